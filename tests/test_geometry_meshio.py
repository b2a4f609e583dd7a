from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import MESSY, YCB, requires_shared, sphere

from graspkit.errors import MeshError
from graspkit.geometry.meshio import atomic_path, load_mesh, resolve_scale, save_mesh


@requires_shared()
def test_textured_obj_without_texture_loads_and_seams_merge():
    lm = load_mesh(MESSY / "mustard_textured_seams.obj")
    assert lm.watertight
    assert len(lm.mesh.vertices) == 7866  # the published mesh has 10983 seam-split vertices
    assert any("UV seams" in r for r in lm.repairs)
    assert lm.mesh.volume > 0


@requires_shared()
def test_ycb_objects_load_in_metres():
    for p in sorted(YCB.glob("*.obj")):
        lm = load_mesh(p)
        assert lm.scale == 1.0, p
        assert 0.05 < lm.mesh.extents.max() < 0.35, p
        assert lm.watertight, p


@pytest.mark.parametrize(
    "name,content,msg",
    [
        ("empty.obj", b"", "empty"),
        ("garbage.ply", b"this is not a ply file\x00\x01", "not a readable"),
        ("nan.obj", b"v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "NaN"),
        ("inf.obj", b"v 0 0 0\nv inf 0 0\nv 0 1 0\nf 1 2 3\n", "NaN or infinite"),
        ("nofaces.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no faces"),
        ("mesh.xyz", b"0 0 0\n", "unsupported extension"),
        # indices numpy would wrap to the last vertex: OBJ's 0, a PLY's -1, and a PLY face past the vertex list
        ("zero.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "face index 0"),
        ("neg.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                    b"element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 -1\n", "corrupt"),
        ("past.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                     b"element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n", "corrupt"),
    ],
)
def test_bad_input_is_one_line_mesh_error(tmp_path, name, content, msg):
    p = tmp_path / name
    p.write_bytes(content)
    with pytest.raises(MeshError) as err:
        load_mesh(p)
    text = str(err.value)
    assert msg in text and str(p) in text and "\n" not in text


def test_truncated_ply_and_absurd_coordinates_are_refused(tmp_path):
    from conftest import SAMPLES

    data = (SAMPLES / "hand.ply").read_bytes()
    cut = tmp_path / "cut.ply"
    cut.write_bytes(data[: data.index(b"end_header") + 11 + 12 * 1000])  # mid-vertex-list
    claim = tmp_path / "claim.ply"
    claim.write_bytes(data.replace(b"element vertex 1610", b"element vertex 1000000000"))
    s = trimesh.creation.icosphere(2, 0.05)
    for name, v in (("huge.obj", s.vertices * 1e30), ("far.obj", s.vertices + 1e12), ("tiny.obj", s.vertices * 1e-9)):
        trimesh.Trimesh(v, s.faces, process=False).export(tmp_path / name)
    for name, msg in (("cut.ply", "truncated"), ("claim.ply", "declares 1000000000|not a readable"), ("huge.obj", "far beyond"), ("far.obj", "far beyond"),
                      ("tiny.obj", "across")):
        with pytest.raises(MeshError, match=msg):
            load_mesh(tmp_path / name, units="m")
    assert len(load_mesh(SAMPLES / "hand.ply").mesh.vertices) > 0


def test_missing_file_is_mesh_error(tmp_path):
    with pytest.raises(MeshError, match="no such file"):
        load_mesh(tmp_path / "nope.obj")


def test_degenerate_and_duplicate_faces_removed_winding_fixed(tmp_path):
    s = sphere(0.05, subdivisions=2)
    faces = s.faces.copy()
    faces[::7] = faces[::7, ::-1]  # flip some faces: inconsistent winding
    v = np.vstack([s.vertices, s.vertices[:1]])  # a duplicate vertex
    extra = np.array([[0, 0, 1], [faces[3][0], faces[3][1], faces[3][2]]])  # degenerate + duplicate
    m = trimesh.Trimesh(v, np.vstack([faces, extra]), process=False)
    p = tmp_path / "broken.ply"
    m.export(p)
    lm = load_mesh(p)
    assert lm.watertight and lm.mesh.is_winding_consistent
    assert len(lm.mesh.faces) == len(s.faces)
    assert lm.mesh.volume == pytest.approx(s.volume, rel=1e-6)  # PLY stores float32


@pytest.mark.parametrize("unit,factor", [("cm", 100.0), ("mm", 1000.0)])
def test_units_auto_converts_cm_and_mm(tmp_path, unit, factor):
    s = sphere(0.05, subdivisions=2)  # 10 cm ball
    s.apply_scale(factor)
    p = tmp_path / f"ball_{unit}.stl"
    s.export(p)
    lm = load_mesh(p, units="auto")
    assert lm.mesh.extents.max() == pytest.approx(0.10, rel=1e-3)
    assert any("converted to metres" in r for r in lm.repairs)
    kept = load_mesh(p, units="m")
    assert kept.mesh.extents.max() == pytest.approx(0.10 * factor, rel=1e-3)
    explicit = load_mesh(p, units=unit)
    assert explicit.mesh.extents.max() == pytest.approx(0.10, rel=1e-3)


def test_resolve_scale_keeps_plausible_metres():
    assert resolve_scale(0.2, "auto")[0] == 1.0
    assert resolve_scale(250.0, "auto")[0] == 0.001
    assert resolve_scale(30.0, "auto")[0] == 0.01


def test_multi_part_glb_concatenated_with_warning(tmp_path):
    scene = trimesh.Scene([sphere(0.02, (0, 0, 0), 2), sphere(0.02, (0.1, 0, 0), 2)])
    p = tmp_path / "two.glb"
    scene.export(p)
    lm = load_mesh(p)
    assert any("2 parts concatenated" in r for r in lm.repairs)
    assert lm.mesh.extents[0] == pytest.approx(0.14, rel=1e-3)


def test_point_cloud_ply(tmp_path, rng):
    pts = rng.normal(size=(50, 3)) * 0.05
    p = tmp_path / "cloud.ply"
    trimesh.PointCloud(pts).export(p)
    with pytest.raises(MeshError, match="point cloud"):
        load_mesh(p)
    lm = load_mesh(p, allow_points=True)
    assert lm.is_point_cloud and np.allclose(lm.points, pts, atol=1e-6)


def test_non_watertight_kept_but_flagged(tmp_path):
    s = sphere(0.05, subdivisions=2)
    m = trimesh.Trimesh(s.vertices, s.faces[:-5], process=False)
    p = tmp_path / "open.obj"
    m.export(p)
    lm = load_mesh(p)
    assert not lm.watertight and any("not watertight" in r for r in lm.repairs)


def test_save_mesh_atomic_and_keeps_vertex_order(tmp_path):
    s = sphere(0.05, subdivisions=2)
    out = save_mesh(s, tmp_path / "s.ply")
    back = trimesh.load(out, process=False)
    assert np.allclose(back.vertices, s.vertices)
    assert not list(tmp_path.glob(".*tmp*"))


def test_atomic_path_leaves_nothing_on_error(tmp_path):
    final = tmp_path / "out.npz"
    with pytest.raises(RuntimeError):
        with atomic_path(final) as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError("interrupted")
    assert not final.exists() and not list(tmp_path.iterdir())


def test_close_holes_caps_a_cylinder_without_its_lid_and_refuses_a_sheet():
    import trimesh

    from graspkit.geometry.meshio import close_holes

    cyl = trimesh.creation.cylinder(radius=0.03, height=0.1, sections=32)
    lidless = trimesh.Trimesh(cyl.vertices, cyl.faces[cyl.triangles_center[:, 2] < 0.049], process=False)
    assert not lidless.is_watertight
    closed, holes = close_holes(lidless)
    assert holes == 1 and closed.is_watertight
    assert closed.volume == pytest.approx(cyl.volume, rel=1e-9)  # the lid was a fan from its centre too
    np.testing.assert_array_equal(closed.faces[:len(lidless.faces)], lidless.faces)  # the mesh's own faces first, unchanged
    np.testing.assert_array_equal(closed.vertices[:len(lidless.vertices)], lidless.vertices)
    sheet = trimesh.Trimesh([[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0], [0, 0.1, 0]], [[0, 1, 2], [0, 2, 3]], process=False)
    same, holes = close_holes(sheet)  # closing a flat sheet encloses nothing
    assert holes == 0 and same is sheet


def test_meshes_over_the_face_limit_are_refused_by_name(tmp_path, monkeypatch):
    """A PLY header or binary STL declaring more faces than the limit is refused before parsing (a 20 M-face scan
    would not fit in memory); a parsed mesh over it too; GRASPKIT_MAX_FACES moves the limit."""
    import struct

    import trimesh

    from graspkit.errors import MeshError
    from graspkit.geometry.meshio import load_mesh

    head = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n" \
           "element face 20000000\nproperty list uchar int vertex_indices\nend_header\n"
    (tmp_path / "scan.ply").write_bytes(head.encode() + b"\0" * 64)  # the header of a 20 M-face scan, the body cut off
    with pytest.raises(MeshError, match="20,000,000 faces, more than graspkit's limit of 10,000,000"):
        load_mesh(tmp_path / "scan.ply")
    stl = b"\0" * 80 + struct.pack("<I", 20_000_000)
    (tmp_path / "scan.stl").write_bytes(stl)
    with pytest.raises(MeshError):  # a count that does not match the size is not trusted: refused as unreadable instead
        load_mesh(tmp_path / "scan.stl")
    box = trimesh.creation.box((0.05, 0.05, 0.05))
    box.export(tmp_path / "box.stl")
    box.export(tmp_path / "box.obj")
    monkeypatch.setenv("GRASPKIT_MAX_FACES", "10")
    with pytest.raises(MeshError, match="12 faces, more than graspkit's limit of 10.*GRASPKIT_MAX_FACES"):
        load_mesh(tmp_path / "box.stl")  # refused from the STL's count
    with pytest.raises(MeshError, match="12 faces"):
        load_mesh(tmp_path / "box.obj")  # refused once parsed
    monkeypatch.setenv("GRASPKIT_MAX_FACES", "12")
    assert len(load_mesh(tmp_path / "box.obj").mesh.faces) == 12


def test_an_object_too_small_to_grasp_is_told_so_before_its_holes(tmp_path):
    import trimesh

    from graspkit.errors import MeshError
    from graspkit.geometry.meshio import load_closed_mesh

    m = trimesh.creation.icosphere(subdivisions=2, radius=1e-6)  # 2 micrometres, and open
    m.faces = m.faces[:-3]
    m.export(tmp_path / "dust.obj")
    with pytest.raises(MeshError, match="too small for a hand to grasp"):
        load_closed_mesh(tmp_path / "dust.obj")
    trimesh.creation.icosphere(subdivisions=2, radius=0.02).export(tmp_path / "ball.obj")
    lm = load_closed_mesh(tmp_path / "ball.obj")
    assert lm.mesh.is_watertight and lm.units_record() == {"file": "ball.obj", "units": "m", "scale_to_m": 1.0}


def test_the_units_record_names_the_factor_applied(tmp_path):
    import trimesh

    from graspkit.geometry.meshio import load_mesh

    trimesh.creation.icosphere(subdivisions=2, radius=30.0).export(tmp_path / "ball_mm.obj")  # 60 mm across
    assert load_mesh(tmp_path / "ball_mm.obj").units_record() == {"file": "ball_mm.obj", "units": "mm", "scale_to_m": 0.001}
    assert load_mesh(tmp_path / "ball_mm.obj", units="cm").units_record()["units"] == "cm"


def test_a_hole_pinched_at_a_vertex_is_widened_and_closed():
    """Two holes meeting at one vertex (a scan's ragged open bottom): the rims are not simple loops until the faces
    round that vertex go; then each is fanned, and the object is closed with about its volume."""
    import trimesh

    from graspkit.geometry.meshio import _pinched_vertices, close_holes

    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.03)
    v = 0
    fan = np.flatnonzero((ball.faces == v).any(1))
    a = fan[0]
    b = next(f for f in fan[1:] if len(set(ball.faces[a]) & set(ball.faces[f])) == 1)  # shares only the vertex v
    open_ball = trimesh.Trimesh(ball.vertices, np.delete(ball.faces, [a, b], axis=0), process=False)
    assert list(_pinched_vertices(open_ball)) == [v]
    closed, holes = close_holes(open_ball)
    assert closed.is_watertight and holes >= 1 and abs(closed.volume - ball.volume) < 0.02 * ball.volume
