"""simulate
========

Simulation displacement with pybullet: does the object stay in the (static) hand under gravity?

* ``gtta``: the peers' scene exactly (GTTA ``metric/simulate.py``, copied from ObMan; DVQ's copy sets the same values):
  static concave-trimesh hand, the object convex-decomposed, 1 kg at its vertex mean, 35 steps of 1/240 s, 150 solver
  iterations; displacement of the object's base position.
* ``strict`` (graspkit): the same scene with friction 0.8, 1 s of simulated time, gravity from each of 6 directions; the
  grasp *holds* when the object moves less than 2 cm in all six. The static hand is 16 convex solids, one per MANO
  link (``hand_link_groups``); a hand mesh of another topology is split into 20 triangle-mesh pieces instead.

Convex decomposition: pybullet's built-in V-HACD (``pybullet.vhacd``, V-HACD 2.x's algorithm compiled into pybullet)
with GTTA's parameters; GTTA called the external ``testVHACD`` 2.x binary, whose parameter names these follow. A failed
simulation is reported as a failure (NaN displacement, counted), never as a number.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from graspkit.errors import GraspkitError

# --- gtta protocol constants (GTTA metric/simulate.py) ---
#: Time step, s (``simulate.py:68,83``).
TIME_STEP_S = 1.0 / 240.0
#: Steps of the gtta protocol: 35 x 1/240 s = 0.146 s (``simulate.py:68,197-198``).
GTTA_STEPS = 35
#: Constraint solver iterations (``simulate.py:82``).
SOLVER_ITERATIONS = 150
#: Gravity magnitude, m/s^2 (``simulate.py:84``: setGravity(0, 9.8, 0) in GTTA's camera frame).
GRAVITY_MS2 = 9.8
#: gtta gravity direction in graspkit's frame. GTTA applied +y of a y-down camera frame after a random rotation of the
#: object, so its direction relative to the object was arbitrary; graspkit uses world -z (Z-up assets) by default.
GTTA_GRAVITY_DIR = (0.0, 0.0, -1.0)
#: Hand lateral friction and restitution (``simulate.py:113-118``, defaults ``:69-70``).
GTTA_HAND_FRICTION, HAND_RESTITUTION = 3.0, 0.0
#: Object lateral friction and restitution (``simulate.py:177-183``).
GTTA_OBJECT_FRICTION, OBJECT_RESTITUTION = 3.0, 0.5
#: Object mass, kg, placed at the vertex mean (``simulate.py:127-175``).
OBJECT_MASS_KG = 1.0
#: V-HACD parameters (``simulate.py:227-263``); maxhulls has no pybullet counterpart.
VHACD_PARAMS = dict(resolution=1000, concavity=0.001, planeDownsampling=4, convexhullDownsampling=4, alpha=0.05, beta=0.0, pca=0, mode=0,
                    maxNumVerticesPerCH=64, minVolumePerCH=0.0001)

# --- strict protocol constants (graspkit) ---
#: Friction of hand and object: a rubbery skin on plastic, instead of GTTA's 3.0 (a coefficient that glues).
STRICT_FRICTION = 0.8
#: Simulated time, s: long enough for a slipping object to fall clear of the hand.
STRICT_TIME_S = 1.0
#: A grasp holds when the object moves less than this in every direction, metres.
STRICT_HOLD_M = 0.02
#: The static hand is simulated as separate bodies: Bullet keeps one contact manifold of at most 4 points per pair of
#: bodies, so a hand that is one concave mesh touches each convex piece of the object at 4 points at most, whatever
#: the grasp; a wrap with contacts on several sides then squirts out (on 62 closed grasps of 8 training objects: 5
#: held as one body, 24 as 20 pieces). A hand of the hand model's topology is 16 convex solids, one per link: the
#: convex hull of the vertices each joint carries most (the collision model of a simulated robot hand: one convex
#: solid per link). Solids, not open shells: a contact's depth and normal are
#: those of a solid, and convex-convex contacts are cheap; on 78 closed candidates of 6 training objects a held
#: grasp's test took 0.6 s instead of about 5 s with 20 open triangle-mesh pieces, and the verdicts agreed on 66
#: (33 held in both, 8 only as pieces, 4 only as solids). Hands of another topology (no skinning to split by) are
#: split into this many triangle-mesh pieces, their faces clustered by seeded k-means on their centroids.
STRICT_HAND_PIECES = 20
#: The strict hand's name, recorded with the grasps it validated ("links": convex link solids; "pieces": the 20
#: triangle-mesh pieces every hand was simulated as until December 2026; see ``STRICT_HAND_PIECES``).
STRICT_HAND_MODEL = "links"
#: Hand pieces farther than this from the object's bounding box are left out of the scene, metres: the object would
#: have to move (or swing its far end) that far to reach them, past the 2 cm at which the test has already failed.
STRICT_PIECE_REACH_M = 0.03
#: The six gravity directions.
STRICT_DIRECTIONS = {"-z": (0, 0, -1), "+z": (0, 0, 1), "-x": (-1, 0, 0), "+x": (1, 0, 0), "-y": (0, -1, 0), "+y": (0, 1, 0)}


class SimulationError(GraspkitError):
    """pybullet failed (convex decomposition or the simulation itself)."""


@dataclass
class StrictResult:
    """Displacement (m, NaN on failure) per gravity direction and whether the grasp holds in all six."""

    displacement_m: dict[str, float] = field(default_factory=dict)
    holds: bool = False
    failed: bool = False


@contextmanager
def _quiet_stdout(fd: int = 1):
    """Silence C-level writes to stdout (pybullet's V-HACD prints its whole manual and progress there), or to the
    file descriptor ``fd`` (2: stderr)."""
    import sys

    (sys.stdout if fd == 1 else sys.stderr).flush()
    saved = os.dup(fd)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
        yield
    finally:
        _libc_fflush()  # C stdio buffers what it printed; flush it into /dev/null before restoring the descriptor
        os.dup2(saved, fd)
        os.close(devnull)
        os.close(saved)


def _libc_fflush() -> None:
    import ctypes

    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


def _pybullet():
    """The pybullet module, imported on first use with its "pybullet build time" banner (written to stderr by its C
    code, on every run of a batch) silenced."""
    import sys

    if "pybullet" not in sys.modules:
        with _quiet_stdout(2):
            import pybullet  # noqa: F401
    return sys.modules["pybullet"]


def _write_obj(path: Path, v: np.ndarray, f: np.ndarray) -> None:
    lines = [f"v {x:.9f} {y:.9f} {z:.9f}" for x, y, z in v] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in f]
    path.write_text("\n".join(lines) + "\n")


class ObjectDecomposition:
    """An object's convex decomposition (pybullet V-HACD), centred on its vertex mean; made once, reused per grasp."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, cache_dir: str | os.PathLike | None = None):
        pb = _pybullet()

        v = np.asarray(vertices, dtype=np.float64)
        self.center = v.mean(axis=0)  # GTTA's "centre of mass" (simulate.py:127-129), computed on a copy
        self.bounds = np.stack([v.min(axis=0), v.max(axis=0)])  # (2, 3) metres, for skipping far hand pieces
        key = hashlib.sha256(np.ascontiguousarray(v).tobytes() + np.ascontiguousarray(faces).tobytes()).hexdigest()[:16]
        self._tmp = None
        if cache_dir is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="graspkit-vhacd-")
            cache_dir = self._tmp.name
        d = Path(cache_dir)
        d.mkdir(parents=True, exist_ok=True)
        self.path = d / f"{key}.vhacd.obj"
        if not self.path.exists():
            # per-process temporary names, then an atomic rename: parallel workers never read a half-written file
            tag = f"{key}.{os.getpid()}"
            src, tmp_out = d / f"{tag}.obj", d / f"{tag}.vhacd.obj"
            _write_obj(src, v - self.center, np.asarray(faces))
            cid = pb.connect(pb.DIRECT)
            try:
                with _quiet_stdout():
                    pb.vhacd(str(src), str(tmp_out), str(d / f"{tag}.vhacd.log"), physicsClientId=cid, **VHACD_PARAMS)
            finally:
                pb.disconnect(cid)
                src.unlink(missing_ok=True)
            if not tmp_out.exists() or tmp_out.stat().st_size == 0:
                raise SimulationError(f"V-HACD produced no decomposition for the object (key {key})")
            os.replace(tmp_out, self.path)
        self.path = self.path.resolve()  # pybullet resolves relative paths against its own data folders


@lru_cache(maxsize=4)
def hand_link_groups(n_vertices: int) -> tuple[np.ndarray, ...] | None:
    """The bundled hand's vertices grouped by link: 16 index arrays, vertex v in the group of the joint with the largest
    skinning weight on it (MANO order, 0 the palm); every vertex in exactly one. None for a mesh of ``n_vertices``
    that is not of the hand model's topology (778 vertices)."""
    from graspkit.hand.asset import load_bundled_asset

    w = np.asarray(load_bundled_asset().weights)  # (778, 16)
    if n_vertices != len(w):
        return None
    link = w.argmax(axis=1)
    return tuple(np.flatnonzero(link == j) for j in range(w.shape[1]))


def links_in_reach(hand_v: np.ndarray, obj: ObjectDecomposition, link_groups: tuple | None = None) -> list[np.ndarray] | None:
    """The hand's links (``hand_link_groups``, or ``link_groups`` when given) as (P_k, 3) vertex arrays, metres,
    without those farther than ``STRICT_PIECE_REACH_M`` from the object's bounding box; None when the hand is not of
    the model's topology."""
    groups = hand_link_groups(len(hand_v)) if link_groups is None else link_groups
    if groups is None:
        return None
    hv = np.asarray(hand_v, dtype=np.float64)
    return [hv[g] for g in groups if len(g) and _in_reach(hv[g], obj)]


def _in_reach(points: np.ndarray, obj: ObjectDecomposition) -> bool:
    """Whether the bounding box of ``points`` (P, 3) metres comes within ``STRICT_PIECE_REACH_M`` of the object's."""
    lo, hi = obj.bounds[0] - STRICT_PIECE_REACH_M, obj.bounds[1] + STRICT_PIECE_REACH_M
    return not ((points.max(axis=0) < lo).any() or (points.min(axis=0) > hi).any())


def hand_pieces(hand_f: np.ndarray, hand_v: np.ndarray, k: int) -> list[np.ndarray]:
    """The hand's faces (F, 3) split into at most ``k`` spatially compact groups (k-means of the face centroids,
    seeded, so the split is deterministic); every face lands in exactly one group."""
    if k <= 1:
        return [np.asarray(hand_f)]
    from scipy.cluster.vq import kmeans2

    f = np.asarray(hand_f)
    centroids = np.asarray(hand_v, dtype=np.float64)[f].mean(axis=1)
    _, label = kmeans2(centroids, min(k, len(f)), seed=0, minit="++")
    return [f[label == j] for j in range(k) if (label == j).any()]


def pieces_in_reach(hand_f: np.ndarray, hand_v: np.ndarray, obj: ObjectDecomposition, k: int = STRICT_HAND_PIECES) -> list[np.ndarray]:
    """``hand_pieces`` without the pieces farther than ``STRICT_PIECE_REACH_M`` from the object's bounding box."""
    hv = np.asarray(hand_v, dtype=np.float64)
    return [f for f in hand_pieces(hand_f, hv, k) if _in_reach(hv[f.reshape(-1)], obj)]


def build_scene(cid: int, hand_v, hand_f, obj: ObjectDecomposition, gravity_dir, friction_hand: float, friction_obj: float,
                pieces: list[np.ndarray] | None = None, links: list[np.ndarray] | None = None) -> int:
    """Set up a simulation scene in the pybullet client ``cid``: the static hand (V, 3) m / (F, 3) (one concave body,
    one per face group of ``pieces``, or with ``links`` one convex solid per (P_k, 3) vertex array), the object's
    decomposition as a dynamic body of ``OBJECT_MASS_KG`` at its vertex mean, gravity along ``gravity_dir``.
    Returns the object's body id."""
    pb = _pybullet()
    pb.resetSimulation(physicsClientId=cid)
    pb.setPhysicsEngineParameter(fixedTimeStep=TIME_STEP_S, numSolverIterations=SOLVER_ITERATIONS, physicsClientId=cid)
    g = GRAVITY_MS2 * np.asarray(gravity_dir, dtype=np.float64) / np.linalg.norm(gravity_dir)
    pb.setGravity(*g.tolist(), physicsClientId=cid)
    hv = np.asarray(hand_v, dtype=np.float64)
    shapes = []
    if links is not None:  # a mesh shape from vertices alone is their convex hull
        shapes = [pb.createCollisionShape(pb.GEOM_MESH, vertices=np.asarray(lv, dtype=np.float64).tolist(), physicsClientId=cid) for lv in links]
    else:
        for f in [np.asarray(hand_f)] if pieces is None else pieces:
            used, local = np.unique(f, return_inverse=True)
            shapes.append(pb.createCollisionShape(pb.GEOM_MESH, vertices=hv[used].tolist(), indices=local.astype(np.int32).reshape(-1).tolist(),
                                                  flags=pb.GEOM_FORCE_CONCAVE_TRIMESH, physicsClientId=cid))
    for hand_shape in shapes:
        hand_body = pb.createMultiBody(baseMass=0, baseCollisionShapeIndex=hand_shape, physicsClientId=cid)
        pb.changeDynamics(hand_body, -1, lateralFriction=friction_hand, restitution=HAND_RESTITUTION, physicsClientId=cid)
    obj_shape = pb.createCollisionShape(pb.GEOM_MESH, fileName=str(obj.path), physicsClientId=cid)
    if obj_shape < 0:
        raise SimulationError(f"pybullet could not load the decomposition {obj.path}")
    body = pb.createMultiBody(baseMass=OBJECT_MASS_KG, baseCollisionShapeIndex=obj_shape, basePosition=obj.center.tolist(),
                              physicsClientId=cid)
    pb.changeDynamics(body, -1, lateralFriction=friction_obj, restitution=OBJECT_RESTITUTION, physicsClientId=cid)
    return body


def _simulate(hand_v, hand_f, obj: ObjectDecomposition, gravity_dir, friction_hand, friction_obj, steps, stop_beyond_m: float | None = None,
              pieces: list[np.ndarray] | None = None, links: list[np.ndarray] | None = None) -> float:
    """Displacement (m) of the object's base after ``steps``; with ``stop_beyond_m``, the run ends as soon as the
    displacement exceeds it (checked every 12 steps, 0.05 s), returning the displacement reached then. ``pieces``:
    the static hand as one body per face group (``pieces_in_reach``); ``links``: as convex solids
    (``links_in_reach``); neither: the whole hand as one concave body."""
    pb = _pybullet()

    cid = pb.connect(pb.DIRECT)
    try:
        body = build_scene(cid, hand_v, hand_f, obj, gravity_dir, friction_hand, friction_obj, pieces, links)
        start = np.array(pb.getBasePositionAndOrientation(body, physicsClientId=cid)[0])
        for k in range(steps):
            pb.stepSimulation(physicsClientId=cid)
            if stop_beyond_m is not None and k % 12 == 11:
                now = np.array(pb.getBasePositionAndOrientation(body, physicsClientId=cid)[0])
                if np.linalg.norm(now - start) > stop_beyond_m:
                    break
        end = np.array(pb.getBasePositionAndOrientation(body, physicsClientId=cid)[0])
    except pb.error as exc:
        raise SimulationError(f"pybullet failed: {exc}") from exc
    finally:
        pb.disconnect(cid)
    disp = float(np.linalg.norm(end - start))
    if not np.isfinite(disp):
        raise SimulationError("the simulation diverged (non-finite position)")
    return disp


def gtta_displacement(hand_v, hand_f, obj: ObjectDecomposition, gravity_dir=GTTA_GRAVITY_DIR) -> float:
    """Displacement (m) of the object after 35 steps in the peers' scene."""
    return _simulate(hand_v, hand_f, obj, gravity_dir, GTTA_HAND_FRICTION, GTTA_OBJECT_FRICTION, GTTA_STEPS)


def kick_displacement(hand_v, hand_f, obj: ObjectDecomposition, steps: int = 12) -> float:
    """Displacement (m) of the object after the first ``steps`` of the strict scene (gravity -z): how hard the static
    hand's contacts throw the object out before gravity matters. A predictor of the strict verdict for choosing among
    closed hands (``PlaceConfig.roll_choice = "kick"``), not a verdict: measured on 78 closed candidates of 6
    training objects, 12 steps rank held against dropped grasps with AUC 0.88 (1 for a perfect ranking; measured with the hand as
    20 mesh pieces, before the strict hand became convex links)."""
    return _simulate(hand_v, hand_f, obj, (0.0, 0.0, -1.0), STRICT_FRICTION, STRICT_FRICTION, steps, None, **strict_hand(hand_v, hand_f, obj))


def strict_hand(hand_v, hand_f, obj: ObjectDecomposition, link_groups: tuple | None = None) -> dict:
    """The ``_simulate``/``build_scene`` keywords of the strict scene's hand: ``links`` (convex solids per link) for a
    hand of the model's topology, else ``pieces`` (``STRICT_HAND_PIECES`` triangle-mesh pieces)."""
    links = links_in_reach(hand_v, obj, link_groups)
    return {"links": links} if links is not None else {"pieces": pieces_in_reach(hand_f, hand_v, obj)}


def strict_test(hand_v, hand_f, obj: ObjectDecomposition, stop_early: bool = False, link_groups: tuple | None = None) -> StrictResult:
    """graspkit's hold test: 1 s at friction 0.8 with gravity from each of six directions, the static hand as 16
    convex link solids (``strict_hand``; ``STRICT_HAND_PIECES`` mesh pieces for a hand of another topology).

    ``stop_early`` (for synthesis, where only the verdict matters): a direction's run ends once the object has moved
    more than the hold threshold, and the remaining directions are not run (their displacement is NaN). Grasps that
    hold are always simulated in full; a grasp turned down early had its object 2 cm out of place, which in the full
    run it practically never recovers from. ``link_groups``: ``hand_link_groups``' answer, when the caller has it
    (a test process then needs neither the hand asset nor torch).
    """
    res = StrictResult()
    steps = int(round(STRICT_TIME_S / TIME_STEP_S))
    hand = strict_hand(hand_v, hand_f, obj, link_groups)  # split once, used for all six directions
    for name, d in STRICT_DIRECTIONS.items():
        try:
            res.displacement_m[name] = _simulate(hand_v, hand_f, obj, d, STRICT_FRICTION, STRICT_FRICTION, steps,
                                                 STRICT_HOLD_M if stop_early else None, **hand)
        except SimulationError:
            res.displacement_m[name] = float("nan")
            res.failed = True
        if stop_early and (res.failed or res.displacement_m[name] >= STRICT_HOLD_M):
            break
    for name in STRICT_DIRECTIONS:
        res.displacement_m.setdefault(name, float("nan"))
    vals = np.array(list(res.displacement_m.values()))
    res.holds = bool(not res.failed and np.isfinite(vals).all() and (vals < STRICT_HOLD_M).all())
    return res


#: Per worker process of ``StrictTester``: the hand's faces and the object's decomposition, set once by its initializer.
_TESTER_STATE: dict = {}


def _tester_init(hand_f: np.ndarray, obj: ObjectDecomposition, link_groups: tuple | None) -> None:
    _TESTER_STATE.update(faces=hand_f, obj=obj, groups=link_groups)
    _pybullet()


def _tester_holds(hand_v: np.ndarray) -> bool:
    groups = _TESTER_STATE["groups"]
    if groups is not None and sum(len(g) for g in groups) != len(hand_v):
        groups = None  # another topology: strict_test finds out itself
    return strict_test(hand_v, _TESTER_STATE["faces"], _TESTER_STATE["obj"], stop_early=True, link_groups=groups).holds


class StrictTester:
    """``strict_test`` (``stop_early``) of many hands on one object, in order, until enough hold, in ``workers``
    processes. Each run is one pybullet scene and independent of every other, so ``workers`` of them at once give the
    same verdicts; the results are read in the hands' order and the testing stops at the hand with which ``need``
    have held, so the hands kept (and the count tested) are exactly those of one process. Up to ``WINDOW`` tests per
    process are queued ahead (a held hand runs all six directions, a dropped one stops in a fraction of that, so one
    ahead per process left them idle), and those past the deciding hand are cancelled or run on unread.
    ``workers`` 1: no processes, the tests run here.

    Processes by the ``spawn`` method (as ``graspkit.grasp.learned.data`` and ``graspkit.deform.tetmesh``): the caller has
    torch's thread pool running, which a forked child must not inherit. They start at ``__enter__``, so they are
    ready by the time the caller has its first hands, and are given the hand's link groups, so they import neither
    the hand asset nor torch (2 s of a fresh process's first test). Use as a context manager."""

    #: Tests queued ahead per process.
    WINDOW = 3

    def __init__(self, hand_f: np.ndarray, obj: ObjectDecomposition, workers: int = 1):
        self.faces, self.obj, self.workers = np.asarray(hand_f), obj, max(1, int(workers))
        self._pool = None

    def __enter__(self) -> "StrictTester":
        if self.workers > 1:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            groups = hand_link_groups(int(self.faces.max()) + 1)
            self._pool = ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"), initializer=_tester_init,
                                             initargs=(self.faces, self.obj, groups))
            for _ in range(self.workers):  # start every process now (the executor starts them on demand)
                self._pool.submit(int)
        return self

    def __exit__(self, *exc) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def first_holding(self, hands: np.ndarray, need: int) -> tuple[np.ndarray, int]:
        """(H,) bool, whether each of (H, V, 3) hand vertices (metres) holds (False for those not tested), and the
        number tested: the hands are tested in order until ``need`` have held."""
        ok = np.zeros(len(hands), dtype=bool)
        verdicts = self._verdicts(hands)
        tested = 0
        for tested, holds in enumerate(verdicts, 1):
            ok[tested - 1] = holds
            if ok.sum() >= need:
                break
        verdicts.close()  # cancels the tests queued past the deciding hand
        return ok, tested

    def _verdicts(self, hands: np.ndarray):
        """The hands' verdicts in order: run here, or up to ``WINDOW`` per process queued ahead."""
        if self._pool is None:
            for v in hands:
                yield strict_test(v, self.faces, self.obj, stop_early=True).holds
            return
        from collections import deque

        inflight, nxt = deque(), 0
        try:
            while inflight or nxt < len(hands):
                while nxt < len(hands) and len(inflight) < self.WINDOW * self.workers:
                    inflight.append(self._pool.submit(_tester_holds, np.asarray(hands[nxt])))
                    nxt += 1
                yield inflight.popleft().result()
        finally:
            for f in inflight:
                f.cancel()
