from __future__ import annotations

import numpy as np
import pytest

from graspkit.grasp.synth.objects import MAX_MINOR_EXTENT_M, PROCEDURAL_KINDS, SIZE_RANGE_M, build_object, recipe_id, training_recipes


def test_recipes_are_reproducible_and_mixed():
    a, b = training_recipes(60, seed=3), training_recipes(60, seed=3)
    assert a == b and training_recipes(60, seed=4) != a
    kinds = {r["kind"] for r in a}
    assert "random_urdf" in kinds and set(PROCEDURAL_KINDS) <= kinds
    assert len({recipe_id(r) for r in a}) == len(a)
    assert all(SIZE_RANGE_M[0] <= r["size_m"] <= SIZE_RANGE_M[1] for r in a)
    assert len({r["index"] for r in training_recipes(2000) if r["kind"] == "random_urdf"}) == 500


@pytest.mark.parametrize("kind", ("random_urdf",) + PROCEDURAL_KINDS)
def test_every_kind_builds_a_closed_graspable_mesh(kind):
    recipe = {"kind": kind, "size_m": 0.12, "seed": 7, **({"index": 42} if kind == "random_urdf" else {})}
    m = build_object(recipe)
    assert m.is_watertight and m.volume > 0
    # largest extent size_m, unless the thinnest side would pass what a hand spans
    assert m.extents.max() == pytest.approx(0.12, rel=1e-6) or m.extents.min() == pytest.approx(MAX_MINOR_EXTENT_M, rel=1e-6)
    assert m.extents.min() <= MAX_MINOR_EXTENT_M * (1 + 1e-6)
    assert np.allclose(m.bounds.mean(axis=0), 0, atol=1e-9)
    again = build_object(recipe)
    assert np.array_equal(m.vertices, again.vertices)  # rebuilt exactly from the recipe


def test_random_urdf_bodies_become_one_solid():
    """pybullet's random objects are soups of 4-6 closed primitives; inside tests by ray parity on the soup miss
    points where bodies meet. Every point inside one of the raw bodies must be inside the built object."""
    from pathlib import Path

    import pybullet_data
    import trimesh

    from graspkit.geometry.solid import Solid

    recipe = {"kind": "random_urdf", "index": 0, "size_m": 0.12, "seed": 0}
    m = build_object(recipe)
    raw = trimesh.load(Path(pybullet_data.getDataPath()) / "random_urdfs" / "000" / "000.obj", force="mesh")
    scale = m.extents.max() / raw.extents.max()
    bodies = raw.split(only_watertight=False)
    assert len(bodies) > 1
    rng = np.random.default_rng(0)
    solid = Solid(m.vertices, m.faces)
    inner = np.concatenate([trimesh.sample.volume_mesh(body, 400) for body in bodies])
    assert not Solid(raw.vertices, raw.faces).inside(inner).all()  # the raw soup: ray parity misses some (the case)
    assert solid.inside((inner - raw.bounds.mean(axis=0)) * scale).all()
    far = rng.uniform(-1, 1, (500, 3)) * 0.3
    far = far[np.abs(far).max(axis=1) > m.extents.max()]
    assert not solid.inside(far).any()


def test_mug_and_torus_have_a_hole():
    assert build_object({"kind": "mug", "size_m": 0.1, "seed": 0}).euler_number == 0
    assert build_object({"kind": "torus", "size_m": 0.1, "seed": 0}).euler_number == 0


def test_dataset_resumes_without_duplicates_or_gaps(tmp_path):
    import json

    from conftest import run_cli

    from graspkit.grasp.synth.dataset import read_shards

    out = tmp_path / "ds"
    args = ["synth-dataset", out, "--objects", "3", "--per-object", "1", "--shard-size", "2", "--iterations", "3", "--no-hold", "-q"]
    assert run_cli([*args, "--worker", "1/2"]).exit_code == 0  # the second of two side-by-side workers
    assert (out / "shard_00001.npz").exists() and not (out / "shard_00000.npz").exists()
    second = (out / "shard_00001.npz").stat().st_mtime_ns
    assert run_cli([*args, "--max-shards", "1"]).exit_code == 0  # one worker picks up the missing shard
    first = (out / "shard_00000.npz").stat().st_mtime_ns
    assert run_cli(args).exit_code == 0  # resumed: nothing left
    assert (out / "shard_00000.npz").stat().st_mtime_ns == first  # finished shards are never redone
    assert (out / "shard_00001.npz").stat().st_mtime_ns == second
    objects = [o["index"] for sh in read_shards(out) for o in json.loads(str(sh["objects"]))]
    assert sorted(objects) == [0, 1, 2]  # every object exactly once
    card = json.loads((out / "dataset_card.json").read_text())
    assert card["shards_done"] == card["shards_total"] == 2
    assert card["candidates"] + card["reject_reasons"].get("no_placement", 0) == 3  # every wanted candidate accounted for
    assert run_cli(["synth-dataset", out, "--objects", "4", "-q"]).exit_code == 2  # another configuration in the same folder
    assert run_cli([*args[:3], "5", *args[4:], "--max-shards", "0"]).exit_code == 2  # 3 objects do not fill whole shards of 2


def test_a_killed_dataset_run_resumes_without_duplicates_or_gaps(tmp_path):
    """A worker killed (SIGKILL, no cleanup) while it builds a shard; the same line run again finishes the dataset."""
    import json
    import subprocess
    import sys
    import time

    from conftest import run_cli

    from graspkit.grasp.synth.dataset import read_shards

    out = tmp_path / "ds"
    args = ["synth-dataset", str(out), "--objects", "4", "--per-object", "1", "--shard-size", "1", "--iterations", "3", "--no-hold", "-q"]
    proc = subprocess.Popen([sys.executable, "-m", "graspkit", *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while not (out / "shard_00000.npz").exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert proc.poll() is None, "the run finished before it could be killed"
        proc.kill()  # mid-run: shard 0 written, shard 1 under way
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    done = sorted(p.name for p in out.glob("shard_*.npz"))
    assert "shard_00000.npz" in done and len(done) < 4
    assert run_cli(args).exit_code == 0  # the same line resumes
    objects = [o["index"] for sh in read_shards(out) for o in json.loads(str(sh["objects"]))]
    assert sorted(objects) == [0, 1, 2, 3]  # every object exactly once
    card = json.loads((out / "dataset_card.json").read_text())
    assert card["shards_done"] == card["shards_total"] == 4 and card["objects_done"] == 4


def test_dataset_grows_by_objects(tmp_path):
    import json

    from conftest import run_cli

    from graspkit.grasp.synth.dataset import read_shards

    assert training_recipes(6, seed=0) == training_recipes(9, seed=0)[:6]  # recipes are a prefix of a longer list
    out = tmp_path / "ds"
    args = ["synth-dataset", out, "--per-object", "1", "--shard-size", "2", "--no-hold", "-q"]
    assert run_cli([*args, "--objects", "2"]).exit_code == 0
    first = (out / "shard_00000.npz").stat().st_mtime_ns
    assert run_cli([*args, "--objects", "4"]).exit_code == 0  # grown: one more shard, the first untouched
    assert (out / "shard_00000.npz").stat().st_mtime_ns == first
    assert sorted(o["index"] for sh in read_shards(out) for o in json.loads(str(sh["objects"]))) == [0, 1, 2, 3]
    assert json.loads((out / "dataset_config.json").read_text())["n_objects"] == 4
    assert run_cli([*args, "--objects", "3"]).exit_code == 2  # shrinking is another configuration


def test_a_failing_object_is_recorded_not_fatal(tmp_path, monkeypatch):
    import json

    import graspkit.grasp.synth.objects as objects
    from graspkit.errors import InputError
    from graspkit.grasp.synth.dataset import DatasetConfig, build_shard, read_shards, write_card

    real = objects.build_object

    def flaky(recipe, *a, **k):
        if recipe is objects.training_recipes(2, 0)[1] or recipe == objects.training_recipes(2, 0)[1]:
            raise InputError("recipe gave an open mesh")
        return real(recipe, *a, **k)

    monkeypatch.setattr(objects, "build_object", flaky)
    cfg = DatasetConfig(n_objects=2, candidates_per_object=1, shard_size=2, synth={"iterations": 2, "require_hold": False})
    build_shard(0, cfg, tmp_path)
    objs = json.loads(str(read_shards(tmp_path)[0]["objects"]))
    assert [o["index"] for o in objs] == [0, 1] and "error" in objs[1] and "error" not in objs[0]
    assert write_card(tmp_path, cfg)["objects_failed"] == 1
    # the benchmark's measured targets put into the card survive the card's rewrite from the shards
    card = json.loads((tmp_path / "dataset_card.json").read_text())
    card["evaluation"] = {"measured": {"hold_rate_pct[strict]": 100.0}}
    (tmp_path / "dataset_card.json").write_text(json.dumps(card))
    again = write_card(tmp_path, cfg)
    assert again["evaluation"] == {"measured": {"hold_rate_pct[strict]": 100.0}} and again["objects_failed"] == 1


def test_a_random_urdf_with_a_non_manifold_body_is_refused_by_name():
    """pybullet's random object 121 has a body that is not a closed 2-manifold: manifold3d 4.x raises on it, which
    killed a dataset worker; it must be an InputError (recorded in the shard, the batch goes on)."""
    from graspkit.errors import InputError

    with pytest.raises(InputError, match="not a closed manifold"):
        build_object({"kind": "random_urdf", "index": 121, "size_m": 0.171, "seed": 0})


def test_revalidation_keeps_exactly_the_grasps_that_hold_now(tmp_path):
    """A shard validated with an older strict hand (here: one made without the hold test and marked "pieces") is
    checked again with the current test: the grasps kept hold, the dropped ones do not, the object's counts follow,
    and a second pass changes nothing."""
    import json

    import torch
    from conftest import run_cli

    from graspkit.geometry.meshio import save_npz_atomic
    from graspkit.grasp.synth.dataset import read_shards
    from graspkit.hand import HandModel
    from graspkit.metrics.simulate import STRICT_HAND_MODEL, ObjectDecomposition, strict_test

    out = tmp_path / "ds"
    assert run_cli(["synth-dataset", out, "--objects", "1", "--per-object", "6", "--shard-size", "1", "--no-hold", "-q"]).exit_code == 0
    path = out / "shard_00000.npz"
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files if k != "strict_hand"}  # as written before the strict hand was recorded
    n_before = len(arrays["params"])
    assert n_before >= 2
    save_npz_atomic(path, arrays)
    assert run_cli(["synth-dataset", out, "--revalidate", "-q"]).exit_code == 0
    sh = read_shards(out)[0]
    assert str(sh["strict_hand"]) == STRICT_HAND_MODEL
    entry = json.loads(str(sh["objects"]))[0]
    kept = len(sh["params"])
    assert entry["accepted"] == kept and entry["revalidated"]["dropped"] == n_before - kept
    mesh = build_object(entry["recipe"])
    dec = ObjectDecomposition(np.asarray(mesh.vertices), np.asarray(mesh.faces), tmp_path / "c")
    model = HandModel(dtype=torch.float64)

    def holds(params):
        p = torch.as_tensor(params)
        with torch.no_grad():
            o = model(hand_pose=p[:, 13:58], betas=p[:, :10], global_orient=p[:, 10:13], transl=p[:, 58:61])
        return [strict_test(v.numpy(), o.faces.numpy(), dec, stop_early=True).holds for v in o.vertices]

    assert 0 < kept < n_before  # the seeded case has both kinds
    assert all(holds(sh["params"]))
    dropped = np.array([not any(np.array_equal(r, k) for k in sh["params"]) for r in arrays["params"]])
    assert dropped.sum() == n_before - kept and not any(holds(arrays["params"][dropped]))
    card = json.loads((out / "dataset_card.json").read_text())
    assert card["strict_hands"] == {STRICT_HAND_MODEL: 1} and card["validated_grasps"] == kept
    assert card["objects_with_several_types"] == int(len(set(sh["grasp_type"].tolist())) >= 2)
    mtime = path.stat().st_mtime_ns
    assert run_cli(["synth-dataset", out, "--revalidate", "-q"]).exit_code == 0 and path.stat().st_mtime_ns == mtime


def test_the_first_1100_recipes_are_data_grasps_and_the_rest_are_wide():
    import json
    from pathlib import Path

    from graspkit.grasp.synth.objects import WIDE_FROM, WIDE_KINDS, WIDE_MINOR_RANGE_M

    root = Path(__file__).resolve().parents[1]
    stored = [o for p in sorted((root / "data" / "grasps").glob("shard_*.npz"))[::9] for o in json.loads(str(np.load(p)["objects"]))]
    built = training_recipes(max(WIDE_FROM, 1 + max(o["index"] for o in stored)))  # the dataset also holds wide shards
    assert len(stored) > 50 and all(built[o["index"]] == o["recipe"] for o in stored)  # the committed dataset's, unchanged
    recipes = training_recipes(WIDE_FROM + 16)
    assert recipes[:WIDE_FROM] == training_recipes(WIDE_FROM)
    wide = recipes[WIDE_FROM:]
    assert {r["kind"] for r in wide} == set(WIDE_KINDS) and all(WIDE_MINOR_RANGE_M[0] <= r["minor_m"] <= WIDE_MINOR_RANGE_M[1] for r in wide)
    thinnest = []
    for r in wide:
        m = build_object(r)
        assert m.is_watertight and m.extents.max() <= r["size_m"] * (1 + 1e-6) and m.extents.min() <= r["minor_m"] * (1 + 1e-6)
        # as wide as the recipe asks unless the largest extent caps it
        assert m.extents.min() == pytest.approx(r["minor_m"], rel=1e-6) or m.extents.max() == pytest.approx(r["size_m"], rel=1e-6)
        thinnest.append(m.extents.min())
    # wider than any object of the first 1,100, nearly all of them (97.5 % of the first 80 wide recipes)
    assert np.mean(np.array(thinnest) > MAX_MINOR_EXTENT_M) >= 0.8 and min(thinnest) > 0.07
