"""objects
=======

The soft-object library of ``graspkit synth-deform``: plush-like closed shapes made as smooth unions of ellipsoids,
capsules and rounded boxes (graspkit.geometry.softshapes) in ten families (teddy, bunny, duck, blob, caterpillar, cushion,
star, pear, bone, fish; library 2 adds ball, fruit, seal and roundbox), and meshes pybullet ships (the soccer ball;
library 2 also its random objects, softened), re-meshed watertight (and smooth) from a signed distance whose sign is
the generalized winding number (libigl), since the originals are not closed manifolds. Every
object is built from its recipe (a JSON-able dict), deterministically; a dataset stores recipes, not meshes. The YCB
evaluation objects are never used.
"""

from __future__ import annotations

import hashlib
import json
import math

import numpy as np

from graspkit.geometry.softshapes import Part, box, capsule, ellipsoid, soft_mesh

#: Library 1 (``data/deform`` of 2026-12): ten procedural families and pybullet's soccer ball.
FAMILIES = ("teddy", "bunny", "duck", "blob", "caterpillar", "cushion", "star", "pear", "bone", "fish")
#: Library 2 adds balls, fruit (apple, lemon, banana, plum), a new plush animal (seal), rounded boxes (pillows, dice,
#: bricks, L-shaped blocks) and pybullet's random objects (``random_urdfs``: unions of boxes and cylinders) softened,
#: i.e. re-meshed as their offset surface (every edge rounded by 3-6 % of the size).
FAMILIES_2 = FAMILIES + ("ball", "fruit", "seal", "roundbox", "random")
#: The recipe libraries ``soft_recipes`` draws from.
LIBRARIES = {1: FAMILIES, 2: FAMILIES_2}
#: pybullet_data's random objects (random_urdfs/NNN/NNN.obj, about 6-8 units across).
N_PYBULLET_RANDOM = 1000
#: pybullet_data meshes used as soft objects (file, longest side in metres before the random scale).
#: (The duck, open and textured, and the teddy, a soup of convex hulls, do not remesh into a closed manifold surface
#: this way, nor does the bunny reliably (its thin ears pinch at 6 mm edges); the procedural duck, teddy and bunny
#: families stand in for them.)
PYBULLET_SOFT = (("soccerball.obj", 0.12),)


def _u(rng, a, b):
    return float(rng.uniform(a, b))


def _family_parts(family: str, rng: np.random.Generator) -> list[Part]:
    """Parts of one random member of ``family``, roughly 1 unit = 10 cm before scaling."""
    if family in ("teddy", "bunny"):
        bw, bh = _u(rng, 0.38, 0.5), _u(rng, 0.45, 0.6)
        hr = _u(rng, 0.28, 0.38)
        hz = 2 * bh * 0.85 + hr * 0.8
        parts = [ellipsoid((0, 0, bh), (bw, bw * _u(rng, 0.8, 1.0), bh)), ellipsoid((0, 0, hz), (hr, hr * 0.92, hr * 0.95))]
        parts.append(ellipsoid((0, -hr * 0.85, hz - hr * 0.2), (hr * 0.42, hr * 0.35, hr * 0.33)))  # snout
        for s in (-1, 1):
            if family == "teddy":
                parts.append(ellipsoid((s * hr * 0.72, 0, hz + hr * 0.78), (hr * 0.33, hr * 0.2, hr * 0.33)))
            else:
                ear = _u(rng, 0.5, 0.8)
                parts.append(capsule((s * hr * 0.35, 0, hz + hr * 0.7), (s * hr * 0.6, 0.02, hz + hr * 0.7 + ear), hr * 0.2))
            ang = _u(rng, -0.3, 0.9)
            a = (s * bw * 0.8, 0, bh * 1.4)
            parts.append(capsule(a, (a[0] + s * 0.35 * math.cos(ang), -0.05, a[2] + 0.35 * math.sin(ang)), _u(rng, 0.1, 0.14)))
            leg = (s * bw * 0.5, -0.05, bh * 0.35)
            parts.append(capsule(leg, (leg[0] + s * 0.08, leg[1] - _u(rng, 0.2, 0.3), 0.1), _u(rng, 0.11, 0.15)))
        return parts
    if family == "duck":
        body = (_u(rng, 0.5, 0.65), _u(rng, 0.35, 0.45), _u(rng, 0.3, 0.38))
        hr = _u(rng, 0.2, 0.27)
        head = (body[0] * 0.6, 0, body[2] + hr * 1.6)
        return [ellipsoid((0, 0, body[2]), body), ellipsoid(head, (hr, hr, hr)),
                ellipsoid((head[0] + hr * 1.05, 0, head[2] - hr * 0.2), (hr * 0.55, hr * 0.4, hr * 0.18)),  # beak
                ellipsoid((-body[0] * 0.9, 0, body[2] * 1.5), (body[0] * 0.3, body[1] * 0.3, body[2] * 0.35))]  # tail
    if family == "blob":
        parts = [ellipsoid((0, 0, 0), (_u(rng, 0.3, 0.5), _u(rng, 0.3, 0.5), _u(rng, 0.3, 0.5)))]
        for _ in range(int(rng.integers(2, 6))):
            c = rng.normal(size=3)
            c = 0.4 * c / np.linalg.norm(c)
            parts.append(ellipsoid(tuple(c), tuple(rng.uniform(0.15, 0.35, size=3))))
        return parts
    if family == "caterpillar":
        n, r = int(rng.integers(4, 8)), _u(rng, 0.14, 0.22)
        pts = [(i * r * 1.5, 0.0, r + 0.06 * math.sin(i * 1.3)) for i in range(n)]
        parts = [ellipsoid(p, (r, r * 0.95, r)) for p in pts]
        parts.append(ellipsoid((-r * 1.2, 0, r * 1.2), (r * 1.3, r * 1.25, r * 1.3)))  # head
        return parts
    if family == "cushion":
        w, d, h = _u(rng, 0.8, 1.2), _u(rng, 0.6, 1.0), _u(rng, 0.18, 0.3)
        parts = [ellipsoid((0, 0, 0), (w * 0.5, d * 0.5, h))]
        for sx in (-1, 1):
            for sy in (-1, 1):
                parts.append(ellipsoid((sx * w * 0.3, sy * d * 0.3, 0), (w * 0.28, d * 0.28, h * 0.8)))
        return parts
    if family == "star":
        r = _u(rng, 0.25, 0.35)
        parts = [ellipsoid((0, 0, 0), (r, r, r * 0.7))]
        arms = int(rng.integers(4, 7))
        for k in range(arms):
            a = 2 * math.pi * k / arms
            length = _u(rng, 0.45, 0.65)
            parts.append(capsule((0, 0, 0), (length * math.cos(a), length * math.sin(a), 0), r * _u(rng, 0.4, 0.55)))
        return parts
    if family == "pear":
        r1, r2 = _u(rng, 0.35, 0.5), _u(rng, 0.2, 0.32)
        return [ellipsoid((0, 0, r1), (r1, r1, r1 * 0.95)), ellipsoid((0, 0, 2 * r1 + r2 * 0.6), (r2, r2, r2 * 1.3))]
    if family == "bone":
        length, r = _u(rng, 0.7, 1.1), _u(rng, 0.1, 0.16)
        parts = [capsule((-length / 2, 0, 0), (length / 2, 0, 0), r)]
        for sx in (-1, 1):
            for sy in (-1, 1):
                parts.append(ellipsoid((sx * length / 2, sy * r * 0.9, 0), (r * 1.4, r * 1.3, r * 1.3)))
        return parts
    if family == "fish":
        L, h = _u(rng, 0.6, 0.9), _u(rng, 0.22, 0.32)
        return [ellipsoid((0, 0, 0), (L * 0.5, h * 0.45, h)),
                capsule((-L * 0.45, 0, 0), (-L * 0.75, 0, h * 0.6), h * 0.22), capsule((-L * 0.45, 0, 0), (-L * 0.75, 0, -h * 0.6), h * 0.22),
                ellipsoid((0, 0, h * 0.9), (L * 0.2, h * 0.12, h * 0.3))]  # dorsal fin
    if family == "ball":
        r = 0.5
        k = int(rng.integers(3))
        if k == 0:  # round
            return [ellipsoid((0, 0, r), (r, r * _u(rng, 0.92, 1.0), r * _u(rng, 0.9, 1.0)))]
        if k == 1:  # rugby / egg
            return [ellipsoid((0, 0, 0.3), (r, r * _u(rng, 0.55, 0.7), r * _u(rng, 0.55, 0.7)))]
        return [ellipsoid((0, 0, r), (r, r, r * _u(rng, 0.55, 0.75)))]  # squashed (a stress ball, a pouf)
    if family == "fruit":
        k = int(rng.integers(4))
        if k == 0:  # apple: two overlapping spheroids, wider at the top
            r = _u(rng, 0.42, 0.5)
            return [ellipsoid((0, 0, r), (r, r, r * 0.85)), ellipsoid((0, 0, r * 1.35), (r * 0.9, r * 0.9, r * 0.55)),
                    capsule((0, 0, r * 1.8), (0.02, 0, r * 2.05), 0.03)]  # stalk stub
        if k == 1:  # lemon: a spheroid with two tips
            r = _u(rng, 0.3, 0.38)
            return [ellipsoid((0, 0, 0), (0.42, r, r)), capsule((0.38, 0, 0), (0.5, 0, 0), r * 0.25), capsule((-0.38, 0, 0), (-0.5, 0, 0), r * 0.25)]
        if k == 2:  # banana: capsules along an arc
            r, n, bend = _u(rng, 0.09, 0.12), 6, _u(rng, 0.5, 0.9)
            pts = [(math.sin(bend * (i / (n - 1) - 0.5)) * 0.9, 0.0, (1 - math.cos(bend * (i / (n - 1) - 0.5))) * 0.9) for i in range(n)]
            return [capsule(pts[i], pts[i + 1], r * (0.75 + 0.5 * math.sin(math.pi * (i + 0.5) / (n - 1)))) for i in range(n - 1)]
        r = _u(rng, 0.35, 0.45)  # plum / peach: a spheroid with a shallow cleft of two lobes
        return [ellipsoid((-r * 0.12, 0, r), (r * 0.9, r, r)), ellipsoid((r * 0.12, 0, r), (r * 0.9, r, r))]
    if family == "seal":
        L, r = _u(rng, 0.8, 1.1), _u(rng, 0.17, 0.24)
        n = 5
        parts = [ellipsoid((-L / 2 + L * i / (n - 1), 0, r), (r * 1.1, r * (1.05 - 0.12 * i), r * (1.0 - 0.13 * i))) for i in range(n)]
        parts.append(ellipsoid((-L / 2 - r * 0.6, 0, r * 1.5), (r * 0.8, r * 0.75, r * 0.75)))  # head, raised
        for sy in (-1, 1):  # front flippers
            parts.append(ellipsoid((-L / 4, sy * r * 1.15, r * 0.4), (r * 0.55, r * 0.55, r * 0.32)))
        parts.append(ellipsoid((L / 2 + r * 0.5, 0, r * 0.45), (r * 0.55, r * 0.75, r * 0.3)))  # tail flipper
        return parts
    if family == "roundbox":
        k = int(rng.integers(3))
        hx, hy, hz = _u(rng, 0.3, 0.5), _u(rng, 0.2, 0.5), _u(rng, 0.12, 0.5)
        rounding = min(hx, hy, hz) * _u(rng, 0.25, 0.6)
        if k < 2:  # a pillow, die or brick
            return [box((0, 0, hz), (hx, hy, hz), rounding)]
        # an L-shaped block: two boxes side by side, one taller
        return [box((0, 0, hz), (hx, hy, hz), rounding), box((hx * 1.2, 0, hz * 1.8), (hx * 0.5, hy, hz * 1.8), rounding)]
    raise ValueError(f"unknown soft family {family!r}")


def soft_recipes(n: int, seed: int = 0, library: int = 1, extra: int = 0) -> list[dict]:
    """``n + extra`` soft-object recipes of ``library`` (``LIBRARIES``): the families in turn, each object with its own
    seed and a random size (longest side 8-22 cm), and, when ``n >= 12``, the pybullet soccer ball in slot ``n - 1``.
    Library 1's list is the one ``data/deform`` was built from (kept bit for bit); library 2's "random" family draws
    one of pybullet's random objects (``index``) and an edge rounding (``round``, a share of the size).

    ``extra`` objects follow the first ``n`` from a random stream of their own (the families' turn goes on where it
    stopped), so a finished library grows without any of its objects changing: the first ``n`` depend on ``n``
    (the soccer ball sits last), which is why growing means ``extra`` and not a larger ``n``."""
    if library not in LIBRARIES:
        raise ValueError(f"unknown soft-object library {library!r} (have {sorted(LIBRARIES)})")
    n_pb = len(PYBULLET_SOFT) if n >= 12 else 0
    rng = np.random.default_rng(seed)
    out = _family_recipes(LIBRARIES[library], range(n - n_pb), rng)
    for f, size in PYBULLET_SOFT[:n_pb]:
        out.append({"kind": "pybullet", "file": f, "size": round(size * _u(rng, 0.8, 1.2), 4)})
    return out + _family_recipes(LIBRARIES[library], range(n - n_pb, n - n_pb + extra), np.random.default_rng([seed, 1]))


def _family_recipes(families: tuple, slots: range, rng: np.random.Generator) -> list[dict]:
    """The procedural and pybullet-random recipes of family turns ``slots`` (slot i is family i % len(families)),
    drawn from ``rng`` (advanced)."""
    out = []
    for i in slots:
        fam = families[i % len(families)]
        if fam == "random":
            out.append({"kind": "pybullet_random", "family": fam, "index": int(rng.integers(N_PYBULLET_RANDOM)),
                        "size": round(_u(rng, 0.08, 0.17), 4), "round": round(_u(rng, 0.03, 0.06), 3)})
            continue
        # library 2's compact families (balls, fruit, boxes) stay under 17 cm: at 22 cm a ball has 10k surface vertices
        # at 6 mm edges, twice the FEM cost of a plush of that size
        hi = 0.17 if fam in ("ball", "fruit", "roundbox") else 0.22
        out.append({"kind": "soft", "family": fam, "seed": int(rng.integers(2**31)), "size": round(_u(rng, 0.08, hi), 4),
                    "blend": round(_u(rng, 0.05, 0.12), 3)})
    return out


def recipe_family(recipe: dict) -> str:
    """The family a recipe belongs to: its procedural family, or the pybullet file it re-meshes (``soccerball.obj``)."""
    return recipe.get("family", recipe.get("file", recipe["kind"]))


def recipe_id(recipe: dict) -> str:
    return hashlib.sha1(json.dumps(recipe, sort_keys=True).encode()).hexdigest()[:12]


def _winding_remesh(v: np.ndarray, f: np.ndarray, edge: float, grid: float, offset: float = 0.0):
    """A watertight remesh of a (possibly open or self-overlapping) surface: a signed distance whose sign is the
    generalized winding number's (libigl; inside where it exceeds 1/2) and whose magnitude is the distance to the
    surface (open3d), sampled on a grid of step ``grid`` and meshed by manifold3d's level set. (The winding number
    alone is nearly a step function: interpolated, it meshes into stairs.) ``offset`` > 0 meshes the offset surface
    that far outside instead (edges rounded by it)."""
    import igl
    import trimesh
    from manifold3d import Manifold

    lo, hi = v.min(0) - 3 * grid - offset, v.max(0) + 3 * grid + offset
    axes = [np.arange(lo[k], hi[k] + grid, grid) for k in range(3)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    from graspkit.geometry.solid import Solid

    dist = Solid(v, f).distance(pts)
    inside = igl.fast_winding_number(np.asarray(v, np.float64), np.asarray(f, np.int64), pts) > 0.5
    w = np.where(inside, dist, -dist).reshape([len(a) for a in axes])
    shape = w.shape
    flat = w.ravel().tolist()  # plain floats: the callback below runs once per level-set sample
    sy, sz = shape[1] * shape[2], shape[2]

    def value(x, y, z):
        gx, gy, gz = (x - lo[0]) / grid, (y - lo[1]) / grid, (z - lo[2]) / grid
        i, j, k = int(min(max(gx, 0), shape[0] - 2)), int(min(max(gy, 0), shape[1] - 2)), int(min(max(gz, 0), shape[2] - 2))
        fx, fy, fz = min(max(gx - i, 0.0), 1.0), min(max(gy - j, 0.0), 1.0), min(max(gz - k, 0.0), 1.0)
        b = i * sy + j * sz + k
        c00 = flat[b] * (1 - fz) + flat[b + 1] * fz
        c01 = flat[b + sz] * (1 - fz) + flat[b + sz + 1] * fz
        c10 = flat[b + sy] * (1 - fz) + flat[b + sy + 1] * fz
        c11 = flat[b + sy + sz] * (1 - fz) + flat[b + sy + sz + 1] * fz
        return (c00 * (1 - fy) + c01 * fy) * (1 - fx) + (c10 * (1 - fy) + c11 * fy) * fx

    # outset by half a grid step: inside walls of a soup (the teddy's overlapping hulls) have distance 0 and would pinch
    man = Manifold.level_set(value, [*lo, *hi], edge, -0.5 * grid - offset)
    mesh = man.to_mesh()
    return trimesh.Trimesh(np.asarray(mesh.vert_properties)[:, :3].astype(np.float64), np.asarray(mesh.tri_verts, dtype=np.int64), process=False)


def build_soft_object(recipe: dict, edge_length: float = 0.006):
    """The closed, watertight trimesh (metres, Z-up, centred on the origin in x/y, resting on z = 0) of ``recipe``,
    triangles of about ``edge_length``."""
    import trimesh

    if recipe["kind"] == "pybullet":
        import pybullet_data

        src = trimesh.load(f"{pybullet_data.getDataPath()}/{recipe['file']}", force="mesh", process=True)
        v = np.asarray(src.vertices, np.float64)
        v = (v - (v.max(0) + v.min(0)) / 2) * (recipe["size"] / (v.max(0) - v.min(0)).max())
        mesh = _winding_remesh(v, np.asarray(src.faces), edge_length, min(0.003, recipe["size"] / 60))
    elif recipe["kind"] == "pybullet_random":
        import pybullet_data

        k = int(recipe["index"])
        src = trimesh.load(f"{pybullet_data.getDataPath()}/random_urdfs/{k:03d}/{k:03d}.obj", force="mesh", process=True)
        v = np.asarray(src.vertices, np.float64)
        rounding = recipe["round"] * recipe["size"]
        # scaled so that the offset surface (every point ``rounding`` from the union of its pieces) spans ``size``
        v = (v - (v.max(0) + v.min(0)) / 2) * ((recipe["size"] - 2 * rounding) / (v.max(0) - v.min(0)).max())
        grid = min(0.003, recipe["size"] / 60)
        mesh = _winding_remesh(v, np.asarray(src.faces), edge_length, grid, offset=rounding)
        parts = mesh.split(only_watertight=False)
        if len(parts) > 1:  # pieces that do not touch even when rounded: keep the largest (a soft toy is one body)
            mesh = max(parts, key=lambda m: len(m.faces))
    else:
        rng = np.random.default_rng(recipe["seed"])
        parts = _family_parts(recipe["family"], rng)
        from graspkit.geometry.softshapes import bounds

        b = np.reshape(bounds(parts, 0.0), (2, 3))
        s = recipe["size"] / (b[1] - b[0]).max()
        scaled = [Part(p.kind, tuple(s * c for c in p.a), tuple(s * c for c in p.b), s * p.r, tuple(s * c for c in p.r3)) for p in parts]
        mesh = soft_mesh(scaled, blend=recipe["blend"] * recipe["size"], edge_length=edge_length)
    # the level set can emit coincident vertices where the surface pinches: merge them (TetGen would), then insist on a
    # closed surface
    mesh = trimesh.Trimesh(mesh.vertices, mesh.faces, process=True)
    if not (mesh.is_watertight and mesh.is_winding_consistent):
        from graspkit.errors import MeshError

        raise MeshError(f"soft object {recipe} did not mesh into a closed surface")
    v = np.asarray(mesh.vertices)
    centre = np.array([(v[:, 0].max() + v[:, 0].min()) / 2, (v[:, 1].max() + v[:, 1].min()) / 2, v[:, 2].min()])
    return trimesh.Trimesh(v - centre, mesh.faces, process=False)
