"""graspkit eval: the field's grasp metrics (protocol-labelled) for grasp files or hand meshes on one object."""

from __future__ import annotations

import json
import logging
import sys
import time
from pathlib import Path
from typing import Annotated, Optional

import typer

from graspkit.cache import cache_dir
from graspkit.cli import _common as c
from graspkit.cli._batch import run_batch
from graspkit.cli._console import err_console, usage_error
from graspkit.run.inputs import BatchInput

SUFFIX = ".eval.json"
log = logging.getLogger("graspkit")


def _worker(item: BatchInput, outputs: list[Path], opts: dict) -> dict:
    import numpy as np

    from graspkit.geometry.meshio import MESH_SUFFIXES, load_mesh, write_bytes_atomic
    from graspkit.io.provenance import recorded_inputs, sha256_file, write_sidecar
    from graspkit.metrics.evaluate import EvalConfig, evaluate_hand, posed_hands, prepare_object

    t0 = time.perf_counter()
    cfg = EvalConfig(**opts["config"])
    obj_mesh = load_mesh(opts["object"], units=opts["units"]).require_mesh()
    obj = prepare_object(obj_mesh, cfg)
    params = keypoints = None
    mismatch = ""
    types: list[str] = []
    if item.path.suffix.lower() in MESH_SUFFIXES:
        hand = load_mesh(item.path, units=opts["units"]).require_mesh()
        hands = [(np.asarray(hand.vertices), np.asarray(hand.faces))]
        types = [""]
    else:
        from graspkit.hand.params import GraspSet

        gs = GraspSet.load(item.path)
        made = recorded_inputs(item.path)  # the object the grasps were sampled for, by its sha256
        if made and sha256_file(opts["object"]) not in {m["sha256"] for m in made}:
            names = ", ".join(Path(m.get("path", "?")).name for m in made)
            log.warning("%s: made for %s, evaluated on --object %s, another file; the metrics are of these grasps on that object", item.path,
                        names, opts["object"])
            mismatch = names
        hands, kp = posed_hands(gs, opts["hand"], item.path)
        params, keypoints, types = gs.params.tolist(), kp.tolist(), gs.grasp_type
    records = [evaluate_hand(v, f, obj, cfg) for v, f in hands]
    doc = {"schema": "graspkit.eval", "schema_version": 1, "source": str(item.path), "object": str(opts["object"]),
           "object_sha256": sha256_file(opts["object"]), "grasp_type": types, "records": records, "params": params, "keypoints": keypoints}
    write_bytes_atomic(outputs[0], (json.dumps(doc, indent=1, default=float) + "\n").encode())
    write_sidecar(outputs[0], [item.path, opts["object"]], config=cfg, seed=cfg.seed, wall_time_s=time.perf_counter() - t0,
                  command=opts["command"])
    return {"grasps": len(records), **({"made_for": mismatch} if mismatch else {})}


def _run_sampler(template: str, obj: str, n: int, out_dir: Path) -> tuple[list[Path], dict]:
    """Run a sampler command twice (a warm-up into a scratch folder, then the timed run into out_dir/sampled).

    The template names ``{object}`` (the object file), ``{out}`` (a folder to write grasp files into) and ``{n}``.
    Returns the grasp files it wrote (other files there, such as a graspkit command's summary.json and provenance
    sidecars, are left out) and {"batch_s", "per_grasp_s", "n_grasps", "command"}.
    """
    import shlex
    import subprocess
    import tempfile

    from graspkit.errors import SchemaError
    from graspkit.hand.params import GraspSet

    def run(folder: Path) -> float:
        folder.mkdir(parents=True, exist_ok=True)
        cmd = template.format(object=shlex.quote(str(obj)), out=shlex.quote(str(folder)), n=n)
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, shell=True, capture_output=True, text=True)
        dt = time.perf_counter() - t0
        if proc.returncode != 0:
            raise usage_error(f"sampler command failed ({proc.returncode}): {cmd}: {proc.stderr.strip()[-300:]}")
        return dt

    with tempfile.TemporaryDirectory(prefix="graspkit-warmup-") as warm:
        run(Path(warm))  # warm-up: imports, caches, JIT; excluded from the timing
    folder = out_dir / "sampled"
    dt = run(folder)
    files, n_grasps = [], 0
    for p in sorted(folder.rglob("*")):
        if p.suffix.lower() in c.GRASP_SUFFIXES and not p.name.endswith(".prov.json"):
            try:
                n_grasps += len(GraspSet.load(p))
            except SchemaError:
                continue  # JSON that is not a grasp file (summary.json)
            files.append(p)
    if n_grasps == 0:
        raise usage_error(f"the sampler wrote no grasp files into {folder}")
    return files, {"batch_s": dt, "per_grasp_s": dt / n_grasps, "n_grasps": n_grasps, "command": template, "warm_up_excluded": True}


def command(
    obj: Annotated[str, typer.Option("--object", help="The object mesh the grasps hold.", show_default=False)],
    inputs: Annotated[Optional[list[str]], typer.Argument(help="Grasp files (.json/.npz) or hand meshes: files, folders, globs.", show_default=False)] = None,
    protocols: Annotated[Optional[list[str]], typer.Option("--protocol", help="Penetration protocols: exact, dvq, gtta; repeat. Default all.")] = None,
    no_sim: Annotated[bool, typer.Option("--no-sim", help="Skip the gtta simulation.")] = False,
    no_strict: Annotated[bool, typer.Option("--no-strict", help="Skip the six-direction strict hold test.")] = False,
    hand: Annotated[str, typer.Option("--hand", help="Hand model of grasp files: 'bundled' or 'mano:PATH'.")] = "bundled",
    seed: Annotated[int, typer.Option("--seed", help="K-means seed.")] = 0,
    sampler: Annotated[Optional[str], typer.Option("--sampler", help="Shell command that writes grasp files: {object}, {out}, {n} are filled in; timed after a warm-up run, its grasps evaluated.")] = None,
    n: Annotated[int, typer.Option("--n", help="With --sampler: grasps to ask for ({n}).", min=1)] = 20,
    units: c.Units = c.UnitsChoice.auto,
    out_dir: c.OutDir = c.DEFAULT_OUT,
    force: c.Force = False,
    skip_existing: c.SkipExisting = False,
    jobs: c.Jobs = 1,
    threads: c.Threads = 0,
    executor: c.Executor = c.ExecutorChoice.local,
    address: c.Address = None,
    quiet: c.Quiet = False,
    as_json: c.AsJson = False,
) -> None:
    """Evaluate grasps on --object: OUT/NAME.eval.json per input, OUT/eval_grasps.csv and OUT/eval_summary.json for the run."""
    from graspkit.geometry.meshio import MESH_SUFFIXES
    from graspkit.metrics.penetration import PROTOCOLS

    if not Path(obj).is_file():
        raise usage_error(f"{obj}: no such object file")
    protos = tuple(protocols or PROTOCOLS)
    bad = [p for p in protos if p not in PROTOCOLS]
    if bad:
        raise usage_error(f"unknown --protocol {', '.join(bad)}; use {', '.join(PROTOCOLS)}")
    config = {"volume_protocols": protos, "simulate_gtta": not no_sim, "simulate_strict": not no_strict, "seed": seed,
              "cache_dir": str(cache_dir("vhacd"))}
    suffixes = (*c.GRASP_SUFFIXES, *MESH_SUFFIXES)
    timing = None
    inputs = list(inputs or [])
    if sampler:
        files, timing = _run_sampler(sampler, obj, n, out_dir)
        inputs += [str(p) for p in files]
    if not inputs:
        raise usage_error("give grasp files or --sampler")
    code = run_batch("eval", inputs, suffixes, lambda it: [it.output(out_dir, SUFFIX)], _worker,
                     {"object": obj, "units": units.value, "hand": hand, "config": config},
                     **c.batch_kwargs(out_dir, force, skip_existing, jobs, quiet or as_json, False, executor, address, threads=threads))
    summary = _aggregate(inputs, suffixes, out_dir, obj, seed, timing)
    if as_json:
        sys.stdout.write(json.dumps(summary, indent=2) + "\n")
    elif not quiet:
        _print(summary)
    raise typer.Exit(code)


def _aggregate(inputs, suffixes, out_dir: Path, obj: str, seed: int, timing: dict | None = None) -> dict:
    import csv

    import numpy as np

    from graspkit.geometry.meshio import atomic_path, write_bytes_atomic
    from graspkit.io.provenance import sha256_file
    from graspkit.metrics.evaluate import aggregate
    from graspkit.run.inputs import collect_inputs

    obj_hash = sha256_file(obj)
    records, rows, params, keypoints = [], [], [], []
    for item in collect_inputs(inputs, suffixes):
        p = item.output(out_dir, SUFFIX)
        if not p.is_file():
            continue
        doc = json.loads(p.read_text())
        if doc.get("object_sha256") != obj_hash:
            continue
        for i, r in enumerate(doc["records"]):
            records.append(r)
            rows.append({"source": doc["source"], "index": i, "grasp_type": (doc["grasp_type"] or [""] * len(doc["records"]))[i], **r})
        if doc["params"]:
            params += doc["params"]
            keypoints += doc["keypoints"]
    summary = {"object": obj, **aggregate(records, np.array(params) if params else None, np.array(keypoints) if keypoints else None, seed)}
    if timing:
        summary["time[sampler]"] = timing
    out_dir.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(out_dir / "eval_summary.json", (json.dumps(summary, indent=2) + "\n").encode())
    if rows:
        fields = list(dict.fromkeys(k for r in rows for k in r))
        with atomic_path(out_dir / "eval_grasps.csv") as tmp:
            with open(tmp, "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=fields)
                w.writeheader()
                w.writerows(rows)
    return summary


def _print(summary: dict) -> None:
    from rich.markup import escape
    from rich.table import Table

    t = Table(title=escape(f"graspkit eval: {summary['n_grasps']} grasps on {summary['object']}"))
    t.add_column("metric [protocol]")
    t.add_column("value", justify="right")
    for k, v in summary.items():
        if k in ("object", "n_grasps"):
            continue
        k = escape(k)  # the protocol labels are in [brackets]
        if isinstance(v, dict) and "mean" in v:
            t.add_row(k, "n/a" if v["mean"] is None else f"{v['mean']:.4g} +- {v['std']:.3g}")
        elif isinstance(v, dict):
            t.add_row(k, ", ".join(f"{a}={b:.4g}" if isinstance(b, float) else f"{a}={b}" for a, b in v.items()))
        elif v is None:
            t.add_row(k, "n/a (fewer grasps than clusters)")
        else:
            t.add_row(k, f"{v:.4g}" if isinstance(v, float) else str(v))
    err_console.print(t)
