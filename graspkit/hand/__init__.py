"""graspkit's MANO-compatible hand: the bundled open hand model, a loader for a user's own MANO, anatomy and grasp files."""

from graspkit.hand.asset import HandAsset, load_bundled_asset
from graspkit.hand.model import HandModel, HandOutput

__all__ = ["HandAsset", "HandModel", "HandOutput", "hand_model_info", "load_bundled_asset", "load_hand_model"]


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
