"""tetmesh
=======

Volumetric meshes for the FEM. ``tetrahedralize`` fills a closed surface with tetrahedra and keeps the surface
vertices first, in their input order (TetGen's ``-Y``: no Steiner points on the boundary), so the FEM moves exactly the
vertices of the user's mesh and UVs survive. Results are cached by the hash of the surface and the options.

Licences: TetGen is AGPL-3.0, so it is not in graspkit's core install; it comes with the optional extra
``graspkit[datagen]`` (PyPI ``tetgen``, MIT wrapper around AGPL TetGen) and is imported only here, only when a tet mesh
is needed. ``box_tets`` (a structured block, used by the tests and benchmarks) needs nothing.
"""

from __future__ import annotations

import hashlib
import logging
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from graspkit.errors import DependencyError, MeshError

log = logging.getLogger(__name__)

#: Bumped when the meshing options change, so stale caches are not reused.
TET_CACHE_VERSION = 1


def tet_volumes(p: np.ndarray) -> np.ndarray:
    """(T,) signed volumes, m^3, of tets given by their corners ``p`` (T, 4, 3)."""
    return np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), p[:, 3] - p[:, 0]) / 6.0


@dataclass
class TetMesh:
    """nodes (N, 3) float64 metres, the first ``n_surface`` are the surface vertices in input order; tets (T, 4) int64,
    positively oriented (det[x1-x0, x2-x0, x3-x0] > 0)."""

    nodes: np.ndarray
    tets: np.ndarray
    n_surface: int

    def volumes(self, x: np.ndarray | None = None) -> np.ndarray:
        """(T,) signed tet volumes, m^3, of the nodes ``x`` (N, 3) (default: rest)."""
        return tet_volumes((self.nodes if x is None else x)[self.tets])


def _orient(nodes: np.ndarray, tets: np.ndarray) -> np.ndarray:
    tm = TetMesh(nodes, tets, 0)
    neg = tm.volumes() < 0
    tets = tets.copy()
    tets[neg, 2], tets[neg, 3] = tets[neg, 3].copy(), tets[neg, 2].copy()
    return tets


def box_tets(size=(0.02, 0.02, 0.02), divisions=(4, 4, 4)) -> TetMesh:
    """A block [0, sx] x [0, sy] x [0, sz] (metres) split into hexahedra of 6 tets each (Kuhn subdivision, conforming).
    Every node counts as "surface" (n_surface = N) since no surface mesh goes with it."""
    nx, ny, nz = divisions
    g = np.stack(np.meshgrid(*[np.linspace(0, s, n + 1) for s, n in zip(size, divisions)], indexing="ij"), -1).reshape(-1, 3)

    def nid(i, j, k):
        return (i * (ny + 1) + j) * (nz + 1) + k

    i, j, k = (a.ravel() for a in np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij"))
    c = [nid(i + (b >> 0 & 1), j + (b >> 1 & 1), k + (b >> 2 & 1)) for b in range(8)]  # corner b = (dx, dy, dz) bits
    # the six tets of the Kuhn subdivision share the diagonal c0-c7; each follows one axis order
    paths = [(1, 3), (1, 5), (2, 3), (2, 6), (4, 5), (4, 6)]
    tets = np.concatenate([np.stack([c[0], c[a], c[b], c[7]], 1) for a, b in paths])
    return TetMesh(g, _orient(g, tets.astype(np.int64)), len(g))


def _cache_dir(cache_dir: str | os.PathLike | None) -> Path:
    if cache_dir is not None:
        return Path(cache_dir)
    root = os.environ.get("GRASPKIT_CACHE_DIR") or os.path.join(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache", "graspkit")
    return Path(root) / "tets"


def _run_tetgen(v: np.ndarray, f: np.ndarray, min_ratio: float) -> tuple[np.ndarray, np.ndarray]:
    """The child-process side of ``tetrahedralize``: TetGen from a scratch working directory."""
    import tetgen

    with tempfile.TemporaryDirectory(prefix="graspkit-tetgen-") as scratch:
        os.chdir(scratch)
        nodes, tets, _, _ = tetgen.TetGen(v, f).tetrahedralize(quality=True, minratio=min_ratio, nobisect=True, quiet=True)
    return np.asarray(nodes), np.asarray(tets)


def tetrahedralize(vertices: np.ndarray, faces: np.ndarray, min_ratio: float = 1.5, cache_dir: str | os.PathLike | None = None,
                   use_cache: bool = True) -> TetMesh:
    """Fill the closed surface (V, 3) metres / (F, 3) with quality tets (radius-edge ratio ``min_ratio``), surface kept.

    Raises DependencyError without ``graspkit[datagen]`` and MeshError when TetGen rejects the surface (open, or
    self-intersecting: repair it, e.g. with a manifold3d round trip)."""
    from graspkit.geometry.meshio import save_npz_atomic

    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int32)
    key = hashlib.sha256(v.tobytes() + f.tobytes() + f"{min_ratio}:{TET_CACHE_VERSION}".encode()).hexdigest()[:24]
    path = _cache_dir(cache_dir) / f"{key}.npz"
    if use_cache and path.exists():
        with np.load(path) as z:
            return TetMesh(z["nodes"], z["tets"].astype(np.int64), int(z["n_surface"]))
    try:
        import tetgen  # noqa: F401  (checked here so a missing extra is reported in this process)
    except ImportError:
        raise DependencyError("the FEM needs a tetrahedralizer: pip install 'graspkit[datagen]' (brings TetGen, AGPL-3.0); "
                              "or use --method graph|arap") from None
    # TetGen calls abort() on some surfaces it rejects (self-intersecting ones), which would kill a whole batch, and
    # dumps the rejected faces as _skipped.face/.node into the working directory: so it runs in a child process
    # (spawned: no fork of a threaded torch), from a throwaway directory. A second or so per object; the result is cached.
    import concurrent.futures
    import multiprocessing

    with concurrent.futures.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        try:
            nodes, tets = pool.submit(_run_tetgen, v, f, min_ratio).result()
        except concurrent.futures.process.BrokenProcessPool:
            raise MeshError("TetGen aborted on this surface; it must be closed and free of self-intersections "
                            "(repair it, e.g. with a manifold3d round trip)") from None
        except RuntimeError as exc:
            raise MeshError(f"TetGen could not fill this surface ({exc}); it must be closed and free of "
                            "self-intersections") from None
    nodes = np.asarray(nodes, dtype=np.float64)
    if len(nodes) < len(v) or np.abs(nodes[: len(v)] - v).max() > 1e-9 * max(1.0, np.abs(v).max()):
        raise MeshError("TetGen moved or dropped surface vertices (duplicate or degenerate faces?); repair the mesh first")
    tm = TetMesh(nodes, _orient(nodes, np.asarray(tets, dtype=np.int64)), len(v))
    if use_cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        save_npz_atomic(path, {"nodes": tm.nodes, "tets": tm.tets.astype(np.int32), "n_surface": np.array(tm.n_surface)})
    log.debug("tetrahedralized %d surface vertices into %d nodes / %d tets", len(v), len(nodes), len(tets))
    return tm
