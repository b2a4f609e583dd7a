from __future__ import annotations

import numpy as np
import pytest
from conftest import box_top_at_zero, sphere

from graspkit.geometry.contact import ContactConfig, depth_colors, quantify_contact
from graspkit.geometry.solid import vertex_normals


def _run(obj, hand, **cfg):
    return quantify_contact(obj.vertices, vertex_normals(obj.vertices, obj.faces), hand.vertices, hand.faces,
                            vertex_normals(hand.vertices, hand.faces), ContactConfig(**cfg))


@pytest.mark.parametrize("h", [0.003, 0.006])
def test_sphere_pressed_into_box_analytic_depths(h):
    r = 0.02
    box = box_top_at_zero()
    ball = sphere(r, (0, 0, r - h), subdivisions=5)
    res = _run(box, ball)
    v = box.vertices
    top = np.abs(v[:, 2]) < 1e-9
    rho = np.linalg.norm(v[:, :2], axis=1)
    a = np.sqrt(r**2 - (r - h) ** 2)  # radius of the dent
    inner = top & (rho < a - 0.001)
    outer = ~top | (rho > a + 0.001)
    assert res.penetrated[inner].all()
    assert not res.penetrated[outer].any()
    expected = np.sqrt(r**2 - rho[inner] ** 2) - (r - h)
    assert np.abs(res.depth[inner] - expected).max() < 2e-4  # 0.2 mm: the icosphere's chord error
    assert res.max_depth == pytest.approx(h, abs=2e-4)
    # hand side: the penetrating cap is marked, the top of the ball is not
    below = ball.vertices[:, 2] < -1e-4
    assert res.hand_contact[below].mean() > 0.95
    assert not res.hand_contact[ball.vertices[:, 2] > 1e-4].any()


def test_far_hand_has_no_contact():
    res = _run(box_top_at_zero(), sphere(0.02, (0, 0, 0.05), 3))
    assert not res.penetrated.any() and not res.hand_contact.any() and res.max_depth == 0.0


def test_object_to_hand_baseline_distances():
    box = box_top_at_zero()
    ball = sphere(0.02, (0, 0, 0.023), subdivisions=5)  # 3 mm above the top face
    res = _run(box, ball, method="object-to-hand", contact_threshold=0.005)
    centre = np.argmin(np.linalg.norm(box.vertices - [0, 0, 0], axis=1))
    assert res.depth[centre] == pytest.approx(0.003, abs=3e-4)
    assert res.penetrated[centre] and res.penetrated.sum() < len(box.vertices) * 0.05


def test_depth_colors():
    c = depth_colors(np.array([0.0, 0.001, 0.002]), np.array([False, True, True]))
    assert c.shape == (3, 4) and tuple(c[0, :3]) == (200, 200, 200)
    assert c[2, 1] < c[1, 1]  # deeper is redder
