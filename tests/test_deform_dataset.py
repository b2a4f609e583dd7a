from __future__ import annotations

import json

import numpy as np
from conftest import ROOT, run_cli

from graspkit.deform.dataset import DeformDatasetConfig, deformed_vertices, held_out, read_shards
from graspkit.deform.objects import FAMILIES, FAMILIES_2, build_soft_object, recipe_id, soft_recipes
from graspkit.geometry.solid import Solid


def test_library_1_is_the_committed_datasets_recipes():
    # data/deform stores its recipes; library 1 must keep drawing exactly them (it predates the library field)
    shards = read_shards(ROOT / "data" / "deform")
    recipes = soft_recipes(42, seed=0, library=1)
    assert len(shards) == 210
    for sh in shards[::7]:
        assert json.loads(str(sh["recipe"])) == recipes[int(sh["object_index"])]


def test_library_2_adds_families_that_mesh_and_holds_back_one_whole():
    a = soft_recipes(150, seed=0, library=2)
    assert {r["family"] for r in a if "family" in r} == set(FAMILIES_2) and len({recipe_id(r) for r in a}) == 150
    new = [next(r for r in a if r.get("family") == fam) for fam in FAMILIES_2[len(FAMILIES):]]
    for r in new:
        m = build_soft_object(r, edge_length=0.012)
        assert m.is_watertight and m.is_winding_consistent and m.volume > 0 and m.body_count == 1, r
        assert abs(m.bounds[0, 2]) < 1e-9 and 0.05 < m.extents.max() < 0.2, r
    cfg = DeformDatasetConfig(n_objects=150)
    held = set(held_out(cfg))
    seals = {i for i, r in enumerate(a) if r.get("family") == "seal"}
    assert seals <= held and len(held - seals) >= 13  # a whole family and every 11th object
    others = {a[i].get("family", "pybullet") for i in held - seals}
    assert len(others) >= 8  # from many families, not the same one every time


def test_extra_objects_grow_a_library_without_changing_its_objects_or_splits(tmp_path):
    from dataclasses import asdict, replace

    import pytest

    from graspkit.cli._batch import open_dataset_folder
    from graspkit.deform.dataset import n_shards, shard_path

    base = soft_recipes(150, seed=0, library=2)
    grown = soft_recipes(150, seed=0, library=2, extra=6)
    assert grown[:150] == base and len({recipe_id(r) for r in grown}) == 156
    # the families' turn goes on after the last procedural slot (149 is the soccer ball)
    assert [r.get("family") for r in grown[150:152]] == [FAMILIES_2[149 % len(FAMILIES_2)], FAMILIES_2[150 % len(FAMILIES_2)]]
    cfg = DeformDatasetConfig(n_objects=150, pairs_per_object=40)
    more = replace(cfg, extra_objects=6)
    assert set(held_out(more)) - set(held_out(cfg)) == {155} | {i for i in range(150, 156) if grown[i].get("family") == "seal"}
    assert n_shards(more) == n_shards(cfg) + 24
    # a folder recorded before the field existed opens with it at its default, then grows by it
    recorded = {k: v for k, v in asdict(cfg).items() if k != "extra_objects"}
    (tmp_path / "dataset_config.json").write_text(json.dumps(recorded))
    assert len(open_dataset_folder(tmp_path, cfg, n_shards(cfg), shard_path)) == 600
    todo = open_dataset_folder(tmp_path, more, n_shards(more), shard_path, growable="extra_objects")
    assert len(todo) == 624 and json.loads((tmp_path / "dataset_config.json").read_text())["extra_objects"] == 6
    import typer

    for other in (cfg, replace(more, extra_objects=7, seed=1)):  # shrinking, or growing with another change, is refused
        with pytest.raises(typer.Exit):
            open_dataset_folder(tmp_path, other, n_shards(other), shard_path, growable="extra_objects")


def test_soft_recipes_are_reproducible_closed_and_varied():
    a = soft_recipes(40, seed=0)
    assert a == soft_recipes(40, seed=0) and a != soft_recipes(40, seed=1)
    assert len({recipe_id(r) for r in a}) == 40  # 40 distinct shapes
    assert {r["family"] for r in a if r["kind"] == "soft"} == set(FAMILIES)
    assert [r["file"] for r in a if r["kind"] == "pybullet"] == ["soccerball.obj"]
    for r in a[:10] + a[-1:]:  # one of each family and the pybullet mesh
        edge = 0.006 if r["kind"] == "pybullet" else 0.012
        m = build_soft_object(r, edge_length=edge)
        assert m.is_watertight and m.is_winding_consistent and m.volume > 0, r
        assert abs(m.bounds[0, 2]) < 1e-12 and 0.05 < m.extents.max() < 0.3, r
        assert np.array_equal(m.vertices, build_soft_object(r, edge_length=edge).vertices)


def test_synth_deform_resumes_without_duplicates_and_pairs_are_physical(tmp_path, monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    out = tmp_path / "dd"
    args = ["synth-deform", out, "--objects", "2", "--per-object", "2", "--shard-size", "1", "--edge-length", "0.012", "-q"]
    assert run_cli([*args, "--worker", "1/2", "--max-shards", "1"]).exit_code == 0  # a run stopped after one shard
    assert [p.name for p in sorted(out.glob("shard_*.npz"))] == ["shard_00001.npz"]
    first = (out / "shard_00001.npz").stat().st_mtime_ns
    assert run_cli(args).exit_code == 0  # resumed by a single worker
    assert (out / "shard_00001.npz").stat().st_mtime_ns == first  # finished shards are never redone
    shards = read_shards(out, arrays=True)
    pairs = [int(p) for sh in shards for p in sh["pair"]]
    failed = [f["pair"] for sh in shards for f in json.loads(str(sh["failed"]))]
    assert sorted(pairs + failed) == [0, 1, 2, 3] and len(pairs) >= 3  # every pair exactly once
    card = json.loads((out / "dataset_card.json").read_text())
    assert card["shards_done"] == card["shards_total"] == 4 and card["pairs"] == len(pairs)
    from graspkit.hand import load_hand_model

    model = load_hand_model("bundled")
    for sh in shards:
        if not len(sh["pair"]):
            continue
        recipe = json.loads(str(sh["recipe"]))
        rest = build_soft_object(recipe, edge_length=0.012)
        assert np.array_equal(sh["rest"], rest.vertices) and np.array_equal(sh["faces"], rest.faces)
        deformed = deformed_vertices(sh)
        assert (sh["min_j"] > 0).all() and (sh["penetration_max_mm"] <= 0.5).all()
        assert ((sh["poisson"] >= 0.25) & (sh["poisson"] <= 0.45)).all()
        import torch

        p = torch.as_tensor(sh["params"], dtype=torch.float32)
        hands = model(betas=p[:, :10], global_orient=p[:, 10:13], hand_pose=p[:, 13:58], transl=p[:, 58:61])
        for k in range(len(sh["pair"])):
            hand = Solid(hands.vertices[k].numpy(), hands.faces.numpy())
            sd_rest = hand.signed_distance(rest.vertices)
            sd_def = hand.signed_distance(deformed[k])
            # the hand was sunk 3-15 mm into the rest shape, and the deformed shape makes way for it
            assert -sd_rest.min() > 0.9 * min(sh["depth_m"][k], 0.003)
            assert -sd_def.min() < 0.0006
            assert np.linalg.norm(deformed[k] - rest.vertices, axis=1).max() > 0.002
    assert run_cli(["synth-deform", out, "--objects", "3", "-q"]).exit_code == 2  # another configuration in the same folder
