"""Shared fixtures: small analytic meshes, the samples folder, the shared YCB/messy assets, and a CLI runner."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import trimesh

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "samples"
SHARED = Path(os.environ.get("GRASPKIT_SHARED", ROOT.parent / "shared"))
YCB = SHARED / "objects" / "ycb"
MESSY = SHARED / "objects" / "messy"


@pytest.fixture(autouse=True)
def _seed():
    np.random.seed(0)


@pytest.fixture
def rng():
    return np.random.default_rng(0)


def box_top_at_zero(extents=(0.10, 0.10, 0.04), max_edge=0.002) -> trimesh.Trimesh:
    """A box whose top face is the plane z = 0, subdivided so no edge is longer than max_edge (metres)."""
    box = trimesh.creation.box(extents=extents)
    box.apply_translation([0, 0, -extents[2] / 2])
    v, f = trimesh.remesh.subdivide_to_size(box.vertices, box.faces, max_edge=max_edge)
    return trimesh.Trimesh(v, f, process=True)


def sphere(radius=0.02, center=(0, 0, 0), subdivisions=4) -> trimesh.Trimesh:
    s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    s.apply_translation(center)
    return s


def run_cli(args: list[str]):
    """Invoke the graspkit app in-process; returns the click Result."""
    from typer.testing import CliRunner

    from graspkit.cli.main import app

    return CliRunner().invoke(app, [str(a) for a in args], catch_exceptions=False)


def requires_shared():
    return pytest.mark.skipif(not YCB.is_dir(), reason=f"shared assets not found at {SHARED} (set GRASPKIT_SHARED)")
