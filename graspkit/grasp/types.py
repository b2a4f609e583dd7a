"""types
=====

The grasp types of synthesis (Feix taxonomy, ``graspkit.hand``'s canonical grasps): the fingers each type puts in
contact, and the types drawn for an object of a given size. Plain data, no torch.
"""

from __future__ import annotations

from enum import Enum

import numpy as np

from graspkit.errors import InputError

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


def types_for_object(extents: np.ndarray) -> tuple[str, ...]:
    """Grasp types by size (notes 3.2): minor extent < 3 cm pinch/precision; 3-7 cm tripod/precision; else power."""
    minor = float(np.sort(extents)[0])
    if minor < 0.03:
        return ("pinch", "lateral_pinch", "precision", "tripod")
    if minor < 0.07:
        return ("tripod", "precision", "medium_wrap", "power_sphere")
    return ("medium_wrap", "large_diameter", "power_sphere", "disk")


#: Up axes of assets that stand upright (``--up``), as indices of x, y, z.
UP_AXES = {"z": 2, "y": 1}


#: The hands: left-hand grasps are right-hand grasps of the mirrored object, mirrored (``graspkit.hand.mirror``).
SIDES = ("right", "left")
#: An asset's up axis: with "z" or "y" grasps from below are dropped; "none": any grasp.
UPS = ("none", "z", "y")


def check_side(side) -> str:
    """``side`` ("right", "left" or an Enum of them) as its string; ``InputError`` for anything else."""
    side = side.value if isinstance(side, Enum) else side
    if side not in SIDES:
        raise InputError(f"side must be right or left, not {side!r}")
    return side


def check_up(up) -> str:
    """``up`` ("z", "y", "none" or an Enum of them) as its string; ``InputError`` for anything else."""
    up = up.value if isinstance(up, Enum) else up
    if up not in UPS:
        raise InputError(f"up axis must be z, y or none, not {up!r}")
    return up


def from_below(hand_vertices: np.ndarray, obj_vertices: np.ndarray, up: str, low_fraction: float = 0.15) -> np.ndarray:
    """(K,) bool: hands (K, V, 3) whose centroid lies in the lowest ``low_fraction`` of the object's extent along the
    axis ``up`` ("z" or "y"), or below the object: grasps that cup an upright asset's base from below, where a person
    lifts it by its side or top."""
    ax = UP_AXES[up]
    lo, hi = float(obj_vertices[:, ax].min()), float(obj_vertices[:, ax].max())
    return np.asarray(hand_vertices).mean(1)[:, ax] < lo + low_fraction * (hi - lo)
