"""Compiled pieces of :mod:`balance_pin.control.contact_mpc`: the linearization of the
dynamics and of the floor wrench at every node, the condensed QP's constraint rows and
cost, and the unconstrained-minimizer check, on the planar chain of
:mod:`balance_pin.sim.rollout` (the RK4 rollout and the chain's parameters come from
there: ``chain.forward_dynamics_into`` and ``chain.floor_wrench_into`` compiled, accepted
against ``pin.aba``/``pin.rnea``; otherwise the controller keeps its Pinocchio path).
Plain ``numba.njit``, cached by :mod:`balance_pin.sim.nbcache`: no parallel, no forced inlining.

The Jacobians are central finite differences of the compiled dynamics and wrench in the
state (step :data:`FD_STEP`) and unit differences in the input (both are affine in u:
exact to round-off); ``tests/test_control_contact_mpc_fast.py`` checks them against the
Pinocchio linearization (``pin.computeABADerivatives``,
``pin.computeCentroidalDynamicsDerivatives``) of :meth:`ContactMPCController._linearize_node`.

States are ABSOLUTE (θ_1…θ_n, θ̇_1…θ̇_n) rad, rad/s; the chain integrates Pinocchio's
RELATIVE (q, v) inside (q_1 = θ_1, q_i = θ_i − θ_{i−1}); inputs N·m; times s. The wrench
is (F_x N along the tipping direction, F_z N up, M N·m = the ankle joint torque), as
:class:`balance_pin.control.contact_mpc.FloorWrench`.
"""

from __future__ import annotations

import numpy as np

from ..sim.rollout import _eval, _jit, _rk4, chain_params, rk4_steps, rollout, scratch  # noqa: F401 - the controller's one import

#: rad, rad/s: the central-difference step of the state Jacobians (truncation ~ step²,
#: round-off ~ 1e-16 |f| / step: about 1e-9 of the entries at 1e-5).
FD_STEP = 1e-5


@_jit
def linearize(p, X, U, h, eps, s, Ad, Bd, w, Wx, Wu):
    """At the nodes (X[j], U[j]), j < N, and (X[N], U[N − 1]): the discrete A_d, B_d
    (the exponential of the continuous Jacobian to third order in h, as
    ``ContactMPCController._linearize_node``) into Ad (N+1, 2n, 2n), Bd (N+1, 2n, nu),
    and the wrench w (N+1, 3), ∂w/∂x Wx (N+1, 3, 2n), ∂w/∂u Wu (N+1, 3, nu)."""
    N, nu = U.shape
    nx = X.shape[1]
    f0 = np.empty(nx)
    fp = np.empty(nx)
    fm = np.empty(nx)
    xp = np.empty(nx)
    up = np.empty(nu)
    Ac = np.empty((nx, nx))
    Bc = np.empty((nx, nu))
    A2 = np.empty((nx, nx))
    A3 = np.empty((nx, nx))
    w0 = np.empty(3)
    wp = np.empty(3)
    ws = s[6]
    for j in range(N + 1):
        x = X[j]
        u = U[min(j, N - 1)]
        _eval(p, x, u, s, f0, True)
        for r in range(3):
            w0[r] = ws[r]
            w[j, r] = ws[r]
        for i in range(nx):
            for c in range(nx):
                xp[c] = x[c]
            xp[i] = x[i] + eps
            _eval(p, xp, u, s, fp, True)
            for r in range(3):
                wp[r] = ws[r]
            xp[i] = x[i] - eps
            _eval(p, xp, u, s, fm, True)
            for r in range(nx):
                Ac[r, i] = (fp[r] - fm[r]) / (2.0 * eps)
            for r in range(3):
                Wx[j, r, i] = (wp[r] - ws[r]) / (2.0 * eps)
        for i in range(nu):
            for c in range(nu):
                up[c] = u[c]
            up[i] = u[i] + 1.0
            _eval(p, x, up, s, fp, True)
            for r in range(nx):
                Bc[r, i] = fp[r] - f0[r]
            for r in range(3):
                Wu[j, r, i] = ws[r] - w0[r]
        # A_d = I + hA + h²/2 A² + h³/6 A³, B_d = (hI + h²/2 A + h³/6 A²) B
        for r in range(nx):
            for c in range(nx):
                a = 0.0
                for m in range(nx):
                    a += Ac[r, m] * Ac[m, c]
                A2[r, c] = a
        for r in range(nx):
            for c in range(nx):
                a = 0.0
                for m in range(nx):
                    a += A2[r, m] * Ac[m, c]
                A3[r, c] = a
        for r in range(nx):
            for c in range(nx):
                Ad[j, r, c] = (1.0 if r == c else 0.0) + h * Ac[r, c] + (h * h / 2) * A2[r, c] \
                    + (h * h * h / 6) * A3[r, c]
            for c in range(nu):
                a = 0.0
                for m in range(nx):
                    a += ((h if r == m else 0.0) + (h * h / 2) * Ac[r, m] + (h * h * h / 6) * A2[r, m]) * Bc[m, c]
                Bd[j, r, c] = a
    return Ad


@_jit
def assemble(Ad, Bd, w, Wx, Wu, U, C, d, Ce, de, end, Gam, rows, rhs):
    """The condensed dynamics and contact rows of ``ContactMPCController._assemble``:
    Gam (N·2n, N·nu) with δx_{k+1} = Gam[k] δU, and rows (r, N·nu) δU ≤ rhs (r,), node
    k's 5 rows then (``end``) hold k's end's 5, k = 0…N−1."""
    N, nu = U.shape
    nx = Ad.shape[1]
    nz = N * nu
    nc = C.shape[0]
    prev = np.zeros((nx, nz))
    nxt = np.zeros((nx, nz))
    CW = np.empty((nc, nx))
    w1 = np.empty(3)
    r0 = 0
    for k in range(N):
        # rows of node k: C Wx_k δx_k + C Wu_k δu_k ≤ −(C w_k + d)
        for a in range(nc):
            for c in range(nx):
                t = 0.0
                for b in range(3):
                    t += C[a, b] * Wx[k, b, c]
                CW[a, c] = t
            for z in range(k * nu):  # δx_k depends on δu_0 … δu_{k−1} only
                t = 0.0
                for c in range(nx):
                    t += CW[a, c] * prev[c, z]
                rows[r0 + a, z] = t
            for z in range(k * nu, nz):
                rows[r0 + a, z] = 0.0
            for i in range(nu):
                t = 0.0
                for b in range(3):
                    t += C[a, b] * Wu[k, b, i]
                rows[r0 + a, k * nu + i] += t
            t = d[a]
            for b in range(3):
                t += C[a, b] * w[k, b]
            rhs[r0 + a] = -t
        r0 += nc
        for r in range(nx):
            for z in range(k * nu):
                t = 0.0
                for c in range(nx):
                    t += Ad[k, r, c] * prev[c, z]
                nxt[r, z] = t
            for i in range(nu):
                nxt[r, k * nu + i] += Bd[k, r, i]
            for z in range(nz):
                Gam[k * nx + r, z] = nxt[r, z]  # nxt is zero beyond column (k + 1) nu
        if end:
            # the hold's end: x_{k+1} under u_k, with node k + 1's state Jacobian
            # (the wrench is affine in u; the last hold's from (X[N], U[N − 1]))
            j = k + 1
            for b in range(3):
                t = w[j, b]
                if j < N:
                    for i in range(nu):
                        t += Wu[j, b, i] * (U[k, i] - U[j, i])
                w1[b] = t
            for a in range(nc):
                for c in range(nx):
                    t = 0.0
                    for b in range(3):
                        t += Ce[a, b] * Wx[j, b, c]
                    CW[a, c] = t
                for z in range((k + 1) * nu):
                    t = 0.0
                    for c in range(nx):
                        t += CW[a, c] * nxt[c, z]
                    rows[r0 + a, z] = t
                for z in range((k + 1) * nu, nz):
                    rows[r0 + a, z] = 0.0
                for i in range(nu):
                    t = 0.0
                    for b in range(3):
                        t += Ce[a, b] * Wu[j, b, i]
                    rows[r0 + a, k * nu + i] += t
                t = de[a]
                for b in range(3):
                    t += Ce[a, b] * w1[b]
                rhs[r0 + a] = -t
            r0 += nc
        for r in range(nx):
            for z in range((k + 1) * nu):
                prev[r, z] = nxt[r, z]
    return r0


@_jit
def condensed_cost(Gam, Qblocks, Rdiag, Xs, Uflat, H, g):
    """H = Γᵀ Q̄ Γ + R̄ (symmetric) and g = Γᵀ Q̄ X̄ + R̄ U of the condensed QP, Q̄ the block
    diagonal of Qblocks (N, 2n, 2n), without BLAS (whose threads cost more than these
    80×80 products on a loaded 2-core machine)."""
    N, nx, _ = Qblocks.shape
    nz = Gam.shape[1]
    QG = np.empty((nx, nz))
    for z in range(nz):
        for y in range(nz):
            H[z, y] = Rdiag[z, y]
        t = 0.0
        for y in range(nz):
            t += Rdiag[z, y] * Uflat[y]
        g[z] = t
    for k in range(N):
        nzk = (k + 1) * (nz // N)  # Γ's block row k is zero beyond its first (k + 1) nu columns
        for r in range(nx):
            for z in range(nzk):
                t = 0.0
                for c in range(nx):
                    t += Qblocks[k, r, c] * Gam[k * nx + c, z]
                QG[r, z] = t
        for z in range(nzk):
            t = 0.0
            for r in range(nx):
                t += QG[r, z] * Xs[k * nx + r]
            g[z] += t
        for r in range(nx):  # H[z, y] += Σ_r Γ[r, z] (QΓ)[r, y], y ≤ z: the inner loop contiguous
            for z in range(nzk):
                a = Gam[k * nx + r, z]
                for y in range(z + 1):
                    H[z, y] += a * QG[r, y]
    for z in range(nz):  # the lower triangle was summed (Q̄, R̄ symmetric)
        for y in range(z):
            H[y, z] = H[z, y]
    return H


@_jit
def unconstrained(H, g, A, upper, lbox, ubox, z, L, res):
    """z = −H⁻¹g (Cholesky into L) and res = A z − upper; True if A z ≤ upper and
    lbox ≤ z ≤ ubox (empty boxes: none), i.e. z is the QP's solution. False also when H
    is not positive definite (then res is not written)."""
    n = H.shape[0]
    for j in range(n):
        d = H[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > 0.0:
            return False
        d = np.sqrt(d)
        L[j, j] = d
        for i in range(j + 1, n):
            t = H[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / d
    for i in range(n):
        t = -g[i]
        for k in range(i):
            t -= L[i, k] * z[k]
        z[i] = t / L[i, i]
    for i in range(n - 1, -1, -1):
        t = z[i]
        for k in range(i + 1, n):
            t -= L[k, i] * z[k]
        z[i] = t / L[i, i]
    ok = True
    for r in range(A.shape[0]):
        t = 0.0
        for c in range(n):
            t += A[r, c] * z[c]
        res[r] = t - upper[r]
        if not t <= upper[r]:
            ok = False
    for c in range(lbox.shape[0]):
        if not (lbox[c] <= z[c] <= ubox[c]):
            ok = False
    return ok


@_jit
def residual(A, z, upper, out):
    """out = A z − upper (no BLAS: its threads cost more than this product here)."""
    for r in range(A.shape[0]):
        t = 0.0
        for c in range(A.shape[1]):
            t += A[r, c] * z[c]
        out[r] = t - upper[r]
    return out
