from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import sphere

from graspkit.errors import ExportError
from graspkit.io.export import ExportScene, export_scene


def _scene():
    obj = trimesh.creation.box((0.1, 0.06, 0.04))
    hands = [sphere(0.02, (0.07, 0, 0), 2), sphere(0.02, (-0.07, 0, 0), 2)]
    deformed = obj.copy()
    deformed.vertices[0] += [0.001, 0, 0]
    return ExportScene(object=obj, hands=hands, deformed=deformed)


@pytest.mark.parametrize("suffix", [".usda", ".usdc", ".usdz"])
def test_usd_read_back_with_pxr(tmp_path, suffix):
    from pxr import Usd, UsdGeom

    sc = _scene()
    path = export_scene(sc, tmp_path / f"scene{suffix}")
    stage = Usd.Stage.Open(str(path))
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    assert stage.GetDefaultPrim().GetPath() == "/World"
    obj = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Object"))
    assert np.allclose(np.array(obj.GetPointsAttr().Get()), sc.object.vertices, atol=1e-7)
    idx = np.array(obj.GetFaceVertexIndicesAttr().Get()).reshape(-1, 3)
    assert np.array_equal(idx, sc.object.faces)
    assert len(obj.GetNormalsAttr().Get()) == len(sc.object.vertices)
    deformed = UsdGeom.Mesh(stage.GetPrimAtPath("/World/ObjectDeformed"))
    assert np.allclose(np.array(deformed.GetPointsAttr().Get()), sc.deformed.vertices, atol=1e-7)
    grasps = stage.GetPrimAtPath("/World/Grasps")
    vset = grasps.GetVariantSets().GetVariantSet("grasp")
    assert vset.GetVariantNames() == ["grasp_000", "grasp_001"]
    for name, hand in zip(["grasp_000", "grasp_001"], sc.hands):
        vset.SetVariantSelection(name)
        pts = np.array(UsdGeom.Mesh(stage.GetPrimAtPath("/World/Grasps/Hand")).GetPointsAttr().Get())
        assert np.allclose(pts, hand.vertices, atol=1e-7)


def test_usdz_names_its_layer_after_the_output_and_is_reproducible(tmp_path):
    import zipfile

    sc = _scene()
    a = export_scene(sc, tmp_path / "a" / "scene.usdz").read_bytes()
    b = export_scene(sc, tmp_path / "b" / "scene.usdz").read_bytes()
    assert a == b
    with zipfile.ZipFile(tmp_path / "a" / "scene.usdz") as z:
        assert z.namelist() == ["scene.usdc"]
        # the zip header's time is fixed, not the export's (two exports a second apart once differed in CI)
        import time

        from graspkit.io.export import _USDZ_EPOCH

        assert z.infolist()[0].date_time == time.localtime(_USDZ_EPOCH)[:6]


def test_glb_read_back_with_trimesh_y_up(tmp_path):
    sc = _scene()
    path = export_scene(sc, tmp_path / "scene.glb")
    back = trimesh.load(path)
    assert set(back.geometry) == {"Object", "ObjectDeformed", "grasp_000", "grasp_001"}
    obj = back.geometry["Object"]
    # Z-up data rotated to glTF's Y-up: (x, y, z) -> (x, z, -y)
    expected = np.c_[sc.object.vertices[:, 0], sc.object.vertices[:, 2], -sc.object.vertices[:, 1]]
    assert np.allclose(np.sort(obj.vertices, axis=0), np.sort(expected, axis=0), atol=1e-6)
    hand = back.geometry["grasp_000"]
    assert np.allclose(hand.bounds.mean(axis=0), [0.07, 0, 0], atol=1e-3)


def test_unknown_format(tmp_path):
    with pytest.raises(ExportError, match="available"):
        export_scene(_scene(), tmp_path / "scene.fbx")


def test_exports_record_the_inputs_units(tmp_path):
    import json

    import pygltflib
    from pxr import Usd

    units = [{"file": "mug_mm.obj", "units": "mm", "scale_to_m": 0.001}]
    scene = ExportScene(object=sphere(0.03), hands=[sphere(0.01)], source_units=units)
    usd = Usd.Stage.Open(str(export_scene(scene, tmp_path / "a.usda")))
    record = json.loads(usd.GetRootLayer().customLayerData["graspkit"])
    assert record["source_units"] == units and record["units"] == "m"
    glb = pygltflib.GLTF2().load(str(export_scene(scene, tmp_path / "a.glb")))
    assert glb.asset.extras["graspkit"]["source_units"] == units


def test_the_object_carries_the_assets_name_in_usd_and_gltf(tmp_path):
    import trimesh as tm
    from pxr import Usd, UsdGeom

    scene = ExportScene(object=sphere(0.03), deformed=sphere(0.03), hands=[sphere(0.01)], object_name="mug v2")
    assert scene.object_names() == ("mug_v2", "mug_v2_deformed")
    stage = Usd.Stage.Open(str(export_scene(scene, tmp_path / "a.usda")))
    assert UsdGeom.Mesh(stage.GetPrimAtPath("/World/mug_v2")) and UsdGeom.Mesh(stage.GetPrimAtPath("/World/mug_v2_deformed"))
    back = tm.load(export_scene(scene, tmp_path / "a.glb"))
    assert {"mug_v2", "mug_v2_deformed"} <= set(back.geometry)
    assert ExportScene(object=None, object_name="3d-scan").object_names()[0] == "_3d_scan"  # a prim name starts with a letter or _


def test_export_names_the_object_after_its_file(tmp_path):
    from conftest import SAMPLES, run_cli
    from pxr import Usd

    res = run_cli(["export", SAMPLES / "mug.obj", "--hand", SAMPLES / "hand.ply", "-f", "usda", "-o", tmp_path, "-q"])
    assert res.exit_code == 0
    assert Usd.Stage.Open(str(tmp_path / "mug.usda")).GetPrimAtPath("/World/mug").IsValid()
