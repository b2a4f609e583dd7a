"""graspkit.geometry.sdf.SDFGrid: the dense-mesh path (KD-trees and ray parity) and the banded one (libigl) agree with
open3d's signed distance."""

from __future__ import annotations

import numpy as np
import trimesh

import graspkit.geometry.sdf as geometry


def test_dense_mesh_sdf_matches_the_exact_one(monkeypatch):
    m = trimesh.creation.icosphere(subdivisions=5, radius=0.04)  # 20 k faces, edges of about 2.4 mm
    exact = geometry.SDFGrid.from_mesh(m.vertices, m.faces, resolution=32).values.numpy()
    monkeypatch.setattr(geometry, "DENSE_FACES", 1000)
    dense = geometry.SDFGrid.from_mesh(m.vertices, m.faces, resolution=32).values.numpy()
    edge = float(m.edges_unique_length.max())
    near = np.abs(exact) < geometry.DENSE_BAND_M
    assert np.abs(dense - exact)[near].max() <= edge / 2  # near the surface: at most half an edge
    assert np.abs(dense - exact).max() < 0.005  # farther: the coarse sample's spacing
    assert (np.sign(dense) == np.sign(exact))[np.abs(exact) > 1e-4].all()  # the same inside and outside


def test_banded_sdf_is_exact_near_the_surface_and_a_lower_bound_beyond():
    """``band_m``: the grid nodes within the band of a mug-like solid (a box with a handle) are open3d's exact signed
    distance (the banded grid's come from libigl); the others keep their sign and never read farther from the surface
    than they are."""
    m = trimesh.util.concatenate([trimesh.creation.box([0.08, 0.06, 0.1]),
                                  trimesh.creation.box([0.02, 0.02, 0.06], trimesh.transformations.translation_matrix([0.05, 0, 0]))])
    m = trimesh.boolean.union([trimesh.creation.box([0.08, 0.06, 0.1]),
                               trimesh.creation.box([0.03, 0.02, 0.06], trimesh.transformations.translation_matrix([0.05, 0, 0]))], engine="manifold")
    exact = geometry.SDFGrid.from_mesh(m.vertices, m.faces, resolution=40, margin=0.05).values.numpy()
    banded = geometry.SDFGrid.from_mesh(m.vertices, m.faces, resolution=40, margin=0.05, band_m=0.01).values.numpy()
    near = np.abs(exact) < 0.01
    assert 0.05 < near.mean() < 0.5
    assert np.abs(banded - exact)[near].max() < 1e-6
    assert (np.sign(banded) == np.sign(exact))[np.abs(exact) > 1e-4].all()
    assert (np.abs(banded) <= np.abs(exact) + 1e-6).all() and (np.abs(banded) >= 0.01 - 1e-6)[~near].all()
    assert (np.abs(banded) < np.abs(exact) - 1e-3).any()  # beyond the band it is a bound, not the distance


def test_banded_sdf_ignores_zero_area_faces():
    """A zero-area face (a repeated corner, a sliver along an edge) has no normal; the banded grid's pseudonormal
    signs stay those of the clean mesh (without the filter, 2,425 nodes of this 32^3 grid read inside a box of 1,000)."""
    b = trimesh.creation.box((0.05, 0.05, 0.05))
    v, f = np.asarray(b.vertices), np.asarray(b.faces)
    v2 = np.vstack([v, (v[f[0, 0]] + v[f[0, 1]]) / 2])
    f2 = np.vstack([f, [[f[0, 0], f[0, 1], len(v)], [f[0, 0], f[0, 0], f[0, 1]]]])
    clean = geometry.SDFGrid.from_mesh(v, f, resolution=32, margin=0.05, band_m=0.02).values.numpy()
    messy = geometry.SDFGrid.from_mesh(v2, f2, resolution=32, margin=0.05, band_m=0.02).values.numpy()
    assert (clean < 0).sum() == 1000 and np.array_equal(np.sign(messy), np.sign(clean))
    assert np.abs(messy - clean).max() < 1e-6


def test_a_noisy_scans_grid_has_the_right_sign_everywhere(tmp_path):
    """A dense, noisy, closed scan (the broad set's bottle, its ragged bottom fanned): libigl's pseudonormal sign read
    a third of its box as inside; the grid notices from the object's volume and signs by the winding number."""
    import torch

    from graspkit.geometry.meshio import load_closed_mesh, save_mesh
    from graspkit.geometry.solid import Solid
    from graspkit.metrics.heldout import build_broad

    save_mesh(build_broad("scan_bottle"), tmp_path / "scan.obj")
    m = load_closed_mesh(tmp_path / "scan.obj").mesh
    grid = geometry.SDFGrid.from_mesh(np.asarray(m.vertices), np.asarray(m.faces), 48, 0.05, band_m=0.01)
    pts = np.random.default_rng(0).uniform(m.bounds[0] - 0.05, m.bounds[1] + 0.05, (5000, 3))
    inside = Solid(m.vertices, m.faces).inside(pts)
    assert ((grid(torch.as_tensor(pts, dtype=torch.float32)).numpy() < 0) != inside).mean() < 0.01
