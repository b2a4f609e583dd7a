from __future__ import annotations

import io

import numpy as np
import trimesh
from conftest import sphere
from PIL import Image

from graspkit.io.render import RenderConfig, encode_png, render_views


def test_render_box_and_sphere_views():
    box = trimesh.creation.box((0.1, 0.06, 0.04))
    ball = sphere(0.02, (0.08, 0, 0), 3)
    img = render_views([box, ball], RenderConfig(size=96, azimuths=(0.0, 90.0, 180.0)))
    assert img.shape == (96, 288, 3) and img.dtype == np.uint8
    tiles = np.split(img, 3, axis=1)
    for t in tiles:
        fg = (t < 245).any(axis=2)
        assert 0.05 < fg.mean() < 0.9  # something drawn, not everything
    assert not np.array_equal(tiles[0], tiles[1])
    # the hand colour (skin: red > blue) appears, the object grey too
    px = img.reshape(-1, 3).astype(int)
    assert ((px[:, 0] - px[:, 2]) > 40).any()
    png = encode_png(img)
    assert Image.open(io.BytesIO(png)).size == (288, 96)


def test_vertex_colours_are_used():
    ball = sphere(0.05, subdivisions=3)
    red = np.tile([255, 0, 0, 255], (len(ball.vertices), 1)).astype(np.uint8)
    img = render_views([ball], RenderConfig(size=64, azimuths=(0.0,)), vertex_colors=[red])
    fg = img[(img < 245).any(axis=2)].astype(int)
    assert (fg[:, 0] > fg[:, 1] + 30).mean() > 0.8


def test_a_render_that_shows_nothing_is_an_error_not_a_blank_picture():
    import pytest

    from graspkit.errors import ResultError

    # every face has zero area (the vertices lie on a line): nothing to rasterize from any side
    line = trimesh.Trimesh(np.array([[0, 0, 0], [0.05, 0, 0], [0.1, 0, 0], [0.15, 0, 0]], float), np.array([[0, 1, 2], [1, 2, 3]]),
                           process=False)
    with pytest.raises(ResultError, match="shows nothing"):
        render_views([line], RenderConfig(size=48, azimuths=(0.0, 120.0)))
    # a thin but real sliver is drawn, and is no error
    render_views([trimesh.creation.box((0.1, 0.004, 0.004))], RenderConfig(size=48, azimuths=(0.0,)))
