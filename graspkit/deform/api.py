"""api
===

``deform_object``: one press of a hand into an object with the Neo-Hookean FEM (graspkit.deform.fem) or a classical
method (Deformation Graph, surface ARAP), the contact re-check loop, and optional Taubin smoothing of the displaced
region. Vertex order and faces of the input are kept.

FEM contact is an active set on the hand's signed distance: the penetrated vertices start at their contact targets
(Dirichlet); after each solve (continued by warm-started Newton steps until every target is reached) the vertices
found more than ``DeformConfig.penetration_tol_mm`` inside the hand join the constraints, at the exit point of a ray
from where they are along their rest normal into the object (the direction their neighbours' contact rays took; the
closest point of the hand where that ray runs along the hand's surface), and the solve goes on, until no vertex is
inside, a re-solve of unreached targets gets no closer (stalled: an element held at the line search's volume floor),
or ``contact_rounds`` solves are spent.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from graspkit.errors import InputError

METHODS = ("uformer", "fem", "graph", "arap")
#: The re-check adds vertices deeper than this inside the hand, metres (float32 distance queries).
RECHECK_TOL_M = 1e-4


@dataclass
class DeformConfig:
    #: "uformer" (the learned Mesh UFormer, graspkit.deform.learned.uformer), "fem", "graph" (Deformation Graph) or "arap".
    method: str = "uformer"
    #: uformer: a shipped model's name or a .safetensors path (graspkit train deform).
    model: str = "uformer"
    #: Contact re-checks (graph, arap): vertices that end inside the hand join the constraints, then solve again.
    recheck: int = 1
    #: FEM: solves of the contact active set at most (the first one included).
    contact_rounds: int = 10
    #: FEM: vertices deeper than this inside the hand join the active set, mm (the goal: none deeper after the solve).
    penetration_tol_mm: float = 0.3
    #: Taubin-smooth the displaced region afterwards (the paper smooths its predicted deformation).
    smooth: bool = False
    #: Options of the method's config (FemConfig, GraphConfig or ArapConfig fields), e.g. {"poisson": 0.4}.
    method_options: dict = field(default_factory=dict)
    #: fem: where tet meshes are cached (default $GRASPKIT_CACHE_DIR/tets or ~/.cache/graspkit/tets).
    cache_dir: str | None = None


@dataclass
class DeformResult:
    """vertices (V, 3) metres; n_constraints; contact_residual_mm (max distance of constrained vertices to targets);
    max_displacement_mm; seconds; solver: method-specific figures (fem: newton_steps, min_j, residual_n, n_tets)."""

    vertices: np.ndarray
    n_constraints: int
    contact_residual_mm: float
    max_displacement_mm: float
    seconds: float
    solver: dict = field(default_factory=dict)


def deform_object(obj_v, obj_f, hand_v, hand_f, config: DeformConfig | None = None, fem_solver=None) -> DeformResult:
    """Press the hand (H, 3)/(G, 3) into the object (V, 3)/(F, 3), metres; ``fem_solver``: a NeoHookeanSolver already
    built on this object's tet mesh (reused across presses), for method "fem"."""
    import time

    from graspkit.deform.arap import ArapConfig, deform_arap
    from graspkit.deform.graph import GraphConfig, deform_graph
    from graspkit.deform.targets import contact_targets, untangle_targets

    cfg = config or DeformConfig()
    if cfg.method not in METHODS:
        raise InputError(f"unknown deformation method {cfg.method!r}; available: {', '.join(METHODS)}")
    t0 = time.perf_counter()
    v = np.asarray(obj_v, dtype=np.float64)
    f = np.asarray(obj_f, dtype=np.int64)
    if cfg.method == "uformer":
        return _deform_learned(v, f, np.asarray(hand_v, np.float64), np.asarray(hand_f, np.int64), cfg, t0)
    ct = contact_targets(v, f, hand_v, hand_f)

    solver_info: dict = {}
    fem = None
    if cfg.method == "fem":
        from graspkit.deform.fem import FemConfig, NeoHookeanSolver
        from graspkit.deform.tetmesh import tetrahedralize
        from graspkit.geometry.meshio import weld_vertices

        wv, wf, weld = weld_vertices(v, f)
        if fem_solver is not None:
            if fem_solver.mesh.n_surface != len(wv):
                raise InputError(f"the FEM solver's mesh has {fem_solver.mesh.n_surface} surface vertices, the object {len(wv)}")
            fem = fem_solver
        else:
            fem = NeoHookeanSolver(tetrahedralize(wv, wf, cache_dir=cfg.cache_dir), FemConfig(**cfg.method_options))
        state = {"x": None}

    # targets that would fold the surface (or a tet) are released; the re-check pushes those vertices out of the hand
    ct = untangle_targets(v, f, ct, tets=fem.mesh.tets if fem is not None and len(wv) == len(v) else None)
    idx, tgt = ct.indices, ct.targets

    def solve(idx, tgt):
        if cfg.method == "graph":
            return deform_graph(v, idx, tgt, GraphConfig(**cfg.method_options))
        if cfg.method == "arap":
            return deform_arap(v, f, idx, tgt, ArapConfig(**cfg.method_options))
        widx, first = np.unique(weld[idx], return_index=True)  # seam copies of one vertex share its target
        r = fem.press(widx, tgt[first], x0=state["x"], max_newton=fem.cfg.recheck_newton if state["x"] is not None else None)
        state["x"] = r.nodes
        solver_info.update(newton_steps=solver_info.get("newton_steps", 0) + r.newton_steps, min_j=r.min_j, residual_n=r.residual_n,
                           last_step_mm=r.last_step_mm, boundary_left_mm=r.boundary_left_mm, n_tets=int(len(fem.mesh.tets)),
                           n_nodes=int(len(fem.mesh.nodes)))
        return r.nodes[weld]

    out = solve(idx, tgt)
    if cfg.method == "fem" or cfg.recheck:
        from graspkit.geometry.solid import Solid

        hand = Solid(hand_v, hand_f)
    if cfg.method == "fem":
        out, idx, tgt = _fem_active_set(v, f, out, idx, tgt, hand, hand_v, hand_f, solve, solver_info, cfg)
    else:
        for _ in range(cfg.recheck):
            # a free vertex that ended inside the hand joins the constraints at its closest point on the hand surface (the
            # contact rays of the first pass need the object's normals, which are unreliable on the deformed surface)
            free = np.setdiff1d(np.arange(len(v)), idx)
            inside = free[hand.signed_distance(out[free]) < -RECHECK_TOL_M]
            if not len(inside):
                break
            idx = np.concatenate([idx, inside])
            tgt = np.concatenate([tgt, hand.closest_points(out[inside])])
            out = solve(idx, tgt)
    if cfg.smooth and len(idx):
        out = _smooth_displaced(v, f, out)
    res = float(np.linalg.norm(out[idx] - tgt, axis=1).max() * 1000) if len(idx) else 0.0
    return DeformResult(out, int(len(idx)), res, float(np.linalg.norm(out - v, axis=1).max() * 1000), time.perf_counter() - t0, solver_info)


def _smooth_displaced(v: np.ndarray, f: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``DeformConfig.smooth``: Taubin smoothing of the vertices displaced from ``v`` by more than 0.1 mm, grown 2 rings."""
    import trimesh

    from graspkit.geometry.smooth import displaced_mask, taubin_smooth

    mesh = trimesh.Trimesh(out, f, process=False)
    return taubin_smooth(mesh, mask=displaced_mask(v, out, 1e-4, 2, mesh)).vertices


def _deform_learned(v, f, hand_v, hand_f, cfg: DeformConfig, t0: float) -> DeformResult:
    """The learned deformation (graspkit.deform.learned.uformer.predict_deformation), then the optional extra smoothing."""
    import time

    from graspkit.deform.learned.uformer import get_deform_model, predict_deformation

    model, _, path = get_deform_model(cfg.model)
    opts = cfg.method_options  # a conditioned model is told the material (DeformModelConfig.condition); others ignore it
    p = predict_deformation(model, v, f, hand_v, hand_f, poisson=opts.get("poisson"), anchor_fraction=opts.get("anchor_fraction"))
    out = _smooth_displaced(v, f, p.vertices) if cfg.smooth else p.vertices
    info = {"model": path.name, "pushed_out": p.pushed_out, "features_s": p.seconds_features, "network_s": p.seconds_network, "post_s": p.seconds_post}
    return DeformResult(out, p.n_constraints, p.contact_residual_mm, float(np.linalg.norm(out - v, axis=1).max() * 1000), time.perf_counter() - t0, info)


#: FEM active set: a solve has reached its targets when none is further than this, mm.
REACHED_MM = 0.01
#: FEM active set: a re-solve of unreached targets that leaves more than this share of the distance is stalled, and
#: the loop ends.
STALL_FRACTION = 0.99


def _fem_active_set(v, f, out, idx, tgt, hand, hand_v, hand_f, solve, info: dict, cfg: DeformConfig):
    """The FEM's contact loop (module docstring): returns (vertices, constrained indices, their targets)."""
    from graspkit.deform.targets import active_set_targets
    from graspkit.geometry.contact import HandScene
    from graspkit.geometry.solid import vertex_normals

    normals = vertex_normals(v, f)
    scene = HandScene(hand_v, hand_f)
    rounds, stalled = 1, False
    depth = -hand.signed_distance(out)
    while rounds < cfg.contact_rounds:
        left = info.get("boundary_left_mm", 0.0)
        if left <= REACHED_MM:
            free = np.setdiff1d(np.arange(len(v)), idx)
            new = free[depth[free] * 1000.0 > cfg.penetration_tol_mm]
            if not len(new):
                break
            q = active_set_targets(out[new], normals[new], depth[new], hand, scene)
            idx, tgt = np.concatenate([idx, new]), np.concatenate([tgt, q])
        out = solve(idx, tgt)
        depth = -hand.signed_distance(out)
        rounds += 1
        if left > REACHED_MM and info.get("boundary_left_mm", 0.0) > STALL_FRACTION * left:
            # the same targets solved again got no closer: the line search is holding an element at min_j, and
            # further solves repeat the same nodes (measured on synth-deform presses: 7-8 identical rounds, 70 % of
            # a rejected pair's time)
            stalled = True
            break
    info.update(contact_rounds=rounds, contact_stalled=stalled, n_active=int(len(idx)),
                penetration_max_mm=float(max(0.0, depth.max()) * 1000.0))
    return out, idx, tgt


def check_press(obj_v: np.ndarray, obj_f: np.ndarray, hand_v: np.ndarray, hand_f: np.ndarray) -> None:
    """Refuse a press that is none: a hand (H, 3) lying wholly inside the object (V, 3)/(F, 3), metres, presses no
    surface (``InputError``). Whether the hand reaches the object at all is known after ``deform_object``: no
    constrained vertex (``DeformResult.n_constraints`` 0)."""
    from graspkit.geometry.solid import Solid

    if len(hand_v) and Solid(obj_v, obj_f).inside(np.asarray(hand_v, dtype=np.float64)).all():
        raise InputError("the hand lies wholly inside the object, so it presses no surface; place it against the object's surface")


#: A FEM press is converged when no object vertex is deeper than this inside the hand and every constrained vertex is
#: within it of its target, mm (``synth-deform`` keeps only such pairs as ground truth), and no element inverted.
FEM_TOL_MM = 0.5


def fem_unconverged(res: DeformResult, hand_v: np.ndarray, hand_f: np.ndarray, tol_mm: float = FEM_TOL_MM) -> list[str]:
    """Why a FEM press (``deform_object`` with method "fem") did not converge, one reason per criterion that failed
    (empty: converged): vertices left inside the hand, constrained vertices short of their targets, inverted elements."""
    from graspkit.geometry.solid import Solid

    why = []
    inside_mm = float(max(0.0, -Solid(hand_v, hand_f).signed_distance(res.vertices).min()) * 1000.0)
    if inside_mm > tol_mm:
        why.append(f"vertices {inside_mm:.2f} mm inside the hand (at most {tol_mm:g})")
    if res.contact_residual_mm > tol_mm:
        why.append(f"contact targets missed by {res.contact_residual_mm:.2f} mm (at most {tol_mm:g})")
    if res.solver.get("min_j", 1.0) <= 0:
        why.append(f"inverted elements (smallest volume ratio {res.solver['min_j']:.3g})")
    return why


def soft_frames(model, motion, mesh, config: DeformConfig | None = None) -> np.ndarray:
    """(T, V, 3) metres: a soft object (``mesh``, metres) pressed by each frame's hand of ``motion`` (a
    ``graspkit.grasp.motion.Motion`` of a ``HandModel``'s grasp) with ``deform_object`` (the learned deformation by
    default); a frame whose hand is nowhere inside the object leaves it at rest."""
    import torch

    from graspkit.geometry.solid import Solid

    v, f = np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces)
    with torch.no_grad():
        hv = model.pose_grasps(torch.as_tensor(motion.frames, dtype=model.v_template.dtype)).vertices.double().numpy()
    hf = model.faces.numpy()
    solid = Solid(v, f)
    out = np.repeat(v[None], len(hv), 0)
    for t, h in enumerate(hv):
        if (solid.signed_distance(h) < 0).any():
            out[t] = deform_object(v, f, h, hf, config).vertices
    return out
