"""softshapes
==========

Plush-like closed surfaces: a smooth union of ellipsoids, capsules and rounded boxes, meshed from its signed distance by manifold3d's
``Manifold.level_set`` (marching tetrahedra on a body-centred grid: always closed and manifold, near-uniform
triangles). A smooth union, not a boolean one, because (1) plush seams are rounded, and (2) a boolean union's creases
carry slivers that any later smoothing folds into self-intersections, which a tetrahedralizer rejects.

A shape is a list of :class:`Part` (metres) and a blend radius; ``soft_mesh`` meshes it. The polynomial smooth
minimum (Quilez) with radius ``k`` rounds every seam over about ``k``; the ellipsoid distance is Quilez's bound
``k0 (k0 - 1) / k1``, exact on the surface, which is all the level set needs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Part:
    """kind "ellipsoid" (centre a, radii r3), "capsule" (segment a-b, radius r) or "box" (centre a, half-extents r3,
    edges rounded by r), metres."""

    kind: str
    a: tuple
    b: tuple = (0.0, 0.0, 0.0)
    r: float = 0.0
    r3: tuple = (0.0, 0.0, 0.0)

    def to_dict(self) -> dict:
        return {"kind": self.kind, "a": list(self.a), "b": list(self.b), "r": self.r, "r3": list(self.r3)}

    @staticmethod
    def from_dict(d: dict) -> "Part":
        return Part(d["kind"], tuple(d["a"]), tuple(d["b"]), float(d["r"]), tuple(d["r3"]))


def ellipsoid(centre, radii) -> Part:
    return Part("ellipsoid", tuple(map(float, centre)), r3=tuple(map(float, radii)))


def capsule(a, b, r: float) -> Part:
    return Part("capsule", tuple(map(float, a)), tuple(map(float, b)), float(r))


def box(centre, half_extents, rounding: float) -> Part:
    """An axis-aligned box with edges and corners rounded by ``rounding`` (at most its smallest half-extent)."""
    return Part("box", tuple(map(float, centre)), r=float(min(rounding, min(half_extents))), r3=tuple(map(float, half_extents)))


def _sdf_fn(parts: list[Part], blend: float):
    """A python callable (x, y, z) -> signed distance, negative inside (manifold3d wants positive inside: negate)."""
    prims = []
    for p in parts:
        if p.kind == "ellipsoid":
            prims.append((0, p.a, p.r3, None))
        elif p.kind == "capsule":
            ba = tuple(p.b[i] - p.a[i] for i in range(3))
            prims.append((1, p.a, ba, (p.r, max(sum(c * c for c in ba), 1e-18))))
        elif p.kind == "box":
            prims.append((2, p.a, tuple(h - p.r for h in p.r3), p.r))
        else:
            raise ValueError(f"unknown part kind {p.kind!r}")
    k = max(blend, 1e-9)

    # Plain python on floats: manifold3d calls this once per grid point, where numpy's per-call overhead would dominate.
    def sdf(x: float, y: float, z: float) -> float:
        d = None
        for kind, a, s, extra in prims:
            if kind == 0:
                px, py, pz = (x - a[0]) / s[0], (y - a[1]) / s[1], (z - a[2]) / s[2]
                k0 = math.sqrt(px * px + py * py + pz * pz)
                k1 = math.sqrt(px * px / s[0] ** 2 + py * py / s[1] ** 2 + pz * pz / s[2] ** 2)
                di = k0 * (k0 - 1.0) / k1 if k1 > 0 else -min(s)
            elif kind == 1:
                qx, qy, qz = x - a[0], y - a[1], z - a[2]
                h = min(1.0, max(0.0, (qx * s[0] + qy * s[1] + qz * s[2]) / extra[1]))
                di = math.sqrt((qx - s[0] * h) ** 2 + (qy - s[1] * h) ** 2 + (qz - s[2] * h) ** 2) - extra[0]
            else:  # rounded box: exact distance (Quilez), the inner box's distance minus the rounding
                qx, qy, qz = abs(x - a[0]) - s[0], abs(y - a[1]) - s[1], abs(z - a[2]) - s[2]
                di = (math.sqrt(max(qx, 0.0) ** 2 + max(qy, 0.0) ** 2 + max(qz, 0.0) ** 2) + min(max(qx, qy, qz), 0.0)) - extra
            if d is None:
                d = di
            else:
                h = max(k - abs(d - di), 0.0) / k
                d = min(d, di) - h * h * k * 0.25
        return d

    return sdf


def bounds(parts: list[Part], margin: float) -> list[float]:
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for p in parts:
        if p.kind in ("ellipsoid", "box"):
            lo, hi = np.minimum(lo, np.subtract(p.a, p.r3)), np.maximum(hi, np.add(p.a, p.r3))
        else:
            for e in (p.a, p.b):
                lo, hi = np.minimum(lo, np.subtract(e, p.r)), np.maximum(hi, np.add(e, p.r))
    return [*(lo - margin), *(hi + margin)]


def soft_mesh(parts: list[Part], blend: float = 0.006, edge_length: float = 0.005):
    """The closed surface of the smooth union of ``parts`` (metres), triangles of about ``edge_length``: a trimesh with
    outward normals (watertight, genus as the shape)."""
    import trimesh
    from manifold3d import Manifold

    sdf = _sdf_fn(parts, blend)
    man = Manifold.level_set(lambda x, y, z: -sdf(x, y, z), bounds(parts, blend + 2 * edge_length), edge_length)
    mesh = man.to_mesh()
    return trimesh.Trimesh(np.asarray(mesh.vert_properties)[:, :3].astype(np.float64), np.asarray(mesh.tri_verts, dtype=np.int64), process=False)
