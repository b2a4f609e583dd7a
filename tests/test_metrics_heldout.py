"""The broad held-out set (graspkit.metrics.heldout): eight classes of five unseen kinds, built from code, closed
(the scans open, noisy and dense by design), in metres, of the sizes their class names."""

from __future__ import annotations

import numpy as np
import pytest

from graspkit.grasp.synth.objects import PROCEDURAL_KINDS
from graspkit.metrics.heldout import BROAD_CLASSES, build_broad, write_broad_set


@pytest.fixture(scope="module")
def meshes():
    return {name: build_broad(name) for names in BROAD_CLASSES.values() for name in names}


def test_eight_classes_of_five_kinds_none_a_training_kind():
    assert len(BROAD_CLASSES) == 8 and all(len(v) == 5 for v in BROAD_CLASSES.values())
    names = [n for v in BROAD_CLASSES.values() for n in v]
    assert len(set(names)) == 40 and not set(names) & set(PROCEDURAL_KINDS)


def test_every_object_is_closed_centred_and_graspable_sized(meshes):
    for cls, names in BROAD_CLASSES.items():
        for name in names:
            m = meshes[name]
            ext = np.sort(m.extents)
            assert np.allclose((m.bounds[0] + m.bounds[1]) / 2, 0.0, atol=1e-9), name
            assert 0.02 <= ext[-1] <= 0.5, (name, ext)
            if cls == "scans":
                assert not m.is_watertight and 20_000 <= len(m.vertices) <= 50_000, (name, len(m.vertices))
            else:
                assert m.is_watertight and m.volume > 0, name


def test_the_classes_are_what_they_say(meshes):
    for name in BROAD_CLASSES["cartons"]:
        assert 0.08 <= np.sort(meshes[name].extents)[0] <= 0.13, name  # wide: past what the training data held
    for name in BROAD_CLASSES["glassware"]:
        m = meshes[name]
        assert m.volume < 0.35 * m.convex_hull.volume, name  # a hollow bowl on a stem, open at the rim
    for name in ("dinner_plate", "saucer", "serving_tray"):
        ext = np.sort(meshes[name].extents)
        assert ext[0] < 0.2 * ext[-1], name  # flat
    for name in BROAD_CLASSES["small"]:
        assert np.sort(meshes[name].extents)[0] <= 0.015, name  # thin


def test_the_set_is_written_once_per_folder(tmp_path):
    paths = write_broad_set(tmp_path)
    assert sum(len(v) for v in paths.values()) == 40
    first = paths["tools"][0].stat().st_mtime_ns
    write_broad_set(tmp_path)
    assert paths["tools"][0].stat().st_mtime_ns == first


def test_every_scan_closes_into_one_body_of_its_sources_volume(tmp_path):
    """What graspkit sample reads of a scan (``load_closed_mesh``): one closed body, its volume that of the shape
    it scans (the ragged open bottoms are widened and fanned; the crumbs that cuts off are not kept)."""
    from graspkit.geometry.meshio import load_closed_mesh, save_mesh
    from graspkit.metrics.heldout import _SCANNED

    for name in BROAD_CLASSES["scans"]:
        save_mesh(build_broad(name), tmp_path / f"{name}.obj")
        closed = load_closed_mesh(tmp_path / f"{name}.obj").mesh
        assert closed.is_watertight and len(closed.split(only_watertight=False)) == 1, name
        if name in _SCANNED:
            source = build_broad(_SCANNED[name])
            assert abs(closed.volume - source.volume) < 0.08 * source.volume, (name, closed.volume, source.volume)
