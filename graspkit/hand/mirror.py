"""mirror
======

Left-hand grasps from right-hand ones. The learned samplers and the synthesizer make right-hand grasps; a left hand's
grasp of an object is the mirror image of a right hand's grasp of the mirrored object. So ``sample --side left`` and
``synth --side left`` mirror the object across the plane x = 0 of its own frame (x is never an asset's up axis,
so upright assets stay upright and ``--up`` means the same), grasp it with the right hand, and map each grasp to the
left-hand parameters whose hand (``HandModel(side="left")``) is the mirror image of that right hand.

The map: the left model poses the right hand with parameters mirrored across its y = 0 plane (S = diag(1, -1, 1);
``graspkit.hand.model``) and mirrors the result, so a left hand is S applied to a right hand. The object's mirror
M = diag(-1, 1, 1) applied to a right hand h equals S applied to (S M) h, where S M = diag(-1, -1, 1) is a rotation
(half a turn about z): the right hand turned by it about the origin, then written in the left model's parameters.
"""

from __future__ import annotations

import numpy as np

from graspkit.hand.params import GLOBAL_ORIENT, HAND_POSE, TRANSL

#: The object's mirror (across its x = 0 plane).
OBJECT_MIRROR = np.diag([-1.0, 1.0, 1.0])


def mirror_mesh(mesh):
    """The mirror image of a trimesh across x = 0, faces re-wound so its normals stay outward."""
    import trimesh

    return trimesh.Trimesh(np.asarray(mesh.vertices, dtype=np.float64) @ OBJECT_MIRROR, np.asarray(mesh.faces)[:, [0, 2, 1]], process=False)


def left_from_right(params: np.ndarray, model) -> np.ndarray:
    """(K, 61) right-hand grasps of the mirrored object -> (K, 61) left-hand grasps of the object: the left model's
    hands are the x-mirror images of the right model's. ``model``: the right ``HandModel`` (its rest wrist J_0(beta))."""
    import torch

    from graspkit.hand.model import AA_MIRROR, MIRROR
    from graspkit.hand.params import rotate_params

    p = np.asarray(params, dtype=np.float64).reshape(-1, 61)
    if not len(p):
        return p.copy()
    turn = torch.as_tensor(MIRROR @ OBJECT_MIRROR, dtype=model.v_template.dtype)  # S M: half a turn about z
    p = rotate_params(torch.as_tensor(p, dtype=model.v_template.dtype), turn, model).double().numpy()
    # then in the left model's parameters: axis-angles mirrored, translation mirrored (S S = I)
    p[:, GLOBAL_ORIENT] *= AA_MIRROR
    p[:, HAND_POSE] = (p[:, HAND_POSE].reshape(-1, 15, 3) * AA_MIRROR).reshape(-1, 45)
    p[:, TRANSL] *= np.diag(MIRROR)
    return p


def left_grasp_set(grasps):
    """A GraspSet of right-hand grasps of the mirrored object -> the left-hand GraspSet of the object (``None`` stays
    ``None``); types and metrics are kept (mirroring changes no distance)."""
    import torch

    from graspkit.hand import HandModel, hand_model_info
    from graspkit.hand.params import GraspSet

    if grasps is None:
        return None
    params = left_from_right(grasps.params, HandModel(dtype=torch.float64))
    return GraspSet(params, hand_model_info(HandModel(side="left")), list(grasps.grasp_type), dict(grasps.metrics))
