"""Every subcommand through the CLI, and the import budget of --help."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh
from conftest import SAMPLES, run_cli

#: Modules ``--help`` must not import: the heavy libraries, and pydantic (Typer 0.29 imports it, 0.13 s of CPU, to
#: coerce an unset flag; ``LazyGroup.get_params``).
HEAVY = ("torch", "open3d", "pxr", "pybullet", "pyrender", "pydantic")


@pytest.mark.parametrize("args", [["--help"], ["voxelize", "--help"], ["contact", "--help"], ["smooth", "--help"],
                                  ["render", "--help"], ["export", "--help"], ["info", "--help"], ["doctor", "--help"],
                                  ["hand", "--help"], ["eval", "--help"], ["synth", "--help"], ["sample", "--help"], ["deform", "--help"],
                                  ["eval-deform", "--help"], ["synth-dataset", "--help"], ["train", "--help"], ["train", "grasp", "--help"]])
def test_help_imports_no_heavy_module(args):
    code = (
        "import sys\nfrom graspkit.cli.main import app\n"
        f"try:\n    app({args!r})\nexcept SystemExit:\n    pass\n"
        f"heavy = [m for m in {HEAVY!r} if m in sys.modules]\nsys.stderr.write('HEAVY=' + ','.join(heavy))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert "HEAVY=" in out.stderr
    assert out.stderr.split("HEAVY=")[-1].strip() == "", out.stderr


def test_top_help_imports_no_subcommand_module_and_lists_each_with_its_own_help():
    """``graspkit --help`` loads no subcommand module (``LazyGroup``), and its listing is each command's own help."""
    import inspect

    from graspkit.cli.main import COMMANDS, load_command

    code = ("import sys\nfrom graspkit.cli.main import app\ntry:\n    app(['--help'])\nexcept SystemExit:\n    pass\n"
            "sys.stderr.write('MODS=' + ','.join(m for m in sys.modules if m.startswith('graspkit.cli.') and m not in "
            "('graspkit.cli.main', 'graspkit.cli._signals', 'graspkit.cli._groups')))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.stderr.split("MODS=")[-1].strip() == "", out.stderr
    for name, (_, line) in COMMANDS.items():
        cmd = load_command(name)
        assert cmd.name == name
        assert inspect.cleandoc(cmd.help or "").split("\n")[0] == line, name


def test_version():
    res = run_cli(["--version"])
    assert res.exit_code == 0 and "graspkit" in res.stdout


def test_pipeline_on_samples(tmp_path):
    out = tmp_path / "out"
    toy, hand = SAMPLES / "toy.obj", SAMPLES / "hand.ply"
    assert run_cli(["voxelize", toy, "-o", out, "-q"]).exit_code == 0
    res = run_cli(["contact", out / "toy.voxels.npz", hand, "-o", out, "-q", "--json"])
    assert res.exit_code == 0, res.stdout
    metrics = json.loads(res.stdout)["items"][0]["metrics"]
    assert metrics["n_penetrated"] > 50 and 5.0 < metrics["max_depth_mm"] < 25.0
    z = np.load(out / "toy.contact.npz")
    assert int(z["n_levels"]) == 3 and z["level1_penetrated"].any()
    ply = trimesh.load(out / "toy.contact.ply", process=False)
    assert len(ply.vertices) == len(z["level0_depth"]) and ply.visual.kind == "vertex"
    res = run_cli(["smooth", toy, "--mask", out / "toy.contact.npz", "-o", out, "-q", "--json"])
    assert res.exit_code == 0
    sm = json.loads(res.stdout)["items"][0]["metrics"]
    assert sm["n_smoothed"] > metrics["n_penetrated"] and sm["volume_after_cm3"] == pytest.approx(sm["volume_before_cm3"], rel=0.01)
    smoothed = trimesh.load(out / "toy.smooth.obj", process=False)
    original = trimesh.load(toy, process=False)
    moved = np.linalg.norm(smoothed.vertices - original.vertices, axis=1) > 1e-9
    assert moved.sum() <= sm["n_smoothed"]
    assert run_cli(["render", out / "toy.contact.ply", "--size", "64", "-o", out, "-q"]).exit_code == 0
    assert (out / "toy.contact.png").stat().st_size > 1000
    assert run_cli(["export", toy, "--hand", hand, "-f", "usda", "-f", "glb", "-o", out, "-q"]).exit_code == 0
    assert (out / "toy.usda").is_file() and (out / "toy.glb").is_file()
    for f in ("toy.voxels.npz", "toy.contact.npz", "toy.smooth.obj", "toy.contact.png", "toy.usda"):
        assert (out / (f + ".prov.json")).is_file(), f
    res = run_cli(["info", out / "toy.voxels.npz", out / "toy.contact.npz", toy, out / "toy.usda.prov.json", "--json"])
    assert res.exit_code == 0
    info = json.loads(res.stdout)
    assert info[0]["schema"] == "graspkit.voxel_hierarchy" and info[1]["method"] == "paper" and info[2]["watertight"]


def test_contact_object_to_hand(tmp_path):
    res = run_cli(["contact", SAMPLES / "toy.obj", SAMPLES / "hand.ply", "--method", "object-to-hand", "-o", tmp_path, "--json"])
    assert res.exit_code == 0
    z = np.load(tmp_path / "toy.contact.npz")
    assert str(z["method"]) == "object-to-hand" and z["level0_penetrated"].any()


def test_smooth_with_reference_moves_only_displaced_region(tmp_path):
    toy = trimesh.load(SAMPLES / "toy.obj", process=False)
    bumped = toy.copy()
    rng = np.random.default_rng(0)
    sel = np.flatnonzero(toy.vertices[:, 2] > 0.3)  # nothing that high: no region
    assert len(sel) == 0
    sel = np.argsort(toy.vertices[:, 1])[:30]  # the 30 front-most vertices
    bumped.vertices[sel] += rng.normal(scale=0.001, size=(30, 3))
    bumped.export(tmp_path / "bumped.obj")
    res = run_cli(["smooth", tmp_path / "bumped.obj", "--reference", SAMPLES / "toy.obj", "-o", tmp_path / "o", "--json"])
    assert res.exit_code == 0
    out = trimesh.load(tmp_path / "o" / "bumped.smooth.obj", process=False)
    moved = np.linalg.norm(out.vertices - bumped.vertices, axis=1) > 1e-12
    assert 30 <= moved.sum() < 400


def test_info_bad_file(tmp_path):
    p = tmp_path / "x.bin"
    p.write_bytes(b"abc")
    assert run_cli(["info", p]).exit_code == 1


def test_info_takes_folders_and_globs_and_reports_a_bad_file_beside_the_good(tmp_path):
    import shutil

    d = tmp_path / "assets"
    d.mkdir()
    shutil.copy(SAMPLES / "mug.obj", d / "mug.obj")
    (d / "bad.obj").write_bytes(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n")
    res = run_cli(["info", d, str(d / "*.obj"), "--json"])
    assert res.exit_code == 1
    described = json.loads(res.stdout[res.stdout.index("["):])
    assert [Path(r["file"]).name for r in described] == ["mug.obj"]  # found twice, described once
    assert "bad.obj" in res.stderr and "face index 0" in res.stderr and "Traceback" not in res.stderr


def test_doctor_json():
    res = run_cli(["doctor", "--json"])
    data = json.loads(res.stdout[res.stdout.index("{"):])
    assert {c["name"] for c in data["checks"]} == {"open3d", "pybullet", "usd", "render", "fem"}
    assert all(c["ok"] for c in data["checks"]), data["checks"]
    assert res.exit_code == 0


def test_hand_command_canonical_and_params(tmp_path):
    from graspkit.hand import HandModel
    from graspkit.hand.params import GraspSet

    res = run_cli(["hand", "--list"])
    assert res.exit_code == 0 and "pinch" in res.stdout.split()
    assert run_cli(["hand", "-g", "pinch", "--parts", "-o", tmp_path, "-f", "ply"]).exit_code == 0
    mesh = trimesh.load(tmp_path / "pinch.ply", process=False)
    model = HandModel()
    expected = model(hand_pose=model.canonical_pose("pinch")[None]).vertices[0].numpy()
    assert np.allclose(mesh.vertices, expected, atol=1e-6)
    assert len(np.unique(mesh.visual.vertex_colors[:, :3], axis=0)) == 6  # palm + five fingers
    assert run_cli(["hand", "-g", "pinch", "-o", tmp_path]).exit_code == 1  # exists, no --force
    # a two-grasp parameter file -> two meshes, as posed by the model
    rng = np.random.default_rng(0)
    gs = GraspSet.from_parts({"name": "graspkit-hand", "version": "1.0", "side": "right"}, rng.normal(size=(2, 45)) * 0.2,
                             transl=rng.normal(size=(2, 3)) * 0.1)
    gs.save(tmp_path / "g.json")
    assert run_cli(["hand", tmp_path / "g.json", "-o", tmp_path / "o", "-f", "obj", "-q"]).exit_code == 0
    m1 = trimesh.load(tmp_path / "o" / "g.hand_001.obj", process=False)
    p = torch.as_tensor(gs.params, dtype=torch.float32)
    ref = model(hand_pose=p[1:2, 13:58], transl=p[1:2, 58:61]).vertices[0].numpy()
    assert np.allclose(m1.vertices, ref, atol=1e-5)
    assert run_cli(["hand", "-g", "nonsense", "-o", tmp_path]).exit_code == 1


def test_eval_command_on_samples(tmp_path):
    res = run_cli(["eval", SAMPLES / "hand_press.json", SAMPLES / "hand.ply", "--object", SAMPLES / "toy.obj", "--no-strict", "-o", tmp_path,
                   "--json"])
    assert res.exit_code == 0
    summary = json.loads(res.stdout[res.stdout.index("{"):])
    assert summary["n_grasps"] == 2 and summary["contact_ratio_pct[gtta]"] == 100.0
    for k in ("penetration_volume_cm3[exact]", "penetration_volume_cm3[dvq]", "penetration_volume_cm3[gtta]", "sim_displacement_cm[gtta]",
              "quality_index[dvq-volume+gtta-sim]"):
        assert summary[k]["n"] == 2, k
    # the json grasp file and its mesh are the same hand: identical metrics
    assert summary["penetration_volume_cm3[exact]"]["std"] < 1e-3
    assert summary["diversity[params61]"] is None  # one grasp file of one grasp: fewer than 20 clusters
    rows = (tmp_path / "eval_grasps.csv").read_text().splitlines()
    assert len(rows) == 3 and "penetration_volume_cm3[exact]" in rows[0]
    assert (tmp_path / "hand_press.eval.json.prov.json").is_file()


def test_eval_times_a_sampler_command(tmp_path):
    import sys

    script = tmp_path / "sampler.py"
    script.write_text(
        "import sys, numpy as np, trimesh, torch\n"
        "from graspkit.hand import HandModel\nfrom graspkit.grasp.synth.init import initial_placements\n"
        "obj, out, n = sys.argv[1], sys.argv[2], int(sys.argv[3])\n"
        "gs = initial_placements(trimesh.load(obj), HandModel(dtype=torch.float64), n, np.random.default_rng(0))\n"
        "gs.save(out + '/grasps.json')\n"
        "open(out + '/summary.json', 'w').write('{\"n\": 3}')\n"  # not a grasp file, as graspkit commands write: left out
    )
    res = run_cli(["eval", "--sampler", f"{sys.executable} {script} {{object}} {{out}} {{n}}", "--n", "3", "--object", SAMPLES / "mug.obj",
                   "--no-strict", "--no-sim", "--protocol", "exact", "-o", tmp_path / "out", "--json"])
    assert res.exit_code == 0, res.stdout
    summary = json.loads(res.stdout[res.stdout.index("{"):])
    t = summary["time[sampler]"]
    assert t["n_grasps"] == 3 and t["batch_s"] > 0 and t["per_grasp_s"] == pytest.approx(t["batch_s"] / 3) and t["warm_up_excluded"]
    assert summary["n_grasps"] == 3
    bad = run_cli(["eval", "--sampler", "false", "--object", SAMPLES / "mug.obj", "-o", tmp_path / "bad"])
    assert bad.exit_code == 2


def test_synth_command_writes_grasps_with_metrics(tmp_path):
    from graspkit.hand.params import GraspSet

    box = trimesh.creation.box((0.05, 0.05, 0.10))
    box.export(tmp_path / "box.obj")
    res = run_cli(["synth", tmp_path / "box.obj", "-n", "2", "--iterations", "10", "--keep-failed", "--meshes", "-o", tmp_path / "out", "--json"])
    assert res.exit_code == 0, res.stdout
    gs = GraspSet.load(tmp_path / "out" / "box.grasps.json")
    assert len(gs) == 2 and "penetration_volume_cm3[exact]" in gs.metrics and "accepted" in gs.metrics
    assert (tmp_path / "out" / "box.hand_001.ply").is_file()
    prov = json.loads((tmp_path / "out" / "box.grasps.json.prov.json").read_text())
    assert prov["n_candidates"] == 2 and prov["seed"] == 0
    # the output folder holds the outputs only: the V-HACD decomposition of the hold test lives in the cache
    assert not [p.name for p in (tmp_path / "out").iterdir() if p.name.startswith(".")]
    # an open mesh with a simple hole is closed first (and says so); one whose boundary is not a simple loop (a
    # non-manifold fin on the rim) is refused with a one-line error, and the batch reports it
    s = trimesh.creation.icosphere(2, 0.025)
    trimesh.Trimesh(s.vertices, s.faces[:-4]).export(tmp_path / "open.obj")
    assert run_cli(["synth", tmp_path / "open.obj", "-n", "1", "--no-hold", "-o", tmp_path / "o2", "-q"]).exit_code == 0
    assert any("closed 1 hole" in r for r in json.loads((tmp_path / "o2" / "open.grasps.json.prov.json").read_text())["mesh_repairs"])
    a, b = s.faces[0][:2]
    fins = np.concatenate([s.faces, [[a, b, len(s.vertices)], [b, a, len(s.vertices) + 1]]])
    trimesh.Trimesh(np.concatenate([s.vertices, [[0, 0, 0.1], [0, 0.1, 0]]]), fins, process=False).export(tmp_path / "fin.obj")
    res = run_cli(["synth", tmp_path / "fin.obj", "-n", "1", "-o", tmp_path / "o3", "--json"])
    assert res.exit_code == 1 and "not watertight" in res.stdout


def test_synth_with_no_grasp_passing_fails_and_writes_no_grasp_file(tmp_path):
    # a 50 cm cube: no opposed placement fits the hand, so no candidate passes; an empty grasp file used to be written
    # and the item reported ok
    trimesh.creation.box((0.5, 0.5, 0.5)).export(tmp_path / "big.obj")
    res = run_cli(["synth", tmp_path / "big.obj", "-n", "2", "-o", tmp_path / "out", "--json"])
    assert res.exit_code == 1
    item = json.loads((tmp_path / "out" / "summary.json").read_text())["items"][0]
    assert item["status"] == "failed" and "no grasp passed in 1 round of -n 2" in item["message"] and "no_placement 2" in item["message"]
    assert not (tmp_path / "out" / "big.grasps.json").exists()


def test_an_error_outside_a_batch_is_one_line_and_an_internal_one_says_it_is_a_bug(monkeypatch, capsys):
    import graspkit.cli.main as cli_main
    from graspkit.errors import InputError

    def broken():
        raise ZeroDivisionError("division by zero")

    def refused():
        raise InputError("x.npz: not a grasp file; pass one written by graspkit sample")

    for app, want in ((broken, "internal error ZeroDivisionError: division by zero (this is a bug in graspkit"), (refused, "x.npz: not a grasp")):
        monkeypatch.setattr(cli_main, "app", app)
        with pytest.raises(SystemExit) as exc:
            cli_main.run()
        err = capsys.readouterr().err
        assert exc.value.code == 1 and want in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_synth_want_makes_rounds_until_enough_are_validated(tmp_path):
    from graspkit.hand.params import GraspSet

    trimesh.creation.box((0.03, 0.05, 0.09)).export(tmp_path / "box.obj")
    res = run_cli(["synth", tmp_path / "box.obj", "-n", "3", "--want", "4", "--max-rounds", "5", "--no-hold", "--seed", "5", "-o", tmp_path / "out", "-q"])
    assert res.exit_code == 0, res.stdout
    gs = GraspSet.load(tmp_path / "out" / "box.grasps.json")
    prov = json.loads((tmp_path / "out" / "box.grasps.json.prov.json").read_text())
    assert len(gs) == 4 == prov["n_accepted"] and (gs.metrics["accepted"] == 1).all()
    assert prov["rounds"] >= 2 and prov["n_candidates"] == 3 * prov["rounds"]  # one round of 3 cannot validate 4


def test_sample_close_writes_n_validated_grasps(tmp_path):
    from graspkit.hand.params import GraspSet

    trimesh.creation.box((0.03, 0.05, 0.09)).export(tmp_path / "box.obj")
    res = run_cli(["sample", tmp_path / "box.obj", "-n", "3", "--method", "close", "--batch", "2", "--no-hold", "--seed", "5", "--meshes",
                   "-o", tmp_path / "out", "-q"])
    assert res.exit_code == 0, res.stdout
    gs = GraspSet.load(tmp_path / "out" / "box.grasps.json")
    assert len(gs) == 3 and (gs.metrics["accepted"] == 1).all() and (gs.metrics["penetration_depth_cm[exact]"] <= 0.3).all()
    assert (tmp_path / "out" / "box.hand_002.ply").is_file()
    assert run_cli(["sample", tmp_path / "box.obj", "--method", "magic", "-o", tmp_path / "o2", "-q"]).exit_code == 2


def test_eval_deform_command(tmp_path):
    res = run_cli(["deform", SAMPLES / "toy.obj", SAMPLES / "hand.ply", "--method", "arap", "-o", tmp_path, "-q"])
    assert res.exit_code == 0
    res = run_cli(["eval-deform", tmp_path / "toy.deformed.obj", SAMPLES / "toy.obj", "--rest", SAMPLES / "toy.obj", "--hand", SAMPLES / "hand.ply",
                   "--json", "-o", tmp_path / "t.json"])
    assert res.exit_code == 0
    rows = json.loads(res.stdout[res.stdout.index("{"):])
    arap, rest = rows[str(tmp_path / "toy.deformed.obj")], rows[str(SAMPLES / "toy.obj")]
    assert arap["contact_distance_mm"] < rest["contact_distance_mm"] and rest["chamfer_noncontact_mm"] == 0.0


def test_train_grasp_writes_weights_and_a_card(tmp_path, monkeypatch):
    monkeypatch.setenv("GRASPKIT_CACHE_DIR", str(tmp_path / "cache"))
    data = Path(__file__).resolve().parents[1] / "data" / "grasps"
    res = run_cli(["train", "grasp", "--model", "cvae", "--data", data, "--max-objects", "4", "--epochs", "1", "--batch", "16", "--workers", "1",
                   "-o", tmp_path / "run", "-q"])
    assert res.exit_code == 0, res.stdout
    card = json.loads((tmp_path / "run" / "model.card.json").read_text())
    assert card["model"] == "cvae" and card["epochs"] == 1 and card["seed"] == 0 and len(card["data"]["sha256"]) == 64
    assert card["command"].startswith("graspkit train grasp --model cvae")
    assert (tmp_path / "run" / "log.csv").is_file() and (tmp_path / "run" / "checkpoint.pt").is_file()
    assert run_cli(["train", "grasp", "--model", "nope", "-o", tmp_path / "x"]).exit_code == 2


def test_top_help_groups_every_command_in_one_panel():
    from graspkit.cli.main import COMMANDS, PANELS

    listed = [name for names in PANELS.values() for name in names]
    assert sorted(listed) == sorted(COMMANDS) and len(set(listed)) == len(listed)
    env = {**os.environ, "COLUMNS": "100", "TERMINAL_WIDTH": "100"}
    out = subprocess.run([sys.executable, "-m", "graspkit", "--help"], capture_output=True, text=True, env=env, timeout=60).stdout
    positions = [out.index(f"─ {panel} ") for panel in PANELS]
    assert positions == sorted(positions)  # in the order of PANELS


def test_sample_help_is_short_and_holds_no_benchmark_figures():
    env = {**os.environ, "COLUMNS": "80", "TERMINAL_WIDTH": "80"}
    out = subprocess.run([sys.executable, "-m", "graspkit", "sample", "--help"], capture_output=True, text=True, env=env, timeout=60).stdout
    assert "--retrieve" in out and "dvqvae2|dvqvae|cvae|close" in out and "|optimize>" in out  # the choices of an Enum
    assert len(out.splitlines()) <= 80, len(out.splitlines())
    for figure in ("YCB", "held", "cm³ against", " % against", "held-out"):
        assert figure not in out, figure


def test_a_bad_grasp_file_fails_its_item_alone(tmp_path):
    """hand over a folder of one good grasp file and files that are no grasp records (a list, null, grasps as a dict,
    deep nesting, NaN, 1e300): the good one is posed, each bad one fails with its one line, summary.json is written."""
    from graspkit.hand.params import GraspSet

    src = tmp_path / "in"
    src.mkdir()
    GraspSet(np.zeros((1, 61)), {"name": "graspkit-hand", "version": "1", "side": "right"}).save(src / "good.json")
    rec = json.loads((src / "good.json").read_text())
    bad = {"list.json": "[1, 2, 3]", "null.json": "null", "dict.json": json.dumps({**rec, "grasps": {"params": [0] * 61}}),
           "deep.json": "[" * 100_000 + "]" * 100_000, "nan.json": json.dumps(rec).replace("0.0", "NaN", 1),
           "far.json": json.dumps({**rec, "grasps": [{"params": [0.0] * 58 + [1e300, 0.0, 0.0]}]})}
    for name, text in bad.items():
        (src / name).write_text(text)
    res = run_cli(["hand", src, "-o", tmp_path / "out", "--json", "-q"])
    assert res.exit_code == 1
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    status = {Path(it["input"]).name: it for it in summary["items"]}
    assert status["good.json"]["status"] == "ok" and (tmp_path / "out" / "good.hand.ply").is_file()
    for name in bad:
        assert status[name]["status"] == "failed" and "internal error" not in status[name]["message"], status[name]


def test_output_and_cache_folders_that_cannot_be_used_are_user_errors(tmp_path, monkeypatch):
    """-o naming a file, an -o that cannot be made, and a cache under a file: one line each, not an internal error."""
    from typer.testing import CliRunner

    from graspkit.cli.main import app

    a_file = tmp_path / "file.txt"
    a_file.write_text("x")
    runner = CliRunner()
    for out in (a_file, a_file / "below"):
        res = runner.invoke(app, ["voxelize", str(SAMPLES / "mug.obj"), "-o", str(out), "-q"])
        assert res.exit_code == 2 and "internal error" not in res.output, res.output
        assert str(out) in res.output
    from graspkit.cache import cache_dir
    from graspkit.errors import InputError

    monkeypatch.setenv("GRASPKIT_CACHE_DIR", str(a_file / "cache"))
    with pytest.raises(InputError, match="GRASPKIT_CACHE_DIR"):
        cache_dir("vhacd")


def test_a_long_run_lists_its_failures_not_every_item(tmp_path, monkeypatch):
    import io

    from rich.console import Console

    import graspkit.cli._summary as summary
    from graspkit.run.inputs import ItemResult

    buf = io.StringIO()
    monkeypatch.setattr(summary, "err_console", Console(file=buf, width=120))
    results = [ItemResult(f"a{i:03d}.obj", "failed" if i % 25 == 0 else "ok") for i in range(100)]
    summary.print_summary("x", results, {"counts": {"ok": 96, "failed": 4, "skipped": 0}, "wall_time_s": 1.0, "out_dir": str(tmp_path)})
    text = buf.getvalue()
    assert "a025.obj" in text and "a001.obj" not in text and "100 items" in text


@pytest.mark.parametrize("method", ["uformer", "graph"])
def test_deform_without_contact_fails_the_item_or_writes_the_rest_mesh(tmp_path, method):
    """A hand 5 m away fails its item with the reason (or, with --allow-no-contact, writes the object unchanged and
    says so); a hand wholly inside the object is refused."""
    hand = trimesh.load(SAMPLES / "hand.ply", process=False)
    far = tmp_path / "far.ply"
    trimesh.Trimesh(np.asarray(hand.vertices) + [5.0, 0.0, 0.0], hand.faces, process=False).export(far)
    res = run_cli(["deform", SAMPLES / "toy.obj", far, "--method", method, "-o", tmp_path / "a", "--json", "-q"])
    assert res.exit_code == 1
    item = json.loads((tmp_path / "a" / "summary.json").read_text())["items"][0]
    assert item["status"] == "failed" and "does not press into it" in item["message"] and not (tmp_path / "a" / "toy.deformed.obj").exists()
    res = run_cli(["deform", SAMPLES / "toy.obj", far, "--method", method, "--allow-no-contact", "-o", tmp_path / "b", "-q"])
    assert res.exit_code == 0
    rest, out = trimesh.load(SAMPLES / "toy.obj", process=False), trimesh.load(tmp_path / "b" / "toy.deformed.obj", process=False)
    np.testing.assert_allclose(out.vertices, rest.vertices, atol=1e-9)
    inside = tmp_path / "inside.ply"
    centre = trimesh.load(SAMPLES / "toy.obj").centroid
    trimesh.creation.icosphere(2, 0.01).apply_translation(centre).export(inside)
    res = run_cli(["deform", SAMPLES / "toy.obj", inside, "--method", method, "-o", tmp_path / "c", "--json", "-q"])
    item = json.loads((tmp_path / "c" / "summary.json").read_text())["items"][0]
    assert item["status"] == "failed" and "wholly inside" in item["message"]


def test_a_millimetre_mesh_is_sampled_in_metres_and_the_outputs_say_so(tmp_path):
    import trimesh

    from graspkit.hand.params import GraspSet

    m = trimesh.load(SAMPLES / "mug.obj")
    m.apply_scale(1000.0)
    m.export(tmp_path / "mug_mm.obj")
    res = run_cli(["sample", tmp_path / "mug_mm.obj", "-n", "2", "--no-refine", "-o", tmp_path / "out", "-q"])
    assert res.exit_code == 0
    g = GraspSet.load(tmp_path / "out" / "mug_mm.grasps.json")
    assert g.source == {"file": "mug_mm.obj", "units": "mm", "scale_to_m": 0.001}
    assert abs(g.part("transl")).max() < 0.5  # metres, not millimetres
    side = json.loads((tmp_path / "out" / "mug_mm.grasps.json.prov.json").read_text())
    assert side["input_units"] == [g.source]


def test_eval_warns_when_the_object_is_not_the_one_the_grasps_were_made_for(tmp_path):
    import subprocess
    import sys

    run_cli(["sample", SAMPLES / "mug.obj", "-n", "2", "--no-refine", "-o", tmp_path / "s", "-q"])

    def evaluate(obj, out):
        return subprocess.run([sys.executable, "-m", "graspkit", "eval", str(tmp_path / "s" / "mug.grasps.json"), "--object", str(obj), "--no-strict",
                               "-o", str(tmp_path / out), "-q"], capture_output=True, text=True, timeout=300)

    other = evaluate(SAMPLES / "toy.obj", "e")
    assert other.returncode == 0 and "made for mug.obj" in " ".join(other.stderr.split())
    item = json.loads((tmp_path / "e" / "summary.json").read_text())["items"][0]
    assert item["metrics"]["made_for"] == "mug.obj"
    same = evaluate(SAMPLES / "mug.obj", "e2")
    assert same.returncode == 0 and "made for" not in same.stderr
