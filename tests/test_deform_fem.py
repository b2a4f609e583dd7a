from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.optimize import brentq

from graspkit.deform.api import DeformConfig, deform_object
from graspkit.deform.fem import FemConfig, NeoHookeanSolver, lame, neo_hookean
from graspkit.deform.tetmesh import box_tets, tetrahedralize
from graspkit.errors import InputError, MeshError
from graspkit.geometry.solid import Solid


def test_neo_hookean_stress_and_tangent_match_finite_differences():
    rng = np.random.default_rng(0)
    f = np.eye(3) + 0.2 * rng.standard_normal((6, 3, 3))
    assert (np.linalg.det(f) > 0).all()
    mu, lam = lame(1e4, 0.35)
    psi, p, c = neo_hookean(f, mu, lam, project=False)
    eps = 1e-6
    for a in range(9):
        df = np.zeros(9)
        df[a] = eps
        df = df.reshape(3, 3)
        pp, ppk, _ = neo_hookean(f + df, mu, lam, tangent=False)
        pm, pmk, _ = neo_hookean(f - df, mu, lam, tangent=False)
        assert np.allclose((pp - pm) / (2 * eps), p.reshape(6, 9)[:, a], rtol=1e-6, atol=1e-6)
        assert np.allclose(((ppk - pmk) / (2 * eps)).reshape(6, 9), c[:, :, a], rtol=1e-5, atol=1e-3)
    # at rest: no stress, and the tangent is linear elasticity (mu I + mu transpose + lam trace)
    psi0, p0, c0 = neo_hookean(np.eye(3)[None], mu, lam)
    assert abs(psi0[0]) < 1e-12 and np.abs(p0).max() < 1e-9
    e = np.eye(3)
    lin = mu * np.einsum("ik,jl->ijkl", e, e) + mu * np.einsum("il,jk->ijkl", e, e) + lam * np.einsum("ij,kl->ijkl", e, e)
    assert np.allclose(c0[0], lin.reshape(9, 9))


def test_rigid_motions_are_in_the_stiffness_null_space():
    mesh = box_tets((0.02, 0.03, 0.01), (3, 4, 2))
    s = NeoHookeanSolver(mesh)
    g, k = s.gradient_hessian(mesh.nodes)
    assert np.abs(g).max() < 1e-12  # the rest state is in equilibrium
    modes = s.rigid_modes(mesh.nodes)  # 3 translations + 3 infinitesimal rotations
    rng = np.random.default_rng(1)
    scale = np.abs(k @ rng.standard_normal(k.shape[0])).max()
    assert np.abs(k @ modes).max() < 1e-10 * scale
    # and a finite rotation costs no energy and no force
    from scipy.spatial.transform import Rotation

    x = mesh.nodes @ Rotation.from_rotvec([0.3, -0.5, 0.8]).as_matrix().T + 0.01
    assert abs(s.energy(x)) < 1e-12 and np.abs(s.gradient_hessian(x, hessian=False)[0]).max() < 1e-9


@pytest.mark.parametrize("poisson", [0.3, 0.45])
def test_block_under_uniaxial_compression_matches_the_analytic_solution(poisson):
    size = 0.02
    mesh = box_tets((size, size, size), (4, 4, 4))
    cfg = FemConfig(young=5e4, poisson=poisson, max_newton=20, step_tol=1e-10, cg_tol=1e-10)
    s = NeoHookeanSolver(mesh, cfg)
    x = mesh.nodes
    stretch = 0.9  # 10 % compression along z
    bottom, top = np.flatnonzero(x[:, 2] < 1e-9), np.flatnonzero(x[:, 2] > size - 1e-9)
    corner = np.flatnonzero(np.linalg.norm(x, axis=1) < 1e-9)
    edge = np.flatnonzero((x[:, 2] < 1e-9) & (x[:, 1] < 1e-9) & (x[:, 0] > size - 1e-9))
    # frictionless plates: z fixed on the faces; x, y of one corner and y of a second pin the in-plane rigid modes
    dofs = np.concatenate([3 * bottom + 2, 3 * top + 2, 3 * corner, 3 * corner + 1, 3 * edge + 1])
    vals = np.concatenate([np.zeros(len(bottom)), np.full(len(top), stretch * size), [0.0, 0.0], [0.0]])
    res = s.solve(dofs, vals)
    mu, lam = lame(cfg.young, poisson)
    # uniaxial stress, F = diag(a, a, stretch): the lateral stress mu (a - 1/a) + lam ln(a^2 stretch) / a vanishes
    a = brentq(lambda a: mu * (a - 1 / a) + lam * np.log(a * a * stretch) / a, 0.5, 2.0)
    f = s.deformation_gradient(res.nodes)
    assert np.allclose(f, np.diag([a, a, stretch]), atol=1e-6)  # homogeneous, as P1 elements represent exactly
    lateral = (res.nodes[:, 0].max() - res.nodes[:, 0].min()) / size - 1
    assert abs(lateral - (a - 1)) < 0.02 * abs(a - 1)
    vol = mesh.volumes(res.nodes).sum() / mesh.volumes().sum() - 1
    assert abs(vol - (a * a * stretch - 1)) < 0.02 * abs(a * a * stretch - 1)
    assert res.min_j > 0


def test_tetrahedralize_keeps_the_surface_and_caches(tmp_path):
    ball = trimesh.creation.icosphere(3, radius=0.03)
    tm = tetrahedralize(ball.vertices, ball.faces, cache_dir=tmp_path)
    assert tm.n_surface == len(ball.vertices) and np.array_equal(tm.nodes[: tm.n_surface], ball.vertices)
    assert (tm.volumes() > 0).all() and abs(tm.volumes().sum() - ball.volume) < 1e-12
    assert len(list(tmp_path.glob("*.npz"))) == 1
    again = tetrahedralize(ball.vertices, ball.faces, cache_dir=tmp_path)
    assert np.array_equal(again.tets, tm.tets) and np.array_equal(again.nodes, tm.nodes)


def test_a_self_intersecting_surface_is_refused_and_leaves_no_litter(tmp_path, monkeypatch):
    # two overlapping balls concatenated (not united): TetGen rejects the crossing faces and, left to itself, writes
    # _skipped.face/.node into the working directory
    a = trimesh.creation.icosphere(2, radius=0.03)
    b = a.copy()
    b.apply_translation([0.03, 0, 0])
    both = trimesh.util.concatenate([a, b])
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    with pytest.raises(MeshError, match="self-intersections"):  # and the process lives on
        tetrahedralize(both.vertices, both.faces, cache_dir=tmp_path / "cache")
    assert list(work.iterdir()) == []
    assert not list(tmp_path.rglob("*.npz"))  # nothing cached for a failure


def _finger_press(depth: float):
    """A 5 cm ball and a capsule 'finger' (radius 8 mm) whose tip is ``depth`` below the north pole."""
    ball = trimesh.creation.icosphere(4, radius=0.05)
    finger = trimesh.creation.capsule(height=0.04, radius=0.008, count=[24, 24])
    finger.apply_translation([0, 0, 0.05 - depth + 0.008 + 0.02])
    return ball, finger


def test_a_1cm_press_on_a_sphere_inverts_nothing_and_ends_on_the_hand(tmp_path):
    ball, finger = _finger_press(0.01)
    res = deform_object(ball.vertices, ball.faces, finger.vertices, finger.faces,
                        DeformConfig(method="fem", cache_dir=str(tmp_path), method_options={"anchor": "far"}))
    assert res.solver["min_j"] > 0.0  # no element inverted
    assert res.n_constraints > 10 and res.contact_residual_mm < 1e-3
    assert len(list(tmp_path.glob("*.npz"))) == 1  # the tet mesh went to the cache folder
    hand = Solid(finger.vertices, finger.faces)
    sd = hand.signed_distance(res.vertices)
    contact = np.abs(sd) < 2e-4
    assert contact.sum() >= res.n_constraints  # the pressed vertices sit on the finger's surface
    assert sd.min() > -5e-4  # and nothing stays more than 0.5 mm inside it
    # the top is dented by the press; the far side does not move (anchored); the volume barely changes (nu = 0.3)
    top = np.argmax(ball.vertices[:, 2])
    assert 0.009 < ball.vertices[top, 2] - res.vertices[top, 2] < 0.011
    vol = trimesh.Trimesh(res.vertices, ball.faces).volume / ball.volume - 1
    assert -0.02 < vol < 0.0


def test_the_solver_inverts_no_tet_and_converges_on_a_press(tmp_path):
    from graspkit.deform.targets import contact_targets

    ball, finger = _finger_press(0.01)
    ct = contact_targets(ball.vertices, ball.faces, finger.vertices, finger.faces)
    tm = tetrahedralize(ball.vertices, ball.faces, cache_dir=tmp_path)
    res = NeoHookeanSolver(tm, FemConfig(max_newton=20)).press(ct.indices, ct.targets)
    vol = tm.volumes(res.nodes)
    assert (vol > 0).all()  # every tet keeps its orientation, recomputed from the nodes
    assert res.last_step_mm < 1e-3 and res.boundary_left_mm == 0.0  # converged, every target met
    assert np.abs(res.nodes[ct.indices] - ct.targets).max() < 1e-9
    # equilibrium: the net force on free nodes is tiny next to the contact forces
    s = NeoHookeanSolver(tm, FemConfig())
    g, _ = s.gradient_hessian(res.nodes, hessian=False)
    fixed = np.zeros(len(tm.nodes), bool)
    fixed[ct.indices] = True
    far = np.argsort(-np.linalg.norm(tm.nodes[: tm.n_surface] - ct.targets.mean(0), axis=1))[: int(0.1 * tm.n_surface)]
    fixed[far] = True
    g = g.reshape(-1, 3)
    assert np.abs(g[~fixed]).max() < 1e-2 * np.abs(g[fixed]).max()


def test_material_is_validated():
    with pytest.raises(InputError):
        lame(1e4, 0.5)
    with pytest.raises(InputError):
        lame(-1.0, 0.3)
