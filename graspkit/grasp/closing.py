"""closing
=======

The approach and closing of a placed hand, the way GraspIt's auto-grasp (ObMan's planner) closes a hand, batched in
torch (``Closer``): synthesis closes its placements with it (``graspkit.grasp.synth.placement``), the learned sampler
its draws (``graspkit.grasp.learned.refine``).

1. **Placement** (``graspkit.grasp.synth.placement``, or a learned draw).
2. **Pre-shape.** The grasp type's canonical pose with every bend scaled by ``open_fraction`` (flat fingers for power
   types); the thumb keeps its opposition twist and spread. On a chord longer than every type's span the thumb also
   swings open (``PlaceConfig.wide_thumb_open_deg``), as a hand opens for a wide can.
3. **Approach.** The hand backs off along its palm normal until nothing penetrates, then moves along it until a vertex
   touches the object (SDF grid) or ``approach_max_m`` is used up.
4. **Close.** Every finger joint bends from the pre-shape towards its anatomical bend limit in ``close_steps`` steps.
   A joint stops as soon as its own link or a link further out on the same finger presses ``squeeze_mm`` into the
   object; the joints distal to the touching link go on (fingers wrap, as GraspIt's auto-grasp does), the thumb
   closes into opposition along its anatomical bend axis.

The squeeze matters: the physics test holds the hand static, so only contacts that press slightly into the object
produce the normal forces friction needs. Why not the energy optimiser (``graspkit.grasp.synth.optimize``) alone: measured
on training objects, its contacts mostly did not oppose one another (issue #5's diagnosis); placing the thumb and the
fingers on an opposed chord and closing makes opposition by construction and leaves the physics test to judge the hold.

Cost: the loops evaluate only the hands still moving, blend each hand's shape once (``HandModel.rest_shapes``) and,
while closing, pose and look up only the points of the fingers that still close (``Closer.finger_depth``); these
change no result beyond rounding.

Letters: B hands, F = 5 fingers, L = 16 links (0 palm, then the 15 finger joints in MANO order), P hand points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from graspkit.hand.anatomy import pose_to_angles
from graspkit.hand.asset import FINGER_JOINTS
from graspkit.hand.lbs import axis_angle_to_matrix
from graspkit.hand.model import RestShapes
from graspkit.hand.params import BETAS, GLOBAL_ORIENT, HAND_POSE, TRANSL

#: Grasp types that hold the object against the palm (placed palm-first, closed from flat fingers).
POWER_TYPES = ("medium_wrap", "power_sphere", "large_diameter")


def angles_to_hand_pose(ang: torch.Tensor, frames: torch.Tensor) -> torch.Tensor:
    """(B, 15, 3) anatomical angles -> (B, 45) axis-angle with (15, 3, 3) joint frames (orthonormal: omega = frame @
    angles; the inverse of ``graspkit.hand.anatomy.pose_to_angles``)."""
    return torch.einsum("jab,Bjb->Bja", frames, ang).reshape(ang.shape[0], 45)


#: Index of the thumb's carpometacarpal joint among the 15 finger joints (MANO joint 13).
THUMB_CMC = FINGER_JOINTS["thumb"][0] - 1


def bent_angles(hand_pose: torch.Tensor, fraction: torch.Tensor, frames: np.ndarray, thumb_open_rad: float | torch.Tensor = 0.0) -> torch.Tensor:
    """(B, 15, 3) anatomical angles of (B, 45) poses with every bend scaled by ``fraction`` (B, 1); twist and spread
    (the thumb's opposition) kept. ``thumb_open_rad`` (a float or (B,) radians): the thumb CMC's bend at fraction 0
    (negative: extended, the thumb swung away from the fingers, which widens the span; 0: flat like the fingers); it
    moves linearly to the pose's own bend at fraction 1."""
    ang = pose_to_angles(hand_pose, frames)
    cmc = ang[..., THUMB_CMC, 2].clone()
    ang[..., 2] = ang[..., 2] * fraction
    ang[..., THUMB_CMC, 2] = thumb_open_rad + (cmc - thumb_open_rad) * fraction[..., 0]
    return ang


#: ``CloseConfig.stop_on_exit``: a link inside the object that gets less than this much deeper in one step, mm, is at
#: the deepest a thin wall allows (a step at contact moves a fingertip up to about 1 mm).
EXIT_MM = 0.01


@dataclass
class CloseConfig:
    """Approach and closing; lengths in metres unless named otherwise."""

    #: Bend of the pre-shape as a fraction of the canonical pose's bend (0: flat fingers, 1: the canonical pose), for
    #: precision types (the fingers reach around an edge) and for power types (flat: the palm meets the object first,
    #: then the fingers wrap it, as GraspIt's power grasps do).
    open_fraction: float = 0.3
    open_fraction_power: float = 0.0
    #: The thumb CMC's bend in a fully open pre-shape, degrees (negative: extended away from the fingers; the limit is
    #: -20): widens the thumb-to-fingers span of open hands, which wide objects (a 10 cm can) need.
    thumb_open_deg: float = 0.0
    #: Approach step and the longest approach along the palm normal.
    approach_step_m: float = 0.002
    approach_max_m: float = 0.08
    #: Closing steps from the pre-shape to the bend limits (about half a degree per step for a finger: a fingertip
    #: moves under 1 mm per step, which bounds the overshoot past the squeeze).
    close_steps: int = 180
    #: A joint whose link and the links distal to it are all further than ``fast_clearance_mm`` from the object takes
    #: ``fast_factor`` steps at once (a fingertip then moves under ``fast_factor`` mm, less than the clearance, so the
    #: overshoot bound of one step at contact stands): fingers that touch nothing curl to their limits in a quarter of
    #: the steps.
    fast_factor: int = 4
    fast_clearance_mm: float = 6.0
    #: Graded steps (the learned sampler's refinement): a joint clear by ``c`` mm takes
    #: ``clamp(floor(c * fast_factor / fast_clearance_mm), 1, fast_factor)`` steps at once (the same bound: a
    #: fingertip moves less than its clearance), and the approach moves by the hand's clearance when it is more
    #: than a step (the SDF is 1-Lipschitz: no point can enter the object), backs off by the deepest point's depth
    #: (no point leaves it faster). False: the fixed rule above, with which ``data/grasps`` was synthesized (its
    #: recipe reproduces it).
    graded: bool = False
    #: With ``graded``: bound a step's motion by each finger's own levers instead of the fixed ``fast_clearance_mm /
    #: fast_factor`` per step (``Closer.levers``): a joint clear by ``c`` mm takes ``floor(c / d)`` steps at once (at
    #: most ``fast_factor``), where ``d`` (mm) is how far one step of its finger's joints still closing can move any
    #: of the finger's points, the sum over those joints of its step (radians) times its lever (the farthest
    #: point it carries, over every pose). The same guarantee (no point moves farther than its link's clearance,
    #: and one step at contact), fewer iterations once only a finger's distal joints close (a fingertip's 2.5 cm
    #: lever: a sixth of the fixed bound's motion). False: the fixed bound.
    lever_steps: bool = False
    #: A link stops closing once its deepest point is this far inside the object, mm (the squeeze).
    squeeze_mm: float = 1.0
    #: Also stop a link that is inside the object and got no deeper (by ``EXIT_MM``) in one step: it has reached the
    #: middle of a wall thinner than twice the squeeze (a coin, a key, a plate's rim, a glass's wall), which it
    #: would otherwise cross, the finger closing through the object. On the signed-distance grid such a wall is
    #: shallower still (a 2.3 mm coin whose faces lie between two grid planes reads at most 0.34 mm deep on a 1.6 mm
    #: grid). False: squeeze only, with which ``data/grasps`` was synthesized (its recipe reproduces it).
    stop_on_exit: bool = False
    #: Hand vertices used (every k-th vertex of each link).
    stride: int = 1


class Closer:
    """Per-hand structures for approach and closing: link membership of the hand points, bend directions."""

    def __init__(self, model, cfg: CloseConfig | None = None):
        self.model, self.cfg = model, cfg or CloseConfig()
        self._memo, self._memo_sdf = {}, None  # closed hands of the last SDF grid (see ``close``)
        self.thumb_open = float(np.radians(self.cfg.thumb_open_deg))
        a = model.asset
        w = np.asarray(a.weights)
        ids = np.arange(0, model.num_vertices, self.cfg.stride)
        self.ids = torch.as_tensor(ids)
        # a point's link is the most distal joint that carries at least 30 % of it (so the palm skin the thumb's
        # metacarpal drags along stops the thumb, not nothing); 0 for the palm. MANO order: distal joints have
        # higher indices within a finger, and fingers do not share skin.
        link = np.zeros(len(ids), dtype=np.int64)
        for j in range(1, 16):
            link = np.where(w[ids, j] >= 0.3, np.maximum(link, j), link)
        self.link = torch.as_tensor(link)  # (P,) 0 palm, j the finger joint j
        frames = np.asarray(a.joint_frames)
        self.frames = frames
        lim = np.asarray(a.limits)
        self.bend_max = torch.as_tensor(lim[1:, 2, 1], dtype=model.v_template.dtype)  # (15,) radians
        self.frame_t = torch.as_tensor(frames[1:], dtype=model.v_template.dtype)  # (15, 3, 3)
        # joint j (1..15) must stop when link j or a link distal to it on the same finger touches
        self.stop_links = torch.zeros(15, 16, dtype=torch.bool)
        for chain in FINGER_JOINTS.values():
            for k, j in enumerate(chain):
                for m in chain[k:]:
                    self.stop_links[j - 1, m] = True
        # the closing loop poses only the fingers that still close (``finger_depth``): each finger's points (F, n)
        # (padded with repeats of its last point: a repeated point changes no link's deepest value), their links,
        # and the finger of each of the 15 joints
        chains = list(FINGER_JOINTS.values())
        pts = [np.flatnonzero(np.isin(link, chain)) for chain in chains]
        n = max(len(x) for x in pts)
        self.finger_points = torch.as_tensor(np.stack([np.pad(x, (0, n - len(x)), mode="edge") for x in pts]))  # (F, n)
        self.finger_links = self.link[self.finger_points]  # (F, n)
        self.finger_weights = model.weights[self.ids[self.finger_points]]  # (F, n, J)
        self.joint_finger = torch.as_tensor([next(f for f, c in enumerate(chains) if j in c) for j in range(1, 16)])  # (15,)
        self.joint_finger_onehot = torch.nn.functional.one_hot(self.joint_finger, len(chains)).to(model.v_template.dtype)  # (15, F)
        # the fast path poses the points itself: a right hand of axis-angle poses without pose correctives (the
        # bundled hand); any other model goes through its own forward
        self._own_skinning = model.posedirs is None and not model.use_pca and not model.mirrored

    def _angles_to_pose(self, ang: torch.Tensor) -> torch.Tensor:
        return angles_to_hand_pose(ang, self.frame_t)

    def link_depth(self, sdf, hand_pose, go, tr, betas) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, 16) deepest penetration per link, mm (positive inside; -inf for a link with no point), and (B, P) SDF, m.
        ``betas``: (B, 10), or the hands' ``RestShapes`` of this closer's points (``HandModel.rest_shapes(betas,
        self.ids)``: a loop posing the same hands many times blends their shapes once)."""
        if isinstance(betas, RestShapes):
            out = self.model(hand_pose=hand_pose, global_orient=go, transl=tr, rest=betas)
        else:
            out = self.model(hand_pose=hand_pose, global_orient=go, transl=tr, betas=betas, vertex_ids=self.ids)
        return self.points_depth(sdf, out.vertices)

    def points_depth(self, sdf, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``link_depth`` of posed points (B, P, 3) metres, this closer's points of B hands."""
        sd = sdf(points)  # (B, P) metres
        depth = torch.full((sd.shape[0], 16), -float("inf"), dtype=sd.dtype)
        depth = depth.scatter_reduce(1, self.link.expand_as(sd), -sd * 1000.0, reduce="amax", include_self=True)
        return depth, sd

    def finger_rest(self, rest: RestShapes) -> torch.Tensor:
        """(B, F, n, 3) metres: the rest positions of each finger's points (``finger_points``) of hands' ``rest``
        shapes on this closer's points, for ``finger_depth``."""
        return rest.vertices[:, self.finger_points]

    def finger_depth(self, sdf, hand_pose, go, tr, rest: RestShapes, fingers: torch.Tensor, hands: torch.Tensor | None = None,
                     finger_rest: torch.Tensor | None = None) -> torch.Tensor:
        """(b, 16) deepest penetration per link, mm, of the fingers (b, F) bool of hands posed by (b, 45) poses, (b, 3)
        orientations and translations; -inf for the palm and for every finger not asked for. ``rest``: the rest shapes
        on this closer's points of B >= b hands, ``hands`` (b,) long their rows (None: all, b = B), ``finger_rest``
        their ``finger_rest`` when the caller keeps it. ``link_depth``'s values on the links it returns (to
        rounding); only the points of the fingers asked for are posed and looked up (the closing loop's: on the sample
        mug and the YCB banana, 44 % of its hands' fingers were still closing)."""
        b = len(hand_pose)
        hands = torch.arange(b) if hands is None else hands
        if not self._own_skinning:
            depth, _ = self.link_depth(sdf, hand_pose, go, tr, rest[hands])
            keep = torch.cat([torch.zeros(b, 1, dtype=torch.bool), fingers[:, self.joint_finger]], dim=1)  # (b, 16)
            return torch.where(keep, depth, torch.tensor(-float("inf"), dtype=depth.dtype))
        from graspkit.hand import lbs

        m = self.model
        finger_rest = self.finger_rest(rest) if finger_rest is None else finger_rest
        rot = lbs.axis_angle_to_matrix(torch.cat([go, hand_pose + m.pose_mean], dim=1).reshape(b, 16, 3))
        _, R, t = lbs.rigid_transforms(rot, rest.joints[hands], m.parents)
        xs, slots = [], []
        for f in range(self.finger_points.shape[0]):
            hb = torch.nonzero(fingers[:, f])[:, 0]
            if not len(hb):
                continue
            # LBS of this finger's points only, each hand's own rest shape: (h, n, 3)
            xs.append((lbs.skin_vertices(finger_rest[hands[hb], f], self.finger_weights[f], R[hb], t[hb]) + tr[hb][:, None]).reshape(-1, 3))
            slots.append((hb[:, None] * 16 + self.finger_links[f][None, :]).reshape(-1))  # (h * n,) into (b * 16)
        depth = torch.full((b * 16,), -float("inf"), dtype=R.dtype)
        if xs:
            sd = sdf(torch.cat(xs))
            depth = depth.scatter_reduce(0, torch.cat(slots), -sd * 1000.0, reduce="amax", include_self=True)
        return depth.reshape(b, 16)

    def levers(self, rest: RestShapes) -> torch.Tensor:
        """(B, 15) metres: per finger joint of hands' ``rest`` shapes on this closer's points, the farthest any of its
        finger's points on its link or a distal one can be from it in any pose (so one of its rotations by ``a``
        radians moves none of them farther than ``a`` times this): the bone lengths down the chain to the point's
        link plus the point's distance from that link's joint, at the rest shape (the triangle inequality: bending
        the joints between does not lengthen the path)."""
        J = rest.joints  # (B, 16, 3)
        out = torch.zeros(J.shape[0], 15, dtype=J.dtype)
        for f, chain in enumerate(FINGER_JOINTS.values()):
            x = rest.vertices[:, self.finger_points[f]]  # (B, n, 3)
            links = self.finger_links[f]  # (n,)
            far = torch.stack([torch.where(links == j, (x - J[:, j, None]).norm(dim=-1), torch.zeros((), dtype=J.dtype)).amax(1)
                               for j in chain], 1)  # (B, 3) the farthest point of each link from its joint
            bone = torch.stack([(J[:, chain[k + 1]] - J[:, chain[k]]).norm(dim=-1) for k in range(len(chain) - 1)], 1)  # (B, 2)
            for k, j in enumerate(chain):
                # a point of link chain[m], m >= k: the bones from joint k to joint m, then its distance from joint m
                reach = [bone[:, k:m].sum(1) + far[:, m] for m in range(k, len(chain))]
                out[:, j - 1] = torch.stack(reach, 1).amax(1)
        return out

    @torch.no_grad()
    def surround(self, sdf, params: np.ndarray, near_m: float = 0.003, chunk: int = 256) -> np.ndarray:
        """(B,) how one-sided closed hands (B, 61) are: the length of the mean outward surface normal (SDF gradient)
        over the hand points inside the object or within ``near_m`` of it; 0 when the contacts surround the object
        evenly, 1 when they all press from one side (1 too for a hand with no such point)."""
        out = []
        for lo in range(0, len(params), chunk):
            p = torch.as_tensor(np.asarray(params[lo:lo + chunk]), dtype=self.model.v_template.dtype)
            x = self.model.pose_grasps(p, vertex_ids=self.ids).vertices
            n = sdf.normals(x)  # (B, P, 3)
            near = (sdf(x) < near_m).to(n.dtype)[..., None]
            mean = (n * near).sum(1) / near.sum(1).clamp(min=1.0)
            out.append(torch.where(near.sum(1)[:, 0] > 0, mean.norm(dim=-1), torch.ones(len(p), dtype=n.dtype)).numpy())
        return np.concatenate(out) if out else np.zeros(0)

    def fractions(self, types) -> torch.Tensor:
        """(B, 1) pre-shape bend fraction per grasp type."""
        f = [self.cfg.open_fraction_power if t in POWER_TYPES else self.cfg.open_fraction for t in types]
        return torch.as_tensor(f, dtype=self.model.v_template.dtype)[:, None]

    def thumb_openings(self, thumb_open, n: int) -> np.ndarray:
        """(n,) float64 radians: each hand's pre-shape thumb CMC bend (``thumb_open`` (n,) or None: the config's)."""
        if thumb_open is None:
            return np.full(n, self.thumb_open)
        return np.broadcast_to(np.asarray(thumb_open, dtype=np.float64), (n,)).copy()

    def preshape(self, params: torch.Tensor, types, thumb_open=None) -> torch.Tensor:
        """(B, 45) the open pre-shape of hands (B, 61) holding their type's canonical pose; ``thumb_open`` (B,)
        radians or None (see ``close``)."""
        th = torch.as_tensor(self.thumb_openings(thumb_open, len(params)), dtype=params.dtype)
        return self._angles_to_pose(bent_angles(params[:, HAND_POSE], self.fractions(types), self.frames, th))

    @torch.no_grad()
    def preshape_depth(self, sdf, params: np.ndarray, types, chunk: int = 512, thumb_open=None) -> np.ndarray:
        """(B,) deepest point of the open pre-shape inside the object, mm (negative: clear of it)."""
        out = []
        th = self.thumb_openings(thumb_open, len(params))
        for lo in range(0, len(params), chunk):
            p = torch.as_tensor(params[lo:lo + chunk], dtype=self.model.v_template.dtype)
            depth, _ = self.link_depth(sdf, self.preshape(p, types[lo:lo + chunk], th[lo:lo + chunk]), p[:, GLOBAL_ORIENT], p[:, TRANSL], p[:, BETAS])
            out.append(depth.max(1).values.numpy())
        return np.concatenate(out) if out else np.zeros(0)

    def close(self, sdf, params: np.ndarray, types, thumb_open=None) -> tuple[np.ndarray, dict]:
        """Approach and close hands (N, 61) (pre-shape poses inside) on the object of ``sdf``; returns the closed
        parameters and per-hand facts: ``touching`` (N, 16) links pressing on the object, ``depth_mm`` (N, 16),
        ``approach_m`` (N,). ``thumb_open`` (N,) radians: each pre-shape's thumb CMC bend (``antipodal_placements``
        swings the thumb open on wide chords and says so in its GraspSet's ``thumb_open_rad`` metric); None: the
        config's ``thumb_open_deg`` for every hand.

        Hands already closed on the same ``sdf`` object are not closed again (the roll choice closes every roll, and
        synthesis then closes the chosen ones: measured, the second pass was a fifth of a training object's time).
        Each hand's closing depends on that hand alone, so a remembered result is the one a new pass would give (to
        rounding: the skinning's matrix product may sum in an order that depends on the batch's size)."""
        params = np.asarray(params, dtype=np.float64).reshape(-1, 61)
        types = list(types)
        th = self.thumb_openings(thumb_open, len(params))
        if self._memo_sdf is not sdf:
            self._memo, self._memo_sdf = {}, sdf
        keys = [row.tobytes() + t.encode() + np.float64(a).tobytes() for row, t, a in zip(params, types, th)]
        todo, seen = [], set()
        for i, k in enumerate(keys):  # each new hand once
            if k not in self._memo and k not in seen:
                seen.add(k)
                todo.append(i)
        if todo:
            closed, facts = self._close(sdf, params[todo], [types[i] for i in todo], th[todo])
            for n, i in enumerate(todo):
                self._memo[keys[i]] = (closed[n], {k: v[n] for k, v in facts.items()})
        rows = [self._memo[k] for k in keys]
        if not rows:
            return np.zeros((0, 61)), {"touching": np.zeros((0, 16), dtype=bool), "depth_mm": np.zeros((0, 16)), "approach_m": np.zeros(0)}
        return np.stack([r[0] for r in rows]), {k: np.stack([r[1][k] for r in rows]) for k in rows[0][1]}

    @torch.no_grad()
    def _close(self, sdf, params: np.ndarray, types, thumb_open: np.ndarray) -> tuple[np.ndarray, dict]:
        """``close`` without the memory."""
        cfg = self.cfg
        dt = self.model.v_template.dtype
        p = torch.as_tensor(np.asarray(params).reshape(-1, 61), dtype=dt)
        B = len(p)
        if B == 0:
            return np.zeros((0, 61)), {"touching": np.zeros((0, 16), dtype=bool), "depth_mm": np.zeros((0, 16)), "approach_m": np.zeros(0)}
        go, tr = p[:, GLOBAL_ORIENT], p[:, TRANSL].clone()
        rest = self.model.rest_shapes(p[:, BETAS], self.ids)  # the hands' shapes, blended once for the loops below
        ang = bent_angles(p[:, HAND_POSE], self.fractions(types), self.frames, torch.as_tensor(thumb_open, dtype=dt))  # (B, 15, 3) the pre-shape
        # palm normal in the world: the hand's -z column of its global rotation
        approach = -axis_angle_to_matrix(go)[:, :, 2]  # (B, 3) the direction the palm faces
        pose0 = self._angles_to_pose(ang)
        # Each loop below evaluates only the hands still moving: a hand's result depends on that hand alone, and a hand
        # that stopped stays where it is, so leaving it out changes nothing but the cost (measured: 80 learned hands
        # on the mug, 7.8 s -> see benchmarks/bench_sample.py).
        # back off along the palm normal until nothing touches (the pre-shape may start inside the object)
        # the approach moves the open pre-shape rigidly: its points are posed once, at no translation, and moved
        shape0 = self.model(hand_pose=pose0, global_orient=go, transl=torch.zeros_like(tr), rest=rest).vertices  # (B, P, 3)
        back = torch.zeros(B, dtype=dt)
        todo = torch.arange(B)
        for k in range(int(cfg.approach_max_m / cfg.approach_step_m)):
            depth, _ = self.points_depth(sdf, shape0[todo] + (tr[todo] - back[todo, None] * approach[todo])[:, None])
            deepest = depth.max(1).values  # (b,) mm
            inside = deepest > 0.0
            if not inside.any():
                break
            todo, deepest = todo[inside], deepest[inside]
            step = torch.full_like(deepest, 2 * cfg.approach_step_m)
            if cfg.graded:
                # a point at depth D is inside until the hand has moved at least D; a hand moving at a slant to the
                # surface needs more, so the step doubles while it stays inside (the approach below moves back in by
                # the clearance: backing off too far costs an iteration or two, not a different contact). Measured
                # on 160 learned hands on the sample mug: 2,577 of the closing's 10,007 hand evaluations went to
                # backing off in steps of the depth alone, in up to 36 rounds.
                step = torch.maximum(step, deepest / 1000.0 * 2.0 ** min(k, 6))
            back[todo] += step
        tr = tr - back[:, None] * approach
        todo = torch.arange(B)
        clear = torch.zeros(B, dtype=dt)  # metres the hand can move in without any point entering (graded)
        moved = torch.zeros(B, dtype=dt)  # metres moved in, at most approach_max_m
        for _ in range(int(cfg.approach_max_m / cfg.approach_step_m)):
            step = torch.full((len(todo),), cfg.approach_step_m, dtype=dt)
            if cfg.graded:
                step = torch.maximum(step, clear[todo] - cfg.approach_step_m)
            trial = tr[todo] + step[:, None] * approach[todo]
            depth, _ = self.points_depth(sdf, shape0[todo] + trial[:, None])
            ok = depth.max(1).values <= 0.0
            clear[todo] = -depth.max(1).values / 1000.0
            todo, step = todo[ok], step[ok]
            tr[todo] = trial[ok]
            moved[todo] += step
            todo = todo[moved[todo] < cfg.approach_max_m - 1e-9]
            if not len(todo):
                break
        # closing: each joint's bend moves from the pre-shape to its limit
        start, end = ang[..., 2].clone(), torch.maximum(self.bend_max.expand(B, 15), ang[..., 2])
        step = (end - start) / cfg.close_steps  # (B, 15)
        active = torch.ones(B, 15, dtype=torch.bool)
        todo = torch.arange(B)
        finger_rest = self.finger_rest(rest) if self._own_skinning else None  # (B, F, n, 3)
        scale = torch.ones(B, 15, dtype=dt)  # fast_factor where a joint's links are clear of the object
        if cfg.graded and cfg.lever_steps:
            lever_step = self.levers(rest) * 1000.0 * step  # (B, 15) mm a point can move in one step of each joint
        last = torch.full((B, 16), -float("inf"), dtype=dt)  # (B, 16) mm each link's depth one step before
        for _ in range(cfg.close_steps):
            a = ang[todo]
            a[..., 2] = torch.minimum(a[..., 2] + step[todo] * scale[todo] * active[todo], end[todo])
            fingers = (active[todo].to(dt) @ self.joint_finger_onehot) > 0  # (b, F) fingers with a joint still closing
            depth = self.finger_depth(sdf, self._angles_to_pose(a), go[todo], tr[todo], rest, fingers, todo, finger_rest)
            if cfg.fast_factor > 1:
                nearest = torch.where(self.stop_links[None], depth[:, None, :], torch.tensor(-float("inf"), dtype=dt)).max(-1).values  # (b, 15)
                if cfg.graded and not cfg.lever_steps:
                    scale[todo] = torch.floor(-nearest * cfg.fast_factor / cfg.fast_clearance_mm).clamp(1, cfg.fast_factor).to(dt)
                elif not cfg.graded:
                    scale[todo] = torch.where(nearest < -cfg.fast_clearance_mm, float(cfg.fast_factor), 1.0).to(dt)
            ang[todo] = a
            pressing = depth > cfg.squeeze_mm  # (b, 16) links pressed in by the squeeze
            if cfg.stop_on_exit:  # or at the middle of a thin wall: inside, and no deeper (by EXIT_MM) than one step before
                pressing |= (last[todo] > 0.0) & (depth < last[todo] + EXIT_MM)
                last[todo] = depth
            stop = (pressing[:, None, :] & self.stop_links[None]).any(-1)  # (b, 15)
            act = active[todo] & ~stop & (a[..., 2] < end[todo] - 1e-6)
            active[todo] = act
            if cfg.fast_factor > 1 and cfg.graded and cfg.lever_steps:
                # mm one step of the joints still closing can move a point of each finger, per joint: (b, 15)
                reach = ((lever_step[todo] * act.to(dt)) @ self.joint_finger_onehot)[:, self.joint_finger]
                scale[todo] = torch.floor(-nearest / reach.clamp(min=1e-6)).clamp(1, cfg.fast_factor).to(dt)
            todo = todo[act.any(1)]
            if not len(todo):
                break
        depth, _ = self.link_depth(sdf, self._angles_to_pose(ang), go, tr, rest)
        out = p.clone()
        out[:, HAND_POSE] = self._angles_to_pose(ang)
        out[:, TRANSL] = tr
        travelled = ((tr - p[:, TRANSL]) * approach).sum(-1)  # (B,) metres along the palm normal (negative: backed off)
        facts = {"touching": (depth > 0).numpy(), "depth_mm": depth.numpy(), "approach_m": travelled.numpy()}
        return out.numpy().astype(np.float64), facts
