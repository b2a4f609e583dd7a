"""placement
=========

Where synthesis puts a hand before the approach and closing (``graspkit.grasp.closing.Closer``): an opposed chord
through the object (its two inward normals within 15 degrees of it; 38 for power types, whose palm and fingers cage
the object) whose length the grasp type's thumb-to-fingers span covers at some bend; the thumb pad goes on one end,
the fingers' pads on the other, the hand rolled about the chord so that, once closed, its contacts surround the
object most evenly (``antipodal_placements``, ``Closer.surround``). Power types can instead go palm-first
(``graspkit.grasp.synth.init``; ``PlaceConfig.power_palm_first``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from graspkit.errors import InputError
from graspkit.grasp.closing import POWER_TYPES, THUMB_CMC, Closer, angles_to_hand_pose, bent_angles
from graspkit.grasp.geometry import finger_pads
from graspkit.grasp.types import TYPE_CONTACTS

#: How ``antipodal_placements`` picks a placement's roll about its chord (see ``PlaceConfig.rolls``).
ROLL_CHOICES = ("wrap", "kick", "penetration")


@dataclass
class PlaceConfig:
    """Where hands start (before the approach and closing)."""

    #: Half-angle of the cone around the inward normal in which chords are cast, degrees (off-centre chords on round
    #: objects, which a hand's span reaches where a diameter is too wide).
    cone_deg: float = 40.0
    #: A chord is opposed when its direction lies within this angle of both inward normals, degrees. Well inside the
    #: friction cone (0.8: 38 degrees). On 12 training objects, 15 degrees with power types on chords gave 44 %
    #: validated candidates, 38 degrees with power types palm-first 30 % (the two changes measured together).
    antipodal_deg: float = 15.0
    #: The same for power types, whose palm and wrapping fingers cage the object: looser, so that off-centre chords
    #: of objects wider than the hand's span (a 10 cm can) qualify.
    antipodal_deg_power: float = 38.0
    #: Rolls about the chord tried per placement; of those whose open pre-shape penetrates no deeper than
    #: ``max_preshape_depth_mm``, the one whose closed hand surrounds the object most evenly wins ("wrap": every roll
    #: is closed, ``Closer.surround``), or the one whose open pre-shape penetrates least ("penetration"). On 137
    #: simulated candidates of 9 training objects, closed hands whose near-surface normals average under 0.5 held 2.6
    #: times as often as the rest; on 11 training objects x 24 candidates, "wrap" validated 74 against 66, at the same
    #: validated grasps per hour (the extra closing costs what the better yield saves).
    rolls: int = 8
    roll_choice: str = "wrap"
    #: With ``roll_choice="kick"``: the ``kick_rolls`` closed rolls that surround the object best are each simulated
    #: for ``kick_steps`` steps of the strict scene, and the one whose object moves least wins
    #: (``graspkit.metrics.simulate.kick_displacement``; needs the object's decomposition). On 20 training objects x
    #: 24 candidates: 171 validated against "wrap"'s 161 of the same 359 candidates, but 451 against 470 validated
    #: per hour (the simulations cost what the yield gains; strict hand then: 20 mesh pieces), so "wrap" stays the default.
    kick_rolls: int = 3
    kick_steps: int = 12
    #: A placement whose best roll still penetrates deeper than this is dropped, mm (the chord is too far from an
    #: edge for the palm to fit).
    max_preshape_depth_mm: float = 10.0
    #: Chords cast per wanted placement (most are not opposed or do not fit a hand).
    oversample: int = 24
    #: Opposed chords a hand spans whose rolls are checked for room for the palm, per wanted placement: the wanted
    #: placements are drawn from the chords with room. 1: draw first, then drop the chords without room (on a
    #: 21x16x7 cm box 23 of 24 drawn chords had none: the palm sits inside the box unless the chord is near an edge).
    chords_checked: int = 8
    #: The thumb CMC's pre-shape bend, degrees, for chords longer than every type's span with the thumb as the closer
    #: has it (``CloseConfig.thumb_open_deg``) but within the span with the thumb swung open to this (-20, the joint's
    #: limit: open spans of 10-12 cm instead of 8-9): wide objects (a 10 cm can, 9 cm spheres and boxes). None: such
    #: chords are not used. The wide chords are checked only after the others (see ``antipodal_placements``).
    #: Measured with 24 candidates per object: 20 training objects 148 validated of 478 against 141 of 473 (the same
    #: within noise; the thumb opened on every hand instead: 143 of 480, fewer on 4-6 cm bottles and capsules, more on
    #: 8 cm spheres); a 10 cm can 1 of 16 against 0 of 9, a 9x10x15 cm box 2 of 20 against 0 of 2.
    wide_thumb_open_deg: float | None = -20.0
    #: The thumb CMC's spread, degrees, for chords longer than every type's span even with ``wide_thumb_open_deg``
    #: (-30, the joint's limit: the thumb abducted away from the palm as well, spans of 12-14.6 cm instead of 10-12;
    #: a 10-13 cm carton or can held across, a large-diameter wrap). The placed pose keeps that spread (the closing
    #: bends the joints only). None: such chords are not used; they are checked after the wide ones.
    wide_thumb_spread_deg: float | None = -30.0
    #: Power types placed palm-first (True, ``graspkit.grasp.synth.init``) or on opposed chords like the precision types
    #: (False; see ``antipodal_deg`` for what was measured).
    power_palm_first: bool = False
    #: Bend fractions of the canonical pose tabulated for the hand's span (0: flat fingers, 1: the canonical pose).
    fractions: tuple[float, ...] = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)

    def __post_init__(self):
        if self.roll_choice not in ROLL_CHOICES:
            raise InputError(f"roll_choice must be one of {', '.join(ROLL_CHOICES)}, not {self.roll_choice!r}")
        if self.kick_rolls < 1 or self.kick_steps < 1:
            raise InputError(f"kick_rolls and kick_steps must be at least 1, not {self.kick_rolls} and {self.kick_steps}")


def thumb_spread_pose(model, grasp_type: str, spread_rad: float | None) -> torch.Tensor:
    """(45,) the canonical pose of ``grasp_type`` with the thumb CMC's spread set to ``spread_rad`` (None: its own)."""
    from graspkit.hand.anatomy import pose_to_angles

    pose = model.canonical_pose(grasp_type)
    if spread_rad is None:
        return pose
    frames = np.asarray(model.asset.joint_frames)
    ang = pose_to_angles(pose[None], frames)
    ang[0, THUMB_CMC, 1] = spread_rad
    return angles_to_hand_pose(ang, torch.as_tensor(frames[1:], dtype=ang.dtype))[0]


def span_table(model, types, fractions, thumb_open_rad: float = 0.0, thumb_spread_rad: float | None = None) -> dict[str, dict[str, np.ndarray]]:
    """Per grasp type and bend fraction (F,), in the hand's frame (no global rotation or translation), metres:
    ``width`` (F,) thumb pad to the other fingers' pads, ``axis`` (F, 3) unit thumb -> fingers, ``centre`` (F, 3) their
    midpoint, ``palm`` (F, 3) the palm pads' centroid. ``thumb_spread_rad``: the thumb CMC's spread
    (``thumb_spread_pose``)."""
    a = model.asset
    pads = finger_pads(model)
    table = {}
    dt = model.v_template.dtype
    frames = torch.as_tensor(np.asarray(a.joint_frames)[1:], dtype=dt)
    frac = torch.as_tensor(fractions, dtype=dt)[:, None]
    for t in types:
        pose = thumb_spread_pose(model, t, thumb_spread_rad).to(dt)[None].expand(len(fractions), 45)
        with torch.no_grad():
            v = model(hand_pose=angles_to_hand_pose(bent_angles(pose, frac, a.joint_frames, thumb_open_rad), frames)).vertices.numpy().astype(np.float64)
        thumb = v[:, pads["thumb"]].mean(1)
        fingers = np.mean([v[:, pads[f]].mean(1) for f in TYPE_CONTACTS[t] if f not in ("thumb", "palm")], axis=0)
        d = fingers - thumb
        w = np.linalg.norm(d, axis=1)
        table[t] = {"width": w, "axis": d / w[:, None], "centre": 0.5 * (thumb + fingers), "palm": v[:, pads["palm"]].mean(1)}
    return table


def opposed_chords(mesh, n: int, rng: np.random.Generator, cfg: PlaceConfig, where=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Up to ``n`` opposed chords: (M, 2, 3) entry and exit points (metres) whose inward normals both lie within
    ``max(antipodal_deg, antipodal_deg_power)`` of the chord, cast inside a cone of ``cone_deg`` around the inward
    normal; (M,) lengths, metres; (M,) the larger of the two normal-to-chord angles, degrees. ``where``: a test of
    points (P, 3) -> (P,) bool that both ends must pass (a region of the surface, ``graspkit.grasp.region``)."""
    from graspkit.geometry.contact import HandScene

    pts, fidx = mesh.sample(n * (8 if where is not None else 1), return_index=True, seed=int(rng.integers(2**31)))
    if where is not None:  # the entry points in the region, as many as asked at most
        inside = np.flatnonzero(where(pts))[:n]
        pts, fidx = pts[inside], fidx[inside]
        n = len(pts)
    nrm = np.asarray(mesh.face_normals)[fidx]
    # random direction in the cone around -n
    u = rng.normal(size=(n, 3))
    u -= (u * nrm).sum(1, keepdims=True) * nrm
    u /= np.linalg.norm(u, axis=1, keepdims=True) + 1e-12
    theta = np.radians(cfg.cone_deg) * np.sqrt(rng.uniform(size=(n, 1)))
    d = -np.cos(theta) * nrm + np.sin(theta) * u
    origin = pts + 1e-5 * d
    t, n2 = HandScene(mesh.vertices, mesh.faces).first_hit_and_normal(origin, d)
    ok = np.isfinite(t) & (t > 1e-3)
    # the exit face's outward normal runs along the chord
    angle = np.degrees(np.arccos(np.clip(np.minimum(-(nrm * d).sum(1), (n2 * d).sum(1)), -1, 1)))
    ok &= angle <= max(cfg.antipodal_deg, cfg.antipodal_deg_power)
    ends = np.stack([pts, origin + np.where(np.isfinite(t), t, 0.0)[:, None] * d], axis=1)  # a miss: the entry point
    if where is not None:
        ok &= where(ends[:, 1])
    ends = ends[ok]
    return ends, t[ok], angle[ok]


def antipodal_placements(mesh, sdf, closer: "Closer", n: int, rng: np.random.Generator, types: tuple[str, ...], cfg: PlaceConfig | None = None,
                         decomposition=None, where=None):
    """``n`` pre-grasps (a GraspSet with the types' canonical poses; ``Closer`` opens and closes them): the thumb pad
    and the fingers' pads on the two ends of an opposed chord whose length the type's span covers, the chord's
    midpoint at the span's centre, rolled about the chord so that the palm has free space. Fewer than ``n`` when
    the object has few chords a hand spans; (N,) chord lengths as the second value. The GraspSet's
    ``thumb_open_rad`` metric (N,) is each pre-shape's thumb opening (``PlaceConfig.wide_thumb_open_deg`` on chords
    too wide for the closer's thumb), to be passed to ``Closer.close``. ``decomposition`` (an
    ``ObjectDecomposition`` of ``mesh``) is needed for ``roll_choice="kick"``. ``where``: chords with both ends in a
    region only (``opposed_chords``)."""
    from scipy.spatial.transform import Rotation

    from graspkit.hand import hand_model_info
    from graspkit.hand.params import GraspSet

    cfg = cfg or PlaceConfig()
    if cfg.roll_choice == "kick" and decomposition is None:
        raise InputError("roll_choice 'kick' simulates closed hands: pass the object's decomposition")
    model = closer.model
    ends, length, angle = opposed_chords(mesh, n * cfg.oversample, rng, cfg, where)
    tol = np.array([cfg.antipodal_deg_power if t in POWER_TYPES else cfg.antipodal_deg for t in types])

    def fitting(table):  # (M, T) bool: the type's span covers the chord, which is opposed enough for the type
        spans = np.array([[table[t]["width"].min() * 0.5, table[t]["width"].max()] for t in types]).reshape(len(types), 2)
        return (spans[None, :, 0] <= length[:, None]) & (length[:, None] <= spans[None, :, 1]) & (angle[:, None] <= tol[None])

    tables = [span_table(model, types, cfg.fractions, closer.thumb_open)]  # [the closer's thumb, the wide thumb]
    thumbs = [closer.thumb_open]
    fits = fitting(tables[0])
    wide = np.zeros(len(length), dtype=bool)  # (M,) chords only a hand with the thumb swung open spans
    if cfg.wide_thumb_open_deg is not None and np.radians(cfg.wide_thumb_open_deg) < closer.thumb_open:
        thumbs.append(float(np.radians(cfg.wide_thumb_open_deg)))
        tables.append(span_table(model, types, cfg.fractions, thumbs[1]))
        fits_wide = fitting(tables[1])
        wide = ~fits.any(1) & fits_wide.any(1)
        fits = np.where(wide[:, None], fits_wide, fits)
    spreads = [None, None]  # the thumb CMC's spread of each tier (None: the canonical pose's)
    tier = wide.astype(np.int64)  # (M,) 0 the closer's thumb, 1 swung open, 2 swung open and abducted
    if cfg.wide_thumb_open_deg is not None and cfg.wide_thumb_spread_deg is not None:
        thumbs.append(thumbs[1])
        spreads.append(float(np.radians(cfg.wide_thumb_spread_deg)))
        tables.append(span_table(model, types, cfg.fractions, thumbs[2], spreads[2]))
        fits_wider = fitting(tables[2])
        wider = ~fits.any(1) & fits_wider.any(1)
        fits = np.where(wider[:, None], fits_wider, fits)
        tier[wider] = 2
        wide = wide | wider
    # chords the closer's thumb spans first, in random order, then the wide ones: those fill in only where the others
    # leave fewer than n placements with room (opening every hand's thumb lost grasps on 4-6 cm bottles and capsules)
    usable = fits.any(1)
    pick = np.concatenate([rng.permutation(np.flatnonzero(usable & (tier == k))) for k in range(3)])[:n * cfg.chords_checked]
    j0 = model.j_template.numpy().astype(np.float64)[0]
    # every (chord, roll) pair as a hand; the roll whose open pre-shape penetrates least wins. The random draws are
    # made chord by chord in a fixed order (type, which end the thumb takes, the first roll), the geometry for all
    # chords at once (a loop of 3x3 products per roll was most of a region's placement time)
    meta, chord_tier, chord_k, swap, roll0 = [], [], [], [], []
    for c in pick:
        t = types[rng.choice(np.flatnonzero(fits[c]))]
        tb = tables[int(tier[c])][t]
        chord_k.append(int(np.argmin(np.abs(tb["width"] - length[c]))))  # the bend at which the span matches the chord
        swap.append(not rng.uniform() < 0.5)
        roll0.append(rng.uniform(0, 2 * np.pi))
        chord_tier.append(int(tier[c]))
        meta.append((t, length[c]))
    rows, row_thumb = np.zeros((0, 61)), np.zeros(0)
    if meta:
        C = len(meta)
        tbs = [tables[chord_tier[i]][meta[i][0]] for i in range(C)]
        a_h = np.stack([tb["axis"][k] for tb, k in zip(tbs, chord_k)])  # (C, 3) in the hand's frame
        g_h = np.stack([tb["centre"][k] for tb, k in zip(tbs, chord_k)])
        palm_h = np.stack([tb["palm"][k] for tb, k in zip(tbs, chord_k)])
        e = ends[pick[:C]]  # (C, 2, 3)
        sw = np.asarray(swap)[:, None]
        p_thumb, p_fing = np.where(sw, e[:, 1], e[:, 0]), np.where(sw, e[:, 0], e[:, 1])
        u = (p_fing - p_thumb) / np.linalg.norm(p_fing - p_thumb, axis=1, keepdims=True)
        mid = 0.5 * (p_thumb + p_fing)
        pd_h = palm_h - g_h  # hand basis: the span axis, the palm direction orthogonal to it, their cross product
        e2 = pd_h - (pd_h * a_h).sum(1, keepdims=True) * a_h
        e2 /= np.linalg.norm(e2, axis=1, keepdims=True)
        E = np.stack([a_h, e2, np.cross(a_h, e2)], axis=2)  # (C, 3, 3) columns
        ref = np.where((np.abs(u[:, 0]) < 0.9)[:, None], np.array([1.0, 0, 0]), np.array([0, 1.0, 0]))
        b1 = np.cross(u, ref)
        b1 /= np.linalg.norm(b1, axis=1, keepdims=True)
        b2 = np.cross(u, b1)
        r = np.asarray(roll0)[:, None] + np.arange(cfg.rolls)[None] * 2 * np.pi / cfg.rolls  # (C, rolls)
        f2 = np.cos(r)[..., None] * b1[:, None] + np.sin(r)[..., None] * b2[:, None]  # (C, rolls, 3)
        uu = np.broadcast_to(u[:, None], f2.shape)
        R = np.stack([uu, f2, np.cross(uu, f2)], axis=3) @ np.swapaxes(E, 1, 2)[:, None]  # (C, rolls, 3, 3)
        transl = mid[:, None] - (np.einsum("crij,cj->cri", R, g_h - j0) + j0)
        poses = {}
        for t, tr in {(m[0], chord_tier[i]) for i, m in enumerate(meta)}:
            poses[t, tr] = thumb_spread_pose(model, t, spreads[tr]).numpy().astype(np.float64)
        pose = np.stack([poses[m[0], chord_tier[i]] for i, m in enumerate(meta)])  # (C, 45)
        rows = np.concatenate([np.zeros((C, cfg.rolls, 10)), Rotation.from_matrix(R.reshape(-1, 3, 3)).as_rotvec().reshape(C, cfg.rolls, 3),
                               np.broadcast_to(pose[:, None], (C, cfg.rolls, 45)), transl], axis=2).reshape(-1, 61)
        row_thumb = np.repeat([thumbs[tr] for tr in chord_tier], cfg.rolls).astype(np.float64)
    params, out_types, widths, out_thumb = [], [], [], []
    if len(rows):
        allp = rows
        row_types = [t for t, _ in meta for _ in range(cfg.rolls)]
        depth = closer.preshape_depth(sdf, allp, row_types, thumb_open=row_thumb).reshape(len(meta), cfg.rolls)  # (C, rolls) mm
        room = np.flatnonzero((depth <= cfg.max_preshape_depth_mm).any(1))[:n]  # the first n chords with room (random order)
        sel = (room[:, None] * cfg.rolls + np.arange(cfg.rolls)[None]).reshape(-1)
        allp, row_types, depth, row_thumb = allp[sel], [row_types[k] for k in sel], depth[room], row_thumb[sel]
        meta = [meta[c] for c in room]
        noise = rng.uniform(0, 0.1, size=depth.shape)  # ties (no penetration) broken at random
        best = np.argmin(depth + noise, axis=1)
        if cfg.roll_choice in ("wrap", "kick"):
            fit = np.flatnonzero((depth <= cfg.max_preshape_depth_mm).ravel())
            score = np.full(depth.size, np.inf)
            closed = np.zeros((depth.size, 61))
            if len(fit):
                closed[fit], _ = closer.close(sdf, allp[fit], [row_types[k] for k in fit], row_thumb[fit])
                score[fit] = closer.surround(sdf, closed[fit])
            score = score.reshape(depth.shape)
            tie = 1e-3  # surround ties broken at random
            if cfg.roll_choice == "kick":
                score, tie = _kick_scores(closer, decomposition, closed, score + tie * noise, cfg), 1e-6
            best = np.where(np.isfinite(score).any(1), np.argmin(score + tie * noise, axis=1), best)
        for c, (t, L) in enumerate(meta):
            if depth[c, best[c]] <= cfg.max_preshape_depth_mm:
                params.append(allp[c * cfg.rolls + best[c]])
                out_types.append(t)
                widths.append(L)
                out_thumb.append(row_thumb[c * cfg.rolls + best[c]])
    params = np.asarray(params).reshape(-1, 61)
    return GraspSet(params, hand_model_info(model), out_types, {"thumb_open_rad": np.asarray(out_thumb, dtype=np.float64)}), np.asarray(widths)


def _kick_scores(closer: "Closer", decomposition, closed: np.ndarray, surround: np.ndarray, cfg: PlaceConfig) -> np.ndarray:
    """(C, R) the kick displacement (m) of each chord's ``kick_rolls`` best-surrounding closed rolls (``closed``
    (C * R, 61), ``surround`` (C, R), inf where a roll does not fit), inf for the others."""
    from graspkit.metrics.simulate import SimulationError, kick_displacement

    C, R = surround.shape
    out = np.full((C, R), np.inf)
    order = np.argsort(surround, axis=1)[:, :cfg.kick_rolls]
    rows = [c * R + r for c in range(C) for r in order[c] if np.isfinite(surround[c, r])]
    if not rows:
        return out
    p = torch.as_tensor(closed[rows], dtype=closer.model.v_template.dtype)
    with torch.no_grad():
        hands = closer.model.pose_grasps(p)
    faces = hands.faces.numpy()
    for k, row in enumerate(rows):
        try:
            out.flat[row] = kick_displacement(hands.vertices[k].numpy().astype(np.float64), faces, decomposition, cfg.kick_steps)
        except SimulationError:
            pass  # left at inf: a roll pybullet cannot simulate is not chosen
    return out


def placements(mesh, sdf, closer: "Closer", n: int, rng: np.random.Generator, types: tuple[str, ...], cfg: PlaceConfig | None = None,
               decomposition=None):
    """``n`` pre-grasps of ``types`` (drawn uniformly): power types palm-first (``graspkit.grasp.synth.init``: the palm facing
    the inflated hull, the fingers across the object's major axis), the others on opposed chords
    (``antipodal_placements``). Returns a GraspSet (possibly fewer hands: objects without chords a hand spans) whose
    ``thumb_open_rad`` metric (N,) is each pre-shape's thumb opening, for ``Closer.close``."""
    from graspkit.grasp.synth.init import InitConfig, initial_placements
    from graspkit.hand.params import GraspSet

    cfg = cfg or PlaceConfig()
    drawn = [types[i] for i in rng.integers(len(types), size=n)]
    palm_first = POWER_TYPES if cfg.power_palm_first else ()
    power = tuple(sorted({t for t in drawn if t in palm_first}))
    n_power = sum(t in palm_first for t in drawn)
    parts = []
    if n_power:
        parts.append(initial_placements(mesh, closer.model, n_power, rng, InitConfig(standoff_m=0.03, grasp_types=power)))
    others = tuple(sorted({t for t in drawn if t not in palm_first}))
    if n - n_power:
        parts.append(antipodal_placements(mesh, sdf, closer, n - n_power, rng, others, cfg, decomposition)[0])
    parts = [p for p in parts if len(p)]
    if not parts:
        from graspkit.hand import hand_model_info

        return GraspSet(np.zeros((0, 61)), hand_model_info(closer.model), [], {"thumb_open_rad": np.zeros(0)})
    thumb = np.concatenate([p.metrics.get("thumb_open_rad", np.full(len(p), closer.thumb_open)) for p in parts])
    return GraspSet(np.concatenate([p.params for p in parts]), parts[0].hand_model, [t for p in parts for t in p.grasp_type],
                    {"thumb_open_rad": thumb})

