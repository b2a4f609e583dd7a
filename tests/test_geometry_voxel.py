from __future__ import annotations

import numpy as np
import pytest
from conftest import sphere
from scipy.spatial import cKDTree

from graspkit.errors import InputError, SchemaError
from graspkit.geometry.solid import vertex_normals
from graspkit.geometry.voxel import HierarchyConfig, VoxelHierarchy, build_hierarchy, object_size


def test_hierarchy_levels_sizes_and_mappings():
    s = sphere(0.05, subdivisions=5)  # 10 cm ball, 10242 vertices
    h = build_hierarchy(s)
    assert h.object_size == pytest.approx(0.10, rel=1e-3)
    assert [lv.voxel_size for lv in h.levels] == pytest.approx([0.0, 0.10 / 16, 0.10 / 8], rel=1e-3)
    n = [len(lv.vertices) for lv in h.levels]
    assert n[0] == len(s.vertices) and n[0] > n[1] > n[2] > 10
    assert np.array_equal(h.levels[0].vertices, s.vertices)
    for i, m in enumerate(h.maps):
        assert m.shape == (n[i],) and m.min() >= 0 and m.max() < n[i + 1]
        # T_l is the nearest vertex of the next level
        d_map = np.linalg.norm(h.levels[i].vertices - h.levels[i + 1].vertices[m], axis=1)
        d_nn, _ = cKDTree(h.levels[i + 1].vertices).query(h.levels[i].vertices)
        assert np.allclose(d_map, d_nn)
        # every coarse vertex lies within one voxel of some fine vertex mapped to it
        assert d_map.max() < 1.5 * h.levels[i + 1].voxel_size
    for lv in h.levels:
        # coarse levels stay on the sphere within a voxel, normals are unit and outward
        r = np.linalg.norm(lv.vertices, axis=1)
        assert np.abs(r - 0.05).max() < max(lv.voxel_size, 1e-6)
        assert np.allclose(np.linalg.norm(lv.normals, axis=1), 1.0)
        assert (np.einsum("ij,ij->i", lv.normals, lv.vertices / r[:, None]) > 0.8).mean() > 0.95


def test_save_load_roundtrip(tmp_path):
    h = build_hierarchy(sphere(0.05, subdivisions=3))
    p = h.save(tmp_path / "s.voxels.npz")
    back = VoxelHierarchy.load(p)
    assert back.object_size == h.object_size and back.config.fractions == h.config.fractions
    for a, b in zip(h.levels, back.levels):
        assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    for a, b in zip(h.maps, back.maps):
        assert np.array_equal(a, b)


def test_load_rejects_other_npz(tmp_path):
    p = tmp_path / "x.npz"
    np.savez(p, a=np.zeros(3))
    with pytest.raises(SchemaError, match="expected a 'graspkit.voxel_hierarchy'"):
        VoxelHierarchy.load(p)


def test_bad_fractions():
    with pytest.raises(InputError):
        build_hierarchy(sphere(0.05, subdivisions=2), HierarchyConfig(fractions=(0.1, 0.05)))


def test_vertex_normals_of_sphere_point_outward():
    s = sphere(0.05, subdivisions=3)
    n = vertex_normals(s.vertices, s.faces)
    assert (np.einsum("ij,ij->i", n, s.vertices / 0.05) > 0.999).all()
    assert object_size(s.vertices) == pytest.approx(0.1, rel=1e-3)
