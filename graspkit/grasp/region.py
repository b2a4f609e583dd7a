"""region
======

Where on an object a grasp should be (``sample --near``, ``--region``, ``--part``): a part of the object's surface,
held as points sampled on it, and the test of a grasp against it.

* ``near_region``: the surface within a radius of a point;
* ``index_region``: the faces (or the faces around the vertices) a file of indices names, indices as the asset file
  stores them;
* ``part_region``: the faces of an OBJ object, group or material, or of a glTF node or mesh, by name.

A grasp is *in* the region (``region_fit``) when the thumb and at least one finger touch it and at least
``MIN_SHARE`` of the hand's contact points (hand vertices within ``graspkit.grasp.patterns.CONTACT_M`` of the
surface) lie on it. Everything is in the asset's frame, metres (the file's coordinates times the scale
``load_mesh`` applied).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from graspkit.errors import InputError, MeshError

#: A grasp is in the region when at least this share of its contact points lie on it (and thumb and a finger do).
MIN_SHARE = 0.8
#: Surface points sampled per square centimetre of the region (at least ``MIN_POINTS``, at most ``MAX_POINTS``).
POINTS_PER_CM2 = 25.0
MIN_POINTS, MAX_POINTS = 200, 50_000
#: ``--near`` without a radius: metres.
DEFAULT_RADIUS_M = 0.03

__all__ = ["Region", "RegionFit", "near_region", "index_region", "part_region", "parse_near", "region_fit", "MIN_SHARE"]


@dataclass
class Region:
    """A part of an object's surface.

    points : (R, 3) float64, metres, in the asset's frame: sampled on the part (area-weighted) and its vertices.
    tol_m : a point within this of one of ``points`` is on the part (the contact distance plus the sampling's spacing).
    label : what it was made from ("--near 0.05,0,0.04:0.03"), for messages.
    area_m2 : the part's area, square metres.
    """

    points: np.ndarray
    tol_m: float
    label: str
    area_m2: float

    def contains(self, x: np.ndarray) -> np.ndarray:
        """(...,) bool: points (..., 3) metres within ``tol_m`` of the part."""
        from scipy.spatial import cKDTree

        if not hasattr(self, "_tree"):
            self._tree = cKDTree(self.points)
        x = np.asarray(x, dtype=np.float64)
        d, _ = self._tree.query(x.reshape(-1, 3), distance_upper_bound=self.tol_m)
        return np.isfinite(d).reshape(x.shape[:-1])


@dataclass
class RegionFit:
    """Per grasp (K,): ``share`` of its contact points on the region (0 with no contact), whether the ``thumb``
    and another ``finger`` touch it there, and ``ok`` (both, and share >= ``MIN_SHARE``)."""

    share: np.ndarray
    thumb: np.ndarray
    finger: np.ndarray
    ok: np.ndarray

    @classmethod
    def concat(cls, parts: list["RegionFit"]) -> "RegionFit":
        """The fits of several batches of grasps, in order (none: an empty fit)."""
        if not parts:
            return cls(np.zeros(0), *(np.zeros(0, dtype=bool) for _ in range(3)))
        return cls(*(np.concatenate([getattr(p, k) for p in parts]) for k in ("share", "thumb", "finger", "ok")))


def _triangles_region(tri: np.ndarray, label: str, seed: int = 0) -> Region:
    """A region of triangles (T, 3, 3) metres: area-weighted samples (seeded) and the corners."""
    from graspkit.grasp.patterns import CONTACT_M

    tri = np.asarray(tri, dtype=np.float64).reshape(-1, 3, 3)
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)  # (T,) m²
    total = float(area.sum())
    if not len(tri) or total <= 0:
        raise InputError(f"{label}: the region has no surface (no face with an area)")
    n = int(np.clip(total * 1e4 * POINTS_PER_CM2, MIN_POINTS, MAX_POINTS))
    rng = np.random.default_rng(seed)
    pick = rng.choice(len(tri), n, p=area / total)
    u, v = rng.random((2, n))
    flip = u + v > 1
    u, v = np.where(flip, 1 - u, u), np.where(flip, 1 - v, v)
    t = tri[pick]
    pts = t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])
    spacing = float(np.sqrt(total / n))  # metres between neighbouring samples, about
    return Region(np.concatenate([pts, tri.reshape(-1, 3)]), CONTACT_M + spacing, label, total)


def parse_near(text: str) -> tuple[np.ndarray, float]:
    """"X,Y,Z" or "X,Y,Z:R" (metres) -> (centre (3,), radius); ``InputError`` naming what is wrong."""
    head, _, radius = str(text).partition(":")
    try:
        centre = np.array([float(s) for s in head.split(",")], dtype=np.float64)
        r = float(radius) if radius.strip() else DEFAULT_RADIUS_M
    except ValueError:
        raise InputError(f"--near {text!r}: write a point and an optional radius in metres, X,Y,Z[:R] (0.06,0,0.05:0.03)") from None
    if centre.shape != (3,) or not np.isfinite(centre).all() or not np.isfinite(r) or r <= 0:
        raise InputError(f"--near {text!r}: write three finite coordinates and a radius above 0, metres: X,Y,Z[:R]")
    return centre, r


def near_region(mesh, centre, radius_m: float, label: str | None = None) -> Region:
    """The surface of ``mesh`` (metres) within ``radius_m`` of ``centre`` (3,) metres. ``InputError`` when none is."""
    centre = np.asarray(centre, dtype=np.float64)
    label = label or f"--near {','.join(f'{c:g}' for c in centre)}:{radius_m:g}"
    tri = np.asarray(mesh.triangles, dtype=np.float64)  # (T, 3, 3)
    # a triangle is kept when its closest point to the centre is within the radius; the samples are then cut to the ball
    import trimesh

    closest = trimesh.triangles.closest_point(tri, np.repeat(centre[None], len(tri), 0))
    near = np.linalg.norm(closest - centre, axis=1) <= radius_m
    if not near.any():
        d = float(np.linalg.norm(closest - centre, axis=1).min())
        raise InputError(f"{label}: no surface of the object lies within {radius_m:g} m of that point (the nearest is {d:.3g} m away); "
                         "give a point on the object (metres, the asset's frame after --units) or a larger radius")
    reg = _triangles_region(tri[near], label)
    inside = np.linalg.norm(reg.points - centre, axis=1) <= radius_m
    reg.points = reg.points[inside] if inside.sum() >= 4 else reg.points
    return reg


def read_indices(path: str | Path) -> np.ndarray:
    """(N,) int64 indices from a .txt (numbers separated by spaces, commas or newlines; # starts a comment) or .npy;
    ``InputError`` naming what is wrong with the file."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file (--region takes a .txt or .npy of vertex or face indices)")
    if path.suffix.lower() == ".npy":
        try:
            a = np.load(path, allow_pickle=False)
        except (ValueError, OSError, EOFError) as exc:
            raise InputError(f"{path}: not a readable .npy array ({exc}); save the indices with numpy.save") from None
        if a.dtype.kind not in "iu" and not (a.dtype.kind == "f" and np.all(np.mod(a, 1) == 0)):
            raise InputError(f"{path}: holds {a.dtype} values, not integer indices")
        if not a.size:
            raise InputError(f"{path}: holds no index; write the vertex (or, in NAME.faces.npy, face) indices of the region")
        return np.asarray(a, dtype=np.int64).ravel()
    if path.suffix.lower() != ".txt":
        raise InputError(f"{path}: --region takes a .txt or .npy of indices, not {path.suffix or 'a file without an extension'}")
    text = re.sub(r"#[^\n]*", "", path.read_text(errors="replace"))
    tokens = [t for t in re.split(r"[\s,;]+", text) if t]
    bad = next((t for t in tokens if not re.fullmatch(r"[+-]?\d{1,18}", t)), None)  # an int64, at most 18 digits
    if bad is not None:
        what = "is too large to be an index" if re.fullmatch(r"[+-]?\d+", bad) else "is not an index"
        raise InputError(f"{path}: {bad[:40]!r} {what}; write whole numbers separated by spaces, commas or newlines")
    if not tokens:
        raise InputError(f"{path}: holds no index; write the vertex (or, in NAME.faces.txt, face) indices of the region")
    return np.array([int(t) for t in tokens], dtype=np.int64)


def _obj_faces(path: Path) -> tuple[np.ndarray, list[list[int]], list[tuple[str, str, str]]]:
    """An OBJ's vertices (V, 3) file units, its faces (as 0-based vertex lists, file order) and each face's
    (object, group, material) names. Own parser: trimesh's OBJ reader renames groups (``body_1``) and reorders
    vertices when a file has texture coordinates, and both are what an artist's indices and names refer to."""
    verts, faces, names = [], [], []
    obj = grp = mtl = ""
    for line in path.read_text(errors="replace").splitlines():
        parts = line.split()
        if not parts:
            continue
        key = parts[0]
        if key == "v" and len(parts) >= 4:
            verts.append([float(x) for x in parts[1:4]])
        elif key == "f":
            idx = []
            for p in parts[1:]:
                i = int(p.split("/")[0])
                idx.append(i - 1 if i > 0 else len(verts) + i)
            faces.append(idx)
            names.append((obj, grp, mtl))
        elif key == "o":
            obj = " ".join(parts[1:])
        elif key == "g":
            grp = " ".join(parts[1:])
        elif key == "usemtl":
            mtl = " ".join(parts[1:])
    return np.asarray(verts, dtype=np.float64).reshape(-1, 3), faces, names


def _fan(faces: list[list[int]], verts: np.ndarray, path: Path) -> np.ndarray:
    """(T, 3, 3) triangles of polygon faces (fans), in the vertices' units."""
    tris = np.asarray([(f[0], f[k], f[k + 1]) for f in faces for k in range(1, len(f) - 1)], dtype=np.int64).reshape(-1, 3)
    if len(tris) and (tris.min() < 0 or tris.max() >= len(verts)):
        raise MeshError(f"{path}: a face indexes vertex {int(tris.max()) + 1 if tris.max() >= len(verts) else int(tris.min()) + 1} "
                        f"of {len(verts)}; the file is corrupt, re-export the asset")
    return verts[tris]


def _raw(path: Path):
    """(vertices (V, 3), faces as vertex lists, per-face names or None) of a mesh file as stored, file units."""
    if path.suffix.lower() == ".obj":
        try:
            return _obj_faces(path)
        except (ValueError, IndexError) as exc:
            raise MeshError(f"{path}: an OBJ line could not be read for the region ({exc}); re-export the asset") from None
    from graspkit.geometry.meshio import _as_trimesh, _read_any

    g = _as_trimesh(_read_any(path), path, [])
    return np.asarray(g.vertices, dtype=np.float64), [list(f) for f in np.asarray(getattr(g, "faces", np.zeros((0, 3), int)))], None


def index_region(path: str | Path, mesh_path: str | Path, scale: float) -> Region:
    """The region a file of indices names on the asset ``mesh_path`` (indices as that file stores them; scale: metres
    per file unit, ``LoadedMesh.scale``). Vertex indices, unless the file's name ends ``.faces.txt`` / ``.faces.npy``:
    face indices. Vertex indices select every face whose corners are all selected (a single vertex or an edge: the
    faces around it)."""
    path, mesh_path = Path(path), Path(mesh_path)
    idx = read_indices(path)
    label = f"--region {path}"
    verts, faces, _ = _raw(mesh_path)
    by_faces = path.name.lower().endswith((".faces.txt", ".faces.npy"))
    count = len(faces) if by_faces else len(verts)
    bad = idx[(idx < 0) | (idx >= count)]
    if len(bad):
        raise InputError(f"{path}: index {int(bad[0])} is past the {count} {'faces' if by_faces else 'vertices'} of {mesh_path} "
                         f"(0..{count - 1}); indices count from 0 in the order the file stores them")
    if by_faces:
        chosen = [faces[i] for i in np.unique(idx)]
    else:
        sel = np.zeros(len(verts), dtype=bool)
        sel[idx] = True
        chosen = [f for f in faces if sel[f].all()] or [f for f in faces if sel[f].any()]
    if not chosen:
        raise InputError(f"{path}: the vertices it names belong to no face of {mesh_path}")
    return _triangles_region(_fan(chosen, verts, mesh_path) * scale, label)


def part_names(mesh_path: str | Path) -> list[str]:
    """The names ``part_region`` can take in an asset: OBJ objects, groups and materials; glTF nodes and meshes."""
    mesh_path = Path(mesh_path)
    if mesh_path.suffix.lower() == ".obj":
        _, _, names = _raw(mesh_path)
        return sorted({n for triple in names for n in triple if n})
    if mesh_path.suffix.lower() in (".glb", ".gltf"):
        scene = _scene(mesh_path)
        return sorted({*scene.graph.nodes_geometry, *scene.geometry})
    return []


def _scene(path: Path):
    import trimesh

    from graspkit.geometry.meshio import _read_any

    raw = _read_any(path)
    return raw if isinstance(raw, trimesh.Scene) else trimesh.Scene(raw)


def part_region(mesh_path: str | Path, name: str, scale: float) -> Region:
    """The faces of the part called ``name`` (case-insensitive): an OBJ object (``o``), group (``g``) or material
    (``usemtl``); a glTF/GLB node or mesh (its primitives ``NAME``, ``NAME_1``, ... too). ``InputError`` naming the
    parts there are when none is called so."""
    mesh_path = Path(mesh_path)
    want = name.strip().lower()
    label = f"--part {name}"
    suffix = mesh_path.suffix.lower()
    if suffix == ".obj":
        verts, faces, names = _raw(mesh_path)
        chosen = [f for f, triple in zip(faces, names) if want in (n.lower() for n in triple)]
        if chosen:
            return _triangles_region(_fan(chosen, verts, mesh_path) * scale, label)
    elif suffix in (".glb", ".gltf"):
        scene = _scene(mesh_path)
        tris = []
        for node in scene.graph.nodes_geometry:
            transform, geom_name = scene.graph[node]
            names = {node.lower(), str(geom_name).lower()}
            if want in names or any(re.fullmatch(re.escape(want) + r"(_\d+)?", n) for n in names):
                g = scene.geometry[geom_name]
                if hasattr(g, "faces") and len(g.faces):
                    v = np.asarray(g.vertices, dtype=np.float64) @ transform[:3, :3].T + transform[:3, 3]
                    tris.append(v[np.asarray(g.faces)])
        if tris:
            return _triangles_region(np.concatenate(tris) * scale, label)
    else:
        raise InputError(f"{label}: {mesh_path} is a {suffix} file, which has no named parts; use an OBJ (objects, groups, materials) or "
                         "a glTF/GLB (nodes, meshes), or give --near or --region")
    there = part_names(mesh_path)
    raise InputError(f"{label}: {mesh_path} has no part of that name; its parts are: {', '.join(there) if there else '(none named)'}")


def region_fit(hand_vertices: np.ndarray, touch: np.ndarray, weights: np.ndarray, region: Region) -> RegionFit:
    """How K posed hands (vertices (K, V, 3) metres, ``touch`` (K, V) bool their contact points) sit on ``region``;
    ``weights`` (V, 16) the hand's skinning weights (a vertex belongs to the joint that moves it most; MANO order,
    13-15 the thumb)."""
    from graspkit.hand.asset import FINGER_JOINTS

    hv = np.asarray(hand_vertices, dtype=np.float64)
    touch = np.asarray(touch, dtype=bool)
    on = region.contains(hv) & touch  # (K, V)
    n_touch = touch.sum(1)
    share = on.sum(1) / np.maximum(n_touch, 1)
    link = np.asarray(weights).argmax(1)  # (V,)
    thumb = on[:, np.isin(link, FINGER_JOINTS["thumb"])].any(1)
    finger = np.zeros(len(hv), dtype=bool)
    for f, chain in FINGER_JOINTS.items():
        if f != "thumb":
            finger |= on[:, np.isin(link, chain)].any(1)
    return RegionFit(share, thumb, finger, thumb & finger & (share >= MIN_SHARE) & (n_touch > 0))


#: ``--approach`` words: the direction the hand moves in along, in the up axis's terms.
APPROACH_WORDS = ("top", "bottom", "side")
_AXES = {"+x": (1, 0, 0), "-x": (-1, 0, 0), "+y": (0, 1, 0), "-y": (0, -1, 0), "+z": (0, 0, 1), "-z": (0, 0, -1)}


def approach_direction(text: str, up: str = "none") -> tuple[np.ndarray, bool]:
    """``--approach`` as (unit direction (3,), side): the direction the hand moves in along (its palm faces it):
    +x, -x, +y, -y, +z, -z, a vector "X,Y,Z", "top" (down the up axis: from above), "bottom" (up it) or "side"
    (``side`` True: any direction across the up axis; the vector is the up axis). ``up``: "z" or "y" ("none": z)."""
    t = str(text).strip().lower()
    upv = np.array((0.0, 1.0, 0.0) if up == "y" else (0.0, 0.0, 1.0))
    if t in _AXES:
        return np.asarray(_AXES[t], dtype=np.float64), False
    if t in ("x", "y", "z"):
        return np.asarray(_AXES["+" + t], dtype=np.float64), False
    if t == "top":
        return -upv, False
    if t == "bottom":
        return upv, False
    if t == "side":
        return upv, True
    try:
        v = np.array([float(s) for s in t.split(",")], dtype=np.float64)
    except ValueError:
        v = np.zeros(0)
    if v.shape != (3,) or not np.isfinite(v).all() or np.linalg.norm(v) < 1e-9:
        raise InputError(f"--approach {text!r}: give +x, -x, +y, -y, +z, -z, top, bottom, side or a vector X,Y,Z (the way the hand "
                         "moves in, its palm facing it)")
    return v / np.linalg.norm(v), False


def approach_ok(palm_normal: np.ndarray, text: str, up: str = "none", max_deg: float = 45.0) -> np.ndarray:
    """(K,) bool: palm normals (K, 3) (unit, the way the palm faces) within ``max_deg`` of ``--approach text``;
    for "side", within ``max_deg`` of the plane across the up axis."""
    d, side = approach_direction(text, up)
    cos = np.asarray(palm_normal, dtype=np.float64) @ d
    if side:
        return np.abs(cos) <= np.sin(np.radians(max_deg))
    return cos >= np.cos(np.radians(max_deg))
