"""graspkit: grasps for rigid objects and hand-induced deformation of soft ones, offline, on a CPU.

Importing this package is cheap: it loads neither torch, open3d nor pxr. Submodules import their heavy
dependencies inside the functions that need them.
"""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__"]
