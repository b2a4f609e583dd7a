"""optimize
========

``synthesize``, the entry point of grasp synthesis: candidates from ``SynthConfig.method`` ("close", the default:
opposed placement, approach and closing, ``graspkit.synth.close``; or "optimize": the energy below), then validation
of every candidate (penetration, contact, opposition, the strict physics test) and a per-type cap.

The optimiser: a differentiable energy (after DexGraspNet and Liu et al. 2021, sized for a CPU;
``../shared/notes/grasp-synthesis.md`` section 3).

Energy per grasp (all lengths in mm inside the energy so the weights are comparable):

* ``dis``: SmoothL1 of the object SDF at the chosen contact vertices towards -1.5 mm (slightly inside: a squeeze);
* ``fc``: force closure, ||sum n_i||^2 + ||sum (x_i - c)/L x n_i||^2 with unit object normals n_i at the contacts;
* ``pen``: hand points inside the object (sum of depths, SDF grid); ``opn``: object points inside the hand's capsules;
* ``spen``: self-collision between capsules of different fingers; ``lim``: joint-limit hinge (rad^2);
* ``prior``: squared anatomical distance to the grasp type's canonical pose, sigma ``prior_sigma_rad``.

Schedule: Adam with a cosine learning-rate decay and annealed Gaussian noise on the pose (a Langevin-flavoured
exploration) for the first ``noise_frac`` of the iterations. Contacts are drawn per grasp from the palmar pads of the
fingers the grasp type uses (plus palm pads for power grasps) and kept fixed.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import torch

from graspkit.errors import InputError
from graspkit.hand.anatomy import limit_violation, pose_to_angles
from graspkit.hand.asset import FINGER_JOINTS
from graspkit.synth.close import CloseConfig, PlaceConfig, finger_pads

#: Fingers (and palm) in contact per grasp type (Feix taxonomy; the thumb always opposes).
TYPE_CONTACTS = {
    "medium_wrap": ("thumb", "index", "middle", "ring", "little", "palm"),
    "power_sphere": ("thumb", "index", "middle", "ring", "little", "palm"),
    "large_diameter": ("thumb", "index", "middle", "ring", "little", "palm"),
    "disk": ("thumb", "index", "middle", "ring", "little"),
    "precision": ("thumb", "index", "middle", "ring"),
    "tripod": ("thumb", "index", "middle"),
    "pinch": ("thumb", "index"),
    "lateral_pinch": ("thumb", "index"),
}


@dataclass
class SynthConfig:
    """How candidates are made and validated (optimiser defaults tuned on training objects on this 2-core CPU)."""

    #: "close": antipodal / palm-first placement, approach and closing (``graspkit.synth.close``, GraspIt's
    #: auto-grasp); "optimize": the energy optimiser below.
    method: str = "close"
    #: Closing (squeeze, pre-shape, steps) and placement (chords, rolls) of the "close" method; dicts are accepted.
    close: CloseConfig = field(default_factory=CloseConfig)
    place: PlaceConfig = field(default_factory=PlaceConfig)
    #: A closed candidate goes to physics only if its thumb and at least this many links touch the object.
    min_touching_links: int = 3
    #: Adam iterations.
    iterations: int = 300
    #: Initial Adam learning rate (radians for rotations and pose; translation is optimised in decimetres).
    lr: float = 0.01
    #: Energy weights.
    w_dis: float = 5.0
    w_fc: float = 20.0
    w_pen: float = 2.0
    w_opn: float = 0.5
    w_spen: float = 1.0
    w_lim: float = 200.0
    w_prior: float = 0.5
    #: Contact target: SDF at the contacts, mm (negative: inside; a 1.5 mm squeeze, the notes advise 2-5 mm "tightening",
    #: since the physics test holds the hand static and only pre-squeezed contacts press on the object).
    contact_target_mm: float = -1.5
    #: Standard deviation of the type prior around the canonical pose, radians (notes: 0.15-0.3).
    prior_sigma_rad: float = 0.3
    #: Annealed exploration noise: initial std (radians) and the fraction of iterations it lasts.
    noise_std: float = 0.01
    noise_frac: float = 0.5
    #: Object SDF grid resolution (cells per axis) and margin, metres.
    sdf_resolution: int = 64
    sdf_margin: float = 0.05
    #: Hand vertices used for penetration (every k-th vertex) and object surface samples.
    hand_stride: int = 2
    object_points: int = 1024
    #: Initial palm stand-off from the hull, metres, and pose noise, radians.
    init_standoff_m: float = 0.015
    init_pose_noise: float = 0.1
    #: Acceptance: deepest hand vertex inside the object (cm), exact penetration volume (cm^3), strict hold test.
    max_depth_cm: float = 0.3
    max_volume_cm3: float = 2.0
    require_hold: bool = True
    #: No grasp type may make up more than this share of an object's validated grasps (diversity: thin objects
    #: would otherwise give mostly lateral pinches); the surplus with the largest displacement is dropped.
    max_type_share: float = 0.5
    #: Grasp types drawn for this object (None: from its size, see ``types_for_object``).
    grasp_types: tuple[str, ...] | None = None

    def __post_init__(self):
        if isinstance(self.close, dict):
            self.close = CloseConfig(**self.close)
        if isinstance(self.place, dict):
            self.place = PlaceConfig(**self.place)


def types_for_object(extents: np.ndarray) -> tuple[str, ...]:
    """Grasp types by size (notes 3.2): minor extent < 3 cm pinch/precision; 3-7 cm tripod/precision; else power."""
    minor = float(np.sort(extents)[0])
    if minor < 0.03:
        return ("pinch", "lateral_pinch", "precision", "tripod")
    if minor < 0.07:
        return ("tripod", "precision", "medium_wrap", "power_sphere")
    return ("medium_wrap", "large_diameter", "power_sphere", "disk")


@dataclass
class SynthResult:
    """Optimised and validated grasps of one object."""

    grasps: object  # GraspSet of the accepted grasps (metrics inside)
    n_candidates: int
    n_accepted: int
    reject_reasons: dict = field(default_factory=dict)
    seconds_optimise: float = 0.0
    seconds_validate: float = 0.0
    all_grasps: object | None = None  # every candidate, accepted or not, with an "accepted" metric
    rounds: int = 1  # rounds of candidates made (``synthesize_rounds``)

    @property
    def n_validated(self) -> int:
        """Candidates that passed validation: the accepted ones plus the surplus ``synthesize_rounds`` left out."""
        return self.n_accepted + self.reject_reasons.get("surplus", 0)


def cap_types(types: list[str], keep: np.ndarray, score: np.ndarray, max_share: float) -> np.ndarray:
    """(N,) bool: ``keep`` with each grasp type limited to ``max_share`` of the kept grasps (at least one each), the
    grasps with the lowest ``score`` (N,) kept first; no cap when only one type is kept (nothing else to balance)."""
    keep = np.asarray(keep, dtype=bool).copy()
    kept_types = {types[i] for i in np.flatnonzero(keep)}
    if len(kept_types) < 2 or max_share >= 1:
        return keep
    limit = max(1, int(np.ceil(max_share * keep.sum())))
    for t in kept_types:
        idx = [i for i in np.flatnonzero(keep) if types[i] == t]
        if len(idx) > limit:
            order = sorted(idx, key=lambda i: (np.nan_to_num(score[i], nan=np.inf), i))
            keep[order[limit:]] = False
    return keep


def contact_distance(sd_mm: torch.Tensor, mask: torch.Tensor, target_mm: float) -> torch.Tensor:
    """(B,) SmoothL1 (beta 1 mm) of the contacts' SDF (B, K) in mm towards ``target_mm``, masked (B, K)."""
    loss = torch.nn.functional.smooth_l1_loss(sd_mm, torch.full_like(sd_mm, target_mm), reduction="none")
    return (loss * mask.to(sd_mm.dtype)).sum(1)


def force_closure(x: torch.Tensor, n: torch.Tensor, center: torch.Tensor, size: float) -> torch.Tensor:
    """(B,) ||sum n_i||^2 + ||sum ((x_i - c) / L) x n_i||^2 for contacts x (B, K, 3) with unit normals n (B, K, 3); masked
    contacts carry n = 0. Zero when equal normal forces balance in net force and torque."""
    r = (x - center) / size
    return n.sum(1).square().sum(-1) + torch.cross(r, n, dim=-1).sum(1).square().sum(-1)


def inside_depth(sd_m: torch.Tensor) -> torch.Tensor:
    """(B,) summed depth of points inside a solid, mm, from their signed distances (B, P), metres (negative inside):
    the two penetration terms (hand points in the object's SDF, object points in the hand's capsules)."""
    return torch.relu(-sd_m * 1000.0).sum(1)


def self_penetration(spheres: torch.Tensor, radius: torch.Tensor, pairs: torch.Tensor) -> torch.Tensor:
    """(B,) summed overlap, mm, of the spheres (B, C, S, 3) (S per capsule, metres; capsule c has radius (C,)[c])
    between capsule pairs (P, 2): every sphere of one against every sphere of the other."""
    pa, pb = spheres[:, pairs[:, 0]], spheres[:, pairs[:, 1]]  # (B, P, S, 3)
    d = (pa[:, :, :, None] - pb[:, :, None]).norm(dim=-1)  # (B, P, S, S)
    rr = (radius[pairs[:, 0]] + radius[pairs[:, 1]])[None, :, None, None]
    return torch.relu(rr - d).sum((1, 2, 3)) * 1000.0


def pose_prior(ang: torch.Tensor, sigma_rad: float) -> torch.Tensor:
    """(B,) squared Mahalanobis distance of anatomical angle offsets (B, 15, 3), radians, from the grasp type's
    canonical pose under an isotropic Gaussian of std ``sigma_rad``."""
    return (ang / sigma_rad).square().sum((-1, -2))


class _Problem:
    """Per-object, per-hand structures of the energy."""

    def __init__(self, model, mesh, cfg: SynthConfig, rng: np.random.Generator):
        from graspkit.synth.geometry import CapsuleProxy, SDFGrid

        dt = model.v_template.dtype
        self.model, self.cfg = model, cfg
        self.sdf = SDFGrid.from_mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces), cfg.sdf_resolution, cfg.sdf_margin, dtype=dt)
        self.center = torch.as_tensor(mesh.bounds.mean(axis=0), dtype=dt)
        self.size = float(mesh.extents.max())
        pts, _ = mesh.sample(cfg.object_points, return_index=True, seed=int(rng.integers(2**31)))
        self.obj_points = torch.as_tensor(pts, dtype=dt)
        self.caps = CapsuleProxy.from_model(model)
        self.hand_ids = torch.arange(0, model.num_vertices, cfg.hand_stride)
        self.candidates = finger_pads(model)
        # capsule pairs on different fingers (the last four capsules are the palm's, left out)
        finger_of = torch.arange(15) // 3
        self.pairs = torch.tensor([(i, j) for i in range(15) for j in range(i + 1, 15) if finger_of[i] != finger_of[j]])

    def contacts_for(self, types: list[str], rng: np.random.Generator) -> torch.Tensor:
        """(B, 6) vertex ids (repeated when a type has fewer than 6 contacts) and (B, 6) mask."""
        ids, mask = np.zeros((len(types), 6), dtype=np.int64), np.zeros((len(types), 6), dtype=bool)
        for b, t in enumerate(types):
            fingers = TYPE_CONTACTS[t]
            for k, f in enumerate(fingers):
                ids[b, k] = rng.choice(self.candidates[f])
                mask[b, k] = True
        return torch.as_tensor(ids), torch.as_tensor(mask)

    def energy(self, hp, go, tr, contact_ids, contact_mask, type_pose) -> dict[str, torch.Tensor]:
        cfg = self.cfg
        B = hp.shape[0]
        ids = torch.cat([self.hand_ids, contact_ids.reshape(-1).unique()])
        out = self.model(hand_pose=hp, global_orient=go, transl=tr, vertex_ids=ids)
        hv = out.vertices[:, : len(self.hand_ids)]
        lookup = {int(v): i for i, v in enumerate(ids.tolist())}
        cidx = torch.tensor([[lookup[int(v)] for v in row] for row in contact_ids.tolist()])
        x = torch.gather(out.vertices, 1, cidx[..., None].expand(B, cidx.shape[1], 3))  # (B, 6, 3)
        m = contact_mask.to(hp.dtype)
        sd_c = self.sdf(x) * 1000.0  # mm
        e_dis = contact_distance(sd_c, contact_mask, cfg.contact_target_mm)
        e_fc = force_closure(x, self.sdf.normals(x) * m[..., None], self.center, self.size)
        e_pen = inside_depth(self.sdf(hv))
        tips = out.keypoints[:, [4, 8, 12, 16, 20]]
        a, b = self.caps.segments(out.joints, tips)
        e_opn = inside_depth(self.caps.signed_distance(self.obj_points.expand(B, -1, -1), a, b))
        mids = torch.stack([a, 0.5 * (a + b), b], dim=2)[:, :15]  # (B, 15, 3, 3) three spheres per finger capsule
        e_spen = self_penetration(mids, self.caps.radius[:15], self.pairs)
        frames, limits = self.model.asset.joint_frames, self.model.asset.limits
        e_lim = limit_violation(hp, frames, limits)
        e_prior = pose_prior(pose_to_angles(hp - type_pose, frames), cfg.prior_sigma_rad)
        terms = {"dis": e_dis, "fc": e_fc, "pen": e_pen, "opn": e_opn, "spen": e_spen, "lim": e_lim, "prior": e_prior}
        terms["total"] = (cfg.w_dis * e_dis + cfg.w_fc * e_fc + cfg.w_pen * e_pen + cfg.w_opn * e_opn + cfg.w_spen * e_spen
                          + cfg.w_lim * e_lim + cfg.w_prior * e_prior)
        return terms


def optimise(problem: _Problem, grasps, rng: np.random.Generator, log_every: int = 0) -> tuple[np.ndarray, dict]:
    """Optimise a GraspSet of initial placements; returns (N, 61) parameters and the final energy terms (numpy)."""
    cfg = problem.cfg
    model = problem.model
    dt = model.v_template.dtype
    p = torch.as_tensor(grasps.params, dtype=dt)
    hp = (p[:, 13:58] + torch.as_tensor(rng.normal(size=(len(p), 45)) * cfg.init_pose_noise, dtype=dt)).clone().requires_grad_()
    go = p[:, 10:13].clone().requires_grad_()
    tr_dm = (p[:, 58:61] * 10).clone().requires_grad_()  # decimetres: a comparable step size to radians
    type_pose = torch.stack([model.canonical_pose(t) for t in grasps.grasp_type]).to(dt)
    cids, cmask = problem.contacts_for(grasps.grasp_type, rng)
    opt = torch.optim.Adam([hp, go, tr_dm], lr=cfg.lr)
    gen = torch.Generator().manual_seed(int(rng.integers(2**31)))
    for it in range(cfg.iterations):
        for g_ in opt.param_groups:
            g_["lr"] = cfg.lr * (0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * it / cfg.iterations)))
        opt.zero_grad()
        terms = problem.energy(hp, go, tr_dm / 10, cids, cmask, type_pose)
        terms["total"].sum().backward()
        opt.step()
        if it < cfg.noise_frac * cfg.iterations:
            scale = cfg.noise_std * (1 - it / (cfg.noise_frac * cfg.iterations))
            with torch.no_grad():
                hp.add_(torch.randn(hp.shape, generator=gen, dtype=dt) * scale)
    with torch.no_grad():
        terms = problem.energy(hp, go, tr_dm / 10, cids, cmask, type_pose)
    params = torch.cat([p[:, :10], go.detach(), hp.detach(), tr_dm.detach() / 10], dim=1).numpy().astype(np.float64)
    return params, {k: v.numpy() for k, v in terms.items()}


def synthesize(mesh, n: int, seed: int = 0, config: SynthConfig | None = None, model=None, cache_dir: str | None = None,
               progress=None) -> SynthResult:
    """Synthesize ``n`` candidate grasps on ``mesh`` (metres, closed), validate them, return the accepted ones.

    ``progress(stage, done, total)`` is called as work advances (for the CLI's progress bar).
    """
    from graspkit.hand import HandModel
    from graspkit.hand.params import GraspSet
    from graspkit.metrics.penetration import contact_flags, penetration
    from graspkit.metrics.simulate import ObjectDecomposition, SimulationError, gtta_displacement, strict_test
    from graspkit.synth.init import InitConfig, initial_placements

    cfg = config or SynthConfig()
    from graspkit.synth import METHODS

    if cfg.method not in METHODS:
        raise InputError(f"unknown synthesis method {cfg.method!r}; use {' or '.join(METHODS)}")
    model = model or HandModel(dtype=torch.float32)
    rng = np.random.default_rng(seed)
    types = cfg.grasp_types or types_for_object(mesh.extents)
    t0 = time.perf_counter()
    touching, decomposition = None, None
    if cfg.method == "close":
        from graspkit.synth.close import Closer, placements
        from graspkit.synth.geometry import SDFGrid

        closer = Closer(model, cfg.close)
        sdf = SDFGrid.from_mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces), cfg.sdf_resolution, cfg.sdf_margin, dtype=model.v_template.dtype)
        decomposition = ObjectDecomposition(np.asarray(mesh.vertices), np.asarray(mesh.faces), cache_dir) if cfg.place.roll_choice == "kick" else None
        init = placements(mesh, sdf, closer, n, rng, tuple(types), cfg.place, decomposition)
        params, facts = closer.close(sdf, init.params, init.grasp_type, init.metrics["thumb_open_rad"])
        touching = facts["touching"]
        terms = {"total": np.full(len(params), np.nan)}
    else:
        problem = _Problem(model, mesh, cfg, rng)
        init = initial_placements(mesh, model, n, rng, InitConfig(standoff_m=cfg.init_standoff_m, grasp_types=tuple(types)))
        params, terms = optimise(problem, init, rng)
    n_asked, n = n, len(params)
    t_opt = time.perf_counter() - t0
    if n == 0:  # no chord of the object fits a hand: nothing to validate
        return SynthResult(None, 0, 0, {"no_placement": n_asked}, t_opt, 0.0, None)
    if progress:
        progress("optimised", n, n)
    t1 = time.perf_counter()
    p = torch.as_tensor(params, dtype=torch.float64)
    model64 = HandModel(asset=model.asset, dtype=torch.float64)
    with torch.no_grad():
        out = model64(hand_pose=p[:, 13:58], betas=p[:, :10], global_orient=p[:, 10:13], transl=p[:, 58:61])
    faces = out.faces.numpy()
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    if decomposition is None:
        decomposition = ObjectDecomposition(v, f, cache_dir)
    cache: dict = {}
    metrics = {k: np.full(n, np.nan) for k in ("penetration_volume_cm3[exact]", "penetration_depth_cm[exact]", "sim_displacement_cm[gtta]",
                                                "holds[strict]", "contact[gtta]", "accepted", "energy")}
    reasons = {"no_placement": n_asked - n, "penetration": 0, "no_contact": 0, "no_opposition": 0, "does_not_hold": 0, "simulation_failed": 0}
    for i in range(n):
        hv = out.vertices[i].numpy()
        pen = penetration(hv, faces, v, f, "exact", True, cache)
        metrics["penetration_volume_cm3[exact]"][i] = pen.volume_cm3
        metrics["penetration_depth_cm[exact]"][i] = pen.depth_cm
        metrics["energy"][i] = float(terms["total"][i])
        contact = contact_flags(hv, v, f, None, cache)["gtta"]
        metrics["contact[gtta]"][i] = contact
        ok = True
        if pen.depth_cm > cfg.max_depth_cm or pen.volume_cm3 > cfg.max_volume_cm3:
            reasons["penetration"] += 1
            ok = False
        elif not contact:
            reasons["no_contact"] += 1
            ok = False
        elif touching is not None and not (touching[i, list(FINGER_JOINTS["thumb"])].any() and touching[i].sum() >= cfg.min_touching_links):
            reasons["no_opposition"] += 1  # the thumb does not touch, or too few links do: no physics for it
            ok = False
        if ok:
            try:
                metrics["sim_displacement_cm[gtta]"][i] = gtta_displacement(hv, faces, decomposition) * 100
            except SimulationError:
                reasons["simulation_failed"] += 1
                ok = False
        if ok and cfg.require_hold:
            s = strict_test(hv, faces, decomposition, stop_early=True)
            metrics["holds[strict]"][i] = s.holds
            if s.failed:
                reasons["simulation_failed"] += 1
                ok = False
            elif not s.holds:
                reasons["does_not_hold"] += 1
                ok = False
        metrics["accepted"][i] = ok
        if progress:
            progress("validated", i + 1, n)
    t_val = time.perf_counter() - t1
    from graspkit.hand import hand_model_info

    keep = metrics["accepted"] == 1
    capped = cap_types(list(init.grasp_type), keep, metrics["sim_displacement_cm[gtta]"], cfg.max_type_share)
    reasons["type_cap"] = int(keep.sum() - capped.sum())
    metrics["accepted"][keep & ~capped] = 0
    keep = capped
    everything = GraspSet(params, hand_model_info(model), list(init.grasp_type), metrics)
    accepted = GraspSet(params[keep], hand_model_info(model), [t for t, k in zip(init.grasp_type, keep) if k],
                        {k: a[keep] for k, a in metrics.items()}) if keep.any() else None
    return SynthResult(accepted, n, int(keep.sum()), reasons, t_opt, t_val, everything)


def _concat(sets: list) -> object | None:
    """One GraspSet of several of the same hand (metrics: the names every set has), or None for none."""
    from graspkit.hand.params import GraspSet

    sets = [g for g in sets if g is not None and len(g)]
    if not sets:
        return None
    keys = [k for k in sets[0].metrics if all(k in g.metrics for g in sets)]
    return GraspSet(np.concatenate([g.params for g in sets]), sets[0].hand_model, [t for g in sets for t in g.grasp_type],
                    {k: np.concatenate([np.asarray(g.metrics[k], dtype=np.float64) for g in sets]) for k in keys})


def synthesize_rounds(mesh, want: int, batch: int, max_rounds: int, seed: int = 0, config: SynthConfig | None = None, model=None,
                      cache_dir: str | None = None, progress=None, patience: int | None = 10) -> SynthResult:
    """``synthesize`` in rounds of ``batch`` candidates (seeds ``seed``, ``seed + 1``, ...) until ``want`` grasps are
    validated or ``max_rounds`` rounds are made: for objects whose yield is low (a 10 cm can: a few % of its
    candidates hold), a number of validated grasps instead of a number of candidates. Returns the first ``want``
    validated grasps (fewer when the rounds run out; the surplus of the last round is counted as
    ``reject_reasons["surplus"]``) and every candidate made in ``all_grasps``; counts and seconds summed over rounds.
    Each round's per-type cap (``SynthConfig.max_type_share``) applies within that round. ``patience``: give up once
    the first this many rounds have validated nothing (an object no hand holds, e.g. one far wider than the hand, would
    otherwise use up every round); None: never.

    ``progress(stage, done, total)``: as ``synthesize``, plus ("rounds", validated so far, want) after each round.
    """
    if want < 1 or batch < 1 or max_rounds < 1:
        raise InputError(f"want, batch and max_rounds must be at least 1, not {want}, {batch} and {max_rounds}")
    from graspkit.hand import HandModel

    model = model or HandModel(dtype=torch.float32)
    accepted, everything, reasons = [], [], {}
    n_cand = n_acc = 0
    t_opt = t_val = 0.0
    r = 0
    while r < max_rounds and n_acc < want and not (patience is not None and r >= patience and n_acc == 0):
        res = synthesize(mesh, batch, seed=seed + r, config=config, model=model, cache_dir=cache_dir, progress=progress)
        r += 1
        n_cand += res.n_candidates
        n_acc += res.n_accepted
        t_opt += res.seconds_optimise
        t_val += res.seconds_validate
        for k, v in res.reject_reasons.items():
            reasons[k] = reasons.get(k, 0) + v
        accepted.append(res.grasps)
        everything.append(res.all_grasps)
        if progress:
            progress("rounds", min(n_acc, want), want)
    grasps = _concat(accepted)
    if grasps is not None and len(grasps) > want:
        from graspkit.hand.params import GraspSet

        reasons["surplus"] = len(grasps) - want
        grasps = GraspSet(grasps.params[:want], grasps.hand_model, grasps.grasp_type[:want], {k: v[:want] for k, v in grasps.metrics.items()})
    every = _concat(everything)
    if every is not None and "accepted" in every.metrics:  # the surplus is not among the returned grasps: not accepted
        ok = np.flatnonzero(every.metrics["accepted"] == 1)
        every.metrics["accepted"][ok[want:]] = 0
    return SynthResult(grasps, n_cand, 0 if grasps is None else len(grasps), reasons, t_opt, t_val, every, rounds=r)
