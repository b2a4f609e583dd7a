"""The fuzz corpus (tests/fuzz_corpus.py: 39 kinds of malformed, hostile and good mesh files) through the batch
commands: no traceback, no signal, no hang, no garbage reported ok, every good control processed.

The default run uses one variant of each kind; ``pytest -m slow tests/test_fuzz.py`` runs the whole corpus (six
variants of each kind, 234 files)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import SAMPLES
from fuzz_corpus import make_corpus

#: (command, its arguments after the corpus folder): the batch commands that read meshes.
COMMANDS = {
    "voxelize": [],
    "contact": [str(SAMPLES / "hand.ply")],
    "smooth": [],
    "render": [],
    "deform": [str(SAMPLES / "hand.ply"), "--method", "arap", "--allow-no-contact"],  # the corpus tests reading; the hand touches few files
    "sample": ["-n", "2", "--no-refine"],
}
#: A command over the corpus that takes longer than this has hung, seconds.
HANG_S = 600


def _run(args: list[str], timeout: float = HANG_S) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "graspkit", *args], capture_output=True, text=True, timeout=timeout)


def _check(corpus: dict[str, str], folder, tmp_path, command: str) -> None:
    res = _run([command, str(folder), *COMMANDS[command], "-o", str(tmp_path / command), "--json", "-q"])
    assert res.returncode in (0, 1), (command, res.returncode, res.stderr[-2000:])  # no signal, no crash
    assert "Traceback" not in res.stderr and "internal error" not in res.stderr, (command, res.stderr[-3000:])
    summary = json.loads(res.stdout)
    status = {p.split("/")[-1]: it["status"] for it in summary["items"] for p in [it["input"]]}
    assert set(status) == set(corpus), (command, set(corpus) ^ set(status))  # every file answered, none dropped
    wrong_ok = sorted(n for n, e in corpus.items() if e == "bad" and status[n] == "ok")
    missed = sorted(n for n, e in corpus.items() if e == "good" and status[n] != "ok")
    assert not wrong_ok, (command, "garbage reported ok", wrong_ok)
    assert not missed, (command, "good files not processed", missed, [it["message"] for it in summary["items"] if it["input"].split("/")[-1] in missed][:3])
    for it in summary["items"]:
        if it["status"] == "failed":
            assert it["message"] and "\n" not in it["message"].strip(), (command, it)  # a one-line reason


@pytest.fixture(scope="module")
def small_corpus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz")
    return make_corpus(folder, seed=0, copies=1), folder


@pytest.mark.parametrize("command", list(COMMANDS))
def test_fuzz_corpus_one_of_each_kind(small_corpus, tmp_path, command):
    corpus, folder = small_corpus
    _check(corpus, folder, tmp_path, command)


def test_fuzz_info_answers_every_file(small_corpus):
    corpus, folder = small_corpus
    res = _run(["info", str(folder), "--json"], timeout=300)
    assert res.returncode in (0, 1) and "Traceback" not in res.stderr, res.stderr[-3000:]
    described = {r.get("path", r.get("file", "")).split("/")[-1] for r in json.loads(res.stdout)}
    errors = [line for line in res.stderr.splitlines() if line.startswith("error:")]
    for name, expect in corpus.items():
        if expect == "good":
            assert name in described, name
    assert len(described) + len(errors) >= len(corpus)  # every file described or refused in one line


@pytest.mark.slow
@pytest.mark.parametrize("command", list(COMMANDS))
def test_fuzz_corpus_whole(tmp_path, command):
    folder = tmp_path / "fuzz"
    corpus = make_corpus(folder, seed=1, copies=6)
    assert len(corpus) >= 200
    _check(corpus, folder, tmp_path, command)
