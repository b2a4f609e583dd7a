"""_deps
=====

Imports of the heavy optional dependencies, in one place, with error messages that say what to install.
"""

from __future__ import annotations

import ctypes
import importlib
import logging
import os
from types import ModuleType

from graspkit.errors import DependencyError

log = logging.getLogger(__name__)


def _preload_libusb() -> None:
    """Load libusb with RTLD_GLOBAL so open3d's extension finds it on systems without a system libusb.

    open3d's wheel links against ``libusb-1.0.so.0``; the PyPI package ``libusb-package`` ships one.
    """
    try:
        ctypes.CDLL("libusb-1.0.so.0", mode=ctypes.RTLD_GLOBAL)
        return
    except OSError:
        pass
    try:
        import libusb_package
    except ImportError:
        return
    path = libusb_package.get_library_path()
    if path is not None:
        ctypes.CDLL(os.fspath(path), mode=ctypes.RTLD_GLOBAL)


def import_open3d() -> ModuleType:
    """Return the ``open3d`` module, loading libusb first when needed."""
    _preload_libusb()
    try:
        return importlib.import_module("open3d")
    except ImportError as exc:  # ImportError covers a missing package and a missing shared library
        raise DependencyError(
            f"open3d failed to import ({exc}); install it with `pip install open3d libusb-package`"
        ) from exc


def import_pxr() -> ModuleType:
    """Return the ``pxr`` package of usd-core (Usd, UsdGeom, Gf, Vt, Sdf are importable from it)."""
    try:
        import pxr
        from pxr import Gf, Sdf, Usd, UsdGeom, Vt  # noqa: F401  (fail here, not later)
    except ImportError as exc:
        raise DependencyError(f"USD support needs usd-core ({exc}); install it with `pip install usd-core`") from exc
    return pxr


def import_pyrender() -> ModuleType:
    """Return ``pyrender`` set up for headless OSMesa rendering unless PYOPENGL_PLATFORM is already set."""
    os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
    try:
        return importlib.import_module("pyrender")
    except ImportError as exc:
        raise DependencyError(
            f"rendering needs pyrender and PyOpenGL>=3.1.7 with OSMesa ({exc}); "
            "install `pip install pyrender 'PyOpenGL>=3.1.7'` and the system package libosmesa6"
        ) from exc
