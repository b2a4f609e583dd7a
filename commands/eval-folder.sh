#!/usr/bin/env bash
# Evaluate a folder of grasp files against a folder of objects: GRASPS/NAME*.json holds grasps on OBJECTS/NAME.obj.
# One `graspkit eval` per object (its summary table and OUT/NAME/eval_summary.json), then one line per object.
#
#   commands/eval-folder.sh GRASP_DIR OBJECT_DIR OUT_DIR [graspkit eval options, e.g. --no-strict]
set -uo pipefail
if [ $# -lt 3 ]; then
  echo "usage: $0 GRASP_DIR OBJECT_DIR OUT_DIR [eval options]" >&2
  exit 2
fi
grasps=$1; objects=$2; out=$3; shift 3
gk=${GRASPKIT:-graspkit}
status=0
for obj in "$objects"/*.obj; do
  name=$(basename "$obj" .obj)
  files=(); for f in "$grasps/$name".*json; do case "$f" in *.prov.json) ;; *) [ -e "$f" ] && files+=("$f") ;; esac; done
  [ ${#files[@]} -gt 0 ] || continue
  $gk eval "${files[@]}" --object "$obj" -o "$out/$name" --skip-existing -q "$@" || status=1
done
python3 - "$out" <<'PY'
import json, sys, pathlib
rows = []
for p in sorted(pathlib.Path(sys.argv[1]).glob("*/eval_summary.json")):
    s = json.loads(p.read_text())
    g = lambda k: (s.get(k) or {}).get("mean")
    rows.append((p.parent.name, s["n_grasps"], g("penetration_volume_cm3[exact]"), g("penetration_volume_cm3[dvq]"), g("sim_displacement_cm[gtta]"),
                 s.get("contact_ratio_pct[gtta]"), s.get("hold_rate_pct[strict]")))
print(f"{'object':<16}{'n':>4}{'vol exact':>11}{'vol dvq':>10}{'disp gtta':>11}{'contact%':>10}{'hold%':>8}")
f = lambda v: "n/a" if v is None else f"{v:.3g}"
for r in rows:
    print(f"{r[0]:<16}{r[1]:>4}{f(r[2]):>11}{f(r[3]):>10}{f(r[4]):>11}{f(r[5]):>10}{f(r[6]):>8}")
PY
exit $status
