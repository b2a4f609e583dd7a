"""graspkit info: a grasp file is summarised (not printed raw), a mesh says what --units auto would read it as."""

from __future__ import annotations

import numpy as np
import trimesh

from graspkit.hand.params import GraspSet
from graspkit.io.info import describe


def test_a_grasp_file_is_summarised(tmp_path):
    rng = np.random.default_rng(0)
    p = np.zeros((5000, 61))
    p[:, 58:61] = rng.uniform(-0.1, 0.1, (5000, 3))
    g = GraspSet(p, {"name": "graspkit-hand", "version": "1", "side": "left"}, ["pinch"] * 4000 + ["disk"] * 1000, {"holds[strict]": np.ones(5000)})
    for suffix in (".json", ".npz"):
        d = describe(g.save(tmp_path / f"g{suffix}"))
        assert d["kind"] == "grasps" and d["grasps"] == 5000 and d["hand_model"]["side"] == "left"
        assert d["grasp_types"] == {"disk": 1000, "pinch": 4000} and d["metrics"] == ["holds[strict]"]
        lo, hi = np.array(d["transl_box_m"])
        np.testing.assert_allclose(lo, p[:, 58:61].min(0), atol=1e-4)
        np.testing.assert_allclose(hi, p[:, 58:61].max(0), atol=1e-4)
        assert "params" not in str(d)  # no raw record


def test_a_millimetre_mesh_says_how_auto_units_read_it(tmp_path):
    path = tmp_path / "box.obj"
    trimesh.creation.box(extents=(112.5, 50, 30)).export(path)
    d = describe(path)
    assert d["extent_m"][0] == 112.5 and d["units_auto"].startswith("read as mm")
    path_m = tmp_path / "box_m.obj"
    trimesh.creation.box(extents=(0.1, 0.05, 0.03)).export(path_m)
    assert "units_auto" not in describe(path_m)
