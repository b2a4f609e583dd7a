"""The fuzz corpora beyond meshes (tests/fuzz_readers.py): grasp files through every command that reads them
(``hand``, ``eval``, ``info``, ``export --grasps``, ``deform`` with a grasp file), model files through ``sample
--model`` and ``deform --model``, and output and cache paths. Every probe is counted as a clean refusal, a wrong
success, an internal error, a traceback, a crash or a hang; the last five must be 0, every good control must be
read. ``python tests/fuzz_readers.py`` writes the counts to ``docs/results/fuzz_readers.json``."""

from __future__ import annotations

import pytest
from fuzz_readers import GRASP_COMMANDS, MODEL_COMMANDS, PATH_PROBES, grasp_counts, model_counts, path_counts


def _clean(counts: dict) -> None:
    bad = {k: counts[k] for k in ("wrong_successes", "internal_errors", "tracebacks", "crashes", "hangs", "good_refused")}
    assert not any(bad.values()), (bad, counts["problems"][:5])
    assert counts["tried"] == counts["clean_refusals"] + counts["good_ok"] + counts["either_ok"]


@pytest.mark.parametrize("command", list(GRASP_COMMANDS))
def test_grasp_file_corpus(tmp_path, command):
    counts = grasp_counts(tmp_path, command)
    assert counts["tried"] >= 40
    _clean(counts)


@pytest.mark.parametrize("command", list(MODEL_COMMANDS))
def test_model_file_corpus(tmp_path, command):
    counts = model_counts(tmp_path, command)
    assert counts["tried"] >= 20
    _clean(counts)


def test_output_and_cache_paths(tmp_path):
    counts = path_counts(tmp_path)
    assert counts["tried"] == len(PATH_PROBES)
    _clean(counts)
