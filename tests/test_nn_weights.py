"""Model files are checked before anything is built or trusted: each bad kind refused in one line naming the file
and the field (graspkit.nn.weights)."""

from __future__ import annotations

import json

import pytest
import torch

from graspkit.errors import ModelAssetError
from graspkit.grasp.learned.rank import RANKER_FORMAT, HoldRanker, RankerConfig, load_ranker
from graspkit.nn.weights import save_tensors


def _ranker_file(tmp_path, name="r.safetensors", tensors=None, config=None, card=None, meta=None):
    """A small hold-ranker weights file, with the given parts replaced (``meta``: raw metadata instead)."""
    net = HoldRanker(RankerConfig(hidden=4), 10)
    cfg = {"ranker": {**RankerConfig(hidden=4).__dict__}, "features": 10} if config is None else config
    t = {k: v.detach().clone() for k, v in net.state_dict().items()} if tensors is None else tensors
    path = save_tensors(t, cfg, tmp_path / name, card, RANKER_FORMAT)
    if meta is not None:
        from safetensors.torch import save_file

        save_file(t, str(path), metadata=meta)
    return path, t


def test_a_good_file_loads(tmp_path):
    path, _ = _ranker_file(tmp_path, card={"model": "tiny"})
    net, config, card = load_ranker(str(path))
    assert isinstance(net, HoldRanker) and config["features"] == 10 and card == {"model": "tiny"}


def _broken(tmp_path, kind):
    path, t = _ranker_file(tmp_path)
    key = next(k for k in t if k.endswith("weight"))
    good_cfg = json.dumps({"ranker": {**RankerConfig(hidden=4).__dict__}, "features": 10})
    if kind == "shape":
        return _ranker_file(tmp_path, tensors={**t, key: torch.zeros(3, 3)})[0], "needs"
    if kind == "nan":
        return _ranker_file(tmp_path, tensors={**t, key: torch.full_like(t[key], float("nan"))})[0], "NaN"
    if kind == "int8":
        return _ranker_file(tmp_path, tensors={k: v.to(torch.int8) if v.is_floating_point() else v for k, v in t.items()})[0], "torch.int8"
    if kind == "missing":
        return _ranker_file(tmp_path, tensors={k: v for k, v in t.items() if k != key})[0], "missing"
    if kind == "no_config":
        return _ranker_file(tmp_path, meta={"format": RANKER_FORMAT, "format_version": "1"})[0], "no 'config'"
    if kind == "bad_config":
        return _ranker_file(tmp_path, meta={"format": RANKER_FORMAT, "format_version": "1", "config": "{nope"})[0], "not readable JSON"
    if kind == "list_config":
        return _ranker_file(tmp_path, meta={"format": RANKER_FORMAT, "format_version": "1", "config": "[1]"})[0], "must be a JSON object"
    if kind == "version":
        return _ranker_file(tmp_path, meta={"format": RANKER_FORMAT, "format_version": "abc", "config": good_cfg})[0], "format_version 'abc'"
    if kind == "unknown_key":
        return _ranker_file(tmp_path, config={"ranker": {"hidden": 4, "colour": "red"}, "features": 10})[0], "does not describe a model"
    if kind == "huge":
        return _ranker_file(tmp_path, config={"ranker": {"hidden": 100_000}, "features": 10})[0], "config.ranker.hidden = 100000"
    if kind == "card_list":
        return _ranker_file(tmp_path, card=[1, 2])[0], "must be a JSON object"
    if kind == "card_deep":
        p, _ = _ranker_file(tmp_path)
        p.with_name("r.card.json").write_text("[" * 200_000 + "]" * 200_000)
        return p, "nested too deep"
    if kind == "format":
        return _ranker_file(tmp_path, meta={"format": "graspkit.grasp_sampler", "format_version": "1", "config": good_cfg})[0], "not a graspkit hold ranker"
    if kind == "not_safetensors":
        p = tmp_path / "junk.safetensors"
        p.write_bytes(b"\x00" * 64)
        return p, "not a readable safetensors file"
    raise AssertionError(kind)


KINDS = ["shape", "nan", "int8", "missing", "no_config", "bad_config", "list_config", "version", "unknown_key", "huge", "card_list",
         "card_deep", "format", "not_safetensors"]


@pytest.mark.parametrize("kind", KINDS)
def test_a_bad_model_file_is_refused_in_one_line(tmp_path, kind):
    path, says = _broken(tmp_path, kind)
    with pytest.raises(ModelAssetError, match=None) as exc:
        load_ranker(str(path))
    message = str(exc.value)
    assert says in message and "\n" not in message, message
    assert str(path.name).split(".")[0] in message


def test_a_huge_config_is_refused_before_anything_is_built(tmp_path, monkeypatch):
    import graspkit.grasp.learned.rank as rank

    built = []
    monkeypatch.setattr(rank, "HoldRanker", lambda *a, **k: built.append(1))
    path, _ = _broken(tmp_path, "huge")
    with pytest.raises(ModelAssetError):
        load_ranker(str(path))
    assert built == []
