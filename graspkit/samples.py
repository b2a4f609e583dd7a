"""samples
=======

Procedural sample assets built with manifold3d booleans (exact, always watertight and manifold): a mug with a
handle, a plush-like toy, and a simple capsule hand proxy pressing into the toy. ``scripts/build_samples.py`` writes
them into ``samples/``; the functions are deterministic (no randomness).

The capsule hand is a stand-in for the bundled hand model's mesh in samples/hand_proxy.ply; it has a palm and five
fingers but no skinning: it exists so the geometric pipelines can be exercised on a closed hand-sized surface.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import trimesh
    from manifold3d import Manifold


def to_trimesh(man: "Manifold") -> "trimesh.Trimesh":
    """A manifold3d solid as a trimesh (metres, outward normals)."""
    import trimesh

    mesh = man.to_mesh()
    return trimesh.Trimesh(np.asarray(mesh.vert_properties)[:, :3].astype(np.float64), np.asarray(mesh.tri_verts, dtype=np.int64), process=True)


def _capsule(a, b, r: float, segments: int = 32) -> "Manifold":
    from manifold3d import Manifold

    s = Manifold.sphere(r, segments)
    return Manifold.batch_hull([s.translate(list(a)), s.translate(list(b))])


def _ellipsoid(center, radii, segments: int = 64) -> "Manifold":
    from manifold3d import Manifold

    return Manifold.sphere(1.0, segments).scale(list(radii)).translate(list(center))


def make_mug(segments: int = 96) -> "trimesh.Trimesh":
    """A 9.5 cm tall mug, outer radius 4 cm, 4 mm walls, 6 mm base, torus handle; Z-up, base at z = 0."""
    from manifold3d import CrossSection, Manifold

    outer = Manifold.cylinder(0.095, 0.040, 0.040, segments)
    inner = Manifold.cylinder(0.095, 0.036, 0.036, segments).translate([0, 0, 0.006])
    ring = Manifold.revolve(CrossSection.circle(0.0055, 32).translate([0.027, 0.0]), segments)  # torus about z
    handle = ring.scale([1.0, 1.0, 1.25]).rotate([90.0, 0.0, 0.0]).translate([0.040, 0.0, 0.050])
    return to_trimesh((outer + handle) - inner)


#: The toy is modelled at unit scale above and scaled by this (1.4: about 25 cm tall, a common plush size).
TOY_SCALE = 1.4


def _toy_solid(segments: int = 64) -> "Manifold":
    parts = [
        _ellipsoid((0, 0, 0.055), (0.045, 0.040, 0.055), segments),  # body
        _ellipsoid((0, 0, 0.135), (0.036, 0.033, 0.034), segments),  # head
        _ellipsoid((0, -0.030, 0.128), (0.016, 0.012, 0.012), 48),  # snout
        _ellipsoid((-0.027, 0, 0.163), (0.012, 0.007, 0.012), 40),  # ears
        _ellipsoid((0.027, 0, 0.163), (0.012, 0.007, 0.012), 40),
        _capsule((-0.035, 0, 0.085), (-0.068, 0.004, 0.112), 0.014, 40),  # arms, raised sideways
        _capsule((0.035, 0, 0.085), (0.068, 0.004, 0.112), 0.014, 40),
        _capsule((-0.022, -0.005, 0.020), (-0.032, -0.030, 0.012), 0.016, 40),  # legs
        _capsule((0.022, -0.005, 0.020), (0.032, -0.030, 0.012), 0.016, 40),
    ]
    from manifold3d import Manifold, OpType

    return Manifold.batch_boolean(parts, OpType.Add).scale([TOY_SCALE] * 3)


#: Longest edge of the toy's surface after refinement, metres.
REFINE_EDGE_M = 0.006


def make_toy(segments: int = 64) -> "trimesh.Trimesh":
    """A plush teddy-like toy about 25 cm tall (body, head, snout, ears, raised arms, legs), closed; Z-up.

    The union's creases are softened by a masked Taubin pass (graspkit.smooth), which keeps the surface closed.
    """
    from graspkit.smooth import TaubinConfig, taubin_smooth

    # Long thin triangles of the hulls shade in stripes and make poor FEM surfaces: split edges longer than 6 mm.
    mesh = to_trimesh(_toy_solid(segments).refine_to_length(REFINE_EDGE_M))
    res = taubin_smooth(mesh, TaubinConfig(lamb=0.5, mu=0.53, iterations=8))
    import trimesh

    return trimesh.Trimesh(res.vertices, mesh.faces, process=False)


def make_hand_proxy() -> "trimesh.Trimesh":
    """A right-hand-sized capsule hand (palm 8.5 x 2.4 x 9 cm, five fingers) pressing its palm about 8 mm into the
    front of :func:`make_toy`'s belly, fingers across it; Z-up, palm facing +y.
    """
    from manifold3d import Manifold, OpType

    y0 = -0.046  # palm-side plane of the hand before placement
    r_palm = 0.012
    palm = Manifold.batch_hull(
        [Manifold.sphere(r_palm, 32).translate([x, y0 - r_palm, z]) for x in (-0.030, 0.030) for z in (0.020, 0.070)]
    )
    fingers = []
    # (x at the knuckle, length of the two segments, radius): index, middle, ring, little
    for x, (l1, l2), r in [(-0.027, (0.045, 0.040), 0.0085), (-0.009, (0.050, 0.045), 0.0090), (0.009, (0.047, 0.042), 0.0085), (0.027, (0.036, 0.032), 0.0075)]:
        k = np.array([x, y0 - r_palm, 0.078])
        mid = k + np.array([0.0, 0.010, l1])  # fingers curl slightly towards the toy
        tip = mid + np.array([0.0, 0.016, l2])
        fingers += [_capsule(k, mid, r), _capsule(mid, tip, r * 0.95)]
    tk = np.array([-0.038, y0 - r_palm, 0.030])
    tmid = tk + np.array([-0.030, 0.004, 0.020])
    ttip = tmid + np.array([-0.020, 0.012, 0.020])
    fingers += [_capsule(tk, tmid, 0.011), _capsule(tmid, ttip, 0.0095)]
    hand = Manifold.batch_boolean([palm, *fingers], OpType.Add)
    # Fingers along +x across the belly (rotation about y by 90 degrees), thumb up the chest, palm plane 8 mm inside
    # the belly front (y = -0.040 * TOY_SCALE).
    belly_y, belly_z = -0.040 * TOY_SCALE, 0.055 * TOY_SCALE
    return to_trimesh(hand.rotate([0.0, 90.0, 0.0]).translate([-0.060, belly_y + 0.008 - y0, belly_z]))
