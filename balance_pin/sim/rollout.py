"""The closed-loop plant's RK4 on the compiled planar chain, for the Python loops that
call a controller between steps (``simulate``'s 'rk4' integrator, contact-mpc's rollout
and predictor).

Nothing of the dynamics is written here: the accelerations are
:func:`balance_pin.sim.chain.forward_dynamics_into` and the floor force
:func:`balance_pin.sim.chain.floor_wrench_into`, the same function objects the batch
engine compiles, bound by name to their compiled forms (as
``balance_pin.sim.kernels._compiled`` binds callees; plain ``numba.njit`` cached by :mod:`balance_pin.sim.nbcache`,
no parallel, no forced inlining, so the cold compile stays short). The chain is used only
when :class:`balance_pin.sim.batch.BatchDynamics` accepted it against ``pin.aba`` and
``pin.rnea`` (:func:`chain_params`); callers keep their Pinocchio path otherwise.

States are ABSOLUTE (θ_1…θ_n, θ̇_1…θ̇_n) rad, rad/s; the chain integrates Pinocchio's
RELATIVE (q, v) inside (q_1 = θ_1, q_i = θ_i − θ_{i−1}); inputs N·m; times s. The wrench
is (F_x N along the tipping direction, F_z N up, M N·m = the ankle joint torque, input
plus passive), as :class:`balance_pin.control.contact_mpc.FloorWrench`.
"""

from __future__ import annotations

import types

import numpy as np
from numba import njit

from . import chain as _chain
from . import nbcache as _nbcache

__all__ = ["chain_params", "scratch", "rk4_steps", "rk4_step_into", "acceleration_into"]


def _jit(f):
    """``njit`` of f, cached in balance-pin's numba cache (:mod:`balance_pin.sim.nbcache`:
    the user's cache directory, keyed by the compiled sources' hash)."""
    return _nbcache.enable(njit(error_model="numpy")(f))


def _bind(f, **callees):
    """``njit`` (cached, :func:`_jit`) of the function object f with the names it calls bound to
    compiled forms (its own code object; cached under a name of its own)."""
    g = dict(f.__globals__)
    g.update(callees)
    f2 = types.FunctionType(f.__code__, g, f.__name__, f.__defaults__, f.__closure__)
    f2.__qualname__ = f.__qualname__ + "_rollout"
    return _jit(f2)


_joint_positions = _bind(_chain.joint_positions)
_lagrange_into = _bind(_chain._lagrange_into)
_solve_into = _bind(_chain._solve_into)
_forward_dynamics_into = _bind(_chain.forward_dynamics_into, _lagrange_into=_lagrange_into,
                               _solve_into=_solve_into)
_exponential_torque = _bind(_chain.exponential_torque)
_floor_wrench_into = _bind(_chain.floor_wrench_into, joint_positions=_joint_positions)


@_jit
def _eval(p, x, u, s, out, wrench):
    """ẋ (ABSOLUTE, (2n,)) into ``out`` at the absolute state x and input u; with
    ``wrench`` also the floor wrench (F_x, F_z, M) into s[5][:3]. ``p`` the chain's
    parameters (:func:`chain_params`), ``s`` scratch (:func:`scratch`)."""
    geom, gravity, S, Ks, Ds, Es, fmap, nopush = p
    xr, tau, acc, P, W, M, w = s
    n = geom.shape[0]
    for i in range(n):
        if i == 0:
            xr[0] = x[0]
            xr[n] = x[n]
        else:
            xr[i] = x[i] - x[i - 1]
            xr[n + i] = x[n + i] - x[n + i - 1]
    for i in range(n):
        a = 0.0
        for j in range(n):
            a -= Ks[i, j] * xr[j] + Ds[i, j] * xr[n + j]
        if Es[i, 0] != 0.0 or Es[i, 2] != 0.0:
            a += _exponential_torque(Es[i, 0], Es[i, 1], Es[i, 2], Es[i, 3], xr[i])
        for j in range(S.shape[1]):
            a += S[i, j] * u[j]
        tau[i] = a
    _forward_dynamics_into(geom, gravity, xr, tau, P, W, M, acc, 0)
    th = 0.0
    for i in range(n):
        out[i] = x[n + i]
        th += acc[i]
        out[n + i] = th
    if wrench:
        _floor_wrench_into(geom, gravity, xr, acc, 0, nopush, P, w)
        f1 = w[0]
        f2 = w[1]
        w[0] = fmap[0] * f1 + fmap[1] * f2 + fmap[2]
        w[1] = fmap[3] * f1 + fmap[4] * f2 + fmap[5]
        w[2] = tau[0]
    return out


@_jit
def _rk4(p, x, u, h, s, k, out):
    """One RK4 step of the absolute state (k (5, 2n) scratch) into out."""
    m = x.shape[0]
    y = k[4]
    _eval(p, x, u, s, k[0], False)
    for i in range(m):
        y[i] = x[i] + 0.5 * h * k[0, i]
    _eval(p, y, u, s, k[1], False)
    for i in range(m):
        y[i] = x[i] + 0.5 * h * k[1, i]
    _eval(p, y, u, s, k[2], False)
    for i in range(m):
        y[i] = x[i] + h * k[2, i]
    _eval(p, y, u, s, k[3], False)
    for i in range(m):
        out[i] = x[i] + (h / 6.0) * (k[0, i] + 2.0 * k[1, i] + 2.0 * k[2, i] + k[3, i])
    return out


@_jit
def rollout(p, x0, U, h, s, k, X):
    """X[0] = x0, X[k + 1] = RK4(X[k], U[k]) with step h (one step per node): X (N + 1, 2n)."""
    X[0] = x0
    for j in range(U.shape[0]):
        _rk4(p, X[j], U[j], h, s, k, X[j + 1])
    return X


@_jit
def rk4_steps(p, x, u, h, m, s, k, out):
    """m RK4 steps of h s from the absolute state x under the held input u, into out."""
    y = np.empty(x.shape[0])
    for i in range(x.shape[0]):
        out[i] = x[i]
    for _ in range(m):
        _rk4(p, out, u, h, s, k, y)
        for i in range(x.shape[0]):
            out[i] = y[i]
    return out

@_jit
def rk4_step_into(p, x, u, h, s, work, out):
    """One RK4 step (h s) of the absolute state x under the held input u into out, with
    the stage derivatives in work[0:4] and the last stage state in work[4] (the layout
    of :func:`balance_pin.sim.numerics.rk4_step_into`, read by ``nonfinite_stage_time``)."""
    return _rk4(p, x, u, h, s, work, out)


@_jit
def acceleration_into(p, x, u, s, out):
    """θ̈ (absolute, (n,)) at the absolute state x and input u into out."""
    n = out.shape[0]
    d = np.empty(2 * n)
    _eval(p, x, u, s, d, False)
    for i in range(n):
        out[i] = d[n + i]
    return out


def chain_params(model):
    """The compiled pieces' parameters for ``model``, or (None, reason) when the planar-chain
    engine does not represent it (or was not accepted against Pinocchio): a tuple
    (geom, gravity, S, K, D, E, floor map, no pushes) of writable float64 arrays."""
    from . import fastpath  # noqa: PLC0415 - the batch engine's acceptance, read once per model

    dyn = fastpath.dynamics_for(model)
    if not dyn.fast or not dyn.has_floor:
        return None, dyn.reason or "no floor model"
    c = dyn.chain

    def arr(a):
        return np.array(a, dtype=np.float64, order="C")  # writable: one numba type per array

    p = (arr(c.geom), arr(c.gravity), arr(c.S), arr(c.K_spring), arr(c.D_spring), arr(c.E_spring),
         arr(_chain.floor_map(c, model)), np.zeros((0, 6)))
    return p, ""


def scratch(n):
    """Scratch buffers of :func:`_eval` for n joints."""
    return (np.empty(2 * n), np.empty(n), np.empty(n), np.empty((n, 5)), np.empty((n, 3)), np.empty((n, n)),
            np.empty(3))
