#!/usr/bin/env bash
# Press one hand into every soft asset of a folder and look at the results:
#   deform (FEM by default) -> Taubin-smoothed variant -> previews coloured by nothing but shape -> USD + GLB with the hand.
#
#   commands/soft-press.sh OUT_DIR HAND OBJECT_OR_FOLDER...     (HAND: a mesh, or a grasp file .json/.npz)
#   METHOD=arap commands/soft-press.sh graspkit-out/press samples/hand.ply samples/toy.obj
#
# METHOD: fem (default; needs graspkit[datagen]), graph or arap. Resumable: rerun the same line and finished outputs are
# skipped; a failed asset is reported by its stage and the others go on; exit status 1 when any stage had a failure.
set -uo pipefail
if [ $# -lt 3 ]; then
  echo "usage: $0 OUT_DIR HAND OBJECT_OR_FOLDER..." >&2
  exit 2
fi
out=$1; hand=$2; shift 2
gk=${GRASPKIT:-graspkit}
method=${METHOD:-fem}
status=0
run() { "$@" || { rc=$?; [ $rc -eq 2 ] && exit 2; status=1; }; }

run $gk deform "$@" "$hand" --method "$method" -o "$out/deformed" --skip-existing -q
run $gk deform "$@" "$hand" --method "$method" --smooth -o "$out/deformed_smooth" --skip-existing -q
run $gk render "$out/deformed" -o "$out/previews" --skip-existing -q
case "$hand" in
  *.json|*.npz) hand_mesh_dir="$out/hand"; run $gk hand "$hand" -o "$hand_mesh_dir" --skip-existing -q
                hand_mesh=$(ls "$hand_mesh_dir"/*.ply 2>/dev/null | head -1) ;;
  *) hand_mesh=$hand ;;
esac
if [ -n "${hand_mesh:-}" ]; then
  run $gk export "$out/deformed" --hand "$hand_mesh" -f usda -f glb -o "$out/export" --skip-existing -q
fi
echo "soft-press: outputs in $out (deformed, deformed_smooth, previews, export); status $status"
exit $status
