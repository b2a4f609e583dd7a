"""samples
=======

Sample assets: a mug with a handle and a plush-like toy, built with manifold3d booleans (exact, always watertight
and manifold), and the bundled hand pressing into the toy. ``scripts/build_samples.py`` writes them into
``samples/``; the functions are deterministic (no randomness).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from graspkit.geometry.solid import to_trimesh

if TYPE_CHECKING:
    import trimesh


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


def toy_parts() -> list:
    """The toy's parts (graspkit.geometry.softshapes), metres, already scaled by TOY_SCALE."""
    from graspkit.geometry.softshapes import capsule, ellipsoid

    k = TOY_SCALE

    def sc(p):
        return tuple(k * c for c in p)

    return [
        ellipsoid(sc((0, 0, 0.055)), sc((0.045, 0.040, 0.055))),  # body
        ellipsoid(sc((0, 0, 0.135)), sc((0.036, 0.033, 0.034))),  # head
        ellipsoid(sc((0, -0.030, 0.128)), sc((0.016, 0.012, 0.012))),  # snout
        ellipsoid(sc((-0.027, 0, 0.163)), sc((0.012, 0.007, 0.012))),  # ears
        ellipsoid(sc((0.027, 0, 0.163)), sc((0.012, 0.007, 0.012))),
        capsule(sc((-0.035, 0, 0.085)), sc((-0.068, 0.004, 0.112)), k * 0.014),  # arms, raised sideways
        capsule(sc((0.035, 0, 0.085)), sc((0.068, 0.004, 0.112)), k * 0.014),
        capsule(sc((-0.022, -0.005, 0.020)), sc((-0.032, -0.030, 0.012)), k * 0.016),  # legs
        capsule(sc((0.022, -0.005, 0.020)), sc((0.032, -0.030, 0.012)), k * 0.016),
    ]


#: Seams of the toy are rounded over this radius, metres.
TOY_BLEND_M = 0.008
#: Target edge length of the toy's surface, metres (about 10k vertices).
TOY_EDGE_M = 0.0055


def make_toy(edge_length: float = TOY_EDGE_M) -> "trimesh.Trimesh":
    """A plush teddy-like toy about 25 cm tall (body, head, snout, ears, raised arms, legs), closed; Z-up.

    A smooth union meshed from its signed distance (graspkit.geometry.softshapes): rounded seams, near-uniform triangles, and a
    surface a tetrahedralizer accepts (no self-intersections) for ``graspkit deform --method fem``.
    """
    from graspkit.geometry.softshapes import soft_mesh

    return soft_mesh(toy_parts(), blend=TOY_BLEND_M, edge_length=edge_length)


#: The sample press: the bundled hand in its rest ("flat") pose, palm towards the toy (global_orient: +90 degrees about
#: x maps the palm normal -z to +y), fingers across the belly, thumb up; transl found by a small search so the palm
#: sinks 8-10 mm into the belly (95th percentile of the contact depth 9.6 mm, deepest 14 mm).
HAND_PRESS = {"grasp": "flat", "global_orient": (np.pi / 2, 0.0, 0.0), "transl": (-0.070, -0.070, 0.090)}


def make_hand_press():
    """The bundled hand pressing into :func:`make_toy`: returns (GraspSet with one grasp, trimesh of the hand)."""
    import torch

    from graspkit.hand import HandModel, hand_model_info
    from graspkit.hand.params import GraspSet

    model = HandModel(dtype=torch.float64)
    pose = model.canonical_pose(HAND_PRESS["grasp"])[None]
    go = torch.tensor([HAND_PRESS["global_orient"]], dtype=torch.float64)
    tr = torch.tensor([HAND_PRESS["transl"]], dtype=torch.float64)
    out = model(hand_pose=pose, global_orient=go, transl=tr)
    grasps = GraspSet.from_parts(hand_model_info(model), pose.numpy(), global_orient=go.numpy(), transl=tr.numpy(), grasp_type=[HAND_PRESS["grasp"]])
    return grasps, model.to_trimesh(out)
