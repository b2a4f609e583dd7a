#!/usr/bin/env bash
# Give every object of an asset folder validated hands: synthesize N candidates per object (placement, closing,
# physics), write the validated hand meshes, export each object with its hands as a USD variant set and a GLB, and
# render a preview with the first hand, and write OUT_DIR/report.html (every object's status, metrics, preview and a
# 3D view; open it from the folder). Resumable: rerun the same line and finished objects are skipped; an object
# that fails (open mesh, no grasp found) is reported and the batch goes on.
#
#   commands/grasp-library.sh OBJECT_DIR OUT_DIR [N=24] [graspkit synth options, e.g. --type pinch, or --want 10: rounds
#   of N candidates until 10 per object are validated]
set -uo pipefail
if [ $# -lt 2 ]; then
  echo "usage: $0 OBJECT_DIR OUT_DIR [N] [synth options]" >&2
  exit 2
fi
objects=$1; out=$2; n=${3:-24}; shift $(( $# < 3 ? 2 : 3 ))
gk=${GRASPKIT:-graspkit}
status=0
$gk synth "$objects" -n "$n" --meshes -o "$out/grasps" --skip-existing -q "$@" || status=1
for obj in "$objects"/*; do
  name=$(basename "$obj"); name=${name%.*}
  hands=(); for h in "$out/grasps/$name".hand_*.ply; do [ -e "$h" ] && hands+=(--hand "$h"); done
  if [ ${#hands[@]} -eq 0 ]; then
    [ -e "$out/grasps/$name.grasps.json" ] && echo "$name: no validated grasp" >&2
    continue
  fi
  $gk export "$obj" "${hands[@]}" --format usda --format glb -o "$out/export" --skip-existing -q || status=1
  $gk render "$obj" "${hands[@]:0:2}" -o "$out/previews" --skip-existing -q || status=1
done
$gk report "$out" >/dev/null || status=1
echo "grasp-library: $out/report.html" >&2
exit $status
