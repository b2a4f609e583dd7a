#!/usr/bin/env bash
# Browse an asset library: a PNG preview and a geometry summary (watertight, size, volume) for every mesh.
#
#   commands/previews.sh ASSET_FOLDER OUT_DIR [--jobs N]
#
# Broken assets are listed in OUT_DIR/summary.json and do not stop the batch; rerun to resume.
set -uo pipefail
if [ $# -lt 2 ]; then
  echo "usage: $0 ASSET_FOLDER OUT_DIR [--jobs N]" >&2
  exit 2
fi
src=$1; out=$2; shift 2
gk=${GRASPKIT:-graspkit}
$gk render "$src" -o "$out" --skip-existing -q "$@"
status=$?
find "$src" -type f \( -iname '*.obj' -o -iname '*.ply' -o -iname '*.stl' -o -iname '*.off' -o -iname '*.glb' -o -iname '*.gltf' \) -print0 \
  | xargs -0 -r $gk info --json > "$out/info.json" 2> "$out/info.errors.txt"
echo "previews: $out (PNG per asset, summary.json, info.json); status $status"
exit $status
