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


#: The largest whole number a weights file's config may hold (counts, lengths), and the largest a model's own
#: section (``model``, ``ranker``: widths, depths, neighbours) may: a config beyond them is refused before anything
#: is built (a 1 kB file asking for ``hidden=100000`` would allocate tens of GB).
MAX_SIZE = 65_536
MAX_WIDTH = 4_096
#: The largest model card graspkit reads, bytes.
MAX_CARD_BYTES = 10_000_000


def read_card(weights: str | Path) -> dict | None:
    """The model card beside ``weights`` (None: no card); a card that is not a JSON object is refused."""
    p = card_path(weights)
    if not p.is_file():
        return None
    try:
        if p.stat().st_size > MAX_CARD_BYTES:
            raise ModelAssetError(f"{p}: a model card of {p.stat().st_size:,} bytes is not one graspkit wrote (at most {MAX_CARD_BYTES:,})")
        card = json.loads(p.read_text())
    except RecursionError:
        raise ModelAssetError(f"{p}: the model card is not readable JSON (nested too deep)") from None
    except (OSError, ValueError) as exc:
        raise ModelAssetError(f"{p}: the model card is not readable JSON ({exc})") from None
    if not isinstance(card, dict):
        raise ModelAssetError(f"{p}: the model card must be a JSON object, not {type(card).__name__}")
    return card


def resolve(spec: str) -> Path:
    """A shipped model's name (``dvqvae2``, ``dvqvae``, ``cvae``) or a path to a ``.safetensors`` file."""
    p = Path(spec)
    if p.suffix == ".safetensors" or p.exists():
        if not p.is_file():
            what = "a folder, not a weights file" if p.is_dir() else "no such weights file"
            raise ModelAssetError(f"{p}: {what}; give a .safetensors file written by graspkit train, or a shipped model's name")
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
    version = meta.get("format_version", "0")
    if not version.isdigit():
        raise ModelAssetError(f"{path}: format_version {version!r} is not a whole number; not a file graspkit wrote")
    if int(version) > FORMAT_VERSION:
        raise ModelAssetError(f"{path}: written by a newer graspkit (format {version}); upgrade graspkit")
    try:
        config = json.loads(meta["config"])
    except KeyError:
        raise ModelAssetError(f"{path}: no 'config' in its metadata; not a file graspkit wrote") from None
    except RecursionError:
        raise ModelAssetError(f"{path}: its 'config' is not readable JSON (nested too deep)") from None
    except ValueError as exc:
        raise ModelAssetError(f"{path}: its 'config' is not readable JSON ({exc})") from None
    if not isinstance(config, dict):
        raise ModelAssetError(f"{path}: its 'config' must be a JSON object, not {type(config).__name__}")
    _check_sizes(path, config)
    return path, tensors, config


def _check_sizes(path: Path, value, field: str = "config", limit: int = MAX_SIZE) -> None:
    """Refuse a config any of whose whole numbers (not seeds) exceeds its limit (``MAX_WIDTH`` in the model's own
    section, ``MAX_SIZE`` elsewhere), or is below 1 in the model's own section, before a model is built."""
    if isinstance(value, dict):
        for k, v in value.items():
            if "seed" not in str(k):
                _check_sizes(path, v, f"{field}.{k}", MAX_WIDTH if field == "config" and k in ("model", "ranker") else limit)
    elif isinstance(value, list):
        if len(value) > limit:
            raise ModelAssetError(f"{path}: {field} has {len(value)} entries (at most {limit})")
        for i, v in enumerate(value):
            _check_sizes(path, v, f"{field}[{i}]", limit)
    elif isinstance(value, int) and not isinstance(value, bool) and abs(value) > limit:
        raise ModelAssetError(f"{path}: {field} = {value} is beyond the sizes graspkit builds (at most {limit}); not a file graspkit wrote")
    elif isinstance(value, int) and not isinstance(value, bool) and limit == MAX_WIDTH and value < 1:
        raise ModelAssetError(f"{path}: {field} = {value}: a model's sizes and counts are at least 1; not a file graspkit wrote")


def build_model_of(path: Path, factory):
    """``factory()``, the model a file's config describes; an unknown or malformed config field is a
    ``ModelAssetError`` naming the file."""
    from graspkit.errors import GraspkitError

    try:
        return factory()
    except (TypeError, KeyError, ValueError, AttributeError, RuntimeError, GraspkitError) as exc:  # RuntimeError: torch's shapes
        raise ModelAssetError(f"{path}: its config does not describe a model this graspkit builds ({type(exc).__name__}: {exc})") from None


def fill_model(model, tensors: dict, path: Path):
    """``model`` with ``tensors`` loaded, in eval mode: every tensor of the model in the file with its shape and
    dtype, no other, all finite; anything else is refused naming the file and the tensor."""
    import torch

    want = model.state_dict()
    missing, unexpected = sorted(set(want) - set(tensors)), sorted(set(tensors) - set(want))
    if missing or unexpected:
        raise ModelAssetError(f"{path}: weights do not fit the model of its config (missing {missing[:3]}, unexpected {unexpected[:3]})")
    for k, w in want.items():
        t = tensors[k]
        if tuple(t.shape) != tuple(w.shape) or t.dtype != w.dtype:
            raise ModelAssetError(f"{path}: tensor {k} is {tuple(t.shape)} {t.dtype}, the model of its config needs {tuple(w.shape)} {w.dtype}")
        if t.is_floating_point() and not bool(torch.isfinite(t).all()):
            raise ModelAssetError(f"{path}: tensor {k} holds NaN or infinite values")
    model.load_state_dict(tensors, strict=True)
    model.eval()
    return model
