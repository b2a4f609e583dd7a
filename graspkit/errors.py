"""errors
======

The one small exception hierarchy of graspkit. Every message names the file (when there is one), what was
wrong and what to do about it; the CLI maps these to a one-line error and an exit code.
"""

from __future__ import annotations


class GraspkitError(Exception):
    """Base class of every error graspkit raises on purpose."""


class MeshError(GraspkitError):
    """An input mesh could not be read or is unusable (empty, NaN, no faces, unknown format)."""


class InputError(GraspkitError):
    """An argument or input file is inconsistent (wrong shape, missing file, bad option value)."""


class SchemaError(GraspkitError):
    """A graspkit file (.npz/.json) is not of the expected schema or version."""


class ExportError(GraspkitError):
    """An output could not be written (unsupported format, existing file without --force)."""


class ModelAssetError(GraspkitError):
    """A hand model or weights file is missing, unreadable or inconsistent."""


class ResultError(GraspkitError):
    """A command ran but what it made is unusable (a render that shows nothing, no grasp that passed); nothing is
    written and the item fails with the reason."""


#: What an internal error (any exception graspkit did not raise on purpose) says after its one line: it is a bug.
BUG_REPORT = ("this is a bug in graspkit, not in your input: please report it to the graspkit maintainers with the command, "
              "the output of `graspkit doctor` and the traceback of a rerun with --verbose")


class DependencyError(GraspkitError):
    """An optional dependency is missing or fails to import."""
