"""types
=====

The grasp types of synthesis (Feix taxonomy, ``graspkit.hand``'s canonical grasps): the fingers each type puts in
contact, and the types drawn for an object of a given size. Plain data, no torch.
"""

from __future__ import annotations

import numpy as np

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
