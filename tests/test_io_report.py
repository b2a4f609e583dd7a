"""graspkit report on a small real run (sample, export, render over a folder with a broken asset), read by the
library and opened in a real browser: headless Chromium (Debian's package; scripts/install.sh installs it)."""

from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pytest
from conftest import SAMPLES, run_cli

from graspkit.errors import InputError
from graspkit.io.report import collect, write_report

#: The viewer panel's background (``#viewer model-viewer`` in the page's style).
VIEWER_BG = np.array([0xEE, 0xF1, 0xF4])


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """OUT of: sample (the mug and a broken mesh) -> export the mug's grasps as a rigged GLB -> render -> report."""
    tmp = tmp_path_factory.mktemp("report")
    objs = tmp / "objects"
    objs.mkdir()
    shutil.copy(SAMPLES / "mug.obj", objs / "mug.obj")
    (objs / "broken.obj").write_text("v 0 0 0\nv 1 0 0\nf 1 2 7\n")  # a face past the vertex list
    out = tmp / "run"
    assert run_cli(["sample", objs, "-n", "2", "-o", out / "grasps", "-q"]).exit_code == 1  # one asset fails, the batch goes on
    r = run_cli(["export", objs / "mug.obj", "--grasps", out / "grasps" / "mug.grasps.json", "--rig", "-f", "glb", "-o", out / "export", "-q"])
    assert r.exit_code == 0, r.output
    assert run_cli(["render", objs / "mug.obj", "-o", out / "previews", "-q"]).exit_code == 0
    r = run_cli(["report", out])
    assert r.exit_code == 0, r.output
    return out


def test_collect_groups_by_asset_failures_first(run_dir):
    rows = collect(run_dir)
    assert [r.name for r in rows] == ["broken", "mug"]
    broken, mug = rows
    assert broken.status == "failed" and broken.reasons and "broken.obj" in broken.reasons[0]
    assert mug.status == "ok" and set(mug.stages) == {"sample", "export", "render"}
    assert mug.metrics["grasps"] == 2 and "grasp touching_links" in mug.metrics
    assert mug.metrics["sample grasps"] == 2 and mug.metrics["export hands"] == 2  # summary.json's per-file metrics
    assert len(mug.glbs) == 2 and len(mug.previews) == 1  # a rigged GLB per grasp


def test_report_writes_only_its_page_and_files(run_dir):
    assert (run_dir / "report.html").is_file() and (run_dir / "report_files" / "model-viewer-umd.min.js").is_file()
    page = (run_dir / "report.html").read_text()
    assert "https://" not in page and "http://" not in page  # offline: nothing from the network
    assert len(list((run_dir / "report_files" / "glb").glob("*.js"))) == 1


def test_report_refuses_a_folder_without_a_run(tmp_path):
    with pytest.raises(InputError, match="summary.json"):
        write_report(tmp_path)
    r = run_cli(["report", tmp_path / "nowhere"])
    assert r.exit_code == 1 and "not a folder" in r.output


def _chromium():
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.fail("Chromium is not installed: run scripts/install.sh as root (apt-get install chromium)")
    return [exe, "--headless=new", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--window-size=1400,900"]


def test_browser_table_has_a_row_per_asset(run_dir):
    dom = subprocess.run([*_chromium(), "--virtual-time-budget=3000", "--dump-dom", (run_dir / "report.html").as_uri()],
                         capture_output=True, text=True, timeout=120).stdout
    assert re.findall(r'<tr data-asset="([^"]+)"', dom) == ["broken", "mug"]
    assert 'class="failures"' in dom and "1 failed" in dom


def test_browser_page_fits_1400_px_and_switches_grasps(run_dir):
    dom = subprocess.run([*_chromium(), "--virtual-time-budget=8000", "--dump-dom", (run_dir / "report.html").as_uri() + "#view=mug&grasp=1"],
                         capture_output=True, text=True, timeout=120).stdout
    width = re.search(r'data-scroll-width="(\d+)"', dom)
    assert width and int(width.group(1)) <= 1400, width and width.group(1)  # no horizontal scrolling in a 1400 px window
    nav = re.search(r'<nav id="viewer-grasps">(.*?)</nav>', dom).group(1)
    assert re.findall(r"<button[^>]*>(grasp \d)</button>", nav) == ["grasp 1", "grasp 2"]
    assert re.search(r'<button class="on">grasp 2</button>', nav)  # #view=mug&grasp=1 opened the second grasp
    assert "height: 200px" in (run_dir / "report.html").read_text()  # previews 200 px high (each view of a tile)


def test_browser_3d_view_renders(run_dir, tmp_path):
    """The page opened at #view=mug shows the viewer with the mug and its rigged hand: the panel is not blank."""
    from PIL import Image

    shot = tmp_path / "report.png"
    for budget_ms in (12000, 30000, 60000):  # on a busy machine the viewer may not have drawn within the first budget
        subprocess.run([*_chromium(), f"--virtual-time-budget={budget_ms}", f"--screenshot={shot}", (run_dir / "report.html").as_uri() + "#view=mug"],
                       capture_output=True, text=True, timeout=240)
        img = np.asarray(Image.open(shot).convert("RGB")).astype(int)
        panel = img[60:, img.shape[1] * 55 // 100:]  # the viewer: the right 48 % of the window, below its title bar
        drawn = (np.abs(panel - VIEWER_BG).sum(-1) > 40).mean()
        if drawn > 0.05:
            break
    assert drawn > 0.05, drawn  # the object and the hand cover part of the panel
    skin = (np.abs(panel - np.array([245, 205, 185])).sum(-1) < 60).mean()
    assert skin > 0.01, skin  # the hand's colour is there
