"""meshio
======

One loader for the mesh formats artists have (OBJ, PLY, STL, OFF, GLB/GLTF) that survives real assets, and
atomic writers. Everything inside graspkit is in metres; ``units`` says how to read the file.

Letters: V vertices, F faces, P points.
"""

from __future__ import annotations

import functools
import io
import logging
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np

from graspkit.errors import ExportError, MeshError

if TYPE_CHECKING:
    import trimesh

log = logging.getLogger(__name__)

#: File endings the loader reads, lower case, with the dot.
MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")

Units = Literal["auto", "m", "cm", "mm"]

#: Metres per file unit.
UNIT_SCALE = {"m": 1.0, "cm": 0.01, "mm": 0.001}

#: With ``units="auto"``, a largest extent (read as metres) inside this range is taken as metres:
#: from a 5 mm bead to a 2.5 m piece of furniture.
PLAUSIBLE_EXTENT_M = (0.005, 2.5)

#: With ``units="auto"``, an implausible size is read in the unit that brings the largest extent closest
#: (in log scale) to this typical hand-held object size, in metres.
TYPICAL_EXTENT_M = 0.15


@dataclass
class LoadedMesh:
    """A mesh as loaded and repaired, with what was done to it.

    Attributes
    ----------
    mesh : trimesh.Trimesh or None
        The surface, in metres; None for a point cloud.
    points : (P, 3) float64, metres
        The vertices (for a point cloud: its points).
    path : Path
        Where it came from.
    scale : float
        Metres per file unit that was applied (1.0 when the file was in metres).
    watertight : bool
        Whether the repaired surface is closed and manifold.
    repairs : list of str
        Human-readable notes of every repair and warning, in order.
    """

    mesh: "trimesh.Trimesh | None"
    points: np.ndarray
    path: Path
    scale: float = 1.0
    watertight: bool = False
    repairs: list[str] = field(default_factory=list)

    @property
    def is_point_cloud(self) -> bool:
        return self.mesh is None

    def units_record(self) -> dict:
        """What outputs record of this input's units: {"file", "units" (``unit_name``), "scale_to_m" (metres per
        file unit that was applied)}."""
        return {"file": self.path.name, "units": unit_name(self.scale), "scale_to_m": self.scale}

    def require_mesh(self) -> "trimesh.Trimesh":
        """Return the surface, or raise MeshError naming the file when this is a point cloud."""
        if self.mesh is None:
            raise MeshError(f"{self.path}: has no faces (a point cloud); this command needs a triangle mesh")
        return self.mesh


def unit_name(scale: float) -> str:
    """The unit (m, cm, mm: ``UNIT_SCALE``) whose metres per unit ``scale`` is, or "x SCALE" for another factor."""
    return next((u for u, k in UNIT_SCALE.items() if abs(k - scale) <= 1e-12 * k), f"x {scale:g}")


def resolve_scale(extent: float, units: Units, path: Path | str = "<mesh>") -> tuple[float, str | None]:
    """Metres per file unit for a mesh whose largest bounding-box extent is ``extent`` file units.

    Returns the scale and, when ``units="auto"`` converted, a note saying so.
    """
    if units != "auto":
        if units not in UNIT_SCALE:
            raise MeshError(f"{path}: unknown units {units!r}; use one of auto, m, cm, mm")
        return UNIT_SCALE[units], None
    lo, hi = PLAUSIBLE_EXTENT_M
    if extent <= 0 or lo <= extent <= hi:
        return 1.0, None
    best = min(UNIT_SCALE, key=lambda u: abs(math.log(extent * UNIT_SCALE[u] / TYPICAL_EXTENT_M)))
    if best == "m":
        return 1.0, None
    note = (
        f"size {extent:.4g} only makes sense in {best} (largest extent {extent * UNIT_SCALE[best]:.3g} m); "
        f"converted to metres (pass --units m to keep it as is)"
    )
    return UNIT_SCALE[best], note


def _read_any(path: Path) -> object:
    import trimesh

    suffix = path.suffix.lower()
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise MeshError(f"{path}: cannot be read ({exc.strerror or exc}); check the path and its permissions") from exc
    if not data.strip():
        raise MeshError(f"{path}: the file is empty; re-export the asset")
    file_type = suffix.lstrip(".")
    if suffix == ".obj":
        import re

        bad = re.search(rb"^f\b[^\n]*?[ \t]0(?=[/ \t\r\n]|$)", data, re.M)
        if bad:  # trimesh shifts OBJ's 1-based indices by one; a 0 would silently become the last vertex
            line = data.count(b"\n", 0, bad.start()) + 1
            raise MeshError(f"{path}: line {line} has a face index 0, but OBJ indices start at 1; the file is corrupt, re-export the asset")
    kwargs: dict = {"file_type": file_type, "process": False}
    if suffix == ".obj":
        # A textured OBJ whose .mtl or image is missing must still load: geometry is all we need.
        kwargs["skip_materials"] = True
    if suffix == ".gltf":
        # A .gltf references buffers beside it; let trimesh resolve them from the folder.
        kwargs["resolver"] = trimesh.resolvers.FilePathResolver(path.parent)
    try:
        return trimesh.load(io.BytesIO(data), **kwargs)
    except (FileNotFoundError, OSError) as exc:  # a .gltf's external buffer or image that is not beside it
        missing = getattr(exc, "filename", None) or str(exc)
        raise MeshError(f"{path}: references a file that is not there ({missing}); put it beside the {suffix} or export the asset as .glb") from exc
    except (ValueError, IndexError, KeyError, TypeError, AttributeError, UnicodeDecodeError, EOFError) as exc:
        # trimesh's parsers raise a variety of exception types on malformed files.
        raise MeshError(f"{path}: not a readable {file_type.upper()} mesh ({type(exc).__name__}: {exc})") from exc


def _as_trimesh(obj: object, path: Path, repairs: list[str]) -> "trimesh.Trimesh | trimesh.PointCloud":
    import trimesh

    if isinstance(obj, trimesh.Scene):
        geoms = [g for g in obj.dump(concatenate=False) if isinstance(g, (trimesh.Trimesh, trimesh.PointCloud))]
        meshes = [g for g in geoms if isinstance(g, trimesh.Trimesh) and len(g.faces)]
        if meshes:
            if len(meshes) > 1:
                repairs.append(f"scene of {len(meshes)} parts concatenated into one mesh")
                log.warning("%s: scene of %d parts concatenated into one mesh", path, len(meshes))
            return trimesh.util.concatenate(meshes) if len(meshes) > 1 else meshes[0]
        clouds = [g for g in geoms if isinstance(g, trimesh.PointCloud)]
        if clouds:
            return trimesh.PointCloud(np.concatenate([c.vertices for c in clouds]))
        raise MeshError(f"{path}: contains no geometry; re-export the asset with its meshes")
    if isinstance(obj, trimesh.Trimesh):
        if len(obj.faces) == 0:
            if len(obj.vertices):
                return trimesh.PointCloud(obj.vertices)
            raise MeshError(f"{path}: contains no vertices and no faces; re-export the asset")
        return obj
    if isinstance(obj, trimesh.PointCloud):
        return obj
    raise MeshError(f"{path}: holds a {type(obj).__name__}, not a mesh or point cloud")


def repair_mesh(mesh: "trimesh.Trimesh", repairs: list[str] | None = None) -> "trimesh.Trimesh":
    """Merge UV-seam duplicates, drop degenerate/duplicate faces, make winding consistent and normals outward.

    Works on a copy; appends a note to ``repairs`` for each change.
    """
    import trimesh

    notes = repairs if repairs is not None else []
    m = trimesh.Trimesh(vertices=np.asarray(mesh.vertices, dtype=np.float64), faces=np.asarray(mesh.faces), process=False)
    n_v = len(m.vertices)
    # Positions alone decide identity: texture seams and split normals are not geometry.
    m.merge_vertices(merge_tex=True, merge_norm=True)
    if len(m.vertices) < n_v:
        notes.append(f"merged {n_v - len(m.vertices)} duplicate vertices (UV seams)")
    n_f = len(m.faces)
    m.update_faces(m.nondegenerate_faces())
    if len(m.faces) < n_f:
        notes.append(f"removed {n_f - len(m.faces)} degenerate faces")
    n_f = len(m.faces)
    m.update_faces(m.unique_faces())
    if len(m.faces) < n_f:
        notes.append(f"removed {n_f - len(m.faces)} duplicate faces")
    m.remove_unreferenced_vertices()
    if len(m.faces) == 0:
        return m
    was_winding = m.is_winding_consistent
    trimesh.repair.fix_winding(m)
    if not was_winding and m.is_winding_consistent:
        notes.append("made face winding consistent")
    if m.is_watertight:
        if m.volume < 0:
            m.invert()
            notes.append("flipped inward-facing normals")
    return m


def weld_vertices(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Merge vertices at the same position (UV seams split them): welded (W, 3) in order of first appearance (without
    seams, the input itself), faces (F', 3) on them without the ones that collapsed, and the map (V,) from input
    vertex to welded vertex."""
    _, first, inverse = np.unique(v, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    inverse = rank[inverse.ravel()]
    wf = inverse[np.asarray(f)]
    ok = (wf[:, 0] != wf[:, 1]) & (wf[:, 1] != wf[:, 2]) & (wf[:, 0] != wf[:, 2])
    return np.asarray(v)[first[order]], wf[ok], inverse


def _edge_use(mesh: "trimesh.Trimesh") -> np.ndarray:
    """(3F,) how many faces share each of ``mesh.edges`` (the directed edges as the faces run): 1 on a hole's rim,
    2 inside a manifold surface, more at a non-manifold edge."""
    _, inv, count = np.unique(mesh.edges_sorted, axis=0, return_inverse=True, return_counts=True)
    return count[inv.reshape(-1)]


def _pinched_vertices(mesh: "trimesh.Trimesh") -> np.ndarray:
    """Vertices two hole rims pass through (a ragged scan's edge: two boundary edges leave them)."""
    starts = np.asarray(mesh.edges)[_edge_use(mesh) == 1][:, 0]
    v, c = np.unique(starts, return_counts=True)
    return v[c > 1]


def close_holes(mesh: "trimesh.Trimesh", max_loop_vertices: int = 4096) -> tuple["trimesh.Trimesh", int]:
    """A watertight copy of ``mesh`` (V, 3) metres with each hole closed by a fan from its boundary loop's centroid
    (one new vertex per hole; the mesh's own vertices and faces come first, unchanged), and the number of holes closed.
    A hole whose rim passes twice through a vertex (the ragged open bottom of a scan) is first widened by the faces
    around that vertex, a few rings at most, until its rims are simple loops (those faces are then not kept), and open
    crumbs (separate pieces of under 1 % of the faces with a hole of their own: a scan's debris) are dropped.
    Returns the mesh unchanged with 0 when it is already watertight, or when it is not a manifold with simple boundary
    loops of at most ``max_loop_vertices`` vertices (then the copy is not watertight and the caller refuses it).

    Why not trimesh: ``trimesh.repair.fill_holes`` closes only holes of one triangle or quad, and a scan or a cup
    without its lid has larger ones. A fan is right for the usual hole, a missing planar cap; for a strongly
    non-planar loop it is a coarse patch, which is what synthesis needs (a closed object for its signed distance).
    """
    import trimesh

    if mesh.is_watertight:
        return mesh, 0
    original = mesh
    for _ in range(8):
        pinched = _pinched_vertices(mesh)
        if not len(pinched):
            break
        mesh = trimesh.Trimesh(mesh.vertices, np.asarray(mesh.faces)[~np.isin(mesh.faces, pinched).any(1)], process=False)
    # open crumbs (a piece of under 1 % of the faces with a hole of its own: what a scan's ragged edge, or the
    # widening, leaves apart) are debris, not parts of the object; small closed parts stay
    labels = trimesh.graph.connected_component_labels(mesh.face_adjacency, node_count=len(mesh.faces))
    sizes = np.bincount(labels)
    open_faces = np.zeros(len(mesh.faces), dtype=bool)
    open_faces[mesh.edges_face[_edge_use(mesh) == 1]] = True
    open_piece = np.bincount(labels, weights=open_faces, minlength=len(sizes)) > 0
    crumb = (sizes < 0.01 * len(mesh.faces)) & open_piece
    if crumb.any():
        mesh = trimesh.Trimesh(mesh.vertices, np.asarray(mesh.faces)[~crumb[labels]], process=False)
    mesh, closed = _fan_holes(mesh, max_loop_vertices)
    return (mesh, closed) if closed else (original, 0)


def _fan_holes(mesh: "trimesh.Trimesh", max_loop_vertices: int) -> tuple["trimesh.Trimesh", int]:
    """``close_holes``' fans, for a mesh whose rims are simple loops; (mesh, 0) unchanged otherwise."""
    import trimesh

    f = np.asarray(mesh.faces)
    edges = np.asarray(mesh.edges)  # (3F, 2) directed edges (a, b) as the faces run
    use = _edge_use(mesh)
    if (use > 2).any():
        return mesh, 0  # a non-manifold edge: no simple hole boundary to follow
    boundary = edges[use == 1]  # (E, 2): each hole's rim, in the direction of the face it bounds
    nxt: dict[int, int] = {}
    for a, b in boundary:
        if int(a) in nxt:
            return mesh, 0  # two rims through one vertex: not a simple loop
        nxt[int(a)] = int(b)
    verts, faces, loops = [np.asarray(mesh.vertices, dtype=np.float64)], [f], 0
    n = len(verts[0])
    seen: set[int] = set()
    for start in list(nxt):
        if start in seen:
            continue
        loop, v = [], start
        while v not in seen:
            seen.add(v)
            loop.append(v)
            if v not in nxt or len(loop) > max_loop_vertices:
                return mesh, 0
            v = nxt[v]
        if v != start or len(loop) < 3:
            return mesh, 0
        centre = verts[0][loop].mean(axis=0)
        verts.append(centre[None])
        # the rim edge (a, b) runs a -> b in its face, so the patch uses it as b -> a: consistent winding
        faces.append(np.array([[loop[(i + 1) % len(loop)], loop[i], n] for i in range(len(loop))], dtype=f.dtype))
        n += 1
        loops += 1
    closed = trimesh.Trimesh(np.concatenate(verts), np.concatenate(faces), process=False)
    tri = closed.triangles
    volume = float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0)  # signed, m³
    if not closed.is_watertight or abs(volume) < 1e-9:  # a closed sheet (under 1 mm³) is no object
        return mesh, 0
    if volume < 0:
        closed.invert()
    return closed, loops


#: load_mesh refuses coordinates beyond this, metres (1000 km: past it a float64 mesh loses sub-millimetre detail and
#: no asset of a hand's world is there) ...
MAX_COORD_M = 1.0e6
#: ... and meshes smaller than this across, metres (a micrometre; what a wrong unit or a corrupt file gives).
MIN_EXTENT_M = 1.0e-6


def _ply_vertex_count(path: Path, element: str = "vertex") -> int | None:
    """The vertex (or ``element``) count a PLY header declares (None when the header cannot be read)."""
    try:
        with open(path, "rb") as f:
            head = f.read(65536)
    except OSError:
        return None
    end = head.find(b"end_header")
    if not head.startswith(b"ply") or end < 0:
        return None
    for line in head[:end].splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[0] == b"element" and parts[1] == element.encode() and parts[2].isdigit():
            return int(parts[2])
    return None


#: The most faces a mesh may have, unless ``GRASPKIT_MAX_FACES`` says otherwise: a 2.6 M-face mesh took 2.9 GB and
#: 23 s in ``graspkit info`` here, so 10 M faces need about 11 GB and a 20 M-face scan would not fit this 24 GB machine.
DEFAULT_MAX_FACES = 10_000_000


def max_faces() -> int:
    """The face limit: ``GRASPKIT_MAX_FACES`` or ``DEFAULT_MAX_FACES``."""
    value = os.environ.get("GRASPKIT_MAX_FACES", "")
    return int(value) if value.strip().isdigit() else DEFAULT_MAX_FACES


def _declared_faces(path: Path) -> int | None:
    """The face count a PLY header or a binary STL declares, read before parsing (None when it does not say)."""
    suffix = path.suffix.lower()
    if suffix == ".ply":
        return _ply_vertex_count(path, "face")
    if suffix == ".stl":
        try:
            size = path.stat().st_size
            with open(path, "rb") as f:
                head = f.read(84)
        except OSError:
            return None
        if len(head) == 84 and not head.lstrip().startswith(b"solid"):
            n = int(np.frombuffer(head[80:84], dtype="<u4")[0])
            return n if size == 84 + 50 * n else None
    return None


def _too_many_faces(path: Path, n: int, limit: int) -> MeshError:
    return MeshError(f"{path}: has {n:,} faces, more than graspkit's limit of {limit:,} (a 2.6 M-face mesh takes about 3 GB to load and "
                     "check); decimate it first (open3d's simplify_quadric_decimation, Blender's Decimate) or raise the limit with "
                     "GRASPKIT_MAX_FACES")


def load_mesh(path: str | os.PathLike, units: Units = "auto", repair: bool = True, allow_points: bool = False) -> LoadedMesh:
    """Load a mesh (or, with ``allow_points``, a point cloud) from any supported file, in metres.

    Parameters
    ----------
    path : path of an .obj, .ply, .stl, .off, .glb or .gltf file.
    units : how to read coordinates: "m", "cm", "mm", or "auto" (convert when the size only makes sense in cm or mm).
    repair : merge duplicate vertices, remove degenerate and duplicate faces, fix winding and normals.
    allow_points : accept a file without faces and return it as a point cloud instead of raising.

    Raises
    ------
    MeshError : the file is missing, empty, unreadable, of an unknown format, has NaN/Inf coordinates or no faces, or
        more faces than ``max_faces()``.
    """
    import trimesh

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise MeshError(f"{path}: unsupported extension {suffix or '(none)'!r}; use one of {', '.join(MESH_SUFFIXES)}")
    if not path.is_file():
        raise MeshError(f"{path}: no such file")
    repairs: list[str] = []
    limit = max_faces()
    declared = _declared_faces(path)
    if declared is not None and declared > limit:  # refused before the parser allocates for it
        raise _too_many_faces(path, declared, limit)
    raw = _read_any(path)
    try:
        geom = _as_trimesh(raw, path, repairs)
    except (IndexError, ValueError) as exc:  # trimesh assembling a scene whose faces index past its vertices
        raise MeshError(f"{path}: corrupt geometry ({type(exc).__name__}: {exc}); re-export the asset") from exc
    verts = np.asarray(geom.vertices, dtype=np.float64)
    if verts.size == 0:
        raise MeshError(f"{path}: contains no vertices; re-export the asset")
    faces = np.asarray(getattr(geom, "faces", np.zeros((0, 3), np.int64)))
    if faces.size and (faces.min() < 0 or faces.max() >= len(verts)):
        # numpy would wrap a negative index (a PLY's -1, an OBJ's 0 after trimesh's 1-based shift) to the last vertex
        raise MeshError(f"{path}: faces index vertices {int(faces.min())}..{int(faces.max())} but the file has {len(verts)} "
                        f"(0..{len(verts) - 1}); the file is corrupt, re-export the asset")
    if not np.isfinite(verts).all():
        bad = int((~np.isfinite(verts)).any(axis=1).sum())
        raise MeshError(f"{path}: {bad} vertices have NaN or infinite coordinates; fix or re-export the asset")
    claimed = _ply_vertex_count(path) if suffix == ".ply" else None
    if claimed is not None and claimed != len(verts):
        raise MeshError(f"{path}: the header declares {claimed} vertices but the file holds {len(verts)}; it is truncated or corrupt, "
                        "re-export the asset")
    extent = float((verts.max(axis=0) - verts.min(axis=0)).max())
    scale, note = resolve_scale(extent, units, path)
    if note:
        repairs.append(note)
        log.warning("%s: %s", path, note)
    far = float(np.abs(verts).max()) * scale
    if far > MAX_COORD_M:
        raise MeshError(f"{path}: coordinates reach {far:.3g} m, far beyond any asset (float64 keeps only {far * 2.2e-16:.2g} m of detail "
                        "there); the file is corrupt or needs re-centring near the origin")
    if extent * scale < MIN_EXTENT_M:
        raise MeshError(f"{path}: the mesh is only {extent * scale:.3g} m across; check its units (--units) or re-export it")
    if isinstance(geom, trimesh.PointCloud):
        if not allow_points:
            raise MeshError(f"{path}: has no faces (a point cloud); this command needs a triangle mesh")
        return LoadedMesh(mesh=None, points=verts * scale, path=path, scale=scale, repairs=repairs)
    if len(geom.faces) > limit:
        raise _too_many_faces(path, len(geom.faces), limit)
    mesh = trimesh.Trimesh(vertices=verts * scale, faces=np.asarray(geom.faces), process=False)
    if len(mesh.faces):  # also when unrepaired (vertex order kept): a face flatter than 1e-6 of its longest edge squared is a line
        tri = mesh.triangles
        longest = np.max([((tri[:, i] - tri[:, (i + 1) % 3]) ** 2).sum(-1) for i in range(3)], axis=0)
        if not (mesh.area_faces > 1e-6 * longest).any():
            raise MeshError(f"{path}: every face is degenerate (no area); nothing is left to use, re-export the asset")
    if repair:
        mesh = repair_mesh(mesh, repairs)
        if len(mesh.faces) == 0:
            raise MeshError(f"{path}: every face is degenerate; nothing is left to use")
    watertight = bool(mesh.is_watertight)
    if not watertight:
        repairs.append("not watertight (kept as is; volume-based steps fall back or refuse)")
    return LoadedMesh(mesh=mesh, points=np.asarray(mesh.vertices), path=path, scale=scale, watertight=watertight, repairs=repairs)


# ---------------------------------------------------------------------------------------------------------------
# atomic writing


@functools.lru_cache(maxsize=1)
def host_tag() -> str:
    """8 hex digits naming this machine (a hash of its host name): temporaries and output locks carry it with the
    pid, so a process on another machine writing into a shared folder is never judged by this machine's pids."""
    import hashlib
    import socket

    return hashlib.sha1(socket.gethostname().encode()).hexdigest()[:8]


def _writer_of(token: str) -> tuple[int, str | None] | None:
    """(pid, host tag or None) of a temporary's writer token ``PID-HOSTTAG`` (``PID`` alone: older graspkit, this
    machine); None when ``token`` is not one."""
    pid, _, tag = token.partition("-")
    if not pid.isdigit() or (tag and (len(tag) != 8 or any(c not in "0123456789abcdef" for c in tag))):
        return None
    return int(pid), tag or None


def is_temporary(path: str | os.PathLike) -> bool:
    """Whether ``path`` is named like ``atomic_path``'s temporaries (``.STEM.PID-HOSTTAG.tmp.SUFFIX``)."""
    name = Path(path).name
    parts = name.split(".")
    return name.startswith(".") and len(parts) >= 4 and "tmp" in parts[2:] and _writer_of(parts[parts.index("tmp", 2) - 1]) is not None


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def remove_stale_temporaries(final: str | os.PathLike) -> int:
    """Remove the temporaries of ``final`` left by writers of this machine that died (SIGKILL, power loss:
    ``atomic_path`` could not clean up); those of live processes, and those of other machines (a shared folder:
    their pids mean nothing here), are kept. Returns how many were removed."""
    import glob as _glob

    final = Path(final)
    head = f".{final.stem}."
    tail = f".tmp{final.suffix}"
    here, n = host_tag(), 0
    for q in final.parent.glob(_glob.escape(head) + "*" + _glob.escape(tail)):
        writer = _writer_of(q.name[len(head):len(q.name) - len(tail)])
        if writer is None or writer[1] not in (None, here):
            continue
        if writer[0] != os.getpid() and not _pid_alive(writer[0]):
            try:
                q.unlink()
                n += 1
            except FileNotFoundError:  # removed by a concurrent run
                pass
    return n


class atomic_path:
    """Context manager yielding a temporary path beside ``final`` (same suffix); renamed onto it on success.

    An interrupt or error leaves no half-written file: the temporary is removed and ``final`` is untouched. A
    temporary of ``final`` left by a writer that was killed is removed on entry.
    """

    def __init__(self, final: str | os.PathLike):
        self.final = Path(final)
        self.tmp = self.final.with_name(f".{self.final.stem}.{os.getpid()}-{host_tag()}.tmp{self.final.suffix}")

    def __enter__(self) -> Path:
        self.final.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_temporaries(self.final)
        return self.tmp

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None and self.tmp.exists():
            os.replace(self.tmp, self.final)
        elif self.tmp.exists():
            self.tmp.unlink()


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def save_npz_atomic(path: str | os.PathLike, arrays: dict[str, np.ndarray]) -> Path:
    """Write a compressed ``.npz`` atomically; returns the path."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)
    return Path(path)


def save_mesh(mesh: "trimesh.Trimesh", path: str | os.PathLike) -> Path:
    """Write a mesh atomically in the format its suffix names (.obj .ply .stl .off .glb), vertex order kept."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".obj", ".ply", ".stl", ".off", ".glb"):
        raise ExportError(f"{path}: cannot write {suffix!r} meshes; use .obj, .ply, .stl, .off or .glb")
    data = mesh.export(file_type=suffix.lstrip("."))
    if isinstance(data, str):
        data = data.encode()
    return write_bytes_atomic(path, data)


#: The smallest object a hand can take, largest extent in metres (a bead between two fingertips); grasping commands
#: refuse smaller ones by their size, before anything else is said of them.
MIN_GRASP_EXTENT_M = 0.003


def load_closed_mesh(path: str | os.PathLike, units: Units = "auto") -> LoadedMesh:
    """An object to grasp, metres: loaded (``load_mesh``), at least ``MIN_GRASP_EXTENT_M`` across, and simple holes
    closed with a fan each (grasping needs the object's signed distance field); a mesh whose holes are not simple
    loops is refused by name. The result's ``mesh`` is the closed surface, its ``repairs`` say what was done."""
    from dataclasses import replace

    lm = load_mesh(path, units=units)
    mesh = lm.require_mesh()
    extent = float(np.ptp(np.asarray(mesh.vertices), axis=0).max())
    if extent < MIN_GRASP_EXTENT_M:
        raise MeshError(f"{path}: the object is {extent:.3g} m across, too small for a hand to grasp (at least {MIN_GRASP_EXTENT_M * 1000:g} mm); "
                        f"check its units ({lm.units_record()['units']} were read; --units says which)")
    repairs = list(lm.repairs)
    if not lm.watertight:
        mesh, holes = close_holes(mesh)
        if not holes:
            raise MeshError(f"{path}: not watertight, and its holes are not simple loops graspkit can close; grasping needs a "
                            "closed object (its signed distance field): close it in your modelling tool")
        repairs.append(f"closed {holes} hole(s) with a fan each")
        log.warning("%s: closed %d hole(s) for grasping", path, holes)
    return replace(lm, mesh=mesh, points=np.asarray(mesh.vertices), repairs=repairs)
