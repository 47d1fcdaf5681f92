"""Linear time-varying MPC of the relative translational state in G (paper section 4).

State x = [p_G_A, v_G_A] (6), input u = thrust acceleration in G (3), eq. (3.1):

    v' = u + M_j p + K_j v + g,   M_j = -beta (gc [w_j x]^2 + ge [alpha_j x]),
                                  K_j = -2 beta gk [w_j x],
                                  g = -(g e3 + beta ga (a_app - g e3)) + d_hat

With an acceleration lag tau (`vehicle.accel_lag` > 0: the attitude loop, the autopilot's rate
loop and the motors between the commanded and the realised thrust acceleration) the state is
x = [p, v, a~] (9) with a~ = a_thrust + g, the realised thrust acceleration plus the affine
term, and

    v' = a~ + M_j p + K_j v,      a~' = ((u + g) - a~) / tau        (g is held: a~ lags u + g)

so that in both forms x+ = A_j x + B_j (u + g): the affine term enters with the input.

The terms linear in p and v (centrifugal, Euler, Coriolis; eq. 3.2-3.3) live in the model
matrices, the apparent acceleration and the disturbance estimate in the affine term g (held
over the horizon, as the preview holds a_app). The problem is condensed over the Nc distinct
inputs (inputs held after Nc).

A step is split in two (the preparation and feedback phases of real-time MPC): `prepare`
builds everything that depends on the model matrices and the weights, the Hessian H, its
Cholesky factor and the linear term as a matrix F with f = F [x0; g; 1]; `finish` takes the
initial state and the affine term, forms f and solves. When the unconstrained minimiser
satisfies every constraint it is the exact QP solution (the problem is convex) and costs two
triangular solves; otherwise OSQP, set up once, solves it: each
such step updates only P's values and the q, l, u vectors.

One module for one object: the model (eq. 3.1), its discretisation, the condensed QP and its
solution are one pipeline over the same matrices, and read best beside the paper's section 4.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import osqp
from scipy import sparse
from scipy.linalg import lapack

from coni_tracker.config import MpcConfig, SchedulingConfig, VehicleConfig
from coni_tracker.frames import E3, GRAVITY, skew
from coni_tracker.scheduling import Weights

_SOLVED = osqp.SolverStatus.OSQP_SOLVED
DIRECT = 'solved directly (no constraint active)'


@dataclass(frozen=True)
class Model:
    """Continuous-time terms of eq. (3.1): M, K (n,3,3) per horizon stage and the affine term
    g (3,), the same at every stage. A model with fewer stages than the MPC horizon holds its
    last stage to the end."""
    M: np.ndarray
    K: np.ndarray
    g: np.ndarray
    lag: float = 0.0
    """Acceleration lag tau [s]; 0: the commanded acceleration acts at once."""

    @property
    def nx(self) -> int:
        """State dimension: [p, v] (6), or [p, v, a~] (9) with a lag."""
        return 9 if self.lag > 0.0 else 6

    def equilibrium_input(self, p_ref: np.ndarray) -> np.ndarray:
        """u_ref_j holding x = [p_ref, 0] at rest in G: u = -(M_j p_ref) - g, shape (n,3)."""
        return -(self.M @ p_ref) - self.g


def affine_term(a_app_G, beta: float, cfg: SchedulingConfig, compensation: bool,
                d_G=None) -> np.ndarray:
    """g of eq. (3.1): static gravity, the gamma-scaled deviation of a_app from it (only with
    compensation) and the disturbance estimate d_G."""
    g = -GRAVITY * E3 if d_G is None else d_G - GRAVITY * E3
    if compensation:
        g = g - (beta * cfg.gamma_app) * (np.asarray(a_app_G, dtype=float) - GRAVITY * E3)
    return g


def platform_model(omega_G, alpha_G, a_app_G, weights: Weights | None,
                   cfg: SchedulingConfig, compensation: bool, d_G=None,
                   lag: float = 0.0) -> Model:
    """Eq. (3.1)-(3.3) terms for an omega sequence (n,3), alpha ((n,3), or (3,) for the same
    value at every stage) and a_app (3,).

    Without compensation (variants no_comp, mpc_only) the model keeps static gravity only.
    The gamma of the apparent acceleration scales its deviation from static gravity. `lag`:
    the acceleration lag tau [s] (0: none).
    """
    omega_G = np.asarray(omega_G, dtype=float).reshape(-1, 3)
    if np.shape(a_app_G) != (3,):
        raise ValueError(f'a_app_G: expected one 3-vector (held over the horizon), got shape '
                         f'{np.shape(a_app_G)}')
    n = len(omega_G)
    beta = 1.0 if weights is None else weights.beta_comp
    g = affine_term(a_app_G, beta, cfg, compensation, d_G)
    if not compensation:
        zeros = np.zeros((n, 3, 3))
        return Model(zeros, zeros.copy(), g, lag)
    W = skew(omega_G)
    M = -beta * (cfg.gamma_cent * (W @ W) + cfg.gamma_eul * skew(alpha_G))
    K = (-2.0 * beta * cfg.gamma_cori) * W
    return Model(M, K, g, lag)


def discretize(model: Model, dt: float):
    """Zero-order-hold discretisation by the matrix-exponential series (to dt^4).

    Returns A (N,nx,nx), B (N,nx,3), c (N,nx) with x_{j+1} = A_j x_j + B_j u_j + c_j, and
    A_inv = A^-1. The series error is O((|A_c| dt)^5 / 120): about 1e-10 at |omega| = 2
    rad/s, dt = 0.01 s; with a lag, (dt / tau)^5 / 120 (the config keeps tau >= 4 dt: below
    1e-5). A_inv is A's exact inverse, not the series of exp(-A_c dt): the condensing chains
    up to N of them, and the lag mode's e^(N dt / tau) would magnify their mismatch.
    """
    A, S, A_inv = _series(model, dt)
    B = S[:, :, 6:9] / model.lag if model.lag > 0.0 else S[:, :, 3:6]
    return A, B, B @ model.g, A_inv


def _series(model: Model, dt: float):
    """exp(A_c dt) (N,nx,nx), its integral S = int_0^dt exp(A_c s) ds and A's inverse.

    A_c is block upper triangular in ([p, v], a~), so the top-left blocks of A and S are those
    of the [p, v] model alone: A[:, :6, :6] and S[:, :6, 3:6] discretise it with the thrust
    acceleration as input (what the relative-state filter predicts with)."""
    n, nx = model.M.shape[0], model.nx
    Ac = np.zeros((n, nx, nx))
    Ac[:, 0:3, 3:6] = np.eye(3)
    Ac[:, 3:6, 0:3] = model.M
    Ac[:, 3:6, 3:6] = model.K
    if nx == 9:
        Ac[:, 3:6, 6:9] = np.eye(3)
        Ac[:, 6:9, 6:9] = np.eye(3) * (-1.0 / model.lag)
    eye = np.eye(nx)
    A2 = Ac @ Ac
    A3 = A2 @ Ac
    A = eye + Ac * dt + A2 * (dt ** 2 / 2) + A3 * (dt ** 3 / 6) + (A3 @ Ac) * (dt ** 4 / 24)
    S = eye * dt + Ac * (dt ** 2 / 2) + A2 * (dt ** 3 / 6) + A3 * (dt ** 4 / 24)
    return A, S, np.linalg.inv(A)


def _prefix_products(A: np.ndarray, right: bool = False) -> np.ndarray:
    """Psi_j = A_j ... A_0 (right: A_0 ... A_j) for j = 0..N-1, A of shape (N,n,n).

    A scan in log2(N) batched products (Hillis-Steele): after the step with shift s each entry
    holds the product of the last 2s factors, P_j <- P_j P_{j-s} (right: P_{j-s} P_j).
    """
    P = A.copy()
    s = 1
    while s < len(P):
        P[s:] = P[:-s] @ P[s:] if right else P[s:] @ P[:-s]
        s *= 2
    return P


def _tail_weight(A, B, q, P_term, x_ref, n: int) -> np.ndarray:
    """Lambda (nz,nz), nz = nx + 4: the cost sum_{k=1}^{n-1} |x_k - x_ref|^2_W +
    |x_n - x_ref|^2_P of n steps of x+ = A x + B v with v = u + g held, as the quadratic form
    z' Lambda z in z = [x_0, v, 1]. With Phi the step on z, x_k - x_ref = E Phi^k z,
    E = [I, 0, -x_ref].

    The powers Phi^1..Phi^n sit side by side in one (nz, nz n) array, so each doubling step
    Phi^(k+1..2k) = Phi^k [Phi^1..Phi^k] is one matrix product."""
    nx = len(x_ref)
    nz = nx + 4
    Q = np.zeros((nz, nz * n))
    Q[:nx, :nx], Q[:nx, nx:nx + 3] = A, B
    Q[nx:nz, nx:nz] = np.eye(4)
    k = 1
    while k < n:
        j = min(k, n - k)
        Q[:, nz * k:nz * (k + j)] = Q[:, nz * (k - 1):nz * k] @ Q[:, :nz * j]
        k *= 2
    E = Q[:nx].reshape(nx, n, nz)                # E[i, k-1]: row i of Phi^k's x part ...
    E[:, :, nz - 1] -= x_ref[:, None]            # ... minus x_ref (Phi^k's last row is e_nz')
    stages = E[:, :-1].reshape(-1, nz)           # the W stages' rows, in any order
    last = E[:, -1]
    return (stages.T * np.repeat(q, n - 1)) @ stages + last.T @ (P_term @ last)


@dataclass(frozen=True)
class PreparedQp:
    """The condensed QP of one step up to its initial state and affine term (`LtvMpc.prepare`):
    cost U'HU + 2f'U with f = F [x0; g; 1], and what `LtvMpc.finish` needs besides."""
    H: np.ndarray
    H_chol: np.ndarray | None
    """Upper Cholesky factor of H (None if the factorisation failed: OSQP decides)."""
    F: np.ndarray
    """(nu, nx + 4): the linear term's map from [x0 (nx), g (3), 1]."""
    u_ref_M: np.ndarray
    """(Nc,3): -(M_j p_ref) at the stages of the Nc distinct inputs; the equilibrium input is
    u_ref_M - g."""
    A: np.ndarray
    B: np.ndarray
    """The model's discretised stages (L,nx,nx), (L,nx,3); the affine part is c_j = B_j g."""
    A_pv: np.ndarray
    B_pv: np.ndarray
    """Stage 0 of the [p, v] part alone (6,6), (6,3), with the thrust acceleration as its
    input: A[0], B[0] without a lag."""
    prepare_ms: float

    def linear_term(self, x0, g) -> np.ndarray:
        """f at initial state x0 (nx) and affine term g (3)."""
        nx = len(x0)
        z = np.empty(nx + 4)
        z[:nx], z[nx:nx + 3], z[nx + 3] = x0, g, 1.0
        return self.F @ z


@dataclass(frozen=True)
class MpcSolution:
    """One step's result: the first input, the solver report (status `DIRECT` and 0
    iterations when no constraint was active and OSQP was skipped) and, on demand, the
    predicted states. solve_ms: `finish` plus the `prepare` it used (wherever that ran)."""
    u0: np.ndarray
    status: str
    iterations: int
    solve_ms: float
    fallback: bool
    _rollout: tuple = field(repr=False, compare=False)   # (x0, A, B, g, U at each stage)

    @property
    def x_pred(self) -> np.ndarray:
        """Predicted state ([p, v], or [p, v, a~] with a lag) at stages 1..N under the
        solution, (N,nx)."""
        x, A, B, g, U = self._rollout
        c = B @ g
        out = np.empty((len(U), len(x)))
        for j, u in enumerate(U):
            k = min(j, len(A) - 1)
            x = out[j] = A[k] @ x + B[k] @ u + c[k]
        return out


class LtvMpc:
    """Condensed LTV MPC with input box |u - u_ref| <= u_delta_max, thrust range and tilt pyramid.

    Physical limits in G (z axis up): thrust_min <= u_z <= thrust_max / sqrt(1 + 2 tan^2),
    |u_x|, |u_y| <= tan(tilt_max) u_z, so |u| <= thrust_max and the tilt stays within limits.
    """

    def __init__(self, cfg: MpcConfig, vehicle: VehicleConfig):
        self.cfg, self.vehicle = cfg, vehicle
        self.lag = vehicle.accel_lag
        nx = self.nx = 9 if self.lag > 0.0 else 6
        nz = nx + 4
        N, Nc = cfg.horizon, cfg.control_horizon
        self.N, self.Nc, self.nu = N, Nc, 3 * Nc
        self.stage_input = np.minimum(np.arange(N), Nc - 1)
        block = np.arange(3 * (Nc - 1)) // 3               # input of each free coordinate
        self._block_lower = block[:, None] >= block[None, :]
        self.hold_count = np.bincount(self.stage_input, minlength=Nc).astype(float)
        self._hold_diag = np.repeat(self.hold_count, 3)
        self.tan_tilt = float(np.tan(vehicle.tilt_max))
        self.uz_max = vehicle.thrust_max / np.sqrt(1.0 + 2.0 * self.tan_tilt ** 2)
        self._triu = np.triu_indices(self.nu)
        order = np.lexsort((self._triu[0], self._triu[1]))  # CSC order: by column, then row
        self._triu = (self._triu[0][order], self._triu[1][order])
        self._triu_flat = np.ravel_multi_index(self._triu, (self.nu, self.nu))
        P0 = sparse.csc_matrix((np.ones(len(order)), self._triu), shape=(self.nu, self.nu))
        self._A = self._constraint_matrix()
        self._A_dense = self._A.toarray()     # the direct solve's check: one dense product
        m = self._A.shape[0]
        self._solver = osqp.OSQP()
        self._solver.setup(P0, np.zeros(self.nu), self._A, -np.ones(m), np.ones(m),
                           verbose=False, warm_starting=True, polishing=False,
                           max_iter=cfg.max_iter, eps_abs=cfg.eps_abs, eps_rel=cfg.eps_rel,
                           adaptive_rho=True, check_termination=5)
        self._n_px = len(order)
        self._tilt_lo = np.tile([-np.inf, 0.0, -np.inf, 0.0], Nc)
        self._tilt_hi = np.tile([0.0, np.inf, 0.0, np.inf], Nc)
        self._G_tail = np.zeros((nz, self.nu))          # U -> [x_m, u_held + g, 1]
        self._G_tail[nx:nx + 3, -3:] = np.eye(3)
        self._Z0_tail = np.zeros((nz, nz))              # [x0, g, 1] -> [x_m, u_held + g, 1]
        self._Z0_tail[nx:nz, nx:nz] = np.eye(4)
        self._g_column = (np.arange(self.nu), nx + np.arange(self.nu) % 3)  # F's g entries
        self._P_term = np.zeros((nx, nx))               # the terminal weight, over x
        self._stage_of: dict[int, np.ndarray] = {}      # horizon stage -> model stage, per L
        self._u_prev: np.ndarray | None = None
        self.solves = 0
        self.direct_solves = 0
        self.fallbacks = 0

    def _constraint_matrix(self) -> sparse.csc_matrix:
        """Rows: the nu inputs (box), then 4 tilt rows per input: u_x -/+ t u_z, u_y -/+ t u_z."""
        t = self.tan_tilt
        rows = [sparse.identity(self.nu, format='csr')]
        tilt = np.array([[1.0, 0.0, -t], [1.0, 0.0, t], [0.0, 1.0, -t], [0.0, 1.0, t]])
        rows.append(sparse.kron(sparse.identity(self.Nc), tilt, format='csr'))
        return sparse.vstack(rows, format='csc')

    def _bounds(self, u_ref_in: np.ndarray, tighten: float):
        """l, u: box |u - c| <= u_delta_max (tightened) intersected with the physical limits.

        The box centre c is u_ref projected into the physical set (thrust range, tilt
        pyramid), so the feasible set is never empty, even when a (noisy) feed-forward asks
        for more than the vehicle can give; the cost still pulls towards u_ref itself.
        """
        half = max(self.cfg.u_delta_max - tighten, 0.1 * self.cfg.u_delta_max)
        z_lo = min(self.vehicle.thrust_min + tighten, 0.5 * self.uz_max)
        z_hi = max(self.uz_max - tighten, z_lo + 0.1)
        c = u_ref_in.copy()
        c[:, 2] = np.minimum(np.maximum(c[:, 2], z_lo), z_hi)        # np.clip, less overhead
        xy_max = self.tan_tilt * c[:, 2:3]
        c[:, :2] = np.minimum(np.maximum(c[:, :2], -xy_max), xy_max)
        lo, hi = c - half, c + half
        lo[:, 2] = np.maximum(lo[:, 2], z_lo)
        hi[:, 2] = np.minimum(hi[:, 2], z_hi)
        return (np.concatenate([lo.ravel(), self._tilt_lo]),
                np.concatenate([hi.ravel(), self._tilt_hi]))

    def condense(self, A, B, A_inv):
        """x_{j+1} = Psi_j (x0 + sum_{i<=j} Y_i (u_{s(i)} + g)) for j = 0..m-1, s(i) =
        min(i, Nc-1), with x+ = A_j x + B_j (u + g).

        Psi_j = A_j ... A_0 (prefix products, a log2(m) scan) and Y_i = Psi_i^-1 B_i: the
        effect of stage i on x_{j+1} is Psi_j Psi_i^-1. Returns Psi (m,6,6), Y (m,6,3).
        """
        Psi = _prefix_products(A)
        Psi_inv = _prefix_products(A_inv, right=True)     # A_inv_0 ... A_inv_j = Psi_j^-1
        return Psi, Psi_inv @ B

    def _cost(self, Psi, Y, err, q, P_term):
        """H, F of sum_j e_j' W e_j over the stages given (W = diag(q); P_term at the last
        stage, unless None), e_j = Gam_j U + err_j z with err (m,6,k) and z (k): the cost's
        linear term is f = F z. Without forming Gam_j (N,6,nu): H = sum_j Gam_j' W Gam_j and
        F = sum_j Gam_j' W err_j, by blocks.

        Gam_j's block of input k < h = Nc-1 is Psi_j Y_k (k <= j), of the held input
        Psi_j C_j with C_j = sum_{h<=i<=j} Y_i (j >= h). With M_j = Psi_j' W Psi_j and its tail
        sums T_m = sum_{j>=m} M_j:  H_kl = Y_k' T_max(k,l) Y_l,  H_kh = Y_k' sum_{j>=h} M_j C_j,
        H_hh = sum_{j>=h} C_j' M_j C_j, and with g_j = Psi_j' W err_j: f_k = Y_k' sum_{j>=k} g_j,
        f_h = sum_{j>=h} C_j' g_j.
        """
        h, nf = self.Nc - 1, 3 * (self.Nc - 1)
        nx = self.nx
        WPsi = q[None, :, None] * Psi
        if P_term is not None:
            WPsi[-1] = P_term @ Psi[-1]
        M = Psi.transpose(0, 2, 1) @ WPsi
        g = WPsi.transpose(0, 2, 1) @ err                  # (m,6,k)
        T = np.cumsum(M[::-1], axis=0)[::-1]
        e = np.cumsum(g[::-1], axis=0)[::-1]
        Yt = Y[:h].transpose(0, 2, 1)                      # (h,3,nx): Y_k'
        H = np.zeros((self.nu, self.nu))
        Hff = ((Yt @ T[:h]) @ Y[:h].transpose(1, 0, 2).reshape(nx, nf)).reshape(nf, nf)
        H[:nf, :nf] = np.where(self._block_lower, Hff, Hff.T)   # block (k, l): T_max(k,l)
        k = err.shape[2]
        f = np.zeros((self.nu, k))
        f[:nf] = (Yt @ e[:h]).reshape(nf, k)
        if len(Psi) > h:                          # stages here that use the held input
            C = np.cumsum(Y[h:], axis=0)
            MC = M[h:] @ C
            H[:nf, nf:] = (Yt @ MC.sum(axis=0)).reshape(nf, 3)
            H[nf:, :nf] = H[:nf, nf:].T
            H[nf:, nf:] = (C.transpose(0, 2, 1) @ MC).sum(axis=0)
            f[nf:] = (C.transpose(0, 2, 1) @ g[h:]).sum(axis=0)
        return H, f

    def _direct(self, prep: PreparedQp, f, lo, hi) -> np.ndarray | None:
        """argmin U'HU + 2f'U = -H^-1 f if it satisfies every constraint (then it is the QP's
        solution), else None. H is positive definite (R > 0); a failed factorisation is None."""
        if prep.H_chol is None:
            return None
        U, info = lapack.dpotrs(prep.H_chol, -f)
        if info != 0 or not math.isfinite(float(U @ U)):
            return None
        AU = self._A_dense @ U
        return U if ((AU >= lo) & (AU <= hi)).all() else None

    def _osqp(self, H, f, lo, hi, u_ref):
        """OSQP on the cost normalised by the mean of H's diagonal, warm started from the
        shifted previous solution. Returns (U, status, iterations, ok); when not ok, U is that
        shifted solution (or u_ref, (Nc,3)) clipped to the box."""
        scale = 1.0 / (float(H.trace()) / self.nu)
        self._solver.update(Px=(2.0 * scale) * H.ravel()[self._triu_flat], q=(2.0 * scale) * f,
                            l=lo, u=hi)
        shifted = (np.concatenate([self._u_prev[3:], self._u_prev[-3:]])
                   if self._u_prev is not None else None)
        if shifted is not None:
            self._solver.warm_start(x=shifted)
        res = self._solver.solve(raise_error=False)
        U = res.x
        ok = res.info.status_val == _SOLVED and U is not None and bool(np.all(np.isfinite(U)))
        if not ok:
            base = shifted if shifted is not None else u_ref.ravel()
            U = np.clip(base, lo[:self.nu], hi[:self.nu])
        return U, res.info.status, int(res.info.iter), ok

    def prepare(self, model: Model, p_ref, weights: Weights) -> PreparedQp:
        """The feedback-independent part of a step: H and F of the condensed cost, eq. (3.6),
        J(U) = U'HU + 2f'U + const over the horizon, f = F [x0; g; 1]:

            sum_{j=1}^{N-1} |x_j - x_ref|^2_W + |x_N - x_ref|^2_P + sum_{j<N} |u_s(j) - u_ref_j|^2_R

        for the model's matrices (model.g is not used: `finish` takes g). The head (the stages
        before both the model and the input hold) is condensed stage by stage; the tail, where
        A, B, u and g are constant, enters as one quadratic form in [x_m, u_held + g, 1]
        (`_tail_weight`). With a lag, a~ is not weighted (W and P are zero there; P over
        [p, v] is the lag-free DARE solution).
        """
        t_start = time.perf_counter()
        if model.lag != self.lag:
            raise ValueError(f'model lag {model.lag} s: this MPC was built for {self.lag} s')
        p_ref = np.asarray(p_ref, dtype=float)
        A_all, S, A_inv = _series(model, self.cfg.dt)
        B_all = S[:, :, 6:9] / self.lag if self.lag > 0.0 else S[:, :, 3:6]
        nx, nz = self.nx, self.nx + 4
        L, N, h = len(A_all), self.N, self.Nc - 1
        m = min(N, max(h, L - 1, 1))             # head length; the tail holds stage L-1
        head = np.minimum(np.arange(m), L - 1) if L < m else slice(0, m)
        A, B, A_inv = A_all[head], B_all[head], A_inv[head]
        x_ref = np.zeros(nx)
        x_ref[:3] = p_ref
        Psi, Y = self.condense(A, B, A_inv)
        # free response x_{j+1} = Psi_j (x0 + sum_{i<=j} Y_i g): err_j = E_j [x0; g; 1]
        E = np.empty((m, nx, nz))
        E[:, :, :nx] = Psi
        E[:, :, nx:nx + 3] = Psi @ np.cumsum(Y, axis=0)
        E[:, :, nz - 1] = -x_ref
        q = np.zeros(nx)
        q[:3], q[3:6] = weights.q_pos, weights.q_vel
        P_term = self._P_term
        P_term[:6, :6] = weights.terminal
        H, F = self._cost(Psi, Y, E, q, P_term if m == N else None)
        if m < N:
            Lam = _tail_weight(A_all[-1], B_all[-1], q, P_term, x_ref, N - m)
            G = self._G_tail.copy()              # [x_m, u_held + g, 1] = G U + Z0 [x0; g; 1]
            nf = 3 * h
            G[:nx, :nf] = Psi[-1] @ Y[:h].transpose(1, 0, 2).reshape(nx, nf)
            if m > h:
                G[:nx, nf:] = Psi[-1] @ Y[h:].sum(axis=0)
            Z0 = self._Z0_tail.copy()
            Z0[:nx, :nx + 3] = E[-1, :, :nx + 3]
            LamG = Lam @ G
            H += G.T @ LamG
            F += LamG.T @ Z0
        r_held = (self._hold_diag.reshape(self.Nc, 3) * weights.r).ravel()
        diag = H.ravel()[::self.nu + 1]                 # a view: H's diagonal
        diag += r_held
        stage_of = self._stage_of.get(L)
        if stage_of is None:
            stage_of = self._stage_of[L] = np.minimum(np.arange(N), L - 1)
        u_ref_M = -(model.M @ p_ref)[stage_of]
        u_sum = u_ref_M[:self.Nc].copy()                # R's pull to u_ref = u_ref_M - g
        u_sum[-1] = u_ref_M[self.Nc - 1:].sum(axis=0)
        F[:, nz - 1] -= (u_sum * weights.r).ravel()
        F[self._g_column] += r_held
        chol, info = lapack.dpotrf(H)
        return PreparedQp(H=H, H_chol=chol if info == 0 else None, F=F,
                          u_ref_M=u_ref_M[:self.Nc], A=A_all, B=B_all,
                          A_pv=A_all[0, :6, :6], B_pv=S[0, :6, 3:6],
                          prepare_ms=1e3 * (time.perf_counter() - t_start))

    def finish(self, prep: PreparedQp, x0, g, tighten: float = 0.0) -> MpcSolution:
        """The feedback part of a step: from relative state x0 ([p, v], or [p, v, a~] with a
        lag) with affine term g (3,) towards [p_ref, 0], on a `prepare`d QP."""
        t_start = time.perf_counter()
        f = prep.linear_term(x0, g)
        u_ref = prep.u_ref_M - g
        lo, hi = self._bounds(u_ref, tighten)
        U = self._direct(prep, f, lo, hi)
        direct = U is not None
        if direct:
            status, iterations, ok = DIRECT, 0, True
        else:
            U, status, iterations, ok = self._osqp(prep.H, f, lo, hi, u_ref)
        self.solves += 1
        self.direct_solves += direct
        self.fallbacks += not ok
        self._u_prev = U.copy()
        Uc = U.reshape(self.Nc, 3)
        solve_ms = prep.prepare_ms + 1e3 * (time.perf_counter() - t_start)
        return MpcSolution(u0=Uc[0].copy(),
                           status=status, iterations=iterations, solve_ms=solve_ms,
                           fallback=not ok, _rollout=(np.array(x0, dtype=float), prep.A,
                                                      prep.B, np.array(g, dtype=float),
                                                      Uc[self.stage_input]))

    def solve(self, x0, p_ref, model: Model, weights: Weights, tighten: float = 0.0,
              ) -> MpcSolution:
        """One receding-horizon step in one call: `prepare` then `finish` with model.g."""
        return self.finish(self.prepare(model, p_ref, weights), x0, model.g, tighten)
