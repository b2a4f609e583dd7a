"""solid
=====

The inside / distance primitives of meshes, one of each (numpy, open3d and manifold3d; no torch):

* ``Solid``: a closed triangle mesh with fast inside, signed-distance, closest-point and ray queries (open3d's
  RaycastingScene), metres;
* ``to_manifold`` / ``to_trimesh``: exact solids (manifold3d) for booleans and volumes;
* ``vertex_normals``: area-weighted vertex normals.

The torch signed-distance grid the grasp closing queries is ``graspkit.geometry.sdf.SDFGrid``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import trimesh
    from manifold3d import Manifold


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V, 3) unit vertex normals: sum of adjacent face normals weighted by area; isolated vertices get 0."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])  # (F, 3), length = 2 * area
    vn = np.zeros_like(v)
    for k in range(3):
        np.add.at(vn, f[:, k], fn)
    norm = np.linalg.norm(vn, axis=1, keepdims=True)
    return np.divide(vn, norm, out=np.zeros_like(vn), where=norm > 0)


def to_manifold(vertices: np.ndarray, faces: np.ndarray) -> "Manifold | None":
    """A manifold3d solid of a mesh (V, 3) metres / (F, 3), or None when the mesh is not a closed 2-manifold
    (manifold3d 3.x flags that in ``status()``, 4.x raises ``ManifoldError``: both mean the same here)."""
    import manifold3d
    from manifold3d import Error, Manifold, Mesh

    not_manifold = getattr(manifold3d, "ManifoldError", ())  # 4.x only; () catches nothing under 3.x
    try:
        man = Manifold(Mesh(vert_properties=np.asarray(vertices, dtype=np.float32), tri_verts=np.asarray(faces, dtype=np.uint32)))
    except not_manifold:
        return None
    return man if man.status() == Error.NoError and man.num_tri() > 0 else None


def to_trimesh(man: "Manifold") -> "trimesh.Trimesh":
    """A manifold3d solid as a trimesh (metres, outward normals)."""
    import trimesh

    mesh = man.to_mesh()
    return trimesh.Trimesh(np.asarray(mesh.vert_properties)[:, :3].astype(np.float64), np.asarray(mesh.tri_verts, dtype=np.int64), process=True)


class Solid:
    """A closed triangle mesh with fast inside / signed-distance queries (open3d RaycastingScene). Metres."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        from graspkit._deps import import_open3d

        self._o3d = o3d = import_open3d()
        self.vertices = np.asarray(vertices, dtype=np.float64)
        self.faces = np.asarray(faces, dtype=np.int64)
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(o3d.core.Tensor(self.vertices.astype(np.float32)), o3d.core.Tensor(self.faces.astype(np.uint32)))

    def inside(self, points: np.ndarray) -> np.ndarray:
        """(P,) bool by ray parity (majority of 3 rays)."""
        if len(points) == 0:
            return np.zeros(0, dtype=bool)
        t = self._o3d.core.Tensor(np.asarray(points, dtype=np.float32))
        return self.scene.compute_occupancy(t, nsamples=3).numpy().astype(bool)

    def first_hit(self, origins: np.ndarray, direction) -> np.ndarray:
        """(P,) distance, metres, from each of ``origins`` (P, 3) along the unit ``direction`` (3,) to the surface;
        inf where the ray leaves without meeting it."""
        o = np.asarray(origins, dtype=np.float32).reshape(-1, 3)
        rays = np.concatenate([o, np.broadcast_to(np.asarray(direction, dtype=np.float32), o.shape)], axis=1)
        return self.scene.cast_rays(self._o3d.core.Tensor(rays))["t_hit"].numpy().astype(np.float64)

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """(P,) metres, negative inside."""
        t = self._o3d.core.Tensor(np.asarray(points, dtype=np.float32))
        return self.scene.compute_signed_distance(t, nsamples=3).numpy().astype(np.float64)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """(P,) unsigned distance to the surface, metres (valid for open meshes and soups too)."""
        t = self._o3d.core.Tensor(np.asarray(points, dtype=np.float32))
        return self.scene.compute_distance(t).numpy().astype(np.float64)

    def closest_points(self, points: np.ndarray) -> np.ndarray:
        """(P, 3) metres: the closest point of the surface to each of ``points`` (P, 3)."""
        t = self._o3d.core.Tensor(np.asarray(points, dtype=np.float32))
        return self.scene.compute_closest_points(t)["points"].numpy().astype(np.float64)

    @property
    def bounds(self) -> np.ndarray:
        return np.stack([self.vertices.min(0), self.vertices.max(0)])
