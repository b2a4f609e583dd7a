"""The fuzz corpora beyond meshes, run through graspkit's commands and counted (tests/test_fuzz_readers.py).

Grasp files (``fuzz_grasps.grasp_kinds``: 60+ kinds) go through ``hand``, ``eval``, ``info`` (one batch over the folder
each), ``export --grasps`` and ``deform`` with the file as its HAND (one command per file, in-process); model files
(``model_kinds``: 20+ kinds of broken weights, made from a shipped file) through ``sample --model``, ``sample --ranker``
and ``deform --model``; output and cache paths (``PATH_PROBES``) through ``sample`` and ``eval``.

Each probe is one of: good_ok (a good control read), good_refused, either_ok (legitimate either way), clean_refusal
(a one-line reason, exit 1 or 2), wrong_success (bad input reported ok), internal_error, traceback, crash (killed by
a signal), hang (past ``HANG_S``). ``python tests/fuzz_readers.py`` writes every count to docs/results/fuzz_readers.json.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from fuzz_grasps import INFO_EITHER, SAMPLES, make_grasp_corpus  # noqa: E402

#: A command that takes longer than this over its corpus has hung, seconds.
HANG_S = 600
MUG, TOY = SAMPLES / "mug.obj", SAMPLES / "toy.obj"

#: Grasp-file readers: (mode, arguments). "batch": one run over the corpus folder; "each": one run per file, where
#: ``{file}`` stands for it.
GRASP_COMMANDS = {
    "hand": ("batch", ["hand", "{folder}", "--json", "-q"]),
    "eval": ("batch", ["eval", "{folder}", "--object", str(MUG), "--json", "-q", "--no-strict"]),
    "info": ("info", ["info", "{folder}", "--json"]),
    "export": ("each", ["export", str(MUG), "--grasps", "{file}", "-f", "glb", "--json", "-q"]),
    "deform": ("each", ["deform", str(TOY), "{file}", "--method", "arap", "--allow-no-contact", "--json", "-q"]),
}
#: Model-file readers: (the shipped file the corpus is made from, arguments with ``{file}``).
MODEL_COMMANDS = {
    "sample --model": ("dvqvae2", ["sample", str(MUG), "-n", "2", "--no-refine", "--retrieve", "0", "--model", "{file}", "--json", "-q"]),
    "sample --ranker": ("hold_ranker", ["sample", str(MUG), "-n", "2", "--retrieve", "0", "--ranker", "{file}", "--json", "-q"]),
    "deform --model": ("uformer", ["deform", str(TOY), str(SAMPLES / "hand_press.json"), "--model", "{file}", "--json", "-q"]),
}


def _classify(expect: str, ok: bool, rc: int | None, text: str, message: str = "") -> str:
    if rc is None:
        return "hang"
    if rc < 0 or rc > 128:
        return "crash"
    if "Traceback (most recent call last)" in text:
        return "traceback"
    if "internal error" in (message or text):
        return "internal_error"
    if ok:
        return {"good": "good_ok", "either": "either_ok"}.get(expect, "wrong_success")
    if expect == "good":
        return "good_refused"
    if rc in (1, 2) and (message or text).strip():
        return "clean_refusal" if expect == "bad" else "either_ok"
    return "internal_error"


def _tally(outcomes: dict[str, tuple[str, str]], seconds: float) -> dict:
    keys = ("good_ok", "good_refused", "either_ok", "clean_refusals", "wrong_successes", "internal_errors", "tracebacks", "crashes", "hangs")
    plural = {"clean_refusal": "clean_refusals", "wrong_success": "wrong_successes", "internal_error": "internal_errors",
              "traceback": "tracebacks", "crash": "crashes", "hang": "hangs"}
    counts = {k: 0 for k in keys}
    problems = []
    for name, (what, msg) in sorted(outcomes.items()):
        counts[plural.get(what, what)] += 1
        if what not in ("good_ok", "either_ok", "clean_refusal"):
            problems.append(f"{name}: {what}: {msg[-400:]}")
    return {"tried": len(outcomes), **counts, "seconds": round(seconds, 1), "problems": problems}


def _subprocess(args: list[str], env: dict | None = None, timeout: float = HANG_S) -> tuple[int | None, str, str]:
    try:
        r = subprocess.run([sys.executable, "-m", "graspkit", *args], capture_output=True, text=True, timeout=timeout,
                           env={**os.environ, **(env or {})})
    except subprocess.TimeoutExpired:
        return None, "", ""
    return r.returncode, r.stdout, r.stderr


def _in_process(args: list[str]) -> tuple[int | None, str, str]:
    """One command in this process (Typer's runner, exceptions caught): (exit code, stdout, stderr + any traceback)."""
    import traceback

    from typer.testing import CliRunner

    from graspkit.cli.main import app

    res = CliRunner().invoke(app, [str(a) for a in args], catch_exceptions=True)
    tb = ""
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        tb = "Traceback (most recent call last)\n" + "".join(traceback.format_exception(res.exception))
    return res.exit_code, res.stdout, (res.stderr if hasattr(res, "stderr") else "") + tb


def _summary_outcomes(corpus: dict[str, str], rc, out: str, err: str) -> dict[str, tuple[str, str]]:
    if rc is None:
        return {n: ("hang", "") for n in corpus}
    try:
        summary = json.loads(out[out.index("{"):])
    except ValueError:
        return {n: (_classify(e, False, rc, err), err) for n, e in corpus.items()}
    items = {Path(it["input"]).name: it for it in summary["items"]}
    outcomes = {}
    for name, expect in corpus.items():
        it = items.get(name)
        if it is None:
            outcomes[name] = ("internal_error", "dropped from the summary")
            continue
        one_line = it["message"] and "\n" not in it["message"].strip()
        what = _classify(expect, it["status"] == "ok", rc, err if "Traceback" in err else "", it["message"])
        if what == "clean_refusal" and not one_line:
            what = "internal_error"
        outcomes[name] = (what, it["message"])
    return outcomes


def _single(expect: str, rc, out: str, err: str) -> tuple[str, str]:
    """The outcome of a one-item command: its summary's item when it got to run, else its exit and message."""
    if "Traceback" in err:
        return "traceback", err
    try:
        items = json.loads(out[out.index("{"):])["items"] if rc in (0, 1) else []
    except ValueError:
        items = []
    if len(items) == 1:
        it = items[0]
        what = _classify(expect, it["status"] == "ok", rc, "", it["message"])
        if what == "clean_refusal" and "\n" in it["message"].strip():
            what = "internal_error"
        return what, it["message"]
    lines = [line for line in err.strip().splitlines() if line.strip()]
    what = _classify(expect, False, rc, err, lines[-1] if lines else "")
    if what == "clean_refusal" and len(lines) > 3:
        what = "internal_error"  # a refusal is a line, not a screen
    return what, err[-400:]


def grasp_counts(tmp: Path, command: str, seed: int = 0) -> dict:
    """Counts of the grasp-file corpus through ``command`` (a key of ``GRASP_COMMANDS``)."""
    folder = tmp / "grasps"
    corpus = make_grasp_corpus(folder, seed)
    mode, template = GRASP_COMMANDS[command]
    t0 = time.perf_counter()
    if mode == "batch":
        args = [a.replace("{folder}", str(folder)) for a in template] + ["-o", str(tmp / "out")]
        rc, out, err = _subprocess(args)
        summary = tmp / "out" / "summary.json"  # the batch's record (eval's --json prints its evaluation instead)
        outcomes = _summary_outcomes(corpus, rc, summary.read_text() if summary.is_file() and rc is not None else out, err)
    elif mode == "info":  # describes any file: a bad grasp file must not be summarised as grasps
        rc, out, err = _subprocess([a.replace("{folder}", str(folder)) for a in template])
        try:
            described = {Path(rec.get("file", "")).name: rec for rec in json.loads(out)}
        except ValueError:
            described = {}
        outcomes = {}
        for name, expect in corpus.items():
            expect = "either" if expect == "bad" and name in INFO_EITHER else expect
            said = next((line for line in err.splitlines() if line.startswith("error:") and name in line), "")
            if rc is None or rc not in (0, 1) or "Traceback" in err:
                outcomes[name] = (_classify(expect, False, rc, err), err[-300:])
            elif name in described:
                rec = described[name]
                read = rec.get("kind") == "grasps"
                outcomes[name] = (_classify(expect, read or expect == "either", 0 if read else 1, "", json.dumps(rec)[:300]), json.dumps(rec)[:300])
            elif said:
                outcomes[name] = (_classify(expect, False, 1, "", said), said)
            else:
                outcomes[name] = ("internal_error", "neither described nor refused")
    else:
        outcomes = {}
        for name, expect in corpus.items():  # the grasp file is an option: the one item is the object
            args = [a.replace("{file}", str(folder / name)) for a in template] + ["-o", str(tmp / "out" / name)]
            outcomes[name] = _single(expect, *_in_process(args))
    return _tally(outcomes, time.perf_counter() - t0)


def model_kinds(good: Path) -> dict[str, tuple[str, callable]]:
    """kind -> (expectation, writer(folder) -> path) of broken model files made from the shipped ``good`` one."""
    import torch
    from safetensors import safe_open
    from safetensors.torch import save_file

    with safe_open(str(good), "pt") as f:
        meta = dict(f.metadata())
        tensors = {k: f.get_tensor(k) for k in f.keys()}
    cfg = json.loads(meta["config"])
    first = next(k for k, v in tensors.items() if v.ndim == 2)

    def st(t=None, m=None, name="m.safetensors"):
        def w(folder: Path) -> Path:
            p = folder / name
            save_file(tensors if t is None else t, str(p), metadata=meta if m is None else m)
            return p
        return w

    def raw(data: bytes, name: str = "m.safetensors"):
        def w(folder: Path) -> Path:
            p = folder / name
            p.write_bytes(data)
            return p
        return w

    def cfg_with(edit):
        c = json.loads(json.dumps(cfg))
        edit(c)
        return {**meta, "config": json.dumps(c)}

    section = next(k for k, v in cfg.items() if isinstance(v, dict))
    width = next((k for k, v in cfg[section].items() if isinstance(v, int) and not isinstance(v, bool) and v > 1), None)
    header = json.dumps({"__metadata__": meta}).encode()
    good_bytes = good.read_bytes()

    def torch_pickle(folder: Path) -> Path:
        p = folder / "m.safetensors"
        torch.save(tensors, p)
        return p

    def a_folder(folder: Path) -> Path:
        p = folder / "m.safetensors"
        p.mkdir()
        return p

    kinds = {
        "good": ("good", st()),
        "good_renamed": ("good", st(name="my weights ü.safetensors")),
        "shape": ("bad", st({**tensors, first: torch.zeros(3, 3)})),
        "nan": ("bad", st({**tensors, first: torch.full_like(tensors[first], float("nan"))})),
        "inf": ("bad", st({**tensors, first: torch.full_like(tensors[first], float("inf"))})),
        "int8": ("bad", st({k: v.to(torch.int8) if v.is_floating_point() else v for k, v in tensors.items()})),
        "float16": ("either", st({k: v.half() if v.is_floating_point() else v for k, v in tensors.items()})),
        "missing_tensor": ("bad", st({k: v for k, v in tensors.items() if k != first})),
        "extra_tensor": ("bad", st({**tensors, "evil.weight": torch.zeros(2, 2)})),
        "no_config": ("bad", st(m={k: v for k, v in meta.items() if k != "config"})),
        "bad_config": ("bad", st(m={**meta, "config": "{nope"})),
        "list_config": ("bad", st(m={**meta, "config": "[1]"})),
        "deep_config": ("bad", st(m={**meta, "config": "[" * 100_000 + "]" * 100_000})),
        "version_text": ("bad", st(m={**meta, "format_version": "abc"})),
        "version_future": ("bad", st(m={**meta, "format_version": "999"})),
        "format_other": ("bad", st(m={**meta, "format": "graspkit.something_else"})),
        "no_metadata": ("bad", st(m={})),
        "unknown_key": ("bad", st(m=cfg_with(lambda c: c[section].update(colour="red")))),
        "huge_width": ("bad", st(m=cfg_with(lambda c: c[section].update({width: 100_000})))),
        "negative_width": ("bad", st(m=cfg_with(lambda c: c[section].update({width: -3})))),
        "card_list": ("bad", lambda folder: (st()(folder), (folder / "m.card.json").write_text("[1, 2]"))[0]),
        "card_deep": ("bad", lambda folder: (st()(folder), (folder / "m.card.json").write_text("[" * 200_000 + "]" * 200_000))[0]),
        "empty": ("bad", raw(b"")),
        "random_bytes": ("bad", raw(np.random.default_rng(0).bytes(4096))),
        "truncated": ("bad", raw(good_bytes[: len(good_bytes) // 2])),
        "header_huge": ("bad", raw((10**15).to_bytes(8, "little") + header)),
        "header_garbage": ("bad", raw(len(b"{not json}").to_bytes(8, "little") + b"{not json}")),
        "torch_pickle": ("bad", torch_pickle),
        "a_folder": ("bad", a_folder),
        "missing": ("bad", lambda folder: folder / "nothing_here.safetensors"),
    }
    if width is None:
        del kinds["huge_width"], kinds["negative_width"]
    return kinds


def model_counts(tmp: Path, command: str) -> dict:
    """Counts of the model-file corpus (made from the shipped model ``MODEL_COMMANDS[command][0]``) through it."""
    from graspkit.nn.weights import __file__ as _w

    shipped, template = MODEL_COMMANDS[command]
    good = Path(_w).resolve().parents[1] / "assets" / "models" / f"{shipped}.safetensors"
    t0 = time.perf_counter()
    outcomes = {}
    for kind, (expect, write) in model_kinds(good).items():
        folder = tmp / kind
        folder.mkdir()
        path = write(folder)
        args = [a.replace("{file}", str(path)) for a in template] + ["-o", str(tmp / "out" / kind)]
        outcomes[kind] = _single(expect, *_in_process(args))
    return _tally(outcomes, time.perf_counter() - t0)


def _a_file(tmp: Path) -> Path:
    f = tmp / "a_file"
    f.write_text("x")
    return f


#: Output and cache path probes: name -> (expectation, how to build (args, env) from a scratch folder).
PATH_PROBES = {
    "out_is_a_file": ("bad", lambda t: (["sample", str(MUG), "-n", "2", "--no-refine", "-o", str(_a_file(t))], {})),
    "out_under_a_file": ("bad", lambda t: (["sample", str(MUG), "-n", "2", "--no-refine", "-o", str(_a_file(t) / "sub")], {})),
    "out_in_proc": ("bad", lambda t: (["sample", str(MUG), "-n", "2", "--no-refine", "-o", "/proc/graspkit_out"], {})),
    "out_unicode_spaces": ("good", lambda t: (["sample", str(MUG), "-n", "2", "--no-refine", "-o", str(t / "ü out 手")], {})),
    "out_dash_name": ("good", lambda t: (["sample", str(MUG), "-n", "2", "--no-refine", "-o", str(t / "-dash")], {})),
    "cache_under_a_file": ("bad", lambda t: (["eval", str(SAMPLES / "hand_press.json"), "--object", str(TOY), "--no-strict", "-o", str(t / "o")],
                                              {"GRASPKIT_CACHE_DIR": str(_a_file(t) / "cache")})),
    "cache_in_proc": ("bad", lambda t: (["eval", str(SAMPLES / "hand_press.json"), "--object", str(TOY), "--no-strict", "-o", str(t / "o")],
                                         {"GRASPKIT_CACHE_DIR": "/proc/graspkit_cache"})),
    "eval_cache_relative": ("good", lambda t: (["eval", str(SAMPLES / "hand_press.json"), "--object", str(TOY), "--no-strict", "-o", str(t / "o")],
                                               {"GRASPKIT_CACHE_DIR": "rel_cache"})),
    "cache_empty_string": ("good", lambda t: (["sample", str(MUG), "-n", "2", "--no-refine", "-o", str(t / "o")], {"GRASPKIT_CACHE_DIR": ""})),
    "cache_relative": ("good", lambda t: (["sample", str(MUG), "-n", "2", "--no-refine", "-o", str(t / "o")], {"GRASPKIT_CACHE_DIR": "rel_cache"})),
}


def path_counts(tmp: Path) -> dict:
    t0 = time.perf_counter()
    outcomes = {}
    for name, (expect, build) in PATH_PROBES.items():
        scratch = tmp / name
        scratch.mkdir()
        args, env = build(scratch)
        cwd = os.getcwd()
        os.chdir(scratch)  # a relative cache lands in the scratch folder
        try:
            rc, out, err = _subprocess([*args, "-q"], env)
        finally:
            os.chdir(cwd)
        ok = rc == 0
        what = _classify(expect, ok, rc, err, err.strip().splitlines()[-1] if err.strip() else "")
        if what == "clean_refusal" and len([line for line in err.strip().splitlines() if line.strip()]) > 3:
            what = "internal_error"  # a refusal is a line, not a screen
        outcomes[name] = (what, err[-400:])
    return _tally(outcomes, time.perf_counter() - t0)


def main() -> None:
    import tempfile

    report = {"grasp_files": {}, "model_files": {}, "paths": {}}
    with tempfile.TemporaryDirectory() as d:
        for k, command in enumerate(GRASP_COMMANDS):
            (Path(d) / f"g{k}").mkdir()
            report["grasp_files"][command] = grasp_counts(Path(d) / f"g{k}", command)
        for k, command in enumerate(MODEL_COMMANDS):
            (Path(d) / f"m{k}").mkdir()
            report["model_files"][command] = model_counts(Path(d) / f"m{k}", command)
        (Path(d) / "p").mkdir()
        report["paths"]["sample, eval"] = path_counts(Path(d) / "p")
    out = Path(__file__).resolve().parents[1] / "docs" / "results" / "fuzz_readers.json"
    out.write_text(json.dumps(report, indent=2) + "\n")
    cols = ("tried", "good_ok", "either_ok", "clean_refusals", "wrong_successes", "internal_errors", "tracebacks", "crashes", "hangs")
    print("| corpus | command | " + " | ".join(cols) + " |")
    print("|---|---|" + "---|" * len(cols))
    for corpus, by in report.items():
        for command, c in by.items():
            print(f"| {corpus} | {command} | " + " | ".join(str(c[k]) for k in cols) + " |")


if __name__ == "__main__":
    main()
