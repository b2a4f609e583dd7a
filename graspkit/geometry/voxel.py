"""voxel
=====

The voxel hierarchy of DVQ-VAE-2 (section IV.A, Mesh UFormer inputs): the mesh is voxel-clustered at sizes
{0, O/16, O/8}, where O is the object size, giving L meshes M_1..M_L (M_1 the input itself), and KD-tree
nearest neighbours give the point-to-point mapping T_l from every vertex of M_l to a vertex of M_{l+1}.

Definition of O (the paper leaves it open): the largest extent of the axis-aligned bounding box, in metres.
A 10 cm mug thus gets 6.25 mm and 12.5 mm voxels.

Letters: V_l vertices of level l, F_l its faces.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from graspkit.errors import InputError, SchemaError
from graspkit.geometry.meshio import save_npz_atomic
from graspkit.geometry.solid import vertex_normals

if TYPE_CHECKING:
    import trimesh

SCHEMA = "graspkit.voxel_hierarchy"
SCHEMA_VERSION = 1


@dataclass
class HierarchyConfig:
    """How the hierarchy is built."""

    #: Voxel sizes as fractions of the object size O; 0 keeps the input mesh (the paper: {0, 1/16, 1/8}).
    fractions: tuple[float, ...] = (0.0, 1.0 / 16.0, 1.0 / 8.0)


@dataclass
class Level:
    """One level of the hierarchy.

    vertices : (V_l, 3) float64, metres
    faces : (F_l, 3) int64
    normals : (V_l, 3) float64, unit vertex normals (area-weighted face normals)
    voxel_size : float, metres (0 for the input mesh)
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    voxel_size: float


@dataclass
class VoxelHierarchy:
    """Meshes M_1..M_L and mappings T_1..T_{L-1}.

    maps[l] : (V_l,) int64, index into levels[l + 1].vertices of the nearest vertex (T_l: M_l -> M_{l+1}).
    object_size : O in metres (largest bounding-box extent).
    """

    levels: list[Level]
    maps: list[np.ndarray]
    object_size: float
    config: HierarchyConfig = field(default_factory=HierarchyConfig)

    def save(self, path: str | os.PathLike) -> Path:
        """Write the versioned ``.npz`` atomically."""
        arrays: dict[str, np.ndarray] = {
            "schema": np.array(SCHEMA),
            "schema_version": np.array(SCHEMA_VERSION),
            "object_size": np.array(self.object_size),
            "voxel_sizes": np.array([lv.voxel_size for lv in self.levels]),
            "fractions": np.array(self.config.fractions),
        }
        for i, lv in enumerate(self.levels):
            arrays[f"level{i}_vertices"] = lv.vertices
            arrays[f"level{i}_faces"] = lv.faces
            arrays[f"level{i}_normals"] = lv.normals
        for i, m in enumerate(self.maps):
            arrays[f"map{i}"] = m
        return save_npz_atomic(path, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "VoxelHierarchy":
        """Read a hierarchy written by :meth:`save`; raises SchemaError for any other file."""
        data = _load_npz(path, SCHEMA, SCHEMA_VERSION)
        sizes = data["voxel_sizes"]
        levels = [
            Level(data[f"level{i}_vertices"], data[f"level{i}_faces"], data[f"level{i}_normals"], float(sizes[i]))
            for i in range(len(sizes))
        ]
        maps = [data[f"map{i}"] for i in range(len(sizes) - 1)]
        return cls(levels, maps, float(data["object_size"]), HierarchyConfig(tuple(float(x) for x in data["fractions"])))


def _load_npz(path: str | os.PathLike, schema: str, version: int) -> dict[str, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise SchemaError(f"{path}: not a readable .npz file ({exc})") from exc
    found = str(data.get("schema", "none"))
    if found != schema:
        raise SchemaError(f"{path}: holds {found!r}, expected a {schema!r} file")
    if int(data["schema_version"]) > version:
        raise SchemaError(f"{path}: schema version {int(data['schema_version'])} is newer than this graspkit reads ({version}); upgrade graspkit")
    return data


def object_size(vertices: np.ndarray) -> float:
    """O: the largest extent of the axis-aligned bounding box of (V, 3) metres."""
    v = np.asarray(vertices)
    return float((v.max(axis=0) - v.min(axis=0)).max())


def cluster_vertices(vertices: np.ndarray, faces: np.ndarray, voxel_size: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertex clustering: average the vertices in each voxel, drop faces that collapse.

    Uses open3d's ``simplify_vertex_clustering`` (average contraction).

    Returns (V', 3) float64 metres and (F', 3) int64.
    """
    from graspkit._deps import import_open3d

    o3d = import_open3d()
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(vertices), o3d.utility.Vector3iVector(faces.astype(np.int32)))
    out = mesh.simplify_vertex_clustering(voxel_size=voxel_size, contraction=o3d.geometry.SimplificationContraction.Average)
    out.remove_degenerate_triangles()
    out.remove_duplicated_triangles()
    out.remove_unreferenced_vertices()
    return np.asarray(out.vertices, dtype=np.float64), np.asarray(out.triangles, dtype=np.int64)


def build_hierarchy(mesh: "trimesh.Trimesh", config: HierarchyConfig | None = None) -> VoxelHierarchy:
    """Build the voxel hierarchy of a mesh (metres).

    Level 0 is the mesh itself when the first fraction is 0; each mapping is the nearest vertex of the next,
    coarser level (scipy cKDTree).
    """
    from scipy.spatial import cKDTree

    config = config or HierarchyConfig()
    fr = config.fractions
    if not fr or any(b < a for a, b in zip(fr, fr[1:])) or fr[0] < 0:
        raise InputError(f"voxel fractions must be non-negative and increasing, got {fr}")
    verts = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    size = object_size(verts)
    levels: list[Level] = []
    for f in fr:
        vs = f * size
        if vs == 0:
            v, fc = verts, faces
        else:
            v, fc = cluster_vertices(verts, faces, vs)
            if len(v) == 0:
                raise InputError(f"voxel size {vs:.4g} m collapses the whole mesh; use smaller fractions")
        levels.append(Level(v, fc, vertex_normals(v, fc), vs))
    maps = [cKDTree(levels[i + 1].vertices).query(levels[i].vertices)[1].astype(np.int64) for i in range(len(levels) - 1)]
    return VoxelHierarchy(levels, maps, size, config)


def voxel_clusters(points: np.ndarray, voxel_size: float) -> tuple[np.ndarray, int]:
    """Voxel clustering of a point set, the point-cloud form of ``cluster_vertices`` (which needs faces): points in the
    same cell of a grid of ``voxel_size`` metres (anchored at the points' minimum) form one cluster.

    points : (P, 3) metres. Returns ``assign`` (P,) int64, each point's cluster in [0, M), and M. Clusters are numbered
    in lexicographic order of their cells, so the result does not depend on the order of the points' rows beyond that.
    """
    p = np.asarray(points, dtype=np.float64)
    if voxel_size <= 0:
        raise InputError(f"voxel size must be positive, got {voxel_size}")
    cells = np.floor((p - p.min(axis=0)) / voxel_size).astype(np.int64)
    _, assign = np.unique(cells, axis=0, return_inverse=True)
    assign = assign.reshape(-1).astype(np.int64)
    return assign, int(assign.max()) + 1 if len(assign) else 0


def point_hierarchy(points: np.ndarray, fractions: tuple[float, ...] = (1.0 / 16.0, 1.0 / 8.0), k: int = 16) -> dict:
    """The voxel hierarchy {0, O/16, O/8} of a point cloud (levels: the points, then voxel clusters of the previous
    level's cluster centres) with each level's ``k`` nearest neighbours, for the Mesh UFormer encoder.

    points : (P, 3) metres. Returns {"assign": [(M_l,) int64 map level l -> l + 1], "knn": [(M_l, k) int64 within
    level l, itself first], "sizes": [M_0 = P, M_1, ...]}. A level with fewer than ``k`` points repeats its
    neighbours (every row still has ``k`` entries). The mapping is by voxel membership, the same as the nearest
    coarse vertex for clusters whose centre lies in their own cell.
    """
    from scipy.spatial import cKDTree

    p = np.asarray(points, dtype=np.float64)
    size = object_size(p)
    levels, assigns = [p], []
    for f in fractions:
        a, m = voxel_clusters(levels[-1], f * size)
        centres = np.zeros((m, 3))
        np.add.at(centres, a, levels[-1])
        centres /= np.bincount(a, minlength=m)[:, None]
        assigns.append(a)
        levels.append(centres)
    knn = []
    for lv in levels:
        kk = min(k, len(lv))
        _, idx = cKDTree(lv).query(lv, kk)
        idx = np.asarray(idx, dtype=np.int64).reshape(len(lv), kk)
        if kk < k:
            idx = idx[:, np.arange(k) % kk]
        knn.append(idx)
    return {"assign": assigns, "knn": knn, "sizes": [len(lv) for lv in levels]}
