"""weights
=======

The weights format of every learned model: a ``.safetensors`` file (tensors only, no pickle) whose metadata names
its ``format`` and holds the model's config as JSON, and a model card ``NAME.card.json`` beside it (data hash,
command, seed, epochs, training time, validation losses, benchmark numbers). The shipped models live in
``graspkit/assets/models/``; a user's own (``graspkit train ... -o RUN``, then ``RUN/model.safetensors``) loads the
same way by path. Each product builds its model from what ``read_tensors`` returns (``grasp.learned.models``,
``grasp.learned.rank``, ``deform.learned.uformer``); this module knows none of them.
"""

from __future__ import annotations

import json
from pathlib import Path

from graspkit.errors import ModelAssetError

#: The version of the metadata layout this graspkit writes and the newest it reads.
FORMAT_VERSION = 1


def models_dir() -> Path:
    """``graspkit/assets/models`` (the shipped weights)."""
    return Path(__file__).resolve().parent.parent / "assets" / "models"


def card_path(weights: str | Path) -> Path:
    p = Path(weights)
    return p.with_name(p.name.removesuffix(".safetensors") + ".card.json")


def save_weights(model, config: dict, path: str | Path, card: dict | None = None, *, format: str) -> Path:
    """Write the model's parameters and buffers (float32) with ``config`` (its training config as a dict) and
    ``format`` (the product's format name) in the metadata, and ``card`` beside it when given. Returns the path."""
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


def read_tensors(spec: str, format: str, what: str) -> tuple[Path, dict, dict]:
    """(path, tensors, config) of a shipped name or weights path whose metadata names ``format`` (``what``: the kind
    of model, for messages)."""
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


def fill_model(model, tensors: dict, path: Path):
    """``model`` with ``tensors`` loaded (every key its own), in eval mode."""
    missing, unexpected = model.load_state_dict(tensors, strict=False)
    if missing or unexpected:
        raise ModelAssetError(f"{path}: weights do not fit the model of its config (missing {missing[:3]}, unexpected {unexpected[:3]})")
    model.eval()
    return model
