"""graspkit's MANO-compatible hand: the bundled open hand model, a loader for a user's own MANO, anatomy and grasp files."""

from graspkit.hand.asset import HandAsset, load_bundled_asset
from graspkit.hand.model import HandModel, HandOutput

__all__ = ["HandAsset", "HandModel", "HandOutput", "grasp_hand_mesh", "hand_model_info", "load_bundled_asset", "load_hand_model"]


def load_hand_model(spec: str = "bundled", side: str = "right", **kwargs) -> HandModel:
    """A hand model from a CLI spec: "bundled" (graspkit's hand) or "mano:PATH" (your own MANO pickle)."""
    from graspkit.errors import InputError

    if spec in ("bundled", "graspkit", "", None):
        return HandModel(side=side, **kwargs)
    if spec.startswith("mano:"):
        return HandModel.from_mano(spec[5:], side=side if side != "right" else None, **kwargs)
    raise InputError(f"unknown hand {spec!r}; use 'bundled' or 'mano:PATH/TO/MANO_RIGHT.pkl'")


def hand_model_info(model: HandModel) -> dict:
    """The {"name", "version", "side"} record stored in grasp files."""
    return {"name": model.asset.name, "version": model.asset.version, "side": model.side}


def grasp_hand_mesh(path, index: int = 0, spec: str = "bundled"):
    """The hand of grasp ``index`` in the grasp file ``path`` (.json/.npz, 61-D layout), posed with the hand model
    ``spec``: (vertices (V, 3) float64 metres, faces (F, 3) int64)."""
    import numpy as np
    import torch

    from graspkit.errors import InputError
    from graspkit.hand.params import GraspSet

    gs = GraspSet.load(path)
    if not 0 <= index < len(gs):
        raise InputError(f"{path}: has {len(gs)} grasps, no grasp {index}; pick one with --grasp 0..{len(gs) - 1}")
    side = str(gs.hand_model.get("side", "right"))
    model = load_hand_model(spec, side=side, dtype=torch.float64)
    p = torch.as_tensor(gs.params[index : index + 1], dtype=torch.float64)
    with torch.no_grad():
        out = model.pose_grasps(p)
    return out.vertices[0].numpy().astype(np.float64), out.faces.numpy().astype(np.int64)
