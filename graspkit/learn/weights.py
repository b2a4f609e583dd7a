"""weights
=======

Shipped and user weights of the learned samplers: a ``.safetensors`` file (tensors only, no pickle) whose metadata
holds the model's config as JSON, and a model card ``NAME.card.json`` beside it (data hash, command, seed, epochs,
training time, validation losses, benchmark numbers). The shipped models live in ``graspkit/assets/models/``; a
user's own (``graspkit train grasp ... -o RUN``, then ``RUN/model.safetensors``) loads the same way by path.
"""

from __future__ import annotations

import json
from pathlib import Path

from graspkit.errors import ModelAssetError

FORMAT = "graspkit.grasp_sampler"
FORMAT_VERSION = 1
#: The learned deformation's weights (graspkit.learn.deform).
DEFORM_FORMAT = "graspkit.deform_model"
#: The sampler's learned hold ranker (graspkit.learn.ranker).
RANKER_FORMAT = "graspkit.hold_ranker"


def models_dir() -> Path:
    """``graspkit/assets/models`` (the shipped weights)."""
    return Path(__file__).resolve().parent.parent / "assets" / "models"


def card_path(weights: str | Path) -> Path:
    p = Path(weights)
    return p.with_name(p.name.removesuffix(".safetensors") + ".card.json")


def save_weights(model, config: dict, path: str | Path, card: dict | None = None, format: str = FORMAT) -> Path:
    """Write the model's parameters and buffers (float32) with ``config`` (a TrainConfig as a dict) in the metadata,
    and ``card`` beside it when given; ``format``: FORMAT (grasp samplers) or DEFORM_FORMAT. Returns the path."""
    tensors = {k: v.detach().contiguous().clone() for k, v in model.state_dict().items()}
    return save_tensors({k: (v.float() if v.is_floating_point() else v) for k, v in tensors.items()}, config, path, card, format)


def save_tensors(tensors: dict, config: dict, path: str | Path, card: dict | None, format: str) -> Path:
    """Write ``tensors`` (name: torch tensor) atomically as safetensors with ``format`` and ``config`` (JSON) in the
    metadata, and ``card`` beside it when given (``save_weights``; the grasp library's ``save_library``)."""
    from safetensors.torch import save_file

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    save_file(tensors, str(tmp), metadata={"format": format, "format_version": str(FORMAT_VERSION), "config": json.dumps(config)})
    tmp.replace(path)
    path.chmod(0o644)  # safetensors writes its file for the owner only
    if card is not None:
        card_path(path).write_text(json.dumps(card, indent=2) + "\n")
    return path


def read_card(weights: str | Path) -> dict | None:
    p = card_path(weights)
    return json.loads(p.read_text()) if p.is_file() else None


def resolve(spec: str) -> Path:
    """A shipped model's name (``dvqvae2``, ``dvqvae``, ``cvae``) or a path to a ``.safetensors`` file."""
    p = Path(spec)
    if p.suffix == ".safetensors" or p.exists():
        if not p.is_file():
            raise ModelAssetError(f"{p}: no such weights file; give a .safetensors file written by graspkit train grasp")
        return p
    shipped = models_dir() / f"{spec}.safetensors"
    if not shipped.is_file():
        names = sorted(q.name.removesuffix(".safetensors") for q in models_dir().glob("*.safetensors")) if models_dir().is_dir() else []
        raise ModelAssetError(f"no shipped model {spec!r} (shipped: {', '.join(names) or 'none'}); give a name or a .safetensors path")
    return shipped


def _read(spec: str, format: str, what: str):
    from safetensors import SafetensorError
    from safetensors.torch import load_file, safe_open

    path = resolve(spec)
    try:
        with safe_open(str(path), "pt") as f:
            meta = f.metadata() or {}
        tensors = load_file(str(path))
    except (SafetensorError, OSError) as exc:
        raise ModelAssetError(f"{path}: not a readable safetensors file ({exc})") from exc
    if meta.get("format") != format:
        raise ModelAssetError(f"{path}: not a graspkit {what} (format {meta.get('format')!r})")
    if int(meta.get("format_version", "0")) > FORMAT_VERSION:
        raise ModelAssetError(f"{path}: written by a newer graspkit (format {meta['format_version']}); upgrade graspkit")
    return path, tensors, json.loads(meta["config"])


def _fill(model, tensors: dict, path: Path):
    missing, unexpected = model.load_state_dict(tensors, strict=False)
    if missing or unexpected:
        raise ModelAssetError(f"{path}: weights do not fit the model of its config (missing {missing[:3]}, unexpected {unexpected[:3]})")
    model.eval()
    return model


def load_deform_model(spec: str):
    """(DeformNet in eval mode, DeformTrainConfig dict, card or None) of a shipped name (``uformer``) or a weights path."""
    from graspkit.learn.deform import DeformNet
    from graspkit.learn.train_deform import DeformTrainConfig

    path, tensors, config = _read(spec, DEFORM_FORMAT, "deformation model")
    model = _fill(DeformNet(DeformTrainConfig.from_dict(config).model), tensors, path)
    return model, config, read_card(path)


def load_ranker(spec: str):
    """(HoldRanker in eval mode, RankerConfig dict, card or None) of a shipped name (``hold_ranker``) or a weights path."""
    from graspkit.learn.ranker import HoldRanker, RankerConfig

    path, tensors, config = _read(spec, RANKER_FORMAT, "hold ranker")
    model = _fill(HoldRanker(RankerConfig(**config["ranker"]), int(config["features"])), tensors, path)
    return model, config, read_card(path)


def load_model(spec: str, hand=None):
    """(model in eval mode, TrainConfig dict, card or None) of a shipped name or a weights path."""
    from graspkit.learn.grasp import GraspModelConfig, build_model

    path, tensors, config = _read(spec, FORMAT, "grasp sampler")
    model = build_model(GraspModelConfig(**config["model"]), hand)
    return _fill(model, tensors, path), config, read_card(path)
