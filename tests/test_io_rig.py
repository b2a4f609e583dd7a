from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh
from conftest import ROOT, run_cli
from gltf_skin import skinned_meshes

from graspkit.errors import ExportError
from graspkit.hand import HandModel
from graspkit.io.export import ExportScene, export_scene
from graspkit.io.rig import rig_grasps, rig_joint_names

#: glTF is Y-up: a Z-up scene is turned by -90 degrees about X (x, y, z) -> (x, z, -y).
Z_TO_Y = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])
VALIDATOR = ROOT / "js" / "validate_gltf.js"


def _params(n=3, seed=0) -> np.ndarray:
    """(n, 61) grasps with random shapes, orientations, bends of up to ~0.5 rad and offsets of ~10 cm."""
    rng = np.random.default_rng(seed)
    p = np.zeros((n, 61))
    p[:, :10] = rng.normal(size=(n, 10))
    p[:, 10:13] = rng.normal(size=(n, 3))
    p[:, 13:58] = rng.normal(size=(n, 45)) * 0.3
    p[:, 58:] = rng.normal(size=(n, 3)) * 0.1
    return p


def _model_vertices(side: str, p: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        return HandModel(side=side, dtype=torch.float64).pose_grasps(torch.as_tensor(p)).vertices.numpy()


@pytest.mark.parametrize("side", ["right", "left"])
def test_rig_reproduces_the_hand_model(side):
    p = _params()
    rigs = rig_grasps(HandModel(side=side, dtype=torch.float64), p)
    v = _model_vertices(side, p)
    for i, r in enumerate(rigs):
        assert np.abs(r.skinned_vertices() - v[i]).max() < 1e-9
        assert np.allclose(np.linalg.det(r.rotations), 1.0)  # proper rotations, also for the mirrored hand
        assert r.joint_names == rig_joint_names("mano", side) and len(r.joint_names) == 21
        assert (r.parents[1:] < np.arange(1, 21)).all() and r.parents[0] == -1
        assert r.joint_weights.shape[1] == 4 and np.allclose(r.joint_weights.sum(1), 1)
        assert not np.isin(np.arange(16, 21), r.joint_indices[r.joint_weights > 0]).any()  # tips are end joints
        # the bind pose is the grasp's shaped hand at rest (no rotation, no translation)
        with torch.no_grad():
            rest = HandModel(side=side, dtype=torch.float64)(betas=torch.as_tensor(p[i:i + 1, :10]))
        assert np.abs(r.rest_vertices - rest.vertices[0].numpy()).max() < 1e-9
        assert np.abs(r.rest_joints[:16] - rest.joints[0].numpy()).max() < 1e-9


def test_rig_refuses_a_hand_with_pose_correctives():
    model = HandModel(dtype=torch.float64)
    model.posedirs = torch.zeros(model.num_vertices, 3, 135, dtype=torch.float64)
    with pytest.raises(ExportError, match="pose-corrective"):
        rig_grasps(model, _params(1))


def _rig_scene(side="right", n=2):
    p = _params(n)
    obj = trimesh.creation.box((0.06, 0.05, 0.04))
    return ExportScene(object=obj, rigs=rig_grasps(HandModel(side=side, dtype=torch.float64), p)), _model_vertices(side, p)


@pytest.mark.parametrize("side", ["right", "left"])
def test_usd_rig_skinned_by_pxr_equals_the_model(tmp_path, side):
    from pxr import Usd, UsdGeom, UsdSkel, UsdValidation, Vt

    scene, v = _rig_scene(side)
    stage = Usd.Stage.Open(str(export_scene(scene, tmp_path / "rig.usda")))
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z and UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    vset = stage.GetPrimAtPath("/World/Grasps").GetVariantSets().GetVariantSet("grasp")
    assert vset.GetVariantNames() == ["grasp_000", "grasp_001"]
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    for i, name in enumerate(vset.GetVariantNames()):
        vset.SetVariantSelection(name)
        errors = UsdValidation.ValidationContext(validators).Validate(stage)
        assert not errors, [e.GetMessage() for e in errors]
        root = UsdSkel.Root(stage.GetPrimAtPath("/World/Grasps/Hand"))
        assert root
        cache = UsdSkel.Cache()
        cache.Populate(root, Usd.PrimDefaultPredicate)
        (binding,) = cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate)
        skel = binding.GetSkeleton()
        assert list(skel.GetJointNamesAttr().Get()) == list(rig_joint_names("mano", side))
        query = cache.GetSkelQuery(skel)
        assert query.GetAnimQuery().GetPrim().GetName() == "Pose"
        xf = query.ComputeSkinningTransforms(Usd.TimeCode.Default())
        (target,) = binding.GetSkinningTargets()
        rest = UsdGeom.Mesh(target.GetPrim()).GetPointsAttr().Get()
        pts = Vt.Vec3fArray(rest)
        assert target.ComputeSkinnedPoints(xf, pts, Usd.TimeCode.Default())
        assert np.abs(np.array(pts, dtype=np.float64) - v[i]).max() < 1e-4  # 0.1 mm (float32 points: ~1e-7 m)
        assert not np.allclose(np.array(rest), np.array(pts), atol=1e-3)  # the pose comes from the animation, not the points


@pytest.mark.parametrize("side", ["right", "left"])
def test_glb_rig_skinned_by_an_independent_reader_equals_the_model(tmp_path, side):
    scene, v = _rig_scene(side)
    path = export_scene(scene, tmp_path / "rig.glb")
    for i in range(2):
        (hand,) = skinned_meshes(path, scene=i)
        assert hand["joint_names"] == list(rig_joint_names("mano", side))
        assert np.abs(hand["vertices"] - v[i] @ Z_TO_Y.T).max() < 1e-4  # glTF's Y-up, metres
        assert (hand["weights"] >= 0).all() and np.allclose(hand["weights"].sum(1), 1, atol=1e-6)
        assert np.array_equal(hand["faces"], HandModel(side=side).faces.numpy())


def test_glb_rig_passes_the_khronos_validator(tmp_path):
    if shutil.which("node") is None or not (ROOT / "js" / "node_modules" / "gltf-validator").is_dir():
        pytest.fail("the glTF validator is not installed: run scripts/install.sh (needs Node.js and npm)")
    scene, _ = _rig_scene("right", n=3)
    path = export_scene(scene, tmp_path / "rig.glb")
    out = subprocess.run(["node", str(VALIDATOR), str(path)], capture_output=True, text=True, timeout=60)
    report = json.loads(out.stdout)
    assert out.returncode == 0 and report["errors"] == 0 and report["warnings"] == 0, report["messages"]


def test_cli_export_and_hand_rigs(tmp_path):
    from graspkit.hand.params import GraspSet

    p = _params(2)
    GraspSet(p, {"name": HandModel().asset.name, "version": HandModel().asset.version, "side": "right"}).save(tmp_path / "g.grasps.json")
    obj = trimesh.creation.box((0.06, 0.05, 0.04))
    obj.export(tmp_path / "box.obj")
    r = run_cli(["export", tmp_path / "box.obj", "--grasps", tmp_path / "g.grasps.json", "--rig", "-f", "glb", "-f", "usda", "-o", tmp_path / "out", "-q"])
    assert r.exit_code == 0, r.output
    v = _model_vertices("right", p)
    assert sorted(q.name for q in (tmp_path / "out").iterdir() if not q.name.endswith(".json")) == [
        "box.grasp_000.rig.glb", "box.grasp_001.rig.glb", "box.rig.usda"]  # a GLB per grasp: one hand each
    (hand,) = skinned_meshes(tmp_path / "out" / "box.grasp_001.rig.glb", scene=0)
    assert np.abs(hand["vertices"] - v[1] @ Z_TO_Y.T).max() < 1e-4
    r = run_cli(["hand", tmp_path / "g.grasps.json", "-f", "usda", "--rig", "-o", tmp_path / "hands", "-q"])
    assert r.exit_code == 0, r.output
    assert sorted(q.name for q in (tmp_path / "hands").glob("*.usda")) == ["g.grasps.hand_000.usda", "g.grasps.hand_001.usda"]
    r = run_cli(["export", tmp_path / "box.obj", "--rig", "-o", tmp_path / "bad"])
    assert r.exit_code == 2 and "--grasps" in r.output
    r = run_cli(["hand", tmp_path / "g.grasps.json", "-f", "ply", "--rig", "-o", tmp_path / "bad"])
    assert r.exit_code == 2 and "--rig writes" in r.output


BLENDER_SCRIPT = r"""
import json, sys
import numpy
# Debian's Blender 3.4 glTF add-on still uses numpy.bool, which Debian's numpy 1.24 no longer has
if not hasattr(numpy, "bool"):
    numpy.bool = bool
import bpy
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=sys.argv[sys.argv.index("--") + 1])
arm = [o for o in bpy.data.objects if o.type == "ARMATURE"]
mesh = [o for o in bpy.data.objects if o.type == "MESH" and o.find_armature() is not None]
dg = bpy.context.evaluated_depsgraph_get()
ev = mesh[0].evaluated_get(dg)
m = ev.to_mesh()
verts = [list(ev.matrix_world @ v.co) for v in m.vertices]
json.dump({"armatures": len(arm), "bones": [b.name for b in arm[0].data.bones], "vertices": verts}, open(sys.argv[-1], "w"))
"""


@pytest.mark.blender
def test_blender_imports_the_rigged_glb_as_an_armature(tmp_path):
    """Blender (Debian's package) imports the rigged GLB as an armature with the hand's joints, and its evaluated mesh
    (Blender converts glTF's Y-up back to Z-up) lies on ``HandModel``'s vertices within 1 mm."""
    blender = shutil.which("blender")
    assert blender, "install Blender (apt-get install blender) to run the blender tests"
    scene, v = _rig_scene("right", n=1)
    glb = export_scene(scene, tmp_path / "rig.glb")
    (tmp_path / "check.py").write_text(BLENDER_SCRIPT)
    out = tmp_path / "out.json"
    proc = subprocess.run([blender, "-b", "--factory-startup", "--python", str(tmp_path / "check.py"), "--", str(glb), str(out)],
                          capture_output=True, text=True, timeout=300)
    assert out.exists(), proc.stdout[-3000:] + proc.stderr[-3000:]
    rec = json.loads(out.read_text())
    assert rec["armatures"] == 1
    assert set(rig_joint_names()) <= set(rec["bones"]) | {"wrist_r"}
    got = np.asarray(rec["vertices"])
    from scipy.spatial import cKDTree

    d1, _ = cKDTree(got).query(v[0])
    d2, _ = cKDTree(v[0]).query(got)
    print(f"blender: {len(rec['bones'])} bones, mesh within {max(d1.max(), d2.max()) * 1000:.4f} mm of the model")
    assert max(d1.max(), d2.max()) < 1e-3, (d1.max(), d2.max())


def test_rig_joint_names_are_the_hand_joints_with_their_side():
    from graspkit.cli._common import BonesChoice
    from graspkit.hand.asset import JOINT_NAMES
    from graspkit.io.rig import BONE_STYLES

    names = rig_joint_names()
    assert names[:16] == tuple(f"{n}_r" for n in JOINT_NAMES) and all(n.endswith("_tip_r") for n in names[16:])
    assert tuple(c.value for c in BonesChoice) == BONE_STYLES
    for style in BONE_STYLES:
        right, left = rig_joint_names(style, "right"), rig_joint_names(style, "left")
        assert len(set(right)) == len(set(left)) == 21 and not set(right) & set(left)  # every bone says its side
    assert rig_joint_names("unreal")[:2] == ("hand_r", "index_01_r") and rig_joint_names("blender", "left")[0] == "hand.L"
    assert rig_joint_names("unity")[13] == "RightHandThumbProximal"
    with pytest.raises(ExportError):
        rig_joint_names("maya")


@pytest.mark.parametrize("style", ["blender", "unity"])
def test_each_bone_style_is_written_and_read_back(tmp_path, style):
    from pxr import Usd, UsdSkel

    p = _params(1)
    scene = ExportScene(object=None, rigs=rig_grasps(HandModel(dtype=torch.float64), p, bones=style))
    (hand,) = skinned_meshes(export_scene(scene, tmp_path / "rig.glb"), scene=0)
    assert hand["joint_names"] == list(rig_joint_names(style))
    stage = Usd.Stage.Open(str(export_scene(scene, tmp_path / "rig.usda")))
    skel = next(UsdSkel.Skeleton(q) for q in stage.Traverse() if q.IsA(UsdSkel.Skeleton))
    assert list(skel.GetJointNamesAttr().Get()) == list(rig_joint_names(style))
    assert all("." not in j for j in skel.GetJointsAttr().Get())  # valid paths: Blender's hand.R is the path element hand_R
    assert Path(VALIDATOR).is_file()


def test_export_and_hand_name_the_bones_as_asked(tmp_path):
    from conftest import SAMPLES

    res = run_cli(["export", SAMPLES / "toy.obj", "--grasps", SAMPLES / "hand_press.json", "--rig", "--bones", "unreal", "-f", "glb",
                   "-o", tmp_path / "e", "-q"])
    assert res.exit_code == 0
    (hand,) = skinned_meshes(tmp_path / "e" / "toy.grasp_000.rig.glb", scene=0)
    assert hand["joint_names"][:2] == ["hand_r", "index_01_r"]
    res = run_cli(["hand", SAMPLES / "hand_press.json", "--rig", "--bones", "unity", "-f", "glb", "-o", tmp_path / "h", "-q"])
    assert res.exit_code == 0
    (hand,) = skinned_meshes(next((tmp_path / "h").glob("*.glb")), scene=0)
    assert hand["joint_names"][0] == "RightHand"
