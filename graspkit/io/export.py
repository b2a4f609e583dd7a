"""export
======

Object + hands (+ a deformed object) into USD (``.usda``/``.usdc``/``.usdz``, usd-core) and glTF binary (``.glb``,
trimesh). Exporters are registered by suffix; an unknown suffix lists the available ones.

Frames and units: coordinates are written as graspkit holds them, in metres (USD ``metersPerUnit = 1``). The USD
stage's ``upAxis`` is the input's up axis (``z`` by default: YCB and robotics assets are Z-up). glTF is Y-up by
specification, so for ``.glb`` a Z-up scene is rotated by -90 degrees about X (documented, never a rescale).

USD layout::

    /World                    Xform (default prim)
      /World/NAME             Mesh: the object (``ExportScene.object_name``: the asset's name; "Object" by default)
      /World/NAME_deformed    Mesh: the deformed object, when given ("ObjectDeformed" by default)
      /World/Grasps           Xform with variant set "grasp": one variant per hand (grasp_000, ...), each
                              holding /World/Grasps/Hand (Mesh)

Rigged hands (``ExportScene.rigs``, ``graspkit.io.rig``): in USD each variant holds /World/Grasps/Hand as a SkelRoot
with its Skeleton (the rig's joints, bind and rest transforms), the Mesh bound to it (``primvars:skel:jointIndices``
/ ``jointWeights``, four per vertex) and a SkelAnimation, Pose, with the grasp's joint rotations. In glTF, one scene
per grasp (the first is the default), each with the object and a skinned hand: one node per joint named after it,
the grasp as the nodes' rotations, ``skin`` with inverse bind matrices, JOINTS_0 / WEIGHTS_0. glTF is written with
pygltflib (trimesh writes no skins).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from graspkit.errors import ExportError
from graspkit.geometry.meshio import atomic_path, write_bytes_atomic

if TYPE_CHECKING:
    import trimesh

    from graspkit.io.rig import HandRig

OBJECT_COLOR = (0.75, 0.75, 0.78)
DEFORMED_COLOR = (0.55, 0.78, 0.45)
HAND_COLOR = (0.91, 0.65, 0.52)


@dataclass
class ExportScene:
    """What goes into an exported file. Meshes in metres."""

    #: The object; None for a file of hands alone (``graspkit hand -f usda|glb``).
    object: "trimesh.Trimesh | None"
    hands: list["trimesh.Trimesh"] = field(default_factory=list)
    deformed: "trimesh.Trimesh | None" = None
    #: Which axis of the data points up: "z" or "y".
    up: str = "z"
    #: Variant/node names for the hands; grasp_000... when empty.
    hand_names: list[str] = field(default_factory=list)
    #: The hands as rigs (``graspkit.io.rig.rig_grasps``), written skinned instead of ``hands``' baked meshes.
    rigs: list["HandRig"] = field(default_factory=list)
    #: The object's name on its node (glTF) and prim (USD, ``/World/NAME``; the deformed one ``NAME_deformed``): the
    #: asset's own name (``graspkit export`` gives the file's stem), made valid for USD (letters, digits, "_").
    object_name: str = "Object"
    #: The inputs' units as read ({"file", "units", "scale_to_m"}: ``LoadedMesh.units_record``), recorded in the file
    #: (USD: the layer's customLayerData["graspkit"], a JSON string; glTF: asset.extras["graspkit"]).
    source_units: list[dict] = field(default_factory=list)
    #: A soft object's shape over each rig's motion: per rig, (T, V, 3) metres, the object's vertices (its faces) at
    #: the motion's frames (``graspkit.deform``); empty: the object is rigid. Written as USD time-sampled points (the
    #: object inside each grasp's variant) and glTF morph targets with a weights animation.
    soft_frames: list[np.ndarray] = field(default_factory=list)

    def object_names(self) -> tuple[str, str]:
        """(object, deformed object) names: ``object_name`` made a valid USD prim name (a leading digit gets "_")."""
        name = _usd_name(self.object_name) or "Object"
        name = "_" + name if name[0].isdigit() else name
        return name, ("ObjectDeformed" if name == "Object" else f"{name}_deformed")

    def record(self) -> dict:
        """What the file says of graspkit: its version and the inputs' units."""
        from graspkit import __version__

        return {"version": __version__, "units": "m", "source_units": self.source_units}

    def __post_init__(self):
        if self.rigs and self.hands:
            raise ExportError("give the hands as meshes or as rigs, not both")
        if self.rigs and not self.hand_names:
            self.hand_names = [r.name for r in self.rigs]

    @property
    def n_hands(self) -> int:
        return len(self.rigs) or len(self.hands)

    def names(self) -> list[str]:
        """Variant names: the hand names made valid for USD (letters, digits, '_', '-'; "hand_press.hand" ->
        "hand_press_hand"), unique, else grasp_000, grasp_001, ..."""
        import re

        if self.hand_names:
            clean = [re.sub(r"[^A-Za-z0-9_\-]", "_", n) or "hand" for n in self.hand_names]
            clean = [n if n[0].isalpha() or n[0] == "_" else f"_{n}" for n in clean]
            if len(set(clean)) == len(clean):
                return clean
        return [f"grasp_{i:03d}" for i in range(self.n_hands)]


def _usd_mesh(stage, path: str, mesh: "trimesh.Trimesh", color: tuple[float, float, float]):
    from pxr import Gf, UsdGeom, Vt

    prim = UsdGeom.Mesh.Define(stage, path)
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    prim.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(v.astype(np.float32)))
    prim.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(f), 3, dtype=np.int32)))
    prim.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(f.reshape(-1).astype(np.int32)))
    prim.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(mesh.vertex_normals, dtype=np.float32)))
    prim.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    prim.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    prim.CreateDisplayColorAttr([Gf.Vec3f(*color)])
    lo, hi = v.min(axis=0), v.max(axis=0)
    prim.CreateExtentAttr([Gf.Vec3f(*lo.tolist()), Gf.Vec3f(*hi.tolist())])
    return prim


def _gf_matrix(m: np.ndarray):
    """A column-vector (4, 4) matrix as USD's row-vector Gf.Matrix4d."""
    from pxr import Gf

    return Gf.Matrix4d(np.asarray(m, dtype=np.float64).T.tolist())


def _quaternions(rotations: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations -> (N, 4) unit quaternions (x, y, z, w) (scipy's conversion)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(np.asarray(rotations, dtype=np.float64)).as_quat()


def _usd_name(name: str) -> str:
    """``name`` with what a USD path element cannot hold replaced by "_" (letters, digits and "_" stay)."""
    import re

    return re.sub(r"[^A-Za-z0-9_]", "_", name)


def _joint_paths(rig: "HandRig") -> list[str]:
    """UsdSkel joint paths: each joint's name under its parent's path ("wrist_r/index1_r/index2_r"), made a valid
    path element (Blender's "hand.R" is "hand_R"; the skeleton's jointNames keep the names as they are)."""
    paths: list[str] = []
    for j, p in enumerate(rig.parents):
        name = _usd_name(rig.joint_names[j])
        paths.append(name if p < 0 else f"{paths[p]}/{name}")
    return paths


def _usd_rig(stage, path: str, rig: "HandRig", color: tuple[float, float, float]) -> None:
    """A SkelRoot at ``path``: Skeleton, the skinned Mesh and a SkelAnimation (``Pose``) of the rig's grasp."""
    import trimesh
    from pxr import Gf, UsdSkel, Vt

    root = UsdSkel.Root.Define(stage, path)
    skel = UsdSkel.Skeleton.Define(stage, f"{path}/Skeleton")
    joints = _joint_paths(rig)
    skel.CreateJointsAttr(joints)
    skel.CreateJointNamesAttr(list(rig.joint_names))
    bind = np.linalg.inv(rig.inverse_bind_matrices())  # (N, 4, 4) world rest transforms
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray([_gf_matrix(m) for m in bind]))
    rest = np.tile(np.eye(4), (len(joints), 1, 1))
    rest[:, :3, 3] = rig.local_translations(rest=True)
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray([_gf_matrix(m) for m in rest]))
    anim = UsdSkel.Animation.Define(stage, f"{path}/Pose")
    anim.CreateJointsAttr(joints)

    def quats(rotations: np.ndarray):
        return Vt.QuatfArray([Gf.Quatf(float(w), Gf.Vec3f(float(x), float(y), float(z))) for x, y, z, w in _quaternions(rotations)])

    translations = anim.CreateTranslationsAttr(Vt.Vec3fArray.FromNumpy(rig.local_translations().astype(np.float32)))
    rotations = anim.CreateRotationsAttr(quats(rig.rotations))  # the default: the grasp
    anim.CreateScalesAttr(Vt.Vec3hArray([Gf.Vec3h(1, 1, 1)] * len(joints)))
    if rig.animation is not None:  # time samples at frames 0, 1, ... (the stage's timeCodesPerSecond is the motion's fps)
        a = rig.animation
        local = a.local_translations(rig).astype(np.float32)
        for f in range(len(a.times)):
            translations.Set(Vt.Vec3fArray.FromNumpy(local[f]), float(f))
            rotations.Set(quats(a.rotations[f]), float(f))
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    mesh = _usd_mesh(stage, f"{path}/Mesh", trimesh.Trimesh(rig.rest_vertices, rig.faces, process=False), color)
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
    binding.CreateJointIndicesPrimvar(False, rig.joint_indices.shape[1]).Set(Vt.IntArray.FromNumpy(rig.joint_indices.reshape(-1).astype(np.int32)))
    binding.CreateJointWeightsPrimvar(False, rig.joint_weights.shape[1]).Set(Vt.FloatArray.FromNumpy(rig.joint_weights.reshape(-1).astype(np.float32)))
    binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1.0))
    posed = rig.skinned_vertices()  # the SkelRoot's extent is the posed hand's
    root.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*posed.min(0).tolist()), Gf.Vec3f(*posed.max(0).tolist())]))


def _usd_soft(stage, path: str, mesh: "trimesh.Trimesh", frames: np.ndarray) -> None:
    """The object at ``path`` with its points time-sampled at frames 0 .. T-1 (``frames`` (T, V, 3) metres), its
    default the last frame's shape."""
    import trimesh
    from pxr import Vt

    frames = np.asarray(frames, dtype=np.float64)
    prim = _usd_mesh(stage, path, trimesh.Trimesh(frames[-1], np.asarray(mesh.faces), process=False), OBJECT_COLOR)
    points = prim.GetPointsAttr()
    for t, v in enumerate(frames):
        points.Set(Vt.Vec3fArray.FromNumpy(v.astype(np.float32)), float(t))


#: The modification time stamped into a .usdz (2000-01-01 UTC: valid DOS time in every time zone).
_USDZ_EPOCH = 946684800


def export_usd(scene: ExportScene, path: str | os.PathLike) -> Path:
    """Write a USD stage (.usda text, .usdc binary or .usdz package) atomically."""
    from graspkit._deps import import_pxr

    import_pxr()
    from pxr import Sdf, Usd, UsdGeom, UsdUtils

    path = Path(path)
    if scene.up not in ("y", "z"):
        raise ExportError(f"{path}: up axis must be 'y' or 'z', got {scene.up!r}")
    suffix = path.suffix.lower()
    import tempfile

    with atomic_path(path) as tmp, tempfile.TemporaryDirectory(prefix="graspkit-usdz-") as tmp_dir:
        # a .usdz names its layer after the output (mug.usdz holds mug.usdc), so its bytes do not depend on the
        # temporary file's name
        layer_path = tmp if suffix != ".usdz" else Path(tmp_dir) / f"{path.stem}.usdc"
        stage = Usd.Stage.CreateNew(str(layer_path))
        UsdGeom.SetStageMetersPerUnit(stage, 1.0)
        stage.GetRootLayer().customLayerData = {"graspkit": json.dumps(scene.record())}
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z if scene.up == "z" else UsdGeom.Tokens.y)
        world = UsdGeom.Xform.Define(stage, "/World")
        stage.SetDefaultPrim(world.GetPrim())
        animated = [r.animation for r in scene.rigs if r.animation is not None]
        if animated:  # frames 0 .. T-1 at the motion's rate
            fps = 1.0 / float(np.diff(animated[0].times[:2])[0]) if len(animated[0].times) > 1 else 24.0
            stage.SetStartTimeCode(0.0)
            stage.SetEndTimeCode(float(max(len(a.times) for a in animated) - 1))
            stage.SetTimeCodesPerSecond(fps)
            stage.SetFramesPerSecond(fps)
        obj_name, deformed_name = scene.object_names()
        if scene.object is not None and not scene.soft_frames:  # a soft object is in each grasp's variant, moving
            _usd_mesh(stage, f"/World/{obj_name}", scene.object, OBJECT_COLOR)
        if scene.deformed is not None:
            _usd_mesh(stage, f"/World/{deformed_name}", scene.deformed, DEFORMED_COLOR)
        if scene.n_hands:
            grasps = UsdGeom.Xform.Define(stage, "/World/Grasps").GetPrim()
            vset = grasps.GetVariantSets().AddVariantSet("grasp")
            for i, name in enumerate(scene.names()):
                vset.AddVariant(name)
                vset.SetVariantSelection(name)
                with vset.GetVariantEditContext():
                    if scene.rigs:
                        _usd_rig(stage, "/World/Grasps/Hand", scene.rigs[i], HAND_COLOR)
                        if scene.soft_frames and scene.object is not None:
                            _usd_soft(stage, f"/World/Grasps/{obj_name}", scene.object, scene.soft_frames[i])
                    else:
                        _usd_mesh(stage, "/World/Grasps/Hand", scene.hands[i], HAND_COLOR)
            vset.SetVariantSelection(scene.names()[0])
        stage.GetRootLayer().Save()
        if suffix == ".usdz":
            # the package's zip header carries the layer file's modification time (USD's zip writer reads it): a fixed
            # one (SOURCE_DATE_EPOCH when set, the reproducible-builds convention) keeps two exports byte-identical
            stamp = int(os.environ.get("SOURCE_DATE_EPOCH", _USDZ_EPOCH))
            os.utime(layer_path, (stamp, stamp))
            if not UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(str(layer_path)), str(tmp)):
                raise ExportError(f"{path}: USD could not package the .usdz")
            layer_path.unlink()
    return path


class _GltfBuilder:
    """Accessors, meshes and nodes of one glTF binary (pygltflib's classes over one little-endian buffer)."""

    def __init__(self):
        import pygltflib as g

        self.g, self.blob = g, bytearray()
        self.doc = g.GLTF2(asset=g.Asset(generator="graspkit", version="2.0"), buffers=[g.Buffer()], bufferViews=[], accessors=[],
                           meshes=[], materials=[], nodes=[], scenes=[], skins=[], animations=[])

    def accessor(self, data: np.ndarray, kind: str, target: int | None = None, bounds: bool = False) -> int:
        """Append ``data`` (float32, uint16 or uint32; (n,) or (n, k)) as a buffer view and an accessor of ``kind``."""
        g = self.g
        data = np.ascontiguousarray(data)
        ctype = {np.dtype(np.float32): g.FLOAT, np.dtype(np.uint16): g.UNSIGNED_SHORT, np.dtype(np.uint32): g.UNSIGNED_INT}[data.dtype]
        while len(self.blob) % 4:
            self.blob.append(0)
        raw = data.astype(data.dtype.newbyteorder("<")).tobytes()
        self.doc.bufferViews.append(g.BufferView(buffer=0, byteOffset=len(self.blob), byteLength=len(raw), target=target))
        self.blob.extend(raw)
        flat = data.reshape(len(data), -1)
        acc = g.Accessor(bufferView=len(self.doc.bufferViews) - 1, componentType=ctype, count=len(data), type=kind)
        if bounds:
            acc.min, acc.max = flat.min(0).tolist(), flat.max(0).tolist()
        self.doc.accessors.append(acc)
        return len(self.doc.accessors) - 1

    def material(self, name: str, color: tuple[float, float, float]) -> int:
        g = self.g
        self.doc.materials.append(g.Material(name=name, pbrMetallicRoughness=g.PbrMetallicRoughness(baseColorFactor=[*color, 1.0], metallicFactor=0.0,
                                                                                                  roughnessFactor=0.8), doubleSided=False))
        return len(self.doc.materials) - 1

    def mesh(self, name: str, vertices: np.ndarray, faces: np.ndarray, material: int, extra: dict | None = None) -> int:
        """A triangle mesh (vertices (V, 3) metres, faces (F, 3)) with vertex normals and ``extra`` attributes."""
        import trimesh

        g = self.g
        normals = np.asarray(trimesh.Trimesh(vertices, faces, process=False).vertex_normals, dtype=np.float32)
        attrs = g.Attributes(POSITION=self.accessor(np.asarray(vertices, dtype=np.float32), g.VEC3, g.ARRAY_BUFFER, bounds=True),
                             NORMAL=self.accessor(normals, g.VEC3, g.ARRAY_BUFFER))
        for key, acc in (extra or {}).items():
            setattr(attrs, key, acc)
        idx = self.accessor(np.asarray(faces, dtype=np.uint32).reshape(-1), g.SCALAR, g.ELEMENT_ARRAY_BUFFER)
        self.doc.meshes.append(g.Mesh(name=name, primitives=[g.Primitive(attributes=attrs, indices=idx, material=material, mode=g.TRIANGLES)]))
        return len(self.doc.meshes) - 1

    def node(self, **kw) -> int:
        self.doc.nodes.append(self.g.Node(**kw))
        return len(self.doc.nodes) - 1

    def to_bytes(self) -> bytes:
        self.doc.buffers[0].byteLength = len(self.blob)
        self.doc.set_binary_blob(bytes(self.blob))
        return b"".join(self.doc.save_to_bytes())


def _export_glb_rigged(scene: ExportScene, path: Path) -> Path:
    """glTF binary with one scene per rig: the object and the hand's joints under a root node that turns a Z-up scene
    to glTF's Y-up (-90 degrees about X), and the skinned hand mesh (a root node: its joints place it)."""
    b = _GltfBuilder()
    g = b.g
    root_rot = [0.0, 0.0, 0.0, 1.0] if scene.up == "y" else [-np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5)]
    obj_name, deformed_name = scene.object_names()
    obj_mesh = None if scene.object is None or scene.soft_frames else b.mesh(obj_name, np.asarray(scene.object.vertices), np.asarray(scene.object.faces),
                                                        b.material(obj_name, OBJECT_COLOR))
    def_mesh = None if scene.deformed is None else b.mesh(deformed_name, np.asarray(scene.deformed.vertices), np.asarray(scene.deformed.faces),
                                                          b.material(deformed_name, DEFORMED_COLOR))
    hand_mat = b.material("Hand", HAND_COLOR)
    for r, (name, rig) in enumerate(zip(scene.names(), scene.rigs)):
        soft = scene.soft_frames[r] if scene.soft_frames and scene.object is not None else None
        if soft is not None:  # this grasp's object: the rest shape with a morph target per frame (the displacement)
            soft = np.asarray(soft, dtype=np.float64)
            rest = np.asarray(scene.object.vertices, dtype=np.float64)
            obj_mesh = b.mesh(obj_name, rest, np.asarray(scene.object.faces), b.material(obj_name, OBJECT_COLOR))
            prim = b.doc.meshes[obj_mesh].primitives[0]
            prim.targets = [{"POSITION": b.accessor((v - rest).astype(np.float32), g.VEC3, g.ARRAY_BUFFER, bounds=True)} for v in soft]
            b.doc.meshes[obj_mesh].weights = [0.0] * (len(soft) - 1) + [1.0]  # the node shows the last frame
        extra = {"JOINTS_0": b.accessor(rig.joint_indices.astype(np.uint16), g.VEC4, g.ARRAY_BUFFER),
                 "WEIGHTS_0": b.accessor(rig.joint_weights.astype(np.float32), g.VEC4, g.ARRAY_BUFFER)}
        hand_mesh = b.mesh(name, rig.rest_vertices, rig.faces, hand_mat, extra)
        q = _quaternions(rig.rotations)
        t = rig.local_translations()
        first = len(b.doc.nodes)
        joint_nodes = [b.node(name=rig.joint_names[j], translation=t[j].tolist(), rotation=q[j].tolist()) for j in range(len(rig.parents))]
        for j, p in enumerate(rig.parents):
            if p >= 0:
                b.doc.nodes[first + p].children.append(joint_nodes[j])
        # column-major 4x4 matrices, as glTF stores them
        ibm = b.accessor(np.stack([m.T.reshape(-1) for m in rig.inverse_bind_matrices()]).astype(np.float32), g.MAT4)
        b.doc.skins.append(g.Skin(name=name, inverseBindMatrices=ibm, joints=joint_nodes, skeleton=joint_nodes[0]))
        kids = [] if obj_mesh is None else [b.node(name=obj_name, mesh=obj_mesh)]
        if def_mesh is not None:
            kids.append(b.node(name=deformed_name, mesh=def_mesh))
        if rig.animation is not None:  # one animation per grasp: every joint's rotation and the root's translation
            a = rig.animation
            times = b.accessor(a.times.astype(np.float32), g.SCALAR)
            b.doc.accessors[times].min, b.doc.accessors[times].max = [float(a.times.min())], [float(a.times.max())]
            samplers, channels = [], []
            moving = [j for j in range(len(rig.parents)) if np.ptp(a.rotations[:, j].reshape(len(a.times), -1), axis=0).max() > 0]
            for j in moving:
                out = b.accessor(_quaternions(a.rotations[:, j]).astype(np.float32), g.VEC4)
                samplers.append(g.AnimationSampler(input=times, output=out, interpolation="LINEAR"))
                channels.append(g.AnimationChannel(sampler=len(samplers) - 1, target=g.AnimationChannelTarget(node=joint_nodes[j], path="rotation")))
            root_j = int(np.flatnonzero(rig.parents < 0)[0])
            samplers.append(g.AnimationSampler(input=times, output=b.accessor(a.root_translations.astype(np.float32), g.VEC3), interpolation="LINEAR"))
            channels.append(g.AnimationChannel(sampler=len(samplers) - 1, target=g.AnimationChannelTarget(node=joint_nodes[root_j], path="translation")))
            if soft is not None:  # frame k shows morph target k alone
                samplers.append(g.AnimationSampler(input=times, output=b.accessor(np.eye(len(soft), dtype=np.float32).reshape(-1), g.SCALAR),
                                                   interpolation="LINEAR"))
                channels.append(g.AnimationChannel(sampler=len(samplers) - 1, target=g.AnimationChannelTarget(node=kids[0], path="weights")))
            b.doc.animations.append(g.Animation(name=name, samplers=samplers, channels=channels))
        root = b.node(name=name, rotation=root_rot, children=[*kids, joint_nodes[0]])
        # a skinned mesh's node transform is ignored (its joints place it), so it is a root node of its own
        skinned = b.node(name=f"{name}_mesh", mesh=hand_mesh, skin=len(b.doc.skins) - 1)
        b.doc.scenes.append(g.Scene(name=name, nodes=[root, skinned]))
    b.doc.asset.extras = {"graspkit": scene.record()}
    b.doc.scene = 0
    return write_bytes_atomic(path, b.to_bytes())


def export_glb(scene: ExportScene, path: str | os.PathLike) -> Path:
    """Write a glTF binary with one node per part (object, deformed object, hands), Y-up; rigged hands
    (``scene.rigs``) as one scene per grasp with a skinned hand (see the module docstring)."""
    import trimesh

    path = Path(path)
    if scene.rigs:
        return _export_glb_rigged(scene, path)
    sc = trimesh.Scene()
    rot = np.eye(4) if scene.up == "y" else trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0])

    def add(mesh: "trimesh.Trimesh", name: str, color: tuple[float, float, float]) -> None:
        m = trimesh.Trimesh(np.asarray(mesh.vertices), np.asarray(mesh.faces), process=False)
        m.apply_transform(rot)
        m.visual = trimesh.visual.ColorVisuals(m, face_colors=np.array([*[int(c * 255) for c in color], 255], dtype=np.uint8))
        sc.add_geometry(m, node_name=name, geom_name=name)

    obj_name, deformed_name = scene.object_names()
    if scene.object is not None:
        add(scene.object, obj_name, OBJECT_COLOR)
    if scene.deformed is not None:
        add(scene.deformed, deformed_name, DEFORMED_COLOR)
    for name, hand in zip(scene.names(), scene.hands):
        add(hand, name, HAND_COLOR)
    record = scene.record()

    def tag(tree: dict) -> None:  # the record in the asset's extras, where the rigged writer puts it too
        tree.setdefault("asset", {}).setdefault("extras", {})["graspkit"] = record

    return write_bytes_atomic(path, sc.export(file_type="glb", tree_postprocessor=tag))


EXPORTERS: dict[str, Callable[[ExportScene, str | os.PathLike], Path]] = {
    ".usda": export_usd,
    ".usdc": export_usd,
    ".usdz": export_usd,
    ".usd": export_usd,
    ".glb": export_glb,
}


def export_scene(scene: ExportScene, path: str | os.PathLike) -> Path:
    """Write ``scene`` in the format the suffix of ``path`` names (see EXPORTERS)."""
    suffix = Path(path).suffix.lower()
    fn = EXPORTERS.get(suffix)
    if fn is None:
        raise ExportError(f"{path}: cannot export {suffix or '(no suffix)'!r}; available: {', '.join(sorted(EXPORTERS))}")
    return fn(scene, path)


def write_hand_meshes(grasps, grasp_file: str | os.PathLike, suffix: str = ".grasps.json") -> list[Path]:
    """A PLY hand mesh per grasp of a ``GraspSet`` beside its grasp file (NAME.hand_000.ply, ...; ``suffix``: the
    grasp file's, replaced), on the grasps' side. Returns the paths."""
    import torch

    from graspkit.geometry.meshio import save_mesh
    from graspkit.hand import HandModel

    grasp_file = Path(grasp_file)
    model = HandModel(side=grasps.hand_model.get("side", "right"), dtype=torch.float64)
    with torch.no_grad():
        posed = model.pose_grasps(grasps.params)
    out = [grasp_file.with_name(grasp_file.name.replace(suffix, f".hand_{i:03d}.ply")) for i in range(len(grasps))]
    for i, path in enumerate(out):
        save_mesh(model.to_trimesh(posed, i), path)
    return out
