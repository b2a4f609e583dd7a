"""heldout
=======

The broad held-out benchmark set: kinds of objects YCB does not have, built from code so anyone can rebuild them, and
never trained on. Eight classes of five objects each (``BROAD_CLASSES``): wide boxes and cartons (8-13 cm across),
stemmed glassware, plates, dishes and lids, objects lying on a side, handled objects, tools, small and thin things,
and scans (open, noisy, 20-50k vertices; the real scan in ``../shared/objects/messy`` joins them when given).

Held out by family, not by instance: none of these shapes is a kind of the synthesizer's training library
(``graspkit.grasp.synth.objects``: boxes, cylinders, spheres, capsules, superquadrics, tori, mugs, bottles, handled
boxes and pybullet's random objects), except the class "on a side", which holds training kinds (a mug, a bottle) in
the pose a user's asset often has, lying down, and the scans, which are noisy open versions of shapes of the
other classes. Every mesh is in metres, closed and manifold except the scans (open by design), centred on its
bounding box, Z-up.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

#: class -> the five object names of that class (``build_broad(name)``).
BROAD_CLASSES = {
    "cartons": ("gable_carton", "lidded_box", "tapered_carton", "hex_tin", "bevelled_box"),
    "glassware": ("wine_glass", "flute", "martini_glass", "goblet", "snifter"),
    "plates": ("dinner_plate", "soup_bowl", "saucer", "pot_lid", "serving_tray"),
    "on_side": ("mug_on_side", "bottle_on_side", "can_on_side", "jar_on_side", "tumbler_on_side"),
    "handled": ("saucepan", "kettle", "jug", "frying_pan", "ladle"),
    "tools": ("hammer", "screwdriver", "spatula", "pistol_drill", "wrench"),
    "small": ("pen", "key", "coin", "card", "battery"),
    "scans": ("scan_carton", "scan_bottle", "scan_mug", "scan_stone", "scan_glass"),
}


def _mesh(man):
    from graspkit.geometry.solid import to_trimesh

    return to_trimesh(man)


def _revolve(profile: list[tuple[float, float]], segments: int = 96):
    """A solid of revolution about z from a closed (radius, height) profile, metres, radius >= 0."""
    from manifold3d import CrossSection, Manifold

    return Manifold.revolve(CrossSection([profile]), segments)


def _glass(foot_r: float, stem_h: float, bowl: list[tuple[float, float]], wall: float = 0.002):
    """A stemmed glass: a 5 mm foot of radius ``foot_r``, a 4 mm-radius stem ``stem_h`` tall, and a bowl whose outer
    profile is ``bowl`` ((radius, height above the stem) from the stem up to the rim), hollow with ``wall`` walls."""
    z0 = 0.005 + stem_h
    outer = [(r, z0 + z) for r, z in bowl]
    inner = [(max(r - wall, 0.0005), z0 + max(z, wall * 2)) for r, z in bowl[1:]]
    profile = [(0.0, 0.0), (foot_r, 0.0), (foot_r, 0.004), (0.005, 0.008), (0.004, 0.012), (0.004, z0)] + outer + inner[::-1] + [(0.0, z0 + wall * 2)]
    return _revolve(profile)


def _hollow_cylinder(r: float, h: float, wall: float, base: float):
    from manifold3d import Manifold

    return Manifold.cylinder(h, r, r, 96) - Manifold.cylinder(h, r - wall, r - wall, 96).translate([0, 0, base])


def _rod(a, b, r: float, segments: int = 32):
    """A round rod from point ``a`` to ``b`` (metres) of radius ``r``: the hull of two spheres."""
    from manifold3d import Manifold

    s = Manifold.sphere(r, segments)
    return Manifold.batch_hull([s.translate(list(a)), s.translate(list(b))])


def _arc(centre, radius: float, tube: float, start_deg: float, end_deg: float, plane: str = "xz", n: int = 10):
    """A bent handle: rods along a circular arc of ``radius`` about ``centre`` in ``plane``, ``tube`` thick."""
    from manifold3d import Manifold

    t = np.radians(np.linspace(start_deg, end_deg, n))
    c = np.asarray(centre, dtype=float)
    pts = [c + radius * (np.array([np.cos(a), 0.0, np.sin(a)]) if plane == "xz" else np.array([np.cos(a), np.sin(a), 0.0])) for a in t]
    return Manifold.batch_boolean([_rod(p, q, tube, 24) for p, q in zip(pts[:-1], pts[1:])], _add())


def _add():
    from manifold3d import OpType

    return OpType.Add


def _shape(name: str):
    """The manifold (or, for scans, trimesh) of a broad-set object, metres."""
    from manifold3d import CrossSection, Manifold

    cube, cyl = Manifold.cube, Manifold.cylinder
    # --- wide boxes and cartons, thinnest side 8-13 cm
    if name == "gable_carton":
        body = cube([0.095, 0.095, 0.20])
        roof = CrossSection([[(0.0, 0.0), (0.095, 0.0), (0.0475, 0.035)]]).extrude(0.095).rotate([90, 0, 0]).translate([0, 0.095, 0.20])
        fin = cube([0.095, 0.006, 0.015]).translate([0, 0.0445, 0.23])
        return body + roof + fin
    if name == "lidded_box":
        return cube([0.13, 0.10, 0.18]) + cube([0.136, 0.106, 0.025]).translate([-0.003, -0.003, 0.165])
    if name == "tapered_carton":
        return Manifold.batch_hull([cube([0.11, 0.11, 0.001], True), cube([0.085, 0.085, 0.001], True).translate([0, 0, 0.16])])
    if name == "hex_tin":
        return cyl(0.12, 0.058, 0.058, 6) + cyl(0.012, 0.06, 0.06, 6).translate([0, 0, 0.11])
    if name == "bevelled_box":
        return Manifold.batch_hull([cube([0.12 - 2 * d, 0.09 - 2 * e, 0.16 - 2 * f], True) for d, e, f in
                                    ((0.01, 0, 0), (0, 0.01, 0), (0, 0, 0.01), (0.006, 0.006, 0.006))])
    # --- stemmed glassware (hollow bowls, open at the rim)
    if name == "wine_glass":
        return _glass(0.035, 0.075, [(0.004, 0.0), (0.03, 0.02), (0.042, 0.05), (0.04, 0.08), (0.034, 0.1)])
    if name == "flute":
        return _glass(0.033, 0.08, [(0.004, 0.0), (0.02, 0.025), (0.027, 0.08), (0.029, 0.13)])
    if name == "martini_glass":
        return _glass(0.04, 0.085, [(0.004, 0.0), (0.055, 0.06)])
    if name == "goblet":
        return _glass(0.042, 0.05, [(0.004, 0.0), (0.038, 0.02), (0.045, 0.06), (0.044, 0.09)], wall=0.003)
    if name == "snifter":
        return _glass(0.036, 0.04, [(0.004, 0.0), (0.045, 0.025), (0.055, 0.055), (0.045, 0.09), (0.033, 0.105)])
    # --- plates, dishes and lids
    if name == "dinner_plate":
        return _revolve([(0.0, 0.0), (0.07, 0.0), (0.075, 0.004), (0.085, 0.008), (0.11, 0.02), (0.11, 0.023), (0.083, 0.011),
                         (0.07, 0.006), (0.0, 0.006)])
    if name == "soup_bowl":
        return _revolve([(0.0, 0.0), (0.04, 0.0), (0.04, 0.008), (0.065, 0.03), (0.08, 0.065), (0.076, 0.065), (0.061, 0.032),
                         (0.036, 0.012), (0.0, 0.012)])
    if name == "saucer":
        return _revolve([(0.0, 0.0), (0.045, 0.0), (0.07, 0.018), (0.07, 0.021), (0.043, 0.008), (0.025, 0.005), (0.0, 0.005)])
    if name == "pot_lid":
        dome = _revolve([(0.0, 0.0), (0.12, 0.0), (0.12, 0.004), (0.09, 0.018), (0.0, 0.03)])
        knob = cyl(0.012, 0.008, 0.008, 32).translate([0, 0, 0.028]) + cyl(0.012, 0.02, 0.02, 48).translate([0, 0, 0.04])
        return dome + knob
    if name == "serving_tray":
        return cube([0.30, 0.20, 0.035]) - cube([0.284, 0.184, 0.035]).translate([0.008, 0.008, 0.006])
    # --- lying on a side (the axis horizontal)
    if name == "mug_on_side":
        from graspkit.geometry.solid import to_manifold
        from graspkit.samples import make_mug

        m = make_mug(64)
        return to_manifold(m.vertices, m.faces).rotate([90, 0, 0])
    if name == "bottle_on_side":
        body = cyl(0.17, 0.036, 0.036, 64) + cyl(0.03, 0.036, 0.013, 64).translate([0, 0, 0.17]) + cyl(0.05, 0.013, 0.013, 48).translate([0, 0, 0.2])
        return body.rotate([0, 90, 0])
    if name == "can_on_side":
        return cyl(0.122, 0.033, 0.033, 64).rotate([0, 90, 0])
    if name == "jar_on_side":
        return (cyl(0.10, 0.045, 0.045, 64) + cyl(0.02, 0.04, 0.04, 64).translate([0, 0, 0.1])).rotate([90, 0, 0])
    if name == "tumbler_on_side":
        return _hollow_cylinder(0.037, 0.11, 0.003, 0.008).rotate([0, 90, 0])
    # --- handled objects
    if name == "saucepan":
        pot = _hollow_cylinder(0.08, 0.09, 0.003, 0.004)
        return pot + _rod((0.075, 0, 0.07), (0.26, 0, 0.085), 0.011)
    if name == "kettle":
        body = _revolve([(0.0, 0.0), (0.08, 0.0), (0.085, 0.06), (0.07, 0.14), (0.03, 0.16), (0.0, 0.16)])
        handle = _arc((0.0, 0.0, 0.13), 0.068, 0.011, 25, 155).rotate([0, 0, 90])  # an arch over the lid, across the spout
        spout = _rod((0.07, 0, 0.05), (0.13, 0, 0.12), 0.012)
        return body + handle + spout
    if name == "jug":
        body = _hollow_cylinder(0.055, 0.2, 0.003, 0.006)
        handle = _arc((0.055, 0.0, 0.11), 0.05, 0.008, -80, 80)
        return body + handle
    if name == "frying_pan":
        pan = _revolve([(0.0, 0.0), (0.10, 0.0), (0.12, 0.045), (0.116, 0.045), (0.097, 0.005), (0.0, 0.005)])
        return pan + _rod((0.115, 0, 0.035), (0.30, 0, 0.05), 0.012)
    if name == "ladle":
        bowl = _revolve([(0.0, 0.0), (0.02, 0.0), (0.04, 0.02), (0.045, 0.04), (0.042, 0.04), (0.037, 0.022), (0.018, 0.004), (0.0, 0.004)])
        return bowl + _rod((0.04, 0, 0.038), (0.08, 0, 0.2), 0.006) + _rod((0.08, 0, 0.2), (0.1, 0, 0.26), 0.008)
    # --- tools: a handle and a working end
    if name == "hammer":
        return _rod((0, 0, 0.0), (0, 0, 0.27), 0.014).scale([1.0, 0.7, 1.0]) + cube([0.11, 0.03, 0.03], True).translate([0.01, 0, 0.285])
    if name == "screwdriver":
        return (cyl(0.1, 0.016, 0.013, 6) + cyl(0.012, 0.006, 0.006, 24).translate([0, 0, 0.1]) + cyl(0.1, 0.0035, 0.0035, 24).translate([0, 0, 0.11])
                + cube([0.007, 0.0015, 0.008], True).translate([0, 0, 0.214]))
    if name == "spatula":
        return _rod((0, 0, 0), (0, 0, 0.16), 0.012) + _rod((0, 0, 0.16), (0, 0, 0.2), 0.005) + cube([0.075, 0.004, 0.09], True).translate([0, 0, 0.245])
    if name == "pistol_drill":
        body = cyl(0.18, 0.033, 0.03, 48).rotate([0, 90, 0]).translate([-0.06, 0, 0.16])
        chuck = cyl(0.05, 0.018, 0.014, 32).rotate([0, 90, 0]).translate([0.12, 0, 0.16])
        grip = cube([0.04, 0.035, 0.12], True).rotate([0, -12, 0]).translate([0.0, 0, 0.08])
        battery = cube([0.09, 0.07, 0.04], True).translate([-0.01, 0, 0.0])
        return body + chuck + grip + battery
    if name == "wrench":
        bar = cube([0.19, 0.022, 0.006], True)
        ring = cyl(0.006, 0.017, 0.017, 48, True) - cyl(0.006, 0.009, 0.009, 6, True)
        jaw = cyl(0.006, 0.02, 0.02, 48, True) - cube([0.03, 0.014, 0.006], True).translate([0.018, 0, 0])
        return bar + ring.translate([-0.1, 0, 0]) + jaw.translate([0.1, 0, 0])
    # --- small and thin
    if name == "pen":
        clip = cube([0.003, 0.006, 0.04]).translate([0.004, -0.003, 0.08])
        return cyl(0.13, 0.0055, 0.0055, 32) + cyl(0.012, 0.0055, 0.001, 32).translate([0, 0, 0.13]) + clip
    if name == "key":
        bow = cyl(0.0025, 0.013, 0.013, 48) - cyl(0.0025, 0.003, 0.003, 24).translate([0, 0.007, 0])
        blade = cube([0.04, 0.008, 0.0025]).translate([0.008, -0.004, 0])
        teeth = Manifold.batch_boolean([cube([0.003, 0.003, 0.0025]).translate([0.02 + 0.006 * k, -0.007, 0]) for k in range(4)], _add())
        return bow + blade + teeth
    if name == "coin":
        return cyl(0.0023, 0.0125, 0.0125, 96)
    if name == "card":
        return Manifold.batch_hull([cyl(0.00076, 0.003, 0.003, 24).translate([x, y, 0]) for x in (0.003, 0.0826) for y in (0.003, 0.051)])
    if name == "battery":
        return cyl(0.049, 0.007, 0.007, 48) + cyl(0.0015, 0.0027, 0.0027, 24).translate([0, 0, 0.049])
    if name.startswith("scan_"):
        return _scan(name)
    raise KeyError(name)


#: Scans: (the shape they are a scan of, relative noise seed).
_SCANNED = {"scan_carton": "gable_carton", "scan_bottle": "bottle_on_side", "scan_mug": "mug_on_side", "scan_glass": "martini_glass"}


def _scan(name: str):
    """A scan-like mesh: a shape of the set (or a stone-like blob) remeshed to 20-50k vertices, 0.4 mm of seeded
    vertex noise, and its bottom (the faces facing down in the lowest 8 % of its height, where a turntable scan
    sees nothing) removed: open, noisy, dense."""
    import trimesh

    rng = np.random.default_rng(sum(map(ord, name)))
    if name == "scan_stone":
        base = trimesh.creation.icosphere(6, 1.0)
        u = base.vertices
        r = 1.0 + 0.08 * np.sin(3 * u[:, 0] + 1.0) * np.cos(2 * u[:, 1]) + 0.05 * np.sin(5 * u[:, 2])
        mesh = trimesh.Trimesh(u * r[:, None] * np.array([0.045, 0.035, 0.028]), base.faces, process=True)
    else:
        mesh = _mesh(_shape(_SCANNED[name]))
        while len(mesh.vertices) < 20_000:
            mesh = mesh.subdivide()
        if name == "scan_mug":  # the mug on its side: scanned standing, like its source
            mesh.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))
    mesh = trimesh.Trimesh(mesh.vertices + rng.normal(scale=0.0004, size=mesh.vertices.shape), mesh.faces, process=False)
    z = mesh.vertices[:, 2]
    low = z.min() + 0.08 * np.ptp(z)
    down = (mesh.face_normals[:, 2] < -0.7) & (mesh.vertices[mesh.faces][:, :, 2].max(1) < low)
    mesh.update_faces(~down)
    mesh.remove_unreferenced_vertices()
    return mesh


def build_broad(name: str):
    """The trimesh of one broad-set object (a name of ``BROAD_CLASSES``), metres, centred on its bounding box."""
    import trimesh

    shape = _shape(name)
    mesh = shape if isinstance(shape, trimesh.Trimesh) else _mesh(shape)
    mesh.apply_translation(-(mesh.bounds[0] + mesh.bounds[1]) / 2)
    return mesh


def write_broad_set(folder: str | os.PathLike) -> dict[str, list[Path]]:
    """Every broad-set object as ``folder/CLASS/NAME.obj`` (made once; files already there are kept): class -> paths."""
    from graspkit.geometry.meshio import save_mesh

    folder = Path(folder)
    out: dict[str, list[Path]] = {}
    for cls, names in BROAD_CLASSES.items():
        for name in names:
            path = folder / cls / f"{name}.obj"
            if not path.is_file():
                path.parent.mkdir(parents=True, exist_ok=True)
                save_mesh(build_broad(name), path)
            out.setdefault(cls, []).append(path)
    return out


#: Where a person holds a handled object or a tool: an axis-aligned box (lo, hi), metres, in the build frame of
#: ``_shape`` (before ``build_broad`` centres it).
_HANDLES = {
    "saucepan": ((0.085, -0.02, 0.05), (0.275, 0.02, 0.105)),
    "frying_pan": ((0.125, -0.02, 0.015), (0.315, 0.02, 0.07)),
    "ladle": ((0.03, -0.02, 0.08), (0.115, 0.02, 0.27)),
    "jug": ((0.055, -0.015, 0.05), (0.115, 0.015, 0.17)),
    "kettle": ((-0.02, -0.08, 0.15), (0.02, 0.08, 0.215)),
    "hammer": ((-0.02, -0.02, -0.015), (0.02, 0.02, 0.24)),
    "screwdriver": ((-0.02, -0.02, -0.005), (0.02, 0.02, 0.105)),
    "spatula": ((-0.015, -0.015, -0.015), (0.015, 0.015, 0.165)),
    "pistol_drill": ((-0.04, -0.025, 0.02), (0.04, 0.025, 0.14)),
    "wrench": ((-0.07, -0.015, -0.005), (0.07, 0.015, 0.005)),
}
#: Open-topped objects standing on their base: the rim's height and radius and the inside floor's height, metres,
#: in the build frame (about the z axis), from the profiles in ``_shape``.
_RIMS = {"wine_glass": (0.18, 0.034, 0.084), "flute": (0.215, 0.029, 0.089), "martini_glass": (0.15, 0.055, 0.094),
         "goblet": (0.145, 0.044, 0.061), "snifter": (0.15, 0.033, 0.049), "soup_bowl": (0.065, 0.08, 0.012), "jug": (0.2, 0.055, 0.006),
         "saucepan": (0.09, 0.08, 0.004), "frying_pan": (0.045, 0.12, 0.005), "ladle": (0.04, 0.045, 0.004)}


def broad_annotations(name: str) -> dict:
    """What the benchmark knows of an object of the set, in the centred frame of ``build_broad``, metres:
    ``handle`` ((3,), (3,)) the box a person holds it by (handled objects and tools); ``rim`` (x, y, z, radius) of an
    open top's opening and ``cavity`` (inner radius, floor height) of the space inside it (open-topped objects
    standing up); empty for the others."""
    import trimesh

    shape = _shape(name)
    raw = shape if isinstance(shape, trimesh.Trimesh) else _mesh(shape)
    centre = (raw.bounds[0] + raw.bounds[1]) / 2
    out: dict = {}
    if name in _HANDLES:
        lo, hi = (np.asarray(b, dtype=np.float64) - centre for b in _HANDLES[name])
        out["handle"] = (lo, hi)
    if name in _RIMS:
        z, r, floor = _RIMS[name]
        out["rim"] = (float(-centre[0]), float(-centre[1]), float(z - centre[2]), r)
        out["cavity"] = (r - 0.003, float(floor - centre[2]))  # inside the wall: (radius, floor height)
    return out
