#!/usr/bin/env bash
# Give every object of an asset folder hands that hold: sample N grasps per object with the learned sampler, each
# kept only when it holds in the strict physics test (graspkit sample --validate), write the hand meshes, export
# each object with its grasps as rigged, animated hands (a reach-and-close per grasp: OBJECT.anim.usda with a
# variant per grasp, OBJECT.grasp_000.anim.glb, ... one hand per GLB), render a preview with the first two hands,
# and write OUT_DIR/report.html (every object's status, metrics, preview and a 3D view that switches grasps and
# plays them; open it from the folder). Resumable: rerun the same line and finished objects are skipped; an object
# that fails (an open mesh, no grasp that holds) is reported and the batch goes on.
#
#   commands/grasp-library.sh OBJECT_DIR OUT_DIR [N=8] [graspkit sample options, e.g. --type pinch, --up z,
#   --near X,Y,Z:R, --max-rounds 20]
set -uo pipefail
if [ $# -lt 2 ]; then
  echo "usage: $0 OBJECT_DIR OUT_DIR [N] [sample options]" >&2
  exit 2
fi
objects=$1; out=$2; n=${3:-8}; shift $(( $# < 3 ? 2 : 3 ))
gk=${GRASPKIT:-graspkit}
status=0
$gk sample "$objects" -n "$n" --validate --meshes -o "$out/grasps" --skip-existing -q "$@" || status=1
for obj in "$objects"/*; do
  name=$(basename "$obj"); name=${name%.*}
  grasps="$out/grasps/$name.grasps.json"
  [ -e "$grasps" ] || continue
  $gk export "$obj" --grasps "$grasps" --animate --format usda --format glb -o "$out/export" --skip-existing -q || status=1
  hands=(); for h in "$out/grasps/$name".hand_00[01].ply; do [ -e "$h" ] && hands+=(--hand "$h"); done
  $gk render "$obj" "${hands[@]}" -o "$out/previews" --skip-existing -q || status=1
done
$gk report "$out" >/dev/null || status=1
echo "grasp-library: $out/report.html" >&2
exit $status
