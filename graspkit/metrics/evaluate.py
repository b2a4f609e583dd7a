"""evaluate
========

``graspkit eval``'s library side: every metric of docs/metrics.md for a set of hands on one object, per grasp and
aggregated. Every number is labelled with its protocol in its key, e.g. ``penetration_volume_cm3[dvq]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from graspkit.metrics.diversity import canonical_keypoints_cm, kmeans_diversity
from graspkit.metrics.penetration import PROTOCOLS, contact_flags, penetration
from graspkit.metrics.simulate import GTTA_GRAVITY_DIR, ObjectDecomposition, SimulationError, gtta_displacement, strict_test

#: Quality index weights (DVQ-VAE paper: Q = 0.301 x volume (cm^3) + 0.699 x displacement (cm)).
Q_VOLUME_WEIGHT, Q_DISPLACEMENT_WEIGHT = 0.301, 0.699


@dataclass
class EvalConfig:
    """What to measure."""

    #: Penetration-volume protocols, any of exact, dvq, gtta.
    volume_protocols: tuple[str, ...] = PROTOCOLS
    #: Run the peers' 35-step pybullet test.
    simulate_gtta: bool = True
    #: Run graspkit's six-direction 1 s hold test (6 simulations per grasp).
    simulate_strict: bool = True
    #: Gravity direction of the gtta test in the object's frame.
    gtta_gravity: tuple[float, float, float] = GTTA_GRAVITY_DIR
    #: Seed of the K-means diversity.
    seed: int = 0
    #: Folder for the object's convex decomposition (reused across grasps and runs); a temporary folder when None.
    cache_dir: str | None = None


@dataclass
class ObjectContext:
    """One object, prepared once: mesh (metres), watertightness, per-protocol caches, convex decomposition."""

    vertices: np.ndarray
    faces: np.ndarray
    watertight: bool
    cache: dict = field(default_factory=dict)
    decomposition: ObjectDecomposition | None = None


def prepare_object(mesh, config: EvalConfig) -> ObjectContext:
    ctx = ObjectContext(np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64), bool(mesh.is_watertight))
    if config.simulate_gtta or config.simulate_strict:
        ctx.decomposition = ObjectDecomposition(ctx.vertices, ctx.faces, config.cache_dir)
    return ctx


def evaluate_hand(hand_v: np.ndarray, hand_f: np.ndarray, obj: ObjectContext, config: EvalConfig) -> dict:
    """All per-grasp metrics of one hand (metres in; cm, cm^3 and booleans out)."""
    rec: dict = {}
    dvq_volume = None
    for proto in config.volume_protocols:
        res = penetration(hand_v, hand_f, obj.vertices, obj.faces, proto, obj.watertight, obj.cache)
        rec[f"penetration_volume_cm3[{proto}]"] = res.volume_cm3
        rec[f"penetration_depth_cm[{proto}]"] = res.depth_cm
        if res.protocol != proto:
            rec[f"protocol_used[{proto}]"] = res.protocol
        if proto == "dvq":
            dvq_volume = res.volume_cm3
    for name, flag in contact_flags(hand_v, obj.vertices, obj.faces, dvq_volume, obj.cache).items():
        if flag is not None:
            rec[f"contact[{name}]"] = flag
    if config.simulate_gtta:
        try:
            rec["sim_displacement_cm[gtta]"] = gtta_displacement(hand_v, hand_f, obj.decomposition, config.gtta_gravity) * 100
            rec["sim_failed[gtta]"] = False
        except SimulationError:
            rec["sim_displacement_cm[gtta]"] = math.nan
            rec["sim_failed[gtta]"] = True
    if config.simulate_strict:
        s = strict_test(hand_v, hand_f, obj.decomposition)
        rec["holds[strict]"] = s.holds
        rec["sim_failed[strict]"] = s.failed
        for d, v in s.displacement_m.items():
            rec[f"sim_displacement_cm[strict{d}]"] = v * 100
    disp = rec.get("sim_displacement_cm[gtta]")
    for proto in ("dvq", "exact"):
        vol = rec.get(f"penetration_volume_cm3[{proto}]")
        if vol is not None and disp is not None:
            rec[f"quality_index[{proto}-volume+gtta-sim]"] = Q_VOLUME_WEIGHT * vol + Q_DISPLACEMENT_WEIGHT * disp
    return rec


def aggregate(records: list[dict], params: np.ndarray | None = None, keypoints: np.ndarray | None = None, seed: int = 0) -> dict:
    """Means and std of numeric metrics (NaN-free: failures are excluded and counted), rates in %, diversity."""
    out: dict = {"n_grasps": len(records)}
    keys = sorted({k for r in records for k in r})
    for k in keys:
        vals = [r[k] for r in records if k in r]
        if all(isinstance(v, (bool, np.bool_)) for v in vals):
            name = {"contact": "contact_ratio_pct", "holds": "hold_rate_pct", "sim_failed": "sim_failure_rate_pct"}.get(k.split("[")[0], k)
            out[name + k[k.index("["):] if "[" in k else name] = 100.0 * float(np.mean(vals))
        elif all(isinstance(v, (int, float, np.floating)) for v in vals):
            a = np.asarray(vals, dtype=np.float64)
            a = a[np.isfinite(a)]
            out[k] = {"mean": float(a.mean()) if len(a) else None, "std": float(a.std()) if len(a) else None, "n": int(len(a))}
    if params is not None and len(params):
        d = kmeans_diversity(params, "params61", seed)
        out["diversity[params61]"] = None if d is None else {"entropy": d.entropy, "cluster_size": d.cluster_size, "n": d.n}
    if keypoints is not None and len(keypoints):
        d = kmeans_diversity(canonical_keypoints_cm(keypoints), "keypoints_cm", seed)
        out["diversity[keypoints_cm]"] = None if d is None else {"entropy": d.entropy, "cluster_size_cm": d.cluster_size, "n": d.n}
    return out


@dataclass
class GraspEvaluation:
    """``evaluate_grasps``' answer: one record of metrics per grasp (cm, cm³, booleans; ``docs/metrics.md``), their
    ``summary`` (``aggregate``), and the posed hands' (N, 21, 3) keypoints, metres."""

    records: list[dict]
    summary: dict
    keypoints: np.ndarray


def posed_hands(grasps, hand: str = "bundled", source: object = "the grasps") -> tuple[list[tuple[np.ndarray, np.ndarray]], np.ndarray]:
    """The hands of a ``GraspSet`` in float64: [(vertices (V, 3), faces (F, 3))] per grasp, metres, and (N, 21, 3)
    keypoints; ``hand``: "bundled" or "mano:PATH" (``graspkit.hand.hand_for_grasps``: the grasps' side, their hand
    model checked), ``source`` naming them in its errors."""
    import torch

    from graspkit.hand import hand_for_grasps

    model = hand_for_grasps(grasps.hand_model, hand, source, dtype=torch.float64)
    with torch.no_grad():
        out = model.pose_grasps(torch.as_tensor(grasps.params, dtype=torch.float64))
    faces = out.faces.numpy()
    return [(out.vertices[i].numpy(), faces) for i in range(len(grasps))], out.keypoints.numpy()


def evaluate_grasps(mesh, grasps, config: EvalConfig | None = None, hand: str = "bundled") -> GraspEvaluation:
    """The field's grasp metrics of a ``GraspSet`` on a closed mesh (metres): penetration under each protocol,
    contact, the gtta and strict simulations (``config``), and their summary with diversity."""
    config = config or EvalConfig()
    obj = prepare_object(mesh, config)
    hands, keypoints = posed_hands(grasps, hand)
    records = [evaluate_hand(v, f, obj, config) for v, f in hands]
    return GraspEvaluation(records, aggregate(records, grasps.params, keypoints, config.seed), keypoints)
