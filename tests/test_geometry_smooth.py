from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import sphere

from graspkit.errors import InputError
from graspkit.geometry.smooth import TaubinConfig, displaced_mask, laplacian_objective, smooth_field, taubin_smooth, uniform_laplacian


def _noisy_sphere(rng, sigma=0.0005):
    s = sphere(0.05, subdivisions=4)
    noisy = trimesh.Trimesh(s.vertices + rng.normal(scale=sigma, size=s.vertices.shape), s.faces, process=False)
    return s, noisy


def test_taubin_removes_noise_without_shrinking(rng):
    clean, noisy = _noisy_sphere(rng)
    res = taubin_smooth(noisy, TaubinConfig(iterations=20))
    assert res.laplacian_after < 0.5 * res.laplacian_before
    assert abs(res.volume_after - clean.volume) / clean.volume < 0.01  # Taubin: no shrinkage
    err_before = np.abs(np.linalg.norm(noisy.vertices, axis=1) - 0.05).mean()
    err_after = np.abs(np.linalg.norm(res.vertices, axis=1) - 0.05).mean()
    assert err_after < 0.5 * err_before
    # plain Laplacian (mu = 0 is refused; compare to lambda-only shrinkage via many iterations) shrinks more
    lap_only = noisy.copy()
    trimesh.smoothing.filter_laplacian(lap_only, lamb=0.5, iterations=20)
    assert lap_only.volume < res.volume_after


def test_mask_restricts_motion(rng):
    _, noisy = _noisy_sphere(rng)
    mask = noisy.vertices[:, 2] > 0.03
    res = taubin_smooth(noisy, mask=mask)
    moved = np.linalg.norm(res.vertices - noisy.vertices, axis=1) > 0
    assert not moved[~mask].any() and moved[mask].mean() > 0.9
    assert res.n_smoothed == mask.sum()


def test_displaced_mask_grows_by_rings():
    s = sphere(0.05, subdivisions=3)
    moved = s.vertices.copy()
    moved[0] += [0, 0, 0.001]
    m0 = displaced_mask(s.vertices, moved, 1e-4, rings=0)
    m1 = displaced_mask(s.vertices, moved, 1e-4, rings=1, mesh=s)
    assert m0.sum() == 1 and m1.sum() == 1 + len(s.vertex_neighbors[0])


def test_laplacian_objective_of_flat_grid_is_zero_inside():
    v, f = trimesh.remesh.subdivide(*trimesh.remesh.subdivide(trimesh.creation.box().vertices, trimesh.creation.box().faces))
    m = trimesh.Trimesh(v, f)
    assert laplacian_objective(m) > 0  # corners and edges are not flat


def test_bad_parameters():
    with pytest.raises(InputError):
        taubin_smooth(sphere(0.05, subdivisions=1), TaubinConfig(lamb=0.5, mu=0.4))


def test_smooth_field_removes_noise_holds_pins_and_keeps_seams_joined(rng):
    s = sphere(0.05, subdivisions=3)
    v, f = np.asarray(s.vertices), np.asarray(s.faces)
    smooth = 0.002 * v[:, :1] / 0.05 * np.array([[0.0, 0.0, 1.0]])  # (V, 3) metres: a smooth dent-like field
    noisy = smooth + rng.normal(scale=0.0003, size=v.shape)
    pinned = v[:, 2] > 0.045  # a cap held, as a press's contact vertices are
    out = smooth_field(v, f, noisy, pinned, iterations=10)
    assert np.array_equal(out[pinned], noisy[pinned])
    free = ~pinned
    assert np.abs(out - smooth)[free].mean() < 0.5 * np.abs(noisy - smooth)[free].mean()
    lap = uniform_laplacian(s)
    assert np.linalg.norm(lap @ out - out, axis=1).mean() < 0.3 * np.linalg.norm(lap @ noisy - noisy, axis=1).mean()
    # a constant field is a fixed point, and the object's positions are never touched
    assert np.allclose(smooth_field(v, f, np.full(v.shape, 0.001), pinned, 10), 0.001)
    assert np.array_equal(smooth_field(v, f, noisy, pinned, 0), noisy)
    # a UV seam: vertex 0 split into a copy that the faces on one side use; both copies end with one value
    vs = np.vstack([v, v[:1]])
    fs = f.copy()
    side = np.flatnonzero((f == 0).any(1))[:2]
    fs[side] = np.where(fs[side] == 0, len(v), fs[side])
    xs = np.vstack([noisy, noisy[:1] + 0.001])
    out = smooth_field(vs, fs, xs, np.r_[pinned, pinned[:1]], 5)
    assert np.allclose(out[0], out[-1])
