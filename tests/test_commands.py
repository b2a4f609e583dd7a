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
    from graspkit.io.report import collect

    rows = {r.name: r for r in collect(out)}  # the recipe ends with graspkit report
    assert (out / "report.html").is_file() and set(rows) == {"broken", "mug", "toy"}
    assert rows["broken"].status == "failed" and rows["toy"].status == "ok" and rows["toy"].glbs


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


def test_eval_folder_recipe(tmp_path):
    import numpy as np
    import torch

    from graspkit.grasp.synth.init import initial_placements
    from graspkit.hand import HandModel

    objects, grasps = tmp_path / "objects", tmp_path / "grasps"
    objects.mkdir()
    shutil.copy(SAMPLES / "mug.obj", objects / "mug.obj")
    mug = trimesh.load(objects / "mug.obj")
    initial_placements(mug, HandModel(dtype=torch.float64), 2, np.random.default_rng(0)).save(grasps / "mug.init.json")
    res = subprocess.run(["bash", str(ROOT / "commands" / "eval-folder.sh"), str(grasps), str(objects), str(tmp_path / "out"), "--no-strict"],
                         capture_output=True, text=True, env=_env(), timeout=600)
    assert res.returncode == 0, res.stderr
    summary = json.loads((tmp_path / "out" / "mug" / "eval_summary.json").read_text())
    assert summary["n_grasps"] == 2 and summary["sim_displacement_cm[gtta]"]["n"] == 2
    assert res.stdout.splitlines()[-1].startswith("mug")


def test_soft_press_recipe_with_a_grasp_file(tmp_path):
    assets = tmp_path / "assets"
    assets.mkdir()
    shutil.copy(SAMPLES / "toy.obj", assets / "toy.obj")
    (assets / "broken.obj").write_text("not a mesh\n")
    out = tmp_path / "press"
    cmd = ["bash", str(ROOT / "commands" / "soft-press.sh"), str(out), str(SAMPLES / "hand_press.json"), str(assets)]
    res = subprocess.run(cmd, capture_output=True, text=True, env={**_env(), "METHOD": "arap"}, timeout=600)
    assert res.returncode == 1, res.stderr  # the broken asset fails, the toy is done
    for f in ("deformed/toy.deformed.obj", "deformed_smooth/toy.deformed.obj", "previews/toy.deformed.png", "export/toy.deformed.usda",
              "export/toy.deformed.glb"):
        assert (out / f).is_file(), f
    from pxr import Usd

    stage = Usd.Stage.Open(str(out / "export" / "toy.deformed.usda"))
    assert stage.GetPrimAtPath("/World/Grasps").GetVariantSets().GetVariantSet("grasp").GetVariantNames() == ["hand_press_hand"]
    moved = trimesh.load(out / "deformed" / "toy.deformed.obj", process=False).vertices
    rest = trimesh.load(SAMPLES / "toy.obj", process=False).vertices
    assert 0.005 < abs(moved - rest).max() < 0.03


def test_grasp_library_recipe(tmp_path):
    """A folder of four objects and a broken file at N=4: every object gets at least 4 grasps that hold, its rigged,
    animated exports (a GLB per grasp), a preview and a report row; the broken one fails and the batch goes on."""
    objects = tmp_path / "objects"
    objects.mkdir()
    trimesh.creation.box((0.03, 0.05, 0.09)).export(objects / "box.obj")
    trimesh.creation.cylinder(radius=0.033, height=0.1, sections=48).export(objects / "can.obj")
    trimesh.creation.icosphere(subdivisions=3, radius=0.035).export(objects / "ball.obj")
    shutil.copy(SAMPLES / "mug.obj", objects / "mug.obj")
    (objects / "broken.stl").write_bytes(b"solid nothing\nendsolid nothing\n")
    out = tmp_path / "out"
    cmd = ["bash", str(ROOT / "commands" / "grasp-library.sh"), str(objects), str(out), "4"]
    res = subprocess.run(cmd, capture_output=True, text=True, env=_env(), timeout=900)
    assert res.returncode == 1, res.stderr  # the broken asset fails, the others are done
    for name in ("box", "can", "ball", "mug"):
        grasps = json.loads((out / "grasps" / f"{name}.grasps.json").read_text())
        assert len(grasps["grasps"]) >= 4, name
        assert all(g["metrics"]["holds[strict]"] == 1 for g in grasps["grasps"])
        for f in (f"export/{name}.anim.usda", *(f"export/{name}.grasp_{i:03d}.anim.glb" for i in range(4)), f"previews/{name}.png"):
            assert (out / f).is_file(), f
    res2 = subprocess.run(cmd, capture_output=True, text=True, env=_env(), timeout=600)  # resumable
    assert res2.returncode == 1  # the broken asset still fails
    assert json.loads((out / "grasps" / "summary.json").read_text())["counts"]["skipped"] == 4
    assert json.loads((out / "export" / "summary.json").read_text())["counts"]["skipped"] == 1
    from graspkit.io.report import collect

    rows = {r.name: r for r in collect(out)}  # the recipe ends with graspkit report
    assert (out / "report.html").is_file() and set(rows) == {"box", "can", "ball", "mug", "broken"}
    assert rows["broken"].status == "failed"
    assert len(rows["mug"].glbs) == 4 and rows["mug"].previews and rows["mug"].metrics["grasps"] >= 4