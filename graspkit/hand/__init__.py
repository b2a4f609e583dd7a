"""graspkit's MANO-compatible hand: the bundled open hand model, a loader for a user's own MANO, anatomy and grasp files."""

from __future__ import annotations

from typing import TYPE_CHECKING

from graspkit.hand.asset import HandAsset, load_bundled_asset

if TYPE_CHECKING:
    from graspkit.hand.model import HandModel, HandOutput

__all__ = ["HandAsset", "HandModel", "HandOutput", "grasp_hand_mesh", "hand_for_grasps", "hand_model_info", "load_bundled_asset",
           "load_hand_model"]


def __getattr__(name: str):
    """``HandModel`` and ``HandOutput`` load torch: imported when first asked for, so reading grasp files
    (``graspkit.hand.params``) does not."""
    if name in ("HandModel", "HandOutput"):
        from graspkit.hand import model

        return getattr(model, name)
    raise AttributeError(f"module 'graspkit.hand' has no attribute {name!r}")


def load_hand_model(spec: str = "bundled", side: str = "right", **kwargs) -> HandModel:
    """A hand model from a CLI spec: "bundled" (graspkit's hand) or "mano:PATH" (your own MANO pickle)."""
    from graspkit.errors import InputError
    from graspkit.hand.model import HandModel

    if spec in ("bundled", "graspkit", "", None):
        return HandModel(side=side, **kwargs)
    if spec.startswith("mano:"):
        return HandModel.from_mano(spec[5:], side=side if side != "right" else None, **kwargs)
    raise InputError(f"unknown hand {spec!r}; use 'bundled' or 'mano:PATH/TO/MANO_RIGHT.pkl'")


def hand_for_grasps(record: dict, spec: str = "bundled", source: object = "the grasp file", **kwargs) -> HandModel:
    """The hand model ``spec`` ("bundled" or "mano:PATH") on the side a grasp file records (``record``: its
    ``hand_model``), refusing grasps made with another hand model than ``spec`` loads (a MANO grasp posed with the
    bundled hand has another shape and reach). ``source`` names the file in the message."""
    from graspkit.errors import InputError

    model = load_hand_model(spec, side=str(record.get("side", "right")), **kwargs)
    name = record.get("name")
    if name is not None and name != model.asset.name:
        bundled = load_bundled_asset().name
        hint = ("pose them with your own MANO file: --hand mano:PATH/TO/MANO_RIGHT.pkl (--hand-model for deform)" if name == "mano"
                else "pose them with graspkit's bundled hand: --hand bundled" if name == bundled
                else f"graspkit poses its bundled hand ({bundled!r}) or your own MANO ('mano:PATH')")
        raise InputError(f"{source}: grasps of the hand model {name!r}, posed here with {model.asset.name!r}; {hint}")
    return model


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
    model = hand_for_grasps(gs.hand_model, spec, path, dtype=torch.float64)
    p = torch.as_tensor(gs.params[index : index + 1], dtype=torch.float64)
    with torch.no_grad():
        out = model.pose_grasps(p)
    return out.vertices[0].numpy().astype(np.float64), out.faces.numpy().astype(np.int64)
