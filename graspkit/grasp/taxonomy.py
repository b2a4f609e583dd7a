"""taxonomy
========

The grasp type of a posed hand, in the terms of Feix et al.'s GRASP taxonomy (2016): its coarse class (power,
intermediate, precision) and its type (wrap, sphere, disk, hook, lateral, pinch, tripod), from which of the hand's
16 links touch the object and how the fingers lie. A labeller of what a grasp *is*, not a classifier trained on
labelled data (none can be downloaded): its rules are Feix's opposition types and virtual fingers, made geometric.

* **power** (the palm touches): ``hook`` the thumb stays off, two or more fingers hold; ``power_disk`` the thumb and
  fingers round the edge of something thin along the palm's normal (under ``DISK_THICKNESS_M``); ``power_sphere``
  the fingers spread (more than ``SPREAD_DEG`` between two touching fingers); ``wrap`` the fingers side by side.
* **intermediate**: ``lateral`` the thumb presses on the side of the index finger's middle or proximal link, not its
  tip.
* **precision** (the palm off, the thumb opposing): ``pinch`` the thumb and one finger (or four side by side);
  ``tripod`` the thumb, index and middle; ``precision_disk`` / ``precision_sphere`` the thumb and three or more
  fingers, thin or spread as above.

A hand the rules do not fit (no thumb and under two fingers: it does not hold) is labelled "" (none).
"""

from __future__ import annotations

import numpy as np

from graspkit.grasp.patterns import TIPS
from graspkit.hand.asset import FINGER_JOINTS, FINGERS

#: Coarse class of each type.
COARSE = {"wrap": "power", "power_sphere": "power", "power_disk": "power", "hook": "power", "lateral": "intermediate",
          "pinch": "precision", "tripod": "precision", "precision_sphere": "precision", "precision_disk": "precision"}
TYPES = tuple(COARSE)
#: Two touching fingers this far apart (degrees, in the palm's plane) make a sphere grasp, not a wrap.
SPREAD_DEG = 35.0
#: Touched links this close along the palm's normal (metres) hold something thin: a disk.
DISK_THICKNESS_M = 0.025
#: A link whose deepest point is at most this far outside the object (mm; ``Closer.link_depth``'s sign: positive
#: inside) touches it.
TOUCH_MM = -2.0
#: Keypoints (21-keypoint order: four a finger, its tip last) of each finger's tip and first joint.
_TIP = dict(zip(FINGERS, TIPS))
_MCP = {f: t - 3 for f, t in _TIP.items()}
_FINGERS = ("index", "middle", "ring", "little")


def check_type(name: str) -> str:
    """``name`` when it is a type (``TYPES``) or a coarse class (power, intermediate, precision), else an
    ``InputError`` listing them."""
    from graspkit.errors import InputError

    known = (*TYPES, *dict.fromkeys(COARSE.values()))
    if name not in known:
        raise InputError(f"grasp type {name!r}: give one of {', '.join(known)}")
    return name


#: The widest the bundled hand's thumb and fingertips open (the thumb swung open), metres: a precision or
#: intermediate grasp needs a part of the object at most this across.
PRECISION_SPAN_M = 0.12
#: A power grasp (the palm on the object) needs the object at least this long, metres.
POWER_MIN_M = 0.02


def type_misfit(name: str, extents) -> str:
    """Why an object of oriented-box ``extents`` (3,) metres cannot take a grasp of type or class ``name`` ("" when
    it can, as far as its size tells): precision and intermediate types need its narrowest side within the fingers'
    span (``PRECISION_SPAN_M``), power ones its longest side at least ``POWER_MIN_M`` (the palm on it)."""
    e = np.sort(np.asarray(extents, dtype=np.float64))
    cls = COARSE.get(name, name)
    if cls in ("precision", "intermediate") and e[0] > PRECISION_SPAN_M:
        return (f"a {name} grasp holds the object between thumb and fingertips, which open {PRECISION_SPAN_M * 100:.0f} cm at most, and "
                f"the object's narrowest side is {e[0] * 100:.1f} cm")
    if cls == "power" and e[-1] < POWER_MIN_M:
        return (f"a {name} grasp puts the palm on the object, which is {e[-1] * 100:.1f} cm long at most (under "
                f"{POWER_MIN_M * 100:.0f} cm): take it with a pinch")
    return ""


def coarse_class(grasp_type: str) -> str:
    """"power", "intermediate" or "precision" of a type; "" for none or a name this labeller does not give."""
    return COARSE.get(grasp_type, "")


def label_grasps(touching: np.ndarray, keypoints: np.ndarray, link_points: np.ndarray | None = None) -> list[str]:
    """The type of each of K hands. ``touching`` (K, 16) bool: the links (MANO joint order, 0 the palm) that touch
    the object; ``keypoints`` (K, 21, 3) metres; ``link_points`` (K, 16, 3) metres, a point of each link (its joint;
    default: the keypoints of the joints), for the thickness between the touched links along the palm's normal."""
    from graspkit.grasp.patterns import palm_normals
    from graspkit.hand.asset import KEYPOINT_ORDER

    t = np.asarray(touching, dtype=bool)
    kp = np.asarray(keypoints, dtype=np.float64)
    if link_points is None:
        link_points = kp[:, np.argsort(KEYPOINT_ORDER)[:16]]  # the 16 joints' keypoints, MANO order
    normal = palm_normals(kp)
    out = []
    for k in range(len(t)):
        links = t[k]
        palm, thumb = bool(links[0]), bool(links[list(FINGER_JOINTS["thumb"])].any())
        fingers = [f for f in _FINGERS if links[list(FINGER_JOINTS[f])].any()]
        if not thumb:
            out.append("hook" if len(fingers) >= 2 else "")
            continue
        if not fingers:
            out.append("")
            continue
        spread = _spread_deg(kp[k], normal[k], fingers)
        pts = link_points[k][links]
        thin = float(np.ptp(pts @ normal[k])) < DISK_THICKNESS_M if len(pts) > 1 else False
        index_side = links[FINGER_JOINTS["index"][0]] or links[FINGER_JOINTS["index"][1]]
        if palm and len(fingers) >= 2:
            out.append("power_disk" if thin and spread > SPREAD_DEG else "power_sphere" if spread > SPREAD_DEG else "wrap")
        elif fingers == ["index"] and index_side and not links[FINGER_JOINTS["index"][2]]:
            out.append("lateral")
        elif len(fingers) == 1:
            out.append("pinch")
        elif set(fingers) == {"index", "middle"}:
            out.append("tripod")
        elif len(fingers) >= 3:
            out.append("precision_disk" if thin and spread > SPREAD_DEG else "precision_sphere" if spread > SPREAD_DEG else "pinch")
        else:
            out.append("pinch")
    return out


def _spread_deg(kp: np.ndarray, normal: np.ndarray, fingers: list[str]) -> float:
    """The largest angle (degrees) between two of ``fingers``' MCP-to-tip directions in the palm's plane."""
    dirs = []
    for f in fingers:
        d = kp[_TIP[f]] - kp[_MCP[f]]
        d = d - normal * (d @ normal)
        n = np.linalg.norm(d)
        if n > 1e-9:
            dirs.append(d / n)
    if len(dirs) < 2:
        return 0.0
    d = np.asarray(dirs)
    return float(np.degrees(np.arccos(np.clip(d @ d.T, -1.0, 1.0))).max())


def touching_links(hand_vertices: np.ndarray, solid, weights: np.ndarray, within_m: float = -TOUCH_MM / 1000) -> np.ndarray:
    """(K, 16) bool: the links with a vertex within ``within_m`` of the object's surface or inside it; hand vertices
    (K, V, 3) metres, ``solid`` the object (``graspkit.geometry.solid.Solid``), ``weights`` (V, 16) the hand's
    skinning weights (a vertex belongs to the link that moves it most)."""
    hv = np.asarray(hand_vertices, dtype=np.float64)
    near = solid.signed_distance(hv.reshape(-1, 3)).reshape(hv.shape[:2]) < within_m  # (K, V)
    link = np.asarray(weights).argmax(1)  # (V,)
    out = np.zeros((len(hv), 16), dtype=bool)
    for j in range(16):
        out[:, j] = near[:, link == j].any(1)
    return out


def type_counts(types: list[str]) -> dict[str, int]:
    """{type: count} over ``TYPES`` and "" (none), zeros kept."""
    return {name: sum(t == name for t in types) for name in (*TYPES, "")}
