"""graspkit.synth.geometry.SDFGrid: the dense-mesh path (KD-trees and ray parity) agrees with open3d's signed
distance."""

from __future__ import annotations

import numpy as np
import trimesh

import graspkit.synth.geometry as geometry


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
