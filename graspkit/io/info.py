"""info
====

A summary of any file graspkit reads or writes: meshes, graspkit ``.npz`` files (by their schema) and provenance
sidecars, as plain dictionaries the CLI prints.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from graspkit.errors import InputError, SchemaError
from graspkit.geometry.meshio import MESH_SUFFIXES, load_mesh, resolve_scale, unit_name
from graspkit.hand.params import BETAS, GLOBAL_ORIENT, LAYOUT, TRANSL, GraspSet
from graspkit.hand.params import SCHEMA as GRASP_SCHEMA


def describe_grasps(path: Path) -> dict:
    """A grasp file's summary: the count, the hand model and side, the layout, the ranges of its parameters (betas,
    the wrist's rotation angle, the translation's box in metres), the grasp types and the metrics it carries; checked
    as graspkit reads it (``GraspSet.load``)."""
    g = GraspSet.load(path)
    p = g.params
    types, counts = np.unique(np.asarray(g.grasp_type, dtype=str), return_counts=True)
    angle = np.degrees(np.linalg.norm(p[:, GLOBAL_ORIENT], axis=1))
    return {
        "file": str(path), "kind": "grasps", "schema": GRASP_SCHEMA, "grasps": len(g), "hand_model": g.hand_model,
        "layout": {k: list(v) for k, v in LAYOUT.items()},
        "betas_range": [round(float(p[:, BETAS].min()), 4), round(float(p[:, BETAS].max()), 4)],
        "wrist_rotation_deg_range": [round(float(angle.min()), 2), round(float(angle.max()), 2)],
        "transl_box_m": [[round(float(x), 4) for x in p[:, TRANSL].min(0)], [round(float(x), 4) for x in p[:, TRANSL].max(0)]],
        "grasp_types": {str(t) or "(none)": int(n) for t, n in zip(types, counts)},
        "metrics": sorted(g.metrics),
    }


def describe(path: str | os.PathLike) -> dict:
    """Summarise a file: kind, schema and arrays (npz), geometry facts (mesh), or the sidecar's record (json)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    name = path.name.lower()
    if name.endswith(".npz"):
        try:
            with np.load(path, allow_pickle=False) as z:
                grasps = "schema" in z.files and str(z["schema"]) == GRASP_SCHEMA
                arrays = {} if grasps else {k: z[k] for k in z.files}  # a grasp file's arrays are read once, checked, below
        except (OSError, ValueError) as exc:
            raise SchemaError(f"{path}: not a readable .npz file ({exc})") from exc
        if grasps:
            return describe_grasps(path)
        out = {
            "file": str(path), "kind": "npz", "schema": str(arrays.get("schema", "unknown")),
            "schema_version": int(arrays["schema_version"]) if "schema_version" in arrays else None,
            "arrays": {k: f"{tuple(v.shape)} {v.dtype}" for k, v in arrays.items() if v.ndim > 0},
        }
        if out["schema"] == "graspkit.voxel_hierarchy":
            out["object_size_m"] = float(arrays["object_size"])
            out["voxel_sizes_m"] = [float(x) for x in arrays["voxel_sizes"]]
            out["level_vertices"] = [int(arrays[f"level{i}_vertices"].shape[0]) for i in range(len(arrays["voxel_sizes"]))]
        if out["schema"] == "graspkit.contact":
            n = int(arrays["n_levels"])
            out["method"] = str(arrays["method"])
            out["penetrated_per_level"] = [int(arrays[f"level{i}_penetrated"].sum()) for i in range(n)]
            out["max_depth_mm"] = [float(arrays[f"level{i}_depth"].max(initial=0.0)) * 1000 for i in range(n)]
        return out
    if name.endswith(".json"):
        try:
            with open(path, "rb") as fh:  # a grasp file is summarised, never printed raw: its schema is on its first lines
                head = fh.read(4096)
            if f'"schema": "{GRASP_SCHEMA}"'.encode() in head:
                return describe_grasps(path)
            record = json.loads(path.read_text())
        except RecursionError:
            raise SchemaError(f"{path}: not valid JSON (nested too deep)") from None
        except (OSError, ValueError) as exc:
            raise SchemaError(f"{path}: not valid JSON ({exc})") from exc
        if isinstance(record, dict) and record.get("schema") == GRASP_SCHEMA:
            return describe_grasps(path)
        return {"file": str(path), "kind": "json", **({k: record[k] for k in list(record)[:12]} if isinstance(record, dict) else {"value": record})}
    if path.suffix.lower() in MESH_SUFFIXES:
        lm = load_mesh(path, units="m", repair=False, allow_points=True)
        out = {"file": str(path), "kind": "point cloud" if lm.is_point_cloud else "mesh", "vertices": int(len(lm.points))}
        lo, hi = lm.points.min(axis=0), lm.points.max(axis=0)
        out["extent_m"] = [round(float(x), 6) for x in hi - lo]
        scale, note = resolve_scale(float((hi - lo).max()), "auto", path)
        if note:  # what the other commands' --units auto would read it as, said here too
            out["units_auto"] = f"read as {unit_name(scale)} by --units auto: {note}"
        if lm.mesh is not None:
            m = lm.mesh
            out.update(faces=int(len(m.faces)), watertight=bool(m.is_watertight), winding_consistent=bool(m.is_winding_consistent),
                       volume_cm3=round(float(m.volume) * 1e6, 4) if m.is_watertight else None, area_cm2=round(float(m.area) * 1e4, 4))
            repaired = load_mesh(path, units="m", repair=True)
            out.update(watertight_after_repair=repaired.watertight, repairs=repaired.repairs)
        return out
    raise InputError(f"{path}: graspkit does not know this kind of file (meshes, .npz and .json)")
