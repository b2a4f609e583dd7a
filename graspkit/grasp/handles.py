"""handles
=======

Where a person holds a tool or a handled object, found from its shape alone (no annotation, no up axis): the
handle of a hammer, a screwdriver, a pan, a kettle or a jug, the pistol grip of a drill.

A **handle** is a bar a hand can wrap, long enough for a hand's width, that is not the whole object. The surface is
sampled about evenly (``even_samples``, seeded) and, at ``POINTS`` of the samples, the object's cross-section is
measured (``classify_bars``): the sample's axis is the direction its neighbours' normals vary least in; its
cross-section is the samples in a thin slab across that axis joined to it in the slab's plane. A sample is on a
*bar* when that cross-section closes within reach (a bar's loop, not a sheet or a body that runs on), is
``BAR_MIN_WIDTH_M`` to ``BAR_WIDTH_M`` across and ``BAR_MIN_THICK_M`` thick at least, and its normals cancel (the
surface wraps it: a box's edge or a sheet's patch does not). Bar samples next to one another form pieces; a ring
(the rim of a lid or of an open tube) is set aside. The longest piece is the handle when:

* it is ``MIN_LENGTH_M`` long at least, or ``MIN_GRIP_LENGTH_M`` for a grip ``GRIP_WIDTH_M`` thick (a mug's 5 cm
  loop takes two or three fingers and is not one; a drill's 9 cm pistol grip is);
* it is the object's dominant bar (at least ``DOMINANCE`` times as long as the next piece);
* the rest of the object is at least ``MIN_REST`` of its surface (a pen, a banana, are all bar).

``find_handle`` returns the handle as a ``graspkit.grasp.region.Region`` (the sampler then grasps it as it does
``--region``) and the measurements that decided it (``Handle.reason`` says why none was found). Why our own
code: no shape-segmentation library among our dependencies finds handles, and no learned part segmenter ships with
weights we may use offline; this is scipy and numpy, 0.2-0.6 s an object.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspkit.grasp.region import Region

#: Surface samples: about evenly spaced, ``SPACING_M`` apart or more, about ``MAX_POINTS`` at most; the cross-section
#: is measured at ``POINTS`` of them (seeded).
POINTS = 1500
MAX_POINTS = 6000
SPACING_M = 0.004
#: The neighbours whose normals give a sample's axis: within this, metres; the second eigenvalue of their normals'
#: scatter is at least ``MIN_TURN`` of the sum on a bar (its normals turn round the axis).
AXIS_RADIUS_M = 0.015
MIN_TURN = 0.08
#: A cross-section is the samples within this of the sample (metres) and within ``SLAB_M`` of its plane.
SLICE_RADIUS_M = 0.07
SLAB_M = 0.005
#: Steps of the flood that joins a cross-section to its sample.
FLOOD_STEPS = 12
#: A slab with more samples than this is not a bar's cross-section.
MAX_SLAB = 160
#: A bar's widest cross-section, metres (a power grasp's widest comfortable wrap is about 5 cm; the extent of a
#: near-square section is measured along its diagonal: a 4 x 3.5 cm grip is 5.3 cm).
BAR_WIDTH_M = 0.056
#: A bar's narrowest cross-section, metres (a screwdriver's 7 mm shaft is not a handle).
BAR_MIN_WIDTH_M = 0.009
#: A bar's narrower cross-section over its wider, at least, and metres at least (a blade, a wrench's 6 mm flat bar,
#: a pair of scissors' closed blades are not a hand's handle).
BAR_ROUNDNESS = 0.25
BAR_MIN_THICK_M = 0.008
#: The mean resultant length of the cross-section's normals across its axis, at most (0 for a wrapped bar, about
#: 0.7 at a box's edge, 1 on a one-sided patch).
BAR_WRAP = 0.35
#: A handle's shortest length (extent along its own principal axis), metres; a thick grip (``GRIP_WIDTH_M`` or more
#: across, a drill's) may be as short as ``MIN_GRIP_LENGTH_M``.
MIN_LENGTH_M = 0.085
GRIP_WIDTH_M = 0.028
MIN_GRIP_LENGTH_M = 0.065
#: A piece whose second extent is over this share of its length and twice its width is a ring (an arc of a jug's
#: handle is 0.4; a lid's rim 1).
MAX_SPREAD = 0.6
#: The handle is at least this many times as long as the next bar piece.
DOMINANCE = 1.6
#: The share of the surface samples off the handle, at least.
MIN_REST = 0.15

__all__ = ["Handle", "find_handle", "classify_bars"]


@dataclass
class Handle:
    """A handle found on an object (``found``) or why none was (``reason``).

    region : the handle's surface (``Region``; None when none was found), metres, in the object's frame.
    length_m : the handle's length along its axis, metres. width_m : its median cross-section, metres.
    axis : (3,) float64 unit, its principal direction. share : the share of the object's surface on it.
    reason : one line: what was found, or why nothing was.
    """

    region: Region | None
    length_m: float
    width_m: float
    axis: np.ndarray
    share: float
    reason: str

    @property
    def found(self) -> bool:
        return self.region is not None


def classify_bars(points: np.ndarray, normals: np.ndarray, link_m: float, queries: np.ndarray | None = None,
                  chunk: int = 128) -> dict[str, np.ndarray]:
    """Measure the cross-section at every sample of ``queries`` (indices into ``points``; all by default).

    points, normals : (N, 3) float64, metres and unit outward normals, about evenly spaced (``even_samples``).
    link_m : samples this close are neighbours on the surface, metres (about twice their spacing).
    Each sample's local axis is the direction its neighbours' normals (within ``AXIS_RADIUS_M``) vary least in (a
    bar's normals are all across its axis); its cross-section is the samples within ``SLAB_M`` of the plane through
    it across that axis, within ``SLICE_RADIUS_M`` and joined to it in that plane by steps of ``link_m`` (so a body
    beside a handle is not part of the handle's cross-section). Returns ``bar`` (N,) bool, the cross-section's
    extents ``width`` (N, 2) metres (widest first), whether it is ``bounded`` (N,) (it closes inside the ball: a
    bar's loop, not a sheet or a body that runs on), the normals' resultant across the axis ``wrap`` (N,), and
    ``axis`` (N, 3), N the number of queries.
    """
    from scipy.spatial import cKDTree

    queries = np.arange(len(points)) if queries is None else np.asarray(queries)
    n = len(queries)
    tree = cKDTree(points)
    width = np.zeros((n, 2))
    wrap = np.ones(n)
    bounded = np.zeros(n, dtype=bool)
    count = np.zeros(n, dtype=int)
    # The axis from the normals within AXIS_RADIUS_M; only samples whose normals turn across it (a bar is curved
    # round its axis; a flat face, or a wide body's gently curved side, is not) are measured further.
    near = tree.query_ball_point(points[queries], AXIS_RADIUS_M)
    k = max(len(x) for x in near)
    idx = np.zeros((n, k), dtype=int)
    ok = np.zeros((n, k), dtype=bool)
    for i, x in enumerate(near):
        idx[i, : len(x)] = x
        ok[i, : len(x)] = True
    nn = normals[idx] * ok[..., None]
    lam, vec = np.linalg.eigh(np.einsum("nki,nkj->nij", nn, nn))  # (n, 3) ascending, the normals' scatter
    axis = vec[:, :, 0]  # (n, 3) the direction the normals vary least in
    turn = lam[:, 1] / np.maximum(lam.sum(1), 1e-12)
    todo = np.flatnonzero(turn >= MIN_TURN)
    for s in range(0, len(todo), chunk):
        q = todo[s : s + chunk]
        lists = tree.query_ball_point(points[queries[q]], SLICE_RADIUS_M)
        k = max(len(x) for x in lists)
        idx = np.zeros((len(q), k), dtype=int)
        ok = np.zeros((len(q), k), dtype=bool)
        for i, x in enumerate(lists):
            idx[i, : len(x)] = x
            ok[i, : len(x)] = True
        rel = points[idx] - points[queries[q]][:, None]  # (C, k, 3) metres
        nn = normals[idx]  # (C, k, 3)
        a = axis[q]
        along = np.einsum("cki,ci->ck", rel, a)
        sl = ok & (np.abs(along) <= SLAB_M)  # (C, k) the slab through the sample
        across = nn - np.einsum("cki,ci->ck", nn, a)[..., None] * a[:, None]
        across /= np.maximum(np.linalg.norm(across, axis=-1, keepdims=True), 1e-9)
        ns = sl.sum(1)
        pre = np.linalg.norm((across * sl[..., None]).sum(1), axis=-1) / np.maximum(ns, 1)
        # Only slabs that may be a bar's are flooded: few samples (a bar's loop at this spacing has fewer than
        # MAX_SLAB) whose normals mostly cancel (a sheet's or a box face's do not).
        cand = (ns >= 6) & (ns <= MAX_SLAB) & (pre <= 2 * BAR_WRAP)
        if not cand.any():
            continue
        q, sl, rel, across, along, a = q[cand], sl[cand], rel[cand], across[cand], along[cand], a[cand]
        order = np.argsort(~sl, axis=1, kind="stable")[:, :MAX_SLAB]  # the slab's samples first
        sl, rel, across, along = (np.take_along_axis(x, order if x.ndim == 2 else order[..., None], 1) for x in (sl, rel, across, along))
        m = int(sl.sum(1).max())
        sl, rel, across, along = sl[:, :m], rel[:, :m], across[:, :m], along[:, :m]
        first = np.argmin(np.where(sl, np.einsum("cki,cki->ck", rel, rel), np.inf), axis=1)  # the sample itself
        flat = (rel - along[..., None] * a[:, None]).astype(np.float32)  # (C, m, 3) in the plane across the axis
        sq = (flat**2).sum(-1)
        d2 = sq[:, :, None] + sq[:, None, :] - 2.0 * np.matmul(flat, flat.transpose(0, 2, 1))
        adj = ((d2 <= link_m**2) & sl[:, :, None] & sl[:, None, :]).astype(np.float32)
        reached = np.zeros(sl.shape, dtype=np.float32)
        reached[np.arange(len(q)), first] = 1.0
        # A bar's loop is at most about 16 cm round: FLOOD_STEPS steps of link_m reach its far side; a cross-section
        # still growing after them runs on (a sheet, a body) and is not a bar's.
        for _ in range(FLOOD_STEPS):
            grown = (np.matmul(adj, reached[..., None])[..., 0] > 0).astype(np.float32)
            growing = (grown != reached).any(1)
            reached = grown
        reached = reached > 0
        flat = flat.astype(np.float64)
        w = reached.astype(np.float64)
        cnt = np.maximum(w.sum(1), 1.0)
        mean = (flat * w[..., None]).sum(1) / cnt[:, None]
        d = (flat - mean[:, None]) * w[..., None]
        v2 = np.linalg.eigh(np.einsum("cki,ckj->cij", d, d))[1][:, :, ::-1][:, :, :2]
        proj = np.einsum("cki,cij->ckj", flat, v2)  # (C, m, 2) along the cross-section's widest two axes
        width[q] = np.where(reached[..., None], proj, -np.inf).max(1) - np.where(reached[..., None], proj, np.inf).min(1)
        bounded[q] = (np.where(reached, np.linalg.norm(rel, axis=-1), 0.0).max(1) < SLICE_RADIUS_M - link_m) & ~growing
        wrap[q] = np.linalg.norm((across * w[..., None]).sum(1), axis=-1) / cnt
        count[q] = reached.sum(1)
    bar = ((width[:, 0] <= BAR_WIDTH_M) & (width[:, 0] >= BAR_MIN_WIDTH_M) & (width[:, 1] >= BAR_ROUNDNESS * width[:, 0])
           & (width[:, 1] >= BAR_MIN_THICK_M) & bounded & (wrap <= BAR_WRAP) & (count >= 6))
    return {"bar": bar, "width": width, "bounded": bounded, "wrap": wrap, "axis": axis}


def even_samples(mesh, seed: int = 0) -> tuple[np.ndarray, np.ndarray, float]:
    """About evenly spaced surface samples: (N, 3) metres, their (N, 3) face normals, and their spacing (metres),
    ``SPACING_M`` or more so that N stays near ``MAX_POINTS`` at most (one seeded sample per cell of that size)."""
    import trimesh

    spacing = max(SPACING_M, float(np.sqrt(mesh.area / MAX_POINTS)))
    pts, fi = trimesh.sample.sample_surface(mesh, 4 * MAX_POINTS, seed=seed)
    cell = np.floor(np.asarray(pts) / spacing).astype(np.int64)
    _, keep = np.unique(cell, axis=0, return_index=True)
    keep.sort()
    return np.asarray(pts, dtype=np.float64)[keep], np.asarray(mesh.face_normals, dtype=np.float64)[fi[keep]], spacing


def _pieces(points: np.ndarray, bar: np.ndarray, link_m: float) -> list[np.ndarray]:
    """The bar samples' connected pieces (indices into ``points``), longest first, with their lengths."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    idx = np.flatnonzero(bar)
    if len(idx) < 2:
        return []
    pairs = cKDTree(points[idx]).query_pairs(link_m, output_type="ndarray")
    g = sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(idx), len(idx)))
    _, lab = connected_components(g, directed=False)
    return [idx[lab == c] for c in np.unique(lab)]


def _extents(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Extents (3,) metres of points (M, 3) along their principal axes (longest first), and the axes (3, 3) rows."""
    q = x - x.mean(0)
    _, _, vt = np.linalg.svd(q, full_matrices=False)
    return np.ptp(q @ vt.T, axis=0), vt


def find_handle(mesh, seed: int = 0) -> Handle:
    """Find the handle of ``mesh`` (a closed trimesh, metres) from its shape; see the module's docstring."""
    none = np.zeros(3)
    if float(np.max(mesh.extents)) < MIN_GRIP_LENGTH_M:
        return Handle(None, 0.0, 0.0, none, 0.0, "smaller than a handle")
    dense, dense_n, spacing = even_samples(mesh, seed)
    qi = np.sort(np.random.default_rng(seed).permutation(len(dense))[:POINTS])
    pts = dense[qi]
    c = classify_bars(dense, dense_n, 2.5 * spacing, qi)
    piece_link = 2.5 * max(spacing, float(np.sqrt(mesh.area / len(qi))))
    pieces = []
    for m in _pieces(pts, c["bar"], piece_link):
        if len(m) < 12:
            continue
        ext, vt = _extents(pts[m])
        if ext[1] > MAX_SPREAD * ext[0] and ext[1] > 2.0 * np.median(c["width"][m, 0]):  # a ring: a lid's or a tube's rim
            continue
        pieces.append((float(ext[0]), float(ext[1]), vt[0], m))
    pieces.sort(key=lambda p: -p[0])
    if not pieces:
        return Handle(None, 0.0, 0.0, none, 0.0, "no bar a hand can wrap")
    length, spread, axis, m = pieces[0]
    width = float(np.median(c["width"][m, 0]))
    share = len(m) / len(pts)
    why = None
    if length < (MIN_GRIP_LENGTH_M if width >= GRIP_WIDTH_M else MIN_LENGTH_M):
        why = f"the longest bar is {length * 100:.1f} cm long and {width * 100:.1f} cm across, too short for a hand"
    elif len(pieces) > 1 and length < DOMINANCE * pieces[1][0]:
        why = f"two bars of similar length ({length * 100:.1f} and {pieces[1][0] * 100:.1f} cm)"
    elif 1.0 - share < MIN_REST:
        why = "the whole object is a bar"
    if why is not None:
        return Handle(None, length, width, axis, share, why)
    # The handle's surface: the even samples whose nearest measured sample is on it (faces can be long: a cube's
    # faces span a whole bar, so the faces themselves are not split by it).
    from scipy.spatial import cKDTree

    from graspkit.grasp.patterns import CONTACT_M

    on = np.zeros(len(pts), dtype=bool)
    on[m] = True
    mine = on[cKDTree(pts).query(dense)[1]]
    label = f"the handle found ({length * 100:.0f} cm long, {width * 100:.1f} cm across)"
    region = Region(dense[mine], CONTACT_M + spacing, label, float(mesh.area) * float(mine.mean()))
    return Handle(region, length, width, np.asarray(axis, dtype=np.float64), float(share), label)
