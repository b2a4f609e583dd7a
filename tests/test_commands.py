"""The shell recipes in commands/ run end to end (with this interpreter's graspkit)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import trimesh

from conftest import ROOT, SAMPLES


def _env():
    return {**os.environ, "GRASPKIT": f"{sys.executable} -m graspkit"}


def test_pipeline_recipe_with_a_broken_asset(tmp_path):
    assets = tmp_path / "assets"
    assets.mkdir()
    shutil.copy(SAMPLES / "toy.obj", assets / "toy.obj")
    shutil.copy(SAMPLES / "mug.obj", assets / "mug.obj")
    (assets / "broken.stl").write_bytes(b"solid nothing\nendsolid nothing\n")
    out = tmp_path / "out"
    cmd = ["bash", str(ROOT / "commands" / "pipeline.sh"), str(out), str(SAMPLES / "hand.ply"), str(assets)]
    res = subprocess.run(cmd, capture_output=True, text=True, env=_env(), timeout=300)
    assert res.returncode == 1, res.stderr  # the broken asset fails, the others are done
    for f in ("voxels/toy.voxels.npz", "contact/toy.contact.npz", "smooth/toy.smooth.obj", "previews/toy.contact.png",
              "previews/with_hand/mug.png", "export/toy.usda", "export/mug.glb"):
        assert (out / f).is_file(), f
    summary = json.loads((out / "voxels" / "summary.json").read_text())
    assert summary["counts"]["failed"] == 1 and summary["counts"]["ok"] == 2
    smoothed = trimesh.load(out / "smooth" / "toy.smooth.obj", process=False)
    assert len(smoothed.vertices) == len(trimesh.load(SAMPLES / "toy.obj", process=False).vertices)
    # resumable: a second run skips everything that exists
    res2 = subprocess.run(cmd, capture_output=True, text=True, env=_env(), timeout=300)
    assert res2.returncode == 1
    assert json.loads((out / "export" / "summary.json").read_text())["counts"]["skipped"] == 2


def test_previews_recipe(tmp_path):
    assets = tmp_path / "assets"
    assets.mkdir()
    shutil.copy(SAMPLES / "mug.obj", assets / "mug.obj")
    out = tmp_path / "prev"
    res = subprocess.run(["bash", str(ROOT / "commands" / "previews.sh"), str(assets), str(out)], capture_output=True, text=True,
                         env=_env(), timeout=300)
    assert res.returncode == 0, res.stderr
    assert (out / "mug.png").is_file()
    info = json.loads((out / "info.json").read_text())
    assert info[0]["watertight"] and info[0]["vertices"] == 2028


def test_hand_pictures_recipe(tmp_path):
    res = subprocess.run(["bash", str(ROOT / "commands" / "hand-pictures.sh"), str(tmp_path / "pics")], capture_output=True, text=True,
                         env=_env(), timeout=600)
    assert res.returncode == 0, res.stderr
    names = {p.name for p in (tmp_path / "pics").glob("*.png")}
    for n in ("rest", "parts", "contact_prior", "pinch", "medium_wrap", "disk"):
        assert f"{n}_palm.png" in names and f"{n}_back.png" in names
