#!/usr/bin/env bash
# The geometric pipeline over a set of assets, chained through files:
#   voxel hierarchy -> contact map (every level) -> Taubin smoothing of the contact region -> previews -> USD + GLB.
#
#   commands/pipeline.sh OUT_DIR HAND_MESH OBJECT_OR_FOLDER...
#   commands/pipeline.sh graspkit-out/demo samples/hand.ply samples/toy.obj
#
# Resumable: rerun the same line after an interruption and finished outputs are skipped. A failed asset is reported
# by its stage and the recipe goes on; the exit status is 1 when any stage had a failure.
set -uo pipefail
if [ $# -lt 3 ]; then
  echo "usage: $0 OUT_DIR HAND_MESH OBJECT_OR_FOLDER..." >&2
  exit 2
fi
out=$1; hand=$2; shift 2
gk=${GRASPKIT:-graspkit}
status=0
run() { "$@" || { rc=$?; [ $rc -eq 2 ] && exit 2; status=1; }; }

run $gk voxelize "$@" -o "$out/voxels" --skip-existing -q
run $gk contact "$out/voxels" "$hand" -o "$out/contact" --skip-existing -q
run $gk smooth "$@" --mask-dir "$out/contact" -o "$out/smooth" --skip-existing -q
run $gk render "$out/contact" -o "$out/previews" --skip-existing -q
run $gk render "$@" --hand "$hand" -o "$out/previews/with_hand" --skip-existing -q
run $gk export "$@" --hand "$hand" -f usda -f glb -o "$out/export" --skip-existing -q
run $gk report "$out" >/dev/null
echo "pipeline: outputs in $out (voxels, contact, smooth, previews, export; report.html); status $status"
exit $status
