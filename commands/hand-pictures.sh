#!/usr/bin/env bash
# Pictures of the bundled hand: rest pose, parts, contact-prior vertices and every canonical grasp, from the back
# and the palm side.
#
#   commands/hand-pictures.sh OUT_DIR          (docs/hand is made with: commands/hand-pictures.sh docs/hand)
set -euo pipefail
if [ $# -lt 1 ]; then
  echo "usage: $0 OUT_DIR" >&2
  exit 2
fi
out=$1
gk=${GRASPKIT:-graspkit}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
$gk hand -g flat -o "$tmp/rest" --force -q
$gk hand -g flat --parts -o "$tmp/parts" --force -q
$gk hand -g flat --prior -o "$tmp/prior" --force -q
mv "$tmp/rest/flat.ply" "$tmp/rest/rest.ply"; mv "$tmp/parts/flat.ply" "$tmp/parts/parts.ply"; mv "$tmp/prior/flat.ply" "$tmp/prior/contact_prior.ply"
grasps=$($gk hand --list | grep -v '^flat$')
args=(); for g in $grasps; do args+=(-g "$g"); done
$gk hand "${args[@]}" -o "$tmp/grasps" --force -q
mkdir -p "$out"
# back of the hand (from above) and palm side (from below), three azimuths each
$gk render "$tmp/rest" "$tmp/parts" "$tmp/prior" "$tmp/grasps" -o "$tmp/back" --force -q --size 256 --azimuth 0 --azimuth 90 --azimuth 200
$gk render "$tmp/rest" "$tmp/parts" "$tmp/prior" "$tmp/grasps" -o "$tmp/palm" --force -q --size 256 --azimuth 0 --azimuth 90 --azimuth 200 --elevation -50
for f in "$tmp"/back/*.png; do
  n=$(basename "$f" .png)
  cp "$f" "$out/${n}_back.png"
  cp "$tmp/palm/$n.png" "$out/${n}_palm.png"
done
echo "hand pictures: $out"
