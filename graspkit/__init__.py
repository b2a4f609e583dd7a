"""graspkit: grasps for rigid objects and hand-induced deformation of soft ones, offline, on a CPU.

The public API, loaded lazily: ``import graspkit`` loads neither torch, open3d nor pxr; each name imports its module
the first time it is used.

    import graspkit
    mug = graspkit.load_mesh("samples/mug.obj").require_mesh()
    grasps = graspkit.sample_grasps(mug, graspkit.SampleConfig(n=20)).grasps
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

#: Public name -> the module that defines it.
_API = {
    "load_mesh": "graspkit.geometry.meshio",
    "save_mesh": "graspkit.geometry.meshio",
    "HandModel": "graspkit.hand.model",
    "GraspSet": "graspkit.hand.params",
    "sample_grasps": "graspkit.grasp.learned.sampler",
    "SampleConfig": "graspkit.grasp.learned.config",
    "synthesize": "graspkit.grasp.synth.api",
    "SynthConfig": "graspkit.grasp.synth.config",
    "deform_object": "graspkit.deform.api",
    "DeformConfig": "graspkit.deform.api",
    "evaluate_grasps": "graspkit.metrics.evaluate",
    "EvalConfig": "graspkit.metrics.evaluate",
    "ExportScene": "graspkit.io.export",
    "export_scene": "graspkit.io.export",
    "GraspkitError": "graspkit.errors",
}

__all__ = ["__version__", *_API]


def __getattr__(name: str):
    if name in _API:
        value = getattr(importlib.import_module(_API[name]), name)
        globals()[name] = value  # once: later lookups do not come here
        return value
    raise AttributeError(f"module 'graspkit' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_API))
