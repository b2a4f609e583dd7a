"""export
======

Object + hands (+ a deformed object) into USD (``.usda``/``.usdc``/``.usdz``, usd-core) and glTF binary (``.glb``,
trimesh). Exporters are registered by suffix; an unknown suffix lists the available ones.

Frames and units: coordinates are written as graspkit holds them, in metres (USD ``metersPerUnit = 1``). The USD
stage's ``upAxis`` is the input's up axis (``z`` by default: YCB and robotics assets are Z-up). glTF is Y-up by
specification, so for ``.glb`` a Z-up scene is rotated by -90 degrees about X (documented, never a rescale).

USD layout::

    /World                    Xform (default prim)
      /World/Object           Mesh: the object
      /World/ObjectDeformed   Mesh: the deformed object, when given
      /World/Grasps           Xform with variant set "grasp": one variant per hand (grasp_000, ...), each
                              holding /World/Grasps/Hand (Mesh)
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from graspkit.errors import ExportError
from graspkit.meshio import atomic_path, write_bytes_atomic

if TYPE_CHECKING:
    import trimesh

OBJECT_COLOR = (0.75, 0.75, 0.78)
DEFORMED_COLOR = (0.55, 0.78, 0.45)
HAND_COLOR = (0.91, 0.65, 0.52)


@dataclass
class ExportScene:
    """What goes into an exported file. Meshes in metres."""

    object: "trimesh.Trimesh"
    hands: list["trimesh.Trimesh"] = field(default_factory=list)
    deformed: "trimesh.Trimesh | None" = None
    #: Which axis of the data points up: "z" or "y".
    up: str = "z"
    #: Variant/node names for the hands; grasp_000... when empty.
    hand_names: list[str] = field(default_factory=list)

    def names(self) -> list[str]:
        """Variant names: the hand names made valid for USD (letters, digits, '_', '-'; "hand_press.hand" ->
        "hand_press_hand"), unique, else grasp_000, grasp_001, ..."""
        import re

        if self.hand_names:
            clean = [re.sub(r"[^A-Za-z0-9_\-]", "_", n) or "hand" for n in self.hand_names]
            clean = [n if n[0].isalpha() or n[0] == "_" else f"_{n}" for n in clean]
            if len(set(clean)) == len(clean):
                return clean
        return [f"grasp_{i:03d}" for i in range(len(self.hands))]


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
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z if scene.up == "z" else UsdGeom.Tokens.y)
        world = UsdGeom.Xform.Define(stage, "/World")
        stage.SetDefaultPrim(world.GetPrim())
        _usd_mesh(stage, "/World/Object", scene.object, OBJECT_COLOR)
        if scene.deformed is not None:
            _usd_mesh(stage, "/World/ObjectDeformed", scene.deformed, DEFORMED_COLOR)
        if scene.hands:
            grasps = UsdGeom.Xform.Define(stage, "/World/Grasps").GetPrim()
            vset = grasps.GetVariantSets().AddVariantSet("grasp")
            for name, hand in zip(scene.names(), scene.hands):
                vset.AddVariant(name)
                vset.SetVariantSelection(name)
                with vset.GetVariantEditContext():
                    _usd_mesh(stage, "/World/Grasps/Hand", hand, HAND_COLOR)
            vset.SetVariantSelection(scene.names()[0])
        stage.GetRootLayer().Save()
        if suffix == ".usdz":
            if not UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(str(layer_path)), str(tmp)):
                raise ExportError(f"{path}: USD could not package the .usdz")
            layer_path.unlink()
    return path


def export_glb(scene: ExportScene, path: str | os.PathLike) -> Path:
    """Write a glTF binary with one node per part (object, deformed object, hands), Y-up."""
    import trimesh

    path = Path(path)
    sc = trimesh.Scene()
    rot = np.eye(4) if scene.up == "y" else trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0])

    def add(mesh: "trimesh.Trimesh", name: str, color: tuple[float, float, float]) -> None:
        m = trimesh.Trimesh(np.asarray(mesh.vertices), np.asarray(mesh.faces), process=False)
        m.apply_transform(rot)
        m.visual = trimesh.visual.ColorVisuals(m, face_colors=np.array([*[int(c * 255) for c in color], 255], dtype=np.uint8))
        sc.add_geometry(m, node_name=name, geom_name=name)

    add(scene.object, "Object", OBJECT_COLOR)
    if scene.deformed is not None:
        add(scene.deformed, "ObjectDeformed", DEFORMED_COLOR)
    for name, hand in zip(scene.names(), scene.hands):
        add(hand, name, HAND_COLOR)
    return write_bytes_atomic(path, sc.export(file_type="glb"))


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
