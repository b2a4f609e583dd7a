"""fem
===

Quasi-static compressible Neo-Hookean FEM on linear tetrahedra (P1), graspkit's physically grounded deformation and
the ground truth of ``graspkit synth-deform``. Written here on numpy/scipy/pyamg because no maintained Python FEM
package offers a CPU projected-Newton solver with Dirichlet contact targets at this speed (NVIDIA Warp's FEM, Newton
and libigl's tetrahedral ARAP were slower or inverted elements on these presses).

Energy density (Bonet and Wood; Smith et al. 2019 call it the "stable" form's ancestor), F the deformation gradient,
J = det F, Lamé parameters (mu, lam) from Young's modulus E and Poisson's ratio nu::

    psi(F) = mu/2 (|F|^2 - 3) - mu ln J + lam/2 (ln J)^2
    P(F)   = mu (F - F^-T) + lam ln J F^-T

Newton: the per-element tangent dP/dF (9 x 9) is projected to positive semi-definite (eigenvalues clamped at 0), the
stiffness is assembled once per step into a fixed CSR pattern, and the free block is solved with conjugate gradients
preconditioned by smoothed-aggregation AMG (pyamg; rigid-body near-null modes), the hierarchy built once per solve
and reused across steps. Each step also carries the remaining Dirichlet displacement; backtracking halves the step
until no element inverts (J > ``min_j``) and, once every target is reached, until the energy decreases.

Rigid modes are pinned by anchors (``anchor="far"``: the nodes farthest from the contact are held at rest, as a table
or the other hand would) or by a weak elastic pull of every node to rest (``anchor="pull"``, stiffness
``pull * E / L^2`` per unit volume, L the bounding-box diagonal).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from graspkit.deform.tetmesh import TetMesh
from graspkit.errors import InputError

log = logging.getLogger(__name__)


@dataclass
class FemConfig:
    """Material and solver settings."""

    #: Young's modulus, Pa (soft foam / plush: 10-100 kPa). Under pure displacement loading only nu changes the shape.
    young: float = 5.0e4
    #: Poisson's ratio (0.3: foam-like; 0.45: nearly incompressible rubber).
    poisson: float = 0.3
    #: Newton steps at most (on a 1 cm press into a 5 cm ball: 4 steps 0.002 mm mean / 0.04 mm max from converged, 5 steps 0.001 / 0.02).
    max_newton: int = 5
    #: Stop when the largest free-node step is below this, metres.
    step_tol: float = 1e-6
    #: Relative tolerance of the preconditioned CG per Newton step (inexact Newton: 1e-4 and 1e-6 land within 0.1 um).
    cg_tol: float = 1e-4
    #: Systems with at most this many free dofs are solved by sparse LU instead of AMG-PCG.
    direct_max_dofs: int = 6000
    #: CG iterations at most per step.
    cg_maxiter: int = 400
    #: Smallest volume ratio J accepted in the line search (elements may compress to 5 %, never invert).
    min_j: float = 0.05
    #: How rigid modes are pinned: "far" (anchors) or "pull" (weak pull to rest).
    anchor: str = "far"
    #: anchor="far": fraction of the surface vertices, farthest from the contact centroid, held at rest.
    anchor_fraction: float = 0.1
    #: anchor="pull": spring stiffness per unit volume as a fraction of E / L^2.
    pull: float = 1e-3
    #: Newton steps of a re-check solve (warm-started from the first solve, so it needs fewer).
    recheck_newton: int = 3


@dataclass
class FemResult:
    """nodes (N, 3) float64 metres (the first ``n_surface`` are the surface vertices); newton_steps; residual_n (largest
    net force on a free node, N); last_step_mm (largest free-node move of the last step); min_j (smallest element volume
    ratio); boundary_left_mm (Dirichlet displacement not reached, 0 when every target is met); seconds."""

    nodes: np.ndarray
    newton_steps: int
    residual_n: float
    last_step_mm: float
    min_j: float
    boundary_left_mm: float
    seconds: float


def lame(young: float, poisson: float) -> tuple[float, float]:
    """(mu, lam), Pa."""
    if not (young > 0 and -1.0 < poisson < 0.5):
        raise InputError(f"material must have E > 0 and -1 < nu < 0.5 (got E={young}, nu={poisson})")
    return young / (2 * (1 + poisson)), young * poisson / ((1 + poisson) * (1 - 2 * poisson))


def _inv_det(f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    det = np.linalg.det(f)
    return np.linalg.inv(f), det


def neo_hookean(f: np.ndarray, mu: float, lam: float, tangent: bool = True, project: bool = True):
    """Energy density psi (T,), first Piola stress P (T, 3, 3) and, if ``tangent``, dP/dF (T, 9, 9) (row-major
    flattening of F), PSD-projected if ``project``. ``f`` (T, 3, 3) deformation gradients with det > 0."""
    finv, j = _inv_det(f)
    lnj = np.log(j)
    psi = 0.5 * mu * (np.einsum("tij,tij->t", f, f) - 3.0) - mu * lnj + 0.5 * lam * lnj**2
    fit = np.swapaxes(finv, 1, 2)  # F^-T
    p = mu * (f - fit) + (lam * lnj)[:, None, None] * fit
    if not tangent:
        return psi, p, None
    t = len(f)
    # dP = mu dF + (mu - lam ln J) F^-T dF^T F^-T + lam tr(F^-1 dF) F^-T
    # d[F^-T dF^T F^-T]_ij / dF_lk = Finv_ki Finv_jl  ->  H[(i,j),(l,k)]
    h = np.einsum("tki,tjl->tijlk", finv, finv).reshape(t, 9, 9)
    g = fit.reshape(t, 9)
    c = (mu - lam * lnj)[:, None, None] * h + lam * g[:, :, None] * g[:, None, :]
    c += mu * np.eye(9)
    if project:
        w, q = np.linalg.eigh(0.5 * (c + np.swapaxes(c, 1, 2)))
        if (w < 0).any():
            c = np.einsum("tij,tj,tkj->tik", q, np.maximum(w, 0.0), q)
    return psi, p, c


class NeoHookeanSolver:
    """Precomputed P1 operators of one tet mesh; ``solve`` presses it into given Dirichlet targets."""

    def __init__(self, mesh: TetMesh, config: FemConfig | None = None):
        self.mesh = mesh
        self.cfg = config or FemConfig()
        self.mu, self.lam = lame(self.cfg.young, self.cfg.poisson)
        x = mesh.nodes
        p = x[mesh.tets]  # (T, 4, 3)
        dm = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0], p[:, 3] - p[:, 0]], axis=2)  # (T, 3, 3) columns = edges
        self.vol = np.linalg.det(dm) / 6.0
        if (self.vol <= 0).any():
            raise InputError(f"tet mesh has {(self.vol <= 0).sum()} degenerate or inverted elements at rest")
        dminv = np.linalg.inv(dm)  # rows: gradients of the shape functions 1..3
        self.grad = np.concatenate([-dminv.sum(1, keepdims=True), dminv], axis=1)  # (T, 4, 3) dN_a/dX
        n = len(x)
        self.n_dof = 3 * n
        # B (T, 9, 12): dF_kj / dx_(a,k) = grad N_a[j], so K_e = vol B^T (dP/dF) B
        self._b = np.zeros((len(p), 9, 12))
        for k in range(3):
            for j in range(3):
                self._b[:, 3 * k + j, k::3] = self.grad[:, :, j]
        edof = (3 * mesh.tets[:, :, None] + np.arange(3)).reshape(-1, 12)  # (T, 12) element dofs, a*3+k
        self._edof = edof
        rows = np.broadcast_to(edof[:, :, None], (len(edof), 12, 12)).ravel()
        cols = np.broadcast_to(edof[:, None, :], (len(edof), 12, 12)).ravel()
        keys, self._inv = np.unique(rows.astype(np.int64) * self.n_dof + cols, return_inverse=True)
        self._rows, self._cols = keys // self.n_dof, keys % self.n_dof
        self._nnz = len(keys)
        self.lumped = np.bincount(mesh.tets.ravel(), weights=np.repeat(self.vol / 4.0, 4), minlength=n)  # (N,) m^3
        self.length = float(np.linalg.norm(x.max(0) - x.min(0)))

    def set_material(self, young: float, poisson: float) -> None:
        """Change E (Pa) and nu; the mesh operators are kept."""
        self.mu, self.lam = lame(young, poisson)
        self.cfg.young, self.cfg.poisson = young, poisson

    # -- element kinematics -------------------------------------------------------------------------------------------
    def deformation_gradient(self, x: np.ndarray) -> np.ndarray:
        """(T, 3, 3) F = sum_a x_a (x) grad N_a for nodes ``x`` (N, 3)."""
        return np.einsum("tai,taj->tij", x[self.mesh.tets], self.grad)

    def energy(self, x: np.ndarray, pull_w: np.ndarray | None = None, rest: np.ndarray | None = None) -> float:
        """Total elastic (+ quadratic pull of dof i to ``rest`` (3N,) with stiffness ``pull_w`` (3N,) N/m) energy, J.
        inf if an element inverts."""
        f = self.deformation_gradient(x)
        if (np.linalg.det(f) <= 0).any():
            return np.inf
        psi, _, _ = neo_hookean(f, self.mu, self.lam, tangent=False)
        e = float(psi @ self.vol)
        if pull_w is not None:
            e += 0.5 * float(pull_w @ (x.ravel() - rest) ** 2)
        return e

    def gradient_hessian(self, x: np.ndarray, hessian: bool = True, project: bool = True):
        """Energy gradient (3N,) N and stiffness (3N, 3N) CSR, N/m."""
        f = self.deformation_gradient(x)
        _, p, c = neo_hookean(f, self.mu, self.lam, tangent=hessian, project=project)
        fe = self.vol[:, None, None] * np.einsum("tkj,taj->tak", p, self.grad)  # (T, 4, 3)
        g = np.bincount(self._edof.ravel(), weights=fe.ravel(), minlength=self.n_dof)
        if not hessian:
            return g, None
        ke = np.matmul(np.matmul(np.swapaxes(self._b, 1, 2), c), self._b) * self.vol[:, None, None]  # (T, 12, 12)
        data = np.bincount(self._inv, weights=ke.ravel(), minlength=self._nnz)
        k = sp.csr_matrix((data, (self._rows, self._cols)), shape=(self.n_dof, self.n_dof))
        return g, k

    def rigid_modes(self, x: np.ndarray) -> np.ndarray:
        """(3N, 6) translations and infinitesimal rotations about the centroid of nodes ``x``."""
        c = x - x.mean(0)
        b = np.zeros((len(x), 3, 6))
        for k in range(3):
            b[:, k, k] = 1.0
        b[:, 1, 3], b[:, 2, 3] = -c[:, 2], c[:, 1]
        b[:, 0, 4], b[:, 2, 4] = c[:, 2], -c[:, 0]
        b[:, 0, 5], b[:, 1, 5] = -c[:, 1], c[:, 0]
        return b.reshape(-1, 6)

    # -- solve --------------------------------------------------------------------------------------------------------
    def solve(self, fixed_dofs: np.ndarray, values: np.ndarray, x0: np.ndarray | None = None, pull: bool = False,
              max_newton: int | None = None) -> FemResult:
        """Equilibrium with dofs ``fixed_dofs`` (D,) (node * 3 + axis) at ``values`` (D,) metres; the rest free.

        ``x0`` (N, 3) warm start (default: rest); ``pull`` adds the weak pull to rest (FemConfig.pull)."""
        import pyamg
        from scipy.sparse.linalg import LinearOperator, cg, splu

        t0 = time.perf_counter()
        cfg = self.cfg
        x = (self.mesh.nodes if x0 is None else x0).astype(np.float64).ravel().copy()
        fixed = np.asarray(fixed_dofs, dtype=np.int64)
        values = np.asarray(values, dtype=np.float64)
        free = np.setdiff1d(np.arange(self.n_dof), fixed)
        pull_k = cfg.pull * cfg.young / self.length**2 if pull else 0.0
        pull_w = np.repeat(self.lumped, 3) * pull_k
        rest = self.mesh.nodes.ravel()
        quadratic = bool(pull_w.any())  # the pull to rest: one quadratic term, pull_w (3N,) N/m, towards rest
        ml = None
        steps, last_step, residual = 0, np.inf, np.inf

        def grad_hess(xf, hessian=True):
            g, k = self.gradient_hessian(xf.reshape(-1, 3), hessian=hessian)
            if quadratic:
                g = g + pull_w * (xf - rest)
                if k is not None:
                    k = k + sp.diags(pull_w)
            return g, k

        for steps in range(1, (max_newton or cfg.max_newton) + 1):
            g, k = grad_hess(x)
            d_fix = values - x[fixed]
            kff = k[free][:, free]
            rhs = -g[free] - (k[free][:, fixed] @ d_fix if len(fixed) else 0.0)
            if len(free) <= cfg.direct_max_dofs:  # small systems: a sparse LU is faster than building an AMG hierarchy
                # the projected stiffness is symmetric positive definite: symmetric mode with a minimum-degree ordering of
                # K + K^T and no pivoting is the Cholesky-like path of SuperLU, half the time of the default COLAMD
                # ordering with partial pivoting (0.10 against 0.20 s at 6,300 dofs) for the same solution to 1e-14
                d_free = splu(kff.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True}).solve(rhs)
            else:
                if ml is None:
                    near_null = self.rigid_modes(x.reshape(-1, 3))[free]
                    # splu on the coarsest level: pinv (the default) is dense and stalls when aggregation stops early
                    ml = pyamg.smoothed_aggregation_solver(kff, B=near_null, max_coarse=500, coarse_solver="splu")
                    pre = ml.aspreconditioner(cycle="V")
                d_free, info = cg(kff, rhs, rtol=cfg.cg_tol, maxiter=cfg.cg_maxiter, M=LinearOperator(kff.shape, matvec=pre.matvec))
                if info > 0:
                    log.debug("CG stopped after %d iterations", info)
            delta = np.zeros(self.n_dof)
            delta[free], delta[fixed] = d_free, d_fix
            e0 = self.energy(x.reshape(-1, 3), pull_w, rest) if np.abs(d_fix).max(initial=0) < 1e-12 else None
            slope = float(g @ delta)
            if not np.isfinite(delta).all():
                log.warning("FEM: the linear solve diverged at Newton step %d; keeping the last state", steps)
                break
            alpha, accepted = 1.0, False
            while alpha > 1e-4:
                xn = x + alpha * delta
                jn = np.linalg.det(self.deformation_gradient(xn.reshape(-1, 3)))
                if jn.min() > cfg.min_j:
                    if e0 is None or self.energy(xn.reshape(-1, 3), pull_w, rest) <= e0 + 1e-4 * alpha * slope:
                        accepted = True
                        break
                alpha *= 0.5
            if not accepted:
                log.debug("FEM: line search found no admissible step at Newton step %d", steps)
                last_step = 0.0
                break
            x = x + alpha * delta
            last_step = float(np.abs(alpha * d_free).max(initial=0.0))
            if alpha == 1.0 and last_step < cfg.step_tol:
                break
        g, _ = grad_hess(x, hessian=False)
        residual = float(np.abs(g[free]).max(initial=0.0))
        nodes = x.reshape(-1, 3)
        min_j = float(np.linalg.det(self.deformation_gradient(nodes)).min())
        left = float(np.abs(values - x[fixed]).max(initial=0.0)) * 1000.0
        return FemResult(nodes, steps, residual, last_step * 1000.0, min_j, left, time.perf_counter() - t0)

    def press(self, constraint_idx: np.ndarray, targets: np.ndarray, x0: np.ndarray | None = None, max_newton: int | None = None) -> FemResult:
        """Move surface vertices ``constraint_idx`` (C,) to ``targets`` (C, 3) metres, rigid modes pinned by the config's
        anchor; returns the equilibrium."""
        cfg = self.cfg
        idx = np.asarray(constraint_idx, dtype=np.int64)
        tgt = np.asarray(targets, dtype=np.float64).reshape(-1, 3)
        nodes = self.mesh.nodes
        pull = cfg.anchor == "pull"
        if cfg.anchor == "far":
            surf = nodes[: self.mesh.n_surface]
            centre = tgt.mean(0) if len(tgt) else surf.mean(0)
            n_far = max(1, int(cfg.anchor_fraction * len(surf)))
            far = np.argsort(-np.linalg.norm(surf - centre, axis=1))[:n_far]
            far = np.setdiff1d(far, idx)
            idx_all = np.concatenate([idx, far])
            tgt = np.concatenate([tgt, nodes[far]])
        elif cfg.anchor == "pull":
            idx_all = idx
        else:
            raise InputError(f"unknown FEM anchor {cfg.anchor!r}; use 'far' or 'pull'")
        dofs = (3 * idx_all[:, None] + np.arange(3)).ravel()
        return self.solve(dofs, tgt.ravel(), x0=x0, pull=pull, max_newton=max_newton)


def deform_fem(mesh: TetMesh, constraint_idx: np.ndarray, targets: np.ndarray, config: FemConfig | None = None,
               x0: np.ndarray | None = None) -> FemResult:
    """One press: the surface vertices ``constraint_idx`` go to ``targets`` (C, 3) metres."""
    return NeoHookeanSolver(mesh, config).press(constraint_idx, targets, x0=x0)
