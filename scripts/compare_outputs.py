"""Run graspkit's main commands on the samples and fingerprint what they write, to check a change keeps behaviour.

    python scripts/compare_outputs.py record OUT.json      # run the commands, write the fingerprints
    python scripts/compare_outputs.py check OUT.json       # run them again, compare with a recorded file

Every output file is fingerprinted by its bytes, except where a file carries a time or a path: JSON by its content
with timing fields removed, ``.npz`` by its arrays. Exit 1 when a fingerprint differs.
"""

from __future__ import annotations

import hashlib
import io
import json
import re
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: JSON keys that hold a time, a machine or a version, not a result.
VOLATILE = re.compile(r"(second|time|date|elapsed|created|duration|wall|host|pid|machine|python|platform|version|cache|_s$|^s$)", re.I)
#: Config fields removed on purpose (switches measured and not adopted, docs/experiments.md), off at every default:
#: a record made before their removal still matches.
REMOVED = {"rank_effort_weight", "rank_gtta_weight", "retrieve_pool", "retrieve_points"}
#: (name, arguments after ``graspkit``); ``{out}`` is the run's output folder, ``{s}`` the samples folder.
COMMANDS = [
    ("sample", ["sample", "{s}/mug.obj", "-n", "8", "-o", "{out}/sample", "--meshes"]),
    ("sample_raw", ["sample", "{s}/mug.obj", "-n", "8", "--no-refine", "-o", "{out}/sample_raw"]),
    ("deform", ["deform", "{s}/toy.obj", "{s}/hand.ply", "-o", "{out}/deform"]),
    ("deform_fem", ["deform", "{s}/toy.obj", "{s}/hand.ply", "--method", "graph", "-o", "{out}/deform_graph"]),
    ("synth", ["synth", "{s}/mug.obj", "-n", "6", "-o", "{out}/synth"]),
    ("eval", ["eval", "{out}/sample/mug.grasps.json", "--object", "{s}/mug.obj", "-o", "{out}/eval"]),
    ("export", ["export", "{s}/toy.obj", "--hand", "{s}/hand.ply", "-f", "usda", "-f", "glb", "-o", "{out}/export"]),
    ("export_rig", ["export", "{s}/mug.obj", "--grasps", "{out}/sample/mug.grasps.json", "--rig", "-f", "glb", "-f", "usda", "-o", "{out}/export_rig"]),
    ("hand", ["hand", "-g", "power_sphere", "-o", "{out}/hand"]),
    ("contact", ["contact", "{s}/toy.obj", "{s}/hand.ply", "-o", "{out}/contact"]),
    ("voxelize", ["voxelize", "{s}/toy.obj", "-o", "{out}/voxelize"]),
    ("smooth", ["smooth", "{s}/toy.obj", "-o", "{out}/smooth"]),
]


def _clean(obj, out: Path):
    if isinstance(obj, dict):
        return {k: _clean(v, out) for k, v in sorted(obj.items()) if not VOLATILE.search(k) and k not in REMOVED}
    if isinstance(obj, list):
        return [_clean(v, out) for v in obj]
    if isinstance(obj, str):
        return obj.replace(str(out), "<out>").replace(str(ROOT), "<root>")
    return obj


def fingerprint(path: Path, out: Path) -> str:
    """A hash of what ``path`` holds, with the run's output folder ``out`` and the repository's path as placeholders."""
    data = path.read_bytes()
    if path.suffix == ".json":
        return hashlib.sha256(json.dumps(_clean(json.loads(data), out), sort_keys=True).encode()).hexdigest()
    if path.suffix in (".csv", ".usda", ".html"):
        data = data.replace(str(out).encode(), b"<out>").replace(str(ROOT).encode(), b"<root>")
    if path.suffix == ".npz":
        import numpy as np

        h = hashlib.sha256()
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            for k in sorted(z.files):
                a = z[k]
                h.update(k.encode() + str(a.dtype).encode() + str(a.shape).encode() + np.ascontiguousarray(a).tobytes())
        return h.hexdigest()
    if path.suffix == ".usdz":
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            return hashlib.sha256(b"".join(z.read(n) for n in sorted(z.namelist()))).hexdigest()
    return hashlib.sha256(data).hexdigest()


def run(graspkit: str) -> dict:
    out = Path(tempfile.mkdtemp(prefix="gk-compare-"))
    result = {}
    for name, args in COMMANDS:
        argv = [graspkit] + [a.format(out=out, s=ROOT / "samples") for a in args] + ["--quiet"]
        proc = subprocess.run(argv, capture_output=True, text=True, cwd=ROOT)
        files = {}
        sub = out / args[args.index("-o") + 1].rsplit("/", 1)[1]
        for p in sorted(sub.rglob("*")) if sub.is_dir() else []:
            if p.is_file():
                files[str(p.relative_to(sub))] = fingerprint(p, out)
        result[name] = {"rc": proc.returncode, "files": files}
        if proc.returncode:
            result[name]["stderr"] = proc.stderr[-2000:]
    return result


def main(argv: list[str]) -> int:
    if len(argv) != 2 or argv[0] not in ("record", "check"):
        sys.stderr.write(__doc__)
        return 2
    graspkit = str(Path(sys.executable).with_name("graspkit"))
    now = run(graspkit)
    path = Path(argv[1])
    if argv[0] == "record":
        path.write_text(json.dumps(now, indent=1, sort_keys=True) + "\n")
        return 0
    before = json.loads(path.read_text())
    bad = 0
    for name in sorted(set(before) | set(now)):
        a, b = before.get(name, {}), now.get(name, {})
        if a.get("rc") != b.get("rc"):
            bad += 1
            sys.stdout.write(f"{name}: exit {a.get('rc')} -> {b.get('rc')} {b.get('stderr', '')}\n")
        fa, fb = a.get("files", {}), b.get("files", {})
        for f in sorted(set(fa) | set(fb)):
            if fa.get(f) != fb.get(f):
                bad += 1
                sys.stdout.write(f"{name}: {f} differs ({'missing' if f not in fb else 'new' if f not in fa else 'content'})\n")
    sys.stdout.write(f"{sum(len(v.get('files', {})) for v in now.values())} files compared, {bad} differ\n")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
