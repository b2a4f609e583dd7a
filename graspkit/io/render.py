"""render
======

Headless PNG previews of meshes (object, hands, deformed objects), several views tiled into one image.

Renderer: pyrender on OSMesa. It is a real OpenGL rasteriser that runs without a display or GPU (Mesa's software
OSMesa context), so previews work in CI and over SSH; open3d's offscreen renderer needs EGL or a headless build of
open3d that PyPI does not ship.
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Sequence

import numpy as np

from graspkit.errors import InputError, ResultError

if TYPE_CHECKING:
    import trimesh

#: Distinct colours (RGBA 0-1) for parts in order: object, then hands.
PALETTE = [
    (0.62, 0.64, 0.68, 1.0),  # object: grey
    (0.91, 0.65, 0.52, 1.0),  # hand: skin
    (0.40, 0.62, 0.86, 1.0),  # blue
    (0.55, 0.78, 0.45, 1.0),  # green
    (0.85, 0.45, 0.60, 1.0),  # pink
    (0.95, 0.80, 0.35, 1.0),  # yellow
]


@dataclass
class RenderConfig:
    """Preview settings."""

    #: Pixel size of one view (square).
    size: int = 384
    #: Camera azimuths in degrees around the up axis, one view each, tiled left to right.
    azimuths: tuple[float, ...] = (30.0, 150.0, 270.0)
    #: Camera elevation in degrees above the horizon.
    elevation: float = 25.0
    #: Which input axis points up: "z" (robotics assets, the default) or "y" (glTF convention).
    up: str = "z"
    #: Vertical field of view, degrees.
    yfov: float = 35.0
    #: Background RGBA, 0-1.
    background: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    #: Per-mesh colours (RGBA 0-1); PALETTE in order when empty.
    colors: list = field(default_factory=list)


def _look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    """(4, 4) camera-to-world pose for an OpenGL camera (looking down its -z) at ``eye`` facing ``target``."""
    z = eye - target
    z = z / np.linalg.norm(z)
    x = np.cross(up, z)
    if np.linalg.norm(x) < 1e-9:
        x = np.cross(np.array([0.0, 1.0, 0.0]), z)
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = x, y, z, eye
    return pose


def render_views(
    meshes: Sequence["trimesh.Trimesh"], config: RenderConfig | None = None, vertex_colors: Sequence[np.ndarray | None] | None = None
) -> np.ndarray:
    """Render meshes from several views; returns (size, size * n_views, 3) uint8 RGB. Raises ResultError when no view
    shows any of the geometry (a blank picture is never an answer).

    ``vertex_colors`` (optional, per mesh) are (V, 4) uint8 colours that replace the flat colour of that mesh.
    """
    from graspkit._deps import import_pyrender

    cfg = config or RenderConfig()
    if not meshes:
        raise InputError("nothing to render")
    pyrender = import_pyrender()
    import trimesh

    up = {"z": np.array([0.0, 0.0, 1.0]), "y": np.array([0.0, 1.0, 0.0])}.get(cfg.up)
    if up is None:
        raise InputError(f"up axis must be 'z' or 'y', got {cfg.up!r}")
    colors = cfg.colors or PALETTE
    scene = pyrender.Scene(bg_color=cfg.background, ambient_light=(0.25, 0.25, 0.25))
    for k, m in enumerate(meshes):
        vc = vertex_colors[k] if vertex_colors is not None and k < len(vertex_colors) else None
        tm = trimesh.Trimesh(np.asarray(m.vertices), np.asarray(m.faces), process=False)
        if vc is not None:
            tm.visual.vertex_colors = vc
            scene.add(pyrender.Mesh.from_trimesh(tm, smooth=True))
        else:
            mat = pyrender.MetallicRoughnessMaterial(baseColorFactor=colors[k % len(colors)], metallicFactor=0.0, roughnessFactor=0.8)
            scene.add(pyrender.Mesh.from_trimesh(tm, material=mat, smooth=True))
    allv = np.concatenate([np.asarray(m.vertices) for m in meshes])
    lo, hi = allv.min(axis=0), allv.max(axis=0)
    center = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 1e-4)
    dist = radius / np.sin(np.radians(cfg.yfov) / 2) * 1.05
    cam = pyrender.PerspectiveCamera(yfov=np.radians(cfg.yfov), znear=dist * 0.05, zfar=dist * 4)
    # A side axis orthogonal to up for building view directions.
    side = np.array([1.0, 0.0, 0.0])
    fwd = np.cross(up, side)
    renderer = pyrender.OffscreenRenderer(cfg.size, cfg.size)
    tiles = []
    covered = 0  # pixels any view drew geometry on
    try:
        for az in cfg.azimuths:
            a, e = np.radians(az), np.radians(cfg.elevation)
            direction = np.cos(e) * (np.cos(a) * side + np.sin(a) * fwd) + np.sin(e) * up
            pose = _look_at(center + dist * direction, center, up)
            cam_node = scene.add(cam, pose=pose)
            key = scene.add(pyrender.DirectionalLight(color=np.ones(3), intensity=2.2), pose=pose)
            fill_pose = _look_at(center + dist * (up + 0.3 * side), center, fwd)
            fill = scene.add(pyrender.DirectionalLight(color=np.ones(3), intensity=1.2), pose=fill_pose)
            color, depth = renderer.render(scene)
            covered += int(np.count_nonzero(depth))
            tiles.append(color[..., :3])
            for node in (cam_node, key, fill):
                scene.remove_node(node)
    finally:
        renderer.delete()
    if covered == 0:
        raise ResultError(f"the render shows nothing in any of its {len(tiles)} views (no face with area faces the camera); "
                          "check the mesh with graspkit info")
    return np.concatenate(tiles, axis=1)


def encode_png(image: np.ndarray) -> bytes:
    """PNG bytes of an (H, W, 3|4) uint8 image (Pillow)."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(image)).save(buf, format="PNG")
    return buf.getvalue()
