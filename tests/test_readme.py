"""The README is the front door: it stays short, its Python example runs, and the names it promises exist."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys

from conftest import ROOT, SAMPLES

README = ROOT / "README.md"


def _python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_readme_is_a_front_door():
    text = README.read_text()
    assert len(text.splitlines()) <= 300 and len(text.encode()) <= 30_000
    for page in re.findall(r"`(docs/[\w/.-]+\.md)`", text):  # every page it names is there
        assert (ROOT / page).is_file(), page
    for pic in re.findall(r"\]\((docs/[^)]+)\)", text):
        assert (ROOT / pic).is_file(), pic


def test_readme_python_example_runs(tmp_path):
    """The example, run as a user would from a folder holding the samples: it writes the grasp file it says and
    prints a volume and a displacement."""
    (block,) = _python_blocks()
    shutil.copytree(SAMPLES, tmp_path / "samples")
    (tmp_path / "example.py").write_text(block)
    proc = subprocess.run([sys.executable, "example.py"], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    from graspkit.hand.params import GraspSet

    grasps = GraspSet.load(tmp_path / "mug.grasps.json")
    assert grasps.params.shape == (4, 61)
    volume, line = proc.stdout.strip().splitlines()
    assert 0.0 <= float(volume) < 5.0  # cm³: refined hands barely enter the mug
    mm, shape = line.split(" ", 1)
    assert float(mm) > 1.0 and shape.startswith("(9253, 3)")  # the toy is dented, every vertex kept


def test_public_api_names_resolve_without_loading_torch():
    code = ("import sys, graspkit; names = graspkit.__all__; assert 'torch' not in sys.modules; "
            "assert 'load_mesh' in dir(graspkit); [getattr(graspkit, n) for n in names]; print(len(names))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert int(proc.stdout) >= 15
