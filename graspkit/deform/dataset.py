"""dataset
=======

Ground-truth deformation pairs (``graspkit synth-deform``): the bundled hand, in a canonical grasp pose with a random
shape and pose jitter, placed palm-first against a soft object (graspkit.deform.objects) and pushed along its
approach until it sinks a sampled 3-15 mm into it; the Neo-Hookean FEM (graspkit.deform.fem, Poisson ratio sampled
in [0.25, 0.45], far-side anchors) gives the deformed object.

Pairs are numbered object-major: pair ``p`` belongs to object ``p // pairs_per_object``; shard ``s`` holds pairs
``[s * shard_size, (s + 1) * shard_size)`` (``shard_size`` divides ``pairs_per_object``, so a shard has one object) and
is written atomically when complete, so a killed run resumes at the missing shards with no duplicates and no gaps.
``--worker i/n`` runs the shards ``s % n == i``, so two processes share a run. Each shard stores the object's recipe,
rest vertices and faces, and per pair the deformed vertices, the 61-D hand parameters, the grasp type, the material,
the press depth and the solver's residual, minimum J and Newton steps. Objects whose index is ``n_objects - 1 - k *
holdout_every`` (and, among the ``extra_objects`` appended after them, every ``holdout_every``-th from their last),
and every object of a ``holdout_families`` family, are the held-back split (never trained on; ``eval-deform
--dataset`` reads them).
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from graspkit.errors import GraspkitError, InputError
from graspkit.geometry.meshio import save_npz_atomic, write_bytes_atomic
from graspkit.hand.params import BETAS, GLOBAL_ORIENT, HAND_POSE, TRANSL

log = logging.getLogger(__name__)

SCHEMA = "graspkit.deform_dataset"
SCHEMA_VERSION = 1
#: Per-pair figures stored in each shard.
PAIR_FIGURES = ("depth_m", "poisson", "young", "anchor_fraction", "n_constraints", "newton_steps", "min_j", "residual_n",
                "last_step_mm", "max_displacement_mm", "penetration_max_mm", "seconds")
#: Pose types used for presses: the canonical grasps plus the flat hand (a palm press).
PRESS_TYPES = ("flat", "medium_wrap", "power_sphere", "large_diameter", "precision", "tripod", "pinch", "lateral_pinch", "disk")


@dataclass
class DeformDatasetConfig:
    """What the deformation dataset holds."""

    #: Soft objects (recipes ``soft_recipes(n_objects, seed, library, extra_objects)``).
    n_objects: int = 40
    #: Objects appended after the first ``n_objects`` (their own recipe stream): how a finished library grows without
    #: any object, pair or split changing. Held back among them: every ``holdout_every``-th from their last, and the
    #: held-back families.
    extra_objects: int = 0
    #: The soft-object library (graspkit.deform.objects.LIBRARIES): 2 has fifteen families; 1 is the ten of
    #: ``data/deform`` (2026-12), whose stored config predates this field.
    library: int = 2
    #: Presses per object.
    pairs_per_object: int = 50
    #: Pairs per shard (divides pairs_per_object).
    shard_size: int = 10
    #: Seed of the recipes and of every pair (pair p uses seed + p).
    seed: int = 0
    #: Target edge length of the object surfaces, metres (2-8k vertices at 8-22 cm).
    edge_length: float = 0.006
    #: Press depth range (deepest hand point inside the object), metres.
    depth_range: tuple = (0.003, 0.015)
    #: Poisson's ratio range (uniform).
    poisson_range: tuple = (0.25, 0.45)
    #: Young's modulus, Pa (only scales forces under displacement loading: kept fixed).
    young: float = 5.0e4
    #: Far-side anchor fraction range (uniform): how much of the object is held, as by a table or the other hand.
    anchor_range: tuple = (0.05, 0.2)
    #: Hand shape: betas ~ N(0, betas_sigma^2).
    betas_sigma: float = 0.7
    #: Pose jitter added to the canonical grasp (radians, per axis-angle component).
    pose_jitter: float = 0.08
    #: Newton steps of the FEM per solve.
    max_newton: int = 4
    #: Every k-th object counted from the last is held back for evaluation (11 against library 2's 15 families, so
    #: the held-back objects come from many families; data/deform used 10).
    holdout_every: int = 11
    #: Families held back whole (never trained on), to measure how the learned model does on a kind of object it
    #: has never seen.
    holdout_families: tuple = ("seal",)
    #: Placement attempts per pair before it is recorded as failed (data/deform used 6; with the 0.5 mm bar a small
    #: bunny accepted 4-6 of 10 pairs that way: most presses into its 3 cm ears and head stall at the FEM's volume floor).
    attempts: int = 10
    #: A pair is turned down when an object vertex stays deeper than this inside the hand, or a contact target is
    #: missed by more, mm (the contact active set could not be met; data/deform of 2026-12 was built with 2.0 before
    #: the active set existed).
    max_penetration_mm: float = 0.5
    fem: dict = field(default_factory=dict)


def n_shards(cfg: DeformDatasetConfig) -> int:
    return (cfg.n_objects + cfg.extra_objects) * cfg.pairs_per_object // cfg.shard_size


#: What each soft-object library's dataset differs in from the config's defaults (library 1 is data/deform's: every
#: 10th object held back, no family held back whole, 6 placement attempts a pair).
LIBRARY_DEFAULTS = {1: {"holdout_every": 10, "holdout_families": (), "attempts": 6}, 2: {}}


def library_config(library: int, **fields) -> DeformDatasetConfig:
    """The dataset config of a soft-object library (``LIBRARY_DEFAULTS``), with ``fields`` set."""
    if library not in LIBRARY_DEFAULTS:
        raise InputError(f"soft-object library {library!r}: use one of {sorted(LIBRARY_DEFAULTS)}")
    return DeformDatasetConfig(library=library, **{**LIBRARY_DEFAULTS[library], **fields})


def shard_path(out_dir: Path, s: int) -> Path:
    return out_dir / f"shard_{s:05d}.npz"


def held_out(cfg: DeformDatasetConfig) -> list[int]:
    """The held-back objects' indices, descending: every ``holdout_every``-th from the last, and every object of a
    ``holdout_families`` family."""
    from graspkit.deform.objects import soft_recipes

    every = set(range(cfg.n_objects - 1, -1, -cfg.holdout_every))
    every |= set(range(cfg.n_objects + cfg.extra_objects - 1, cfg.n_objects - 1, -cfg.holdout_every))
    fams = set(cfg.holdout_families)
    if fams:
        recipes = soft_recipes(cfg.n_objects, cfg.seed, cfg.library, cfg.extra_objects)
        every |= {i for i, r in enumerate(recipes) if r.get("family") in fams}
    return sorted(every, reverse=True)


def validate(cfg: DeformDatasetConfig) -> None:
    if cfg.pairs_per_object % cfg.shard_size:
        raise InputError(f"shard size {cfg.shard_size} must divide the pairs per object ({cfg.pairs_per_object})")
    lo, hi = cfg.depth_range
    if not 0 < lo <= hi:
        raise InputError(f"depth range {cfg.depth_range} must be positive and increasing")


class _ObjectContext:
    """Per-object state reused by all its pairs: the mesh, its tet mesh and FEM operators, an inside test."""

    def __init__(self, index: int, recipe: dict, cfg: DeformDatasetConfig, cache_dir: str | None):
        from graspkit.deform.fem import FemConfig, NeoHookeanSolver
        from graspkit.deform.objects import build_soft_object
        from graspkit.deform.tetmesh import tetrahedralize
        from graspkit.geometry.solid import Solid

        self.index, self.recipe = index, recipe
        self.mesh = build_soft_object(recipe, cfg.edge_length)
        self.v, self.f = np.asarray(self.mesh.vertices), np.asarray(self.mesh.faces)
        self.tets = tetrahedralize(self.v, self.f, cache_dir=cache_dir)
        self.solver = NeoHookeanSolver(self.tets, FemConfig(young=cfg.young, max_newton=cfg.max_newton, **cfg.fem))
        self.solid = Solid(self.v, self.f)


def _place(ctx: _ObjectContext, model, rng: np.random.Generator, cfg: DeformDatasetConfig, depth: float):
    """A hand (GraspSet of one, hand vertices (H, 3), faces) sunk ``depth`` into the object, or None."""
    import torch

    from graspkit.grasp.synth.init import InitConfig, initial_placements

    gtype = PRESS_TYPES[int(rng.integers(len(PRESS_TYPES)))]
    betas = tuple(rng.normal(0.0, cfg.betas_sigma, size=10))
    gs = initial_placements(ctx.mesh, model, 1, rng, InitConfig(grasp_types=(gtype,), betas=betas, standoff_m=0.04))
    p = gs.params.copy()
    p[0, HAND_POSE] += rng.normal(0.0, cfg.pose_jitter, size=45)
    from scipy.spatial.transform import Rotation

    approach = Rotation.from_rotvec(p[0, GLOBAL_ORIENT]).apply([0.0, 0.0, -1.0])  # the palm normal, towards the object
    dt = model.v_template.dtype
    with torch.no_grad():
        out = model(hand_pose=torch.as_tensor(p[:, HAND_POSE], dtype=dt), betas=torch.as_tensor(p[:, BETAS], dtype=dt),
                    global_orient=torch.as_tensor(p[:, GLOBAL_ORIENT], dtype=dt), transl=torch.as_tensor(p[:, TRANSL], dtype=dt))
    hv = out.vertices[0].numpy().astype(np.float64)

    def sink(t):  # deepest hand vertex inside the object after moving t along the approach
        return float(-ctx.solid.signed_distance(hv + t * approach).min())

    ts = np.arange(0.0, 0.06 + float(np.ptp(ctx.v, axis=0).max()), 0.002)  # march in 2 mm steps to the first crossing
    k = 0
    for k, t in enumerate(ts):  # noqa: B007 (k and t are used after the loop)
        if sink(t) >= depth:
            break
    else:
        return None
    lo, hi = (ts[k - 1], t) if k else (0.0, 0.0)
    if k == 0:  # the placement starts inside the object
        return None
    for _ in range(12):  # bisection to 0.5 um
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if sink(mid) < depth else (lo, mid)
    t = hi
    p[0, TRANSL] += t * approach
    gs.params[:] = p
    gs.grasp_type[0] = gtype
    return gs, hv + t * approach, out.faces.numpy().astype(np.int64), gtype


def build_pair(ctx: _ObjectContext, model, seed: int, cfg: DeformDatasetConfig, rejected: dict | None = None) -> dict:
    """One pair; raises GraspkitError when no valid press was found in ``cfg.attempts`` placements. ``rejected`` counts
    the placements turned down, by reason."""
    rejected = {} if rejected is None else rejected
    from graspkit.deform.api import DeformConfig, deform_object

    rng = np.random.default_rng(seed)
    # never deeper than 30 % of the object's thinnest side: a hand does not pass through a 2 cm caterpillar
    depth = float(min(rng.uniform(*cfg.depth_range), 0.3 * np.ptp(ctx.v, axis=0).min()))
    nu = float(rng.uniform(*cfg.poisson_range))
    anchor = float(rng.uniform(*cfg.anchor_range))
    for _ in range(cfg.attempts):
        placed = _place(ctx, model, rng, cfg, depth)
        if placed is None:
            rejected["no_press"] = rejected.get("no_press", 0) + 1
            continue
        gs, hv, hf, gtype = placed
        ctx.solver.set_material(cfg.young, nu)
        ctx.solver.cfg.anchor_fraction = anchor
        t0 = time.perf_counter()
        res = deform_object(ctx.v, ctx.f, hv, hf, DeformConfig(method="fem"), fem_solver=ctx.solver)
        if res.n_constraints < 3:
            continue
        pen = ctx_penetration(res.vertices, hv, hf)
        if pen > cfg.max_penetration_mm or res.contact_residual_mm > cfg.max_penetration_mm:  # not a trustworthy ground truth
            rejected["penetration"] = rejected.get("penetration", 0) + 1
            continue
        return {"deformed": res.vertices, "params": gs.params[0], "grasp_type": gtype, "depth_m": depth, "poisson": nu,
                "young": cfg.young, "anchor_fraction": anchor, "n_constraints": res.n_constraints,
                "newton_steps": res.solver["newton_steps"], "min_j": res.solver["min_j"], "residual_n": res.solver["residual_n"],
                "last_step_mm": res.solver["last_step_mm"], "max_displacement_mm": res.max_displacement_mm,
                "penetration_max_mm": pen, "seconds": time.perf_counter() - t0}
    raise GraspkitError(f"no press of {depth * 1000:.1f} mm found on object {ctx.index} in {cfg.attempts} placements")


def ctx_penetration(vertices: np.ndarray, hand_v: np.ndarray, hand_f: np.ndarray) -> float:
    """Deepest object vertex still inside the hand, mm."""
    from graspkit.geometry.solid import Solid

    return float(max(0.0, -Solid(hand_v, hand_f).signed_distance(vertices).min()) * 1000.0)


def _arrays(s: int, obj: int, recipe: dict, cfg: DeformDatasetConfig, ctx, pairs: list, failed: list, rejected: dict) -> dict:
    from graspkit.deform.objects import recipe_id

    v = ctx.v if ctx is not None else np.zeros((0, 3))
    arrays = {
        "schema": np.array(SCHEMA), "schema_version": np.array(SCHEMA_VERSION), "shard": np.array(s),
        "object_index": np.array(obj), "recipe": np.array(json.dumps(recipe)), "recipe_id": np.array(recipe_id(recipe)),
        "split": np.array("heldout" if obj in held_out(cfg) else "train"),
        "rest": v.astype(np.float64), "faces": (ctx.f if ctx is not None else np.zeros((0, 3))).astype(np.int32),
        "n_tets": np.array(len(ctx.tets.tets) if ctx is not None else 0),
        "failed": np.array(json.dumps(failed)), "rejected": np.array(json.dumps(rejected)), "config": np.array(json.dumps(asdict(cfg))),
        "pair": np.array([q["pair"] for q in pairs], dtype=np.int64),
        # deformed - rest in micrometres (int32 compresses far better than float noise; 0.5 um rounding, solver ~1 um)
        "displacement_um": (np.round((np.stack([q["deformed"] for q in pairs]).astype(np.float64) - v) * 1e6).astype(np.int32)
                            if pairs else np.zeros((0, len(v), 3), np.int32)),
        "params": np.stack([q["params"] for q in pairs]) if pairs else np.zeros((0, 61)),
        "grasp_type": np.array([q["grasp_type"] for q in pairs], dtype=str),
    }
    for k in PAIR_FIGURES:
        arrays[k] = np.array([q[k] for q in pairs], dtype=np.float64)
    return arrays


def build_shard(s: int, cfg: DeformDatasetConfig, out_dir: Path, cache_dir: str | None = None, progress=None, _ctx: dict | None = None) -> Path:
    """Build every pair of shard ``s`` and write it atomically; ``_ctx`` (a dict) keeps the object between shards."""
    import torch

    from graspkit.deform.objects import soft_recipes
    from graspkit.hand import load_hand_model

    recipes = soft_recipes(cfg.n_objects, cfg.seed, cfg.library, cfg.extra_objects)
    p0 = s * cfg.shard_size
    obj = p0 // cfg.pairs_per_object
    cache = _ctx if _ctx is not None else {}
    if cache.get("index") != obj:
        cache.clear()
        try:
            cache.update(index=obj, ctx=_ObjectContext(obj, recipes[obj], cfg, cache_dir))
        except GraspkitError as exc:  # an object that cannot be meshed: its pairs are recorded as failed, the run goes on
            cache.update(index=obj, ctx=None, error=str(exc))
    if "model" not in cache:
        cache["model"] = load_hand_model("bundled", dtype=torch.float64)
    ctx, model = cache["ctx"], cache["model"]
    pairs, failed, rejected = [], [], {}
    if ctx is None:
        failed = [{"pair": p, "error": f"object {obj}: {cache['error']}"} for p in range(p0, p0 + cfg.shard_size)]
        return save_npz_atomic(shard_path(out_dir, s), _arrays(s, obj, recipes[obj], cfg, None, [], failed, {}))
    for p in range(p0, p0 + cfg.shard_size):
        try:
            pairs.append({"pair": p, **build_pair(ctx, model, cfg.seed + p, cfg, rejected)})
        except GraspkitError as exc:  # recorded in the shard and counted in the card, the shard goes on
            failed.append({"pair": p, "error": str(exc)})
        if progress:
            progress()
    return save_npz_atomic(shard_path(out_dir, s), _arrays(s, obj, recipes[obj], cfg, ctx, pairs, failed, rejected))


def read_shards(out_dir: Path, arrays: bool = False, limit: int | None = None) -> list[dict]:
    """Every shard's scalars and per-pair figures (and the vertex arrays when ``arrays``); the first ``limit`` only."""
    out = []
    for p in sorted(Path(out_dir).glob("shard_*.npz"))[:limit]:
        with np.load(p, allow_pickle=False) as z:
            keys = z.files if arrays else [k for k in z.files if k not in ("rest", "faces", "displacement_um")]
            out.append({k: z[k] for k in keys})
    return out


def deformed_vertices(shard: dict) -> np.ndarray:
    """(P, V, 3) float64 metres: the deformed vertices of every pair of a shard read with ``arrays=True``."""
    return shard["rest"][None].astype(np.float64) + shard["displacement_um"].astype(np.float64) * 1e-6


def write_card(out_dir: Path, cfg: DeformDatasetConfig) -> dict:
    """Summarise the shards into dataset_card.json: counts, objects, splits, failures, material and solver figures."""
    from graspkit.deform.objects import recipe_family

    shards = read_shards(out_dir)
    pairs = int(sum(len(sh["pair"]) for sh in shards))
    failed = sum(len(json.loads(str(sh["failed"]))) for sh in shards)
    objects = sorted({int(sh["object_index"]) for sh in shards})
    rejected: dict = {}
    for sh in shards:
        for k, n in json.loads(str(sh["rejected"])).items():
            rejected[k] = rejected.get(k, 0) + n
    dist = {}
    for k in ("depth_m", "poisson", "anchor_fraction", "n_constraints", "newton_steps", "min_j", "residual_n", "last_step_mm",
              "max_displacement_mm", "penetration_max_mm", "seconds"):
        a = np.concatenate([sh[k] for sh in shards]) if shards else np.zeros(0)
        if len(a):
            dist[k] = {"mean": float(a.mean()), "min": float(a.min()), "p50": float(np.median(a)), "p90": float(np.percentile(a, 90)),
                       "max": float(a.max())}
    types: dict = {}
    for sh in shards:
        for t in sh["grasp_type"]:
            types[str(t)] = types.get(str(t), 0) + 1
    secs = float(sum(sh["seconds"].sum() for sh in shards))
    card = {
        "schema": SCHEMA, "schema_version": SCHEMA_VERSION, "config": asdict(cfg),
        "recipe": "graspkit.deform.objects.soft_recipes(n_objects, seed, library, extra_objects); pairs as in graspkit.deform.dataset",
        "heldout_families": list(cfg.holdout_families),
        "solver": "Neo-Hookean FEM, projected Newton + AMG-PCG (graspkit.deform.fem), TetGen tets (graspkit[datagen])",
        "shards_done": len(shards), "shards_total": n_shards(cfg), "pairs": pairs, "failed_pairs": failed,
        "rejected_placements": rejected, "objects": len(objects),
        "heldout_objects": [o for o in held_out(cfg) if o in objects],
        "heldout_pairs": int(sum(len(sh["pair"]) for sh in shards if str(sh["split"]) == "heldout")),
        "families": sorted({recipe_family(json.loads(str(sh["recipe"]))) for sh in shards}),
        "grasp_types": types, "distributions": dist, "solve_seconds_total": secs,
        "pairs_per_hour_per_worker": 3600.0 * pairs / secs if secs else None,
    }
    write_bytes_atomic(out_dir / "dataset_card.json", (json.dumps(card, indent=2) + "\n").encode())
    return card
