"""graspkit.grasp.handles: handles found from the shape alone, checked against the broad set's annotations and on
constructed shapes with and without one; the sampler grasps a found handle."""

import numpy as np
import pytest
import trimesh

from graspkit.errors import InputError
from graspkit.grasp.handles import classify_bars, even_samples, find_handle


def _pan() -> trimesh.Trimesh:
    """A 20 x 20 x 6 cm box (too wide for a hand) with a 2.4 cm rod 16 cm long out of its side, metres."""
    body = trimesh.creation.box([0.2, 0.2, 0.06])
    rod = trimesh.creation.cylinder(0.012, 0.17, sections=24)
    rod.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    rod.apply_translation([0.1 + 0.08, 0, 0])
    return trimesh.boolean.union([body, rod], engine="manifold")


def test_a_rod_on_a_wide_body_is_its_handle():
    pan = _pan()
    h = find_handle(pan)
    assert h.found, h.reason
    assert 0.12 <= h.length_m <= 0.18 and 0.018 <= h.width_m <= 0.03
    assert abs(h.axis[0]) > 0.95  # along the rod
    x = h.region.points[:, 0]
    assert np.mean(x > 0.1) >= 0.95  # the region is on the rod, off the box
    assert h.region.area_m2 == pytest.approx(np.pi * 0.024 * 0.16, rel=0.35)


@pytest.mark.parametrize("name, why", [("box", "no bar"), ("rod", "whole object"), ("torus", "no bar")])
def test_no_handle_where_there_is_none(name, why):
    if name == "box":
        mesh = trimesh.creation.box([0.2, 0.12, 0.08])
    elif name == "rod":  # a bar a hand wraps, but nothing else: the whole object is the handle, so none is found
        mesh = trimesh.creation.cylinder(0.012, 0.2, sections=24)
    else:  # a ring of a bar, 24 cm across: a lid's rim, not a handle
        mesh = trimesh.creation.torus(0.11, 0.012, major_sections=96, minor_sections=16)
    h = find_handle(mesh)
    assert not h.found and why in h.reason, h.reason


def test_bars_are_wrapped_cross_sections():
    rod = trimesh.creation.cylinder(0.012, 0.2, sections=32)
    pts, nrm, spacing = even_samples(rod)
    c = classify_bars(pts, nrm, 2.5 * spacing)
    side = np.abs(pts[:, 2]) < 0.06  # the rod's side, away from its ends
    assert c["bar"][side].mean() > 0.9
    assert np.median(c["width"][side, 0]) == pytest.approx(0.024, abs=0.004)
    assert np.abs(c["axis"][side, 2]).min() > 0.9
    box = trimesh.creation.box([0.2, 0.12, 0.08])  # flat faces and edges: no bar
    pts, nrm, spacing = even_samples(box)
    assert not classify_bars(pts, nrm, 2.5 * spacing)["bar"].any()


def test_the_broad_sets_handles_are_found_where_annotated():
    from graspkit.metrics.heldout import broad_annotations, build_broad

    for name in ("hammer", "frying_pan", "jug"):
        h = find_handle(build_broad(name))
        assert h.found, (name, h.reason)
        lo, hi = broad_annotations(name)["handle"]
        inside = ((h.region.points >= lo - 0.005) & (h.region.points <= hi + 0.005)).all(1).mean()
        assert inside >= 0.8, (name, inside)
    for name in ("wine_glass", "mug_on_side", "pen", "dinner_plate"):
        assert not find_handle(build_broad(name)).found, name


def test_the_sample_mug_is_held_anywhere():
    """Its small loop of a handle takes two or three fingers, not a hand: the mug is grasped by body or handle, as
    before (the handle is no bar a hand wraps, or too short)."""
    from pathlib import Path

    from graspkit.geometry.meshio import load_closed_mesh

    h = find_handle(load_closed_mesh(Path(__file__).resolve().parents[1] / "samples" / "mug.obj").mesh)
    assert not h.found and ("too short" in h.reason or "no bar" in h.reason), h.reason


def test_the_sampler_grasps_a_found_handle():
    from graspkit.grasp.learned.config import SampleConfig
    from graspkit.grasp.learned.sampler import sample_grasps

    with pytest.raises(InputError, match="handles"):
        SampleConfig(handles="maybe")
    pan = _pan()
    res = sample_grasps(pan, SampleConfig(n=4, seed=0, region_hold_rounds=0))
    assert res.model["handle"]["used"] and res.model["handle"]["length_cm"] > 12
    assert np.mean(res.grasps.metrics["in_region"]) >= 0.75  # on the rod
    off = sample_grasps(pan, SampleConfig(n=4, seed=0, region_hold_rounds=0, handles="off"))
    assert "handle" not in off.model and "in_region" not in off.grasps.metrics


def test_cli_says_where_the_handle_was_and_no_handle_turns_it_off(tmp_path):
    import json

    from conftest import run_cli

    from graspkit.geometry.meshio import save_mesh

    save_mesh(_pan(), tmp_path / "pan.obj")
    res = run_cli(["sample", tmp_path / "pan.obj", "-n", "2", "--max-rounds", "1", "-o", tmp_path / "a", "-q"])
    assert res.exit_code == 0, res.output
    item = json.loads((tmp_path / "a" / "summary.json").read_text())["items"][0]["metrics"]
    assert item["handle_cm"] > 12 and item["rounds"] == 1
    prov = json.loads((tmp_path / "a" / "pan.grasps.json.prov.json").read_text())
    assert prov["model"]["handle"]["used"] and prov["config"]["handles"] == "auto"
    res = run_cli(["sample", tmp_path / "pan.obj", "-n", "2", "--no-handle", "-o", tmp_path / "b", "-q"])
    assert res.exit_code == 0, res.output
    item = json.loads((tmp_path / "b" / "summary.json").read_text())["items"][0]["metrics"]
    assert "handle_cm" not in item and "rounds" not in item
    assert json.loads((tmp_path / "b" / "pan.grasps.json.prov.json").read_text())["config"]["handles"] == "off"
