"""objects
=======

The training object library of grasp synthesis, referenced by recipe (never stored): the 1000 procedurally generated
objects pybullet ships in ``pybullet_data/random_urdfs`` and graspkit's own procedural shapes (boxes, cylinders,
spheres, capsules, superquadrics, tori, and composite household shapes made with manifold3d booleans: mugs, bottles,
handled boxes), each randomly scaled to a graspable size. ``build_object(recipe)`` rebuilds the exact mesh from the
recipe. The YCB objects are the evaluation set and are never part of this library.

A recipe is a plain dict: ``{"kind": ..., "seed": ..., "size_m": ...}`` plus kind-specific parameters drawn from the
seed, so the whole library is reproducible from ``training_recipes(n, seed)``.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from graspkit.errors import InputError

#: Largest extent of a training object, metres: from a small tool handle to a large box.
SIZE_RANGE_M = (0.05, 0.22)
#: Thinnest extent of a training object at most, metres: an object is scaled down further where its thinnest side
#: would exceed what one hand spans (pybullet's random objects are compact: at 22 cm they are 20 cm balls).
MAX_MINOR_EXTENT_M = 0.08
PROCEDURAL_KINDS = ("box", "cylinder", "sphere", "capsule", "superquadric", "torus", "mug", "bottle", "handled_box")
N_RANDOM_URDFS = 1000
#: Recipes from this index on are *wide* objects: ``data/grasps`` holds the first 1,100 recipes, none thicker than
#: ``MAX_MINOR_EXTENT_M``, and the learned sampler's grasps stop holding past it (``benchmarks/bench_width.py``:
#: cylinders 37 % at 5 cm, 0 % from 9.5 cm), so the library grows with what it lacked: growing the dataset
#: (``synth-dataset --objects N`` with N > 1100) adds wide objects only.
WIDE_FROM = 1100
#: Kinds of the wide objects (no torus: a 10 cm thick ring is a different object).
WIDE_KINDS = ("cylinder", "box", "sphere", "superquadric", "bottle", "mug", "handled_box", "capsule")
#: A wide object's thinnest side (uniform), metres, and its largest extent at most (uniform), metres.
WIDE_MINOR_RANGE_M = (0.08, 0.12)
WIDE_SIZE_RANGE_M = (0.22, 0.30)


def recipe_id(recipe: dict) -> str:
    """A stable 12-hex id of a recipe (sha256 of its sorted JSON)."""
    return hashlib.sha256(json.dumps(recipe, sort_keys=True).encode()).hexdigest()[:12]


def training_recipes(n: int, seed: int = 0) -> list[dict]:
    """``n`` recipes: pybullet's random URDF objects first (each with its own size), then procedural kinds in turn,
    and from ``WIDE_FROM`` on wide procedural objects (``minor_m``: the thinnest side they are scaled to, when their
    largest extent stays within ``size_m``). The first k recipes do not depend on n."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        if i >= WIDE_FROM:
            out.append({"kind": WIDE_KINDS[i % len(WIDE_KINDS)], "size_m": round(float(rng.uniform(*WIDE_SIZE_RANGE_M)), 4),
                        "minor_m": round(float(rng.uniform(*WIDE_MINOR_RANGE_M)), 4), "seed": int(rng.integers(2**31))})
            continue
        size = float(rng.uniform(*SIZE_RANGE_M))
        if i < N_RANDOM_URDFS and i % 2 == 0:
            out.append({"kind": "random_urdf", "index": (i // 2) % N_RANDOM_URDFS, "size_m": round(size, 4), "seed": int(seed)})
        else:
            kind = PROCEDURAL_KINDS[(i // 2 if i < N_RANDOM_URDFS else i) % len(PROCEDURAL_KINDS)]
            out.append({"kind": kind, "size_m": round(size, 4), "seed": int(rng.integers(2**31))})
    return out


def _manifold_mesh(man):
    from graspkit.geometry.solid import to_trimesh

    return to_trimesh(man)


def _union_bodies(mesh):
    """One solid from a mesh of overlapping closed bodies (pybullet's random URDF objects are 4-6 primitives that
    interpenetrate): their boolean union by manifold3d. Ray-parity inside tests, and so the SDF grid and the
    penetration metrics, are wrong where bodies overlap (a point inside two bodies crosses four surfaces)."""
    import trimesh
    from manifold3d import Manifold, OpType

    from graspkit.geometry.solid import to_manifold

    mesh = trimesh.Trimesh(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces), process=True)
    parts = []
    for body in mesh.split(only_watertight=False):
        if body.volume < 0:
            body.invert()
        m = to_manifold(body.vertices, body.faces)
        if m is None:
            raise InputError("a body of a random URDF object is not a closed manifold; the object is skipped")
        parts.append(m)
    return _manifold_mesh(Manifold.batch_boolean(parts, OpType.Add) if len(parts) > 1 else parts[0])


def _procedural(kind: str, rng: np.random.Generator):
    import trimesh
    from manifold3d import CrossSection, Manifold

    if kind == "box":
        return trimesh.creation.box(rng.uniform(0.3, 1.0, 3))
    if kind == "cylinder":
        return _manifold_mesh(Manifold.cylinder(1.0, rng.uniform(0.15, 0.5), -1.0, 64, True))
    if kind == "sphere":
        return trimesh.creation.icosphere(4, 0.5)
    if kind == "capsule":
        r = rng.uniform(0.12, 0.3)
        s = Manifold.sphere(r, 48)
        return _manifold_mesh(Manifold.batch_hull([s.translate([0, 0, -0.5 + r]), s.translate([0, 0, 0.5 - r])]))
    if kind == "superquadric":
        base = trimesh.creation.icosphere(4, 1.0)
        u = base.vertices / np.linalg.norm(base.vertices, axis=1, keepdims=True)
        e = rng.uniform(2.0, 6.0)  # 2: ellipsoid, large: box-like
        axes = rng.uniform(0.3, 1.0, 3)
        r = (np.abs(u / axes) ** e).sum(1) ** (-1.0 / e)
        return trimesh.Trimesh(u * r[:, None], base.faces, process=True)
    if kind == "torus":
        R = rng.uniform(0.3, 0.4)
        tube = rng.uniform(0.06, 0.12)
        return _manifold_mesh(Manifold.revolve(CrossSection.circle(tube, 32).translate([R, 0.0]), 64))
    if kind == "mug":
        from graspkit.samples import make_mug

        return make_mug(64)
    if kind == "bottle":
        r = rng.uniform(0.15, 0.3)
        body = Manifold.cylinder(0.65, r, r, 64)
        shoulder = Manifold.cylinder(0.12, r, 0.35 * r, 64).translate([0, 0, 0.65])
        neck = Manifold.cylinder(0.23, 0.35 * r, 0.35 * r, 48).translate([0, 0, 0.77])
        return _manifold_mesh(body + shoulder + neck)
    if kind == "handled_box":
        w, d, h = rng.uniform(0.4, 1.0), rng.uniform(0.3, 0.6), rng.uniform(0.3, 0.6)
        box = Manifold.cube([w, d, h], True)
        bar = Manifold.cylinder(0.8 * w, 0.04, -1.0, 24, True).rotate([0, 90, 0]).translate([0, 0, h / 2 + 0.12])
        posts = [Manifold.cylinder(0.14, 0.035, -1.0, 16).translate([x, 0, h / 2 - 0.01]) for x in (-0.35 * w, 0.35 * w)]
        return _manifold_mesh(box + bar + posts[0] + posts[1])
    raise InputError(f"unknown object kind {kind!r}; use random_urdf or one of {', '.join(PROCEDURAL_KINDS)}")


def build_object(recipe: dict, random_urdf_dir: str | Path | None = None):
    """The mesh of a recipe, metres, centred on its bounding box, largest extent ``size_m`` (smaller where the thinnest
    extent would pass ``MAX_MINOR_EXTENT_M``, or a wide recipe's ``minor_m``), watertight."""
    import trimesh

    kind = recipe.get("kind")
    if kind == "random_urdf":
        from graspkit.geometry.meshio import load_mesh

        if random_urdf_dir is None:
            import pybullet_data

            random_urdf_dir = Path(pybullet_data.getDataPath()) / "random_urdfs"
        i = int(recipe["index"])
        mesh = _union_bodies(load_mesh(Path(random_urdf_dir) / f"{i:03d}" / f"{i:03d}.obj", units="m").require_mesh())
    else:
        mesh = _procedural(kind, np.random.default_rng(int(recipe["seed"])))
    mesh = trimesh.Trimesh(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces), process=True)
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    minor = float(recipe.get("minor_m", MAX_MINOR_EXTENT_M))
    mesh.apply_scale(min(float(recipe["size_m"]) / float(mesh.extents.max()), minor / float(mesh.extents.min())))
    if not mesh.is_watertight:
        raise InputError(f"recipe {recipe_id(recipe)} ({kind}) did not give a closed mesh")
    if mesh.volume < 0:
        mesh.invert()
    return mesh
