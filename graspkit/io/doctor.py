"""doctor
======

What works in this installation: versions of graspkit and its dependencies, which optional parts import and run
(open3d, pybullet, USD, the headless renderer), and where hand assets are looked for.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import os
import platform
from dataclasses import dataclass

from graspkit import __version__

#: Distributions reported by version.
PACKAGES = ("numpy", "scipy", "torch", "trimesh", "open3d", "manifold3d", "usd-core", "pybullet", "pyrender", "PyOpenGL", "libigl", "pyamg",
            "tetgen", "typer", "rich")

#: Environment variable naming the folder that holds a user's own MANO_RIGHT.pkl / MANO_LEFT.pkl.
MANO_DIR_ENV = "GRASPKIT_MANO_DIR"


@dataclass
class Check:
    """One capability: name, whether it works, and a detail (a version, or why not)."""

    name: str
    ok: bool
    detail: str


def _version(dist: str) -> str | None:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


def _try(name: str, fn) -> Check:
    try:
        return Check(name, True, fn() or "ok")
    except Exception as exc:  # noqa: BLE001 - the doctor reports any failure of an optional part, whatever its type
        return Check(name, False, f"{type(exc).__name__}: {exc}")


def _open3d() -> str:
    from graspkit._deps import import_open3d

    o3d = import_open3d()
    scene = o3d.t.geometry.RaycastingScene()
    del scene
    return f"open3d {o3d.__version__}, RaycastingScene ok"


def _pybullet() -> str:
    from graspkit.metrics.simulate import _pybullet as quiet_import

    pb = quiet_import()

    cid = pb.connect(pb.DIRECT)
    pb.disconnect(cid)
    return "DIRECT mode ok"


def _usd() -> str:
    from graspkit._deps import import_pxr

    import_pxr()
    from pxr import Usd

    Usd.Stage.CreateInMemory()
    return "in-memory stage ok"


def _render() -> str:
    import trimesh

    from graspkit.io.render import RenderConfig, render_views

    img = render_views([trimesh.creation.box((0.1, 0.1, 0.1))], RenderConfig(size=32, azimuths=(30.0,)))
    if not (img < 250).any():
        raise RuntimeError("rendered an empty image")
    return f"pyrender via {os.environ.get('PYOPENGL_PLATFORM', '?')}, {img.shape[1]}x{img.shape[0]} ok"


def _fem() -> str:
    import trimesh

    from graspkit.deform.fem import FemConfig, NeoHookeanSolver
    from graspkit.deform.tetmesh import tetrahedralize

    ball = trimesh.creation.icosphere(1, radius=0.02)
    tm = tetrahedralize(ball.vertices, ball.faces, use_cache=False)
    top = int(ball.vertices[:, 2].argmax())
    res = NeoHookeanSolver(tm, FemConfig()).press([top], ball.vertices[[top]] - [0, 0, 0.002])
    if not res.min_j > 0:
        raise RuntimeError("an element inverted")
    return f"TetGen {len(tm.tets)} tets, Neo-Hookean press in {res.newton_steps} Newton steps (deform --method fem)"


def threads_per_run() -> str:
    """What a batch run on this machine would use (``graspkit.run.threads``): the cores, and each worker's threads
    for a few ``--jobs``."""
    from graspkit.run.threads import available_cores, thread_share

    cores = available_cores()
    jobs = sorted({1, 2, max(1, cores // 2), cores})
    return f"{cores} cores; --jobs " + ", ".join(f"{j}: {thread_share(j)} thread{'s' if thread_share(j) > 1 else ''} a worker" for j in jobs)


def run_checks() -> tuple[dict, list[Check]]:
    """Return (facts, checks): facts are versions and paths; checks try each optional part for real."""
    facts = {
        "graspkit": __version__,
        "python": platform.python_version(),
        "platform": platform.platform(),
        **{p: _version(p) or "not installed" for p in PACKAGES},
        MANO_DIR_ENV: os.environ.get(MANO_DIR_ENV, "(unset: pass --hand mano:PATH to use your own MANO_RIGHT.pkl)"),
        "threads": threads_per_run(),
    }
    checks = [_try("open3d", _open3d), _try("pybullet", _pybullet), _try("usd", _usd), _try("render", _render), _try("fem", _fem)]
    return facts, checks
