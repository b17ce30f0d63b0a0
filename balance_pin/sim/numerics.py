"""Numerical building blocks written once, shared by the Python and compiled paths.

Each function here is plain Python on scalars or numpy arrays and is also
compiled by numba (``numba.njit(f)`` of the same function object, see
:mod:`balance_pin.sim.kernels`), so ``simulate``'s RK4, the batch engine's numpy
fallback and its compiled kernel run the same arithmetic.

States are whatever the caller integrates (absolute or relative); angles in rad,
rates in rad/s, times in s.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["rk4_step", "rk4_step_into", "nonfinite_stage_time", "crossing_fraction", "settling_time", "settled", "hermite_into",
           "history_state_into", "sample_times", "merge_times", "member", "control_instants",
           "segment_edges", "segment_steps", "rk4_schedule", "fixed_step_run", "EPS_T"]

#: s: times closer than this are the same instant (sample grid, control instants, switches).
EPS_T = 1e-12
#: The state length as a compile-time constant: 0 here (read from x); the compiled
#: kernels bind it per chain (:mod:`balance_pin.sim.kernels`) so that numba unrolls.
NX = 0


def rk4_step_into(f, t, x, h, args, work, out):
    """One classical Runge–Kutta 4 step of ẋ = f(t, x, args) from (t, x), step h (s),
    without allocating: ``f(t, y, args, dy)`` writes ẋ at y into ``dy``.

    x is one state, shape (m,), or states as columns, shape (m, M) (each row
    operation is then vectorized over the M states). ``work`` has shape
    (5,) + x.shape (the four stage derivatives and a stage state); ``out``
    (shaped like x, not x itself) receives x(t + h) and is returned.
    """
    k1 = work[0]
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    y = work[4]
    m = x.shape[0] if NX == 0 else NX
    h2 = 0.5 * h
    f(t, x, args, k1)
    for i in range(m):
        y[i] = x[i] + h2 * k1[i]
    f(t + h2, y, args, k2)
    for i in range(m):
        y[i] = x[i] + h2 * k2[i]
    f(t + h2, y, args, k3)
    for i in range(m):
        y[i] = x[i] + h * k3[i]
    f(t + h, y, args, k4)
    h6 = h / 6.0
    for i in range(m):
        out[i] = x[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return out


def _returning(t, x, fa, out):
    """Adapter: the in-place form of a right-hand side ``f(t, x, args)`` that returns ẋ."""
    f, args = fa
    out[...] = f(t, x, args)
    return out


def rk4_step(f, t, x, h, args, work=None):
    """One classical Runge–Kutta 4 step of ẋ = f(t, x, args) from (t, x), step h (s).

    ``f`` returns an array shaped like ``x``. Returns x(t + h) (a new array); the
    arithmetic is :func:`rk4_step_into`'s. ``work`` (optional, shape (5,) + x.shape)
    receives the stage derivatives (read by :func:`nonfinite_stage_time`).
    """
    x = np.asarray(x, dtype=float)
    work = np.empty((5,) + x.shape) if work is None else work
    return rk4_step_into(_returning, t, x, h, (f, args), work, np.empty_like(x))


def nonfinite_stage_time(work, m, t, h):
    """When an RK4 step (t, h) that ended non-finite met it: the time of its first stage
    whose derivative (``work[0:4]`` of :func:`rk4_step_into`, each of length m) has a
    non-finite entry, t, t + h/2, t + h/2 or t + h (s); t if every stage is finite
    (only the step's combination overflowed). The one definition of a divergence's
    event time for ``simulate``'s 'rk4', its compiled path and the batch engine."""
    for s in range(4):
        for i in range(m):
            if not math.isfinite(work[s, i]):
                if s == 0:
                    return t
                if s == 3:
                    return t + h
                return t + 0.5 * h
    return t


def crossing_fraction(before, after, limit):
    """Where inside a step a quantity first reaches ``limit`` in magnitude.

    Parameters
    ----------
    before, after : ndarray, shape (k,)
        The quantities (e.g. absolute angles, rad) at the start and end of the step.
    limit : float
        The limit (e.g. the fall limit, rad).

    Returns
    -------
    frac : float
        The smallest fraction in [0, 1] of the step at which a linear
        interpolation of any component reaches |·| = limit; 2.0 if none does.
    index : int
        Which component (-1 if none).
    """
    frac = 2.0
    index = -1
    for i in range(before.shape[0]):
        over = abs(after[i]) - limit
        if over >= 0.0:
            under = limit - abs(before[i])
            f = under / (under + over) if under + over > 0.0 else 0.0
            if f < frac:
                frac = f
                index = i
    return frac, index


def settling_time(t, angles, band):
    """Last time at which any |θ_i| ≥ ``band`` (rad); 0.0 if never.

    ``t`` shape (N,) in s; ``angles`` shape (N, n) absolute angles in rad.
    """
    angles = np.asarray(angles, float)
    out = np.flatnonzero(np.any(np.abs(angles) >= band, axis=1))
    return float(np.asarray(t, float)[out[-1]]) if out.size else 0.0


def settled(x_final, n, settle_angle, settle_rate):
    """True if the final absolute state (θ, θ̇), shape (2n,), is inside the
    'recovered' bounds: every |θ_i| < settle_angle (rad), |θ̇_i| < settle_rate (rad/s)."""
    for i in range(n):
        if not (abs(x_final[i]) < settle_angle and abs(x_final[n + i]) < settle_rate):
            return False
    return True


def hermite_into(t0, t1, x0, f0, x1, f1, s, out):
    """Cubic Hermite interpolant at time s between the nodes (t0, x0, ẋ0 = f0) and
    (t1, x1, ẋ1 = f1), into ``out`` (shape of x0); exact at the nodes. The
    interpolation :func:`balance_pin.sim.simulate.simulate`'s RK4 uses for the
    delayed state x(t − τ) (times in s, states in whatever units x has)."""
    h = t1 - t0
    r = (s - t0) / h
    r2 = r * r
    r3 = r2 * r
    h00 = 2 * r3 - 3 * r2 + 1
    h10 = r3 - 2 * r2 + r
    h01 = -2 * r3 + 3 * r2
    h11 = r3 - r2
    for i in range(x0.shape[0]):
        out[i] = h00 * x0[i] + h10 * h * f0[i] + h01 * x1[i] + h11 * h * f1[i]
    return out


def history_state_into(s, count, t0s, t1s, X, F0, F1, out):
    """The state at time s of a trajectory stored as ``count`` Hermite pieces, into ``out``.

    Piece k spans [t0s[k], t1s[k]] from node X[k] (derivative F0[k]) to node X[k+1]
    (derivative F1[k]); X[0] is the initial state, which is also the state for
    s <= 0 (the body held still before t = 0). The piece used is the first whose end
    is >= s (the last one past the end), as ``simulate``'s history. Shapes: t0s, t1s
    (K,), X (K+1, m), F0, F1 (K, m), out (m,).
    """
    m = out.shape[0]
    if s <= 0.0 or count == 0:
        for i in range(m):
            out[i] = X[0, i]
        return out
    lo = 0
    hi = count
    while lo < hi:  # bisect_left over t1s[:count]
        mid = (lo + hi) // 2
        if t1s[mid] < s:
            lo = mid + 1
        else:
            hi = mid
    k = min(lo, count - 1)
    hermite_into(t0s[k], t1s[k], X[k], F0[k], X[k + 1], F1[k], s, out)
    return out


# -- the fixed-step schedule (Python only) ---------------------------------------------------
def sample_times(t_final, sample_dt):
    """The output grid: 0, sample_dt, 2 sample_dt, … and t_final, s."""
    n = int(math.floor(t_final / sample_dt + 1e-9))
    ts = np.arange(n + 1) * sample_dt
    if t_final - ts[-1] > EPS_T:
        ts = np.append(ts, t_final)
    ts[-1] = min(ts[-1], t_final)
    return ts


def merge_times(*groups):
    """The sorted union of groups of times, s (times within EPS_T are one)."""
    ts = np.sort(np.concatenate([np.asarray(g, float).ravel() for g in groups]))
    if ts.size == 0:
        return ts
    return ts[np.concatenate([[True], np.diff(ts) > EPS_T])]


def member(sorted_ts, ts):
    """For each of ``ts``: is it in ``sorted_ts`` (within EPS_T)? Boolean array."""
    ts = np.atleast_1d(np.asarray(ts, float))
    if sorted_ts.size == 0:
        return np.zeros(ts.size, bool)
    i = np.clip(np.searchsorted(sorted_ts, ts - EPS_T), 0, sorted_ts.size - 1)
    return np.abs(sorted_ts[i] - ts) <= EPS_T


def control_instants(t_final, control_rate):
    """Zero-order-hold control instants k / control_rate in [0, t_final], s."""
    return np.arange(int(math.floor(t_final * control_rate + 1e-9)) + 1) / control_rate


def segment_edges(t_final, samples, control_times=(), breakpoints=(), delay=0.0, sample_cuts=True):
    """Segment boundaries of a run, s: 0, t_final, the perturbations' switches, the
    control instants, with a delay τ > 0 also kτ for k = 1…8 (the delayed feedback
    makes the derivatives jump there), and (``sample_cuts``) the sample times."""
    inner = [p for p in breakpoints if EPS_T < p < t_final - EPS_T]
    if delay > 0:
        inner += [k * delay for k in range(1, 9) if EPS_T < k * delay < t_final - EPS_T]
    ct = np.asarray(control_times, float)
    cuts = [inner, ct[(ct > EPS_T) & (ct < t_final - EPS_T)]]
    if sample_cuts:
        s = np.asarray(samples, float)
        cuts.append(s[(s > EPS_T) & (s < t_final - EPS_T)])
    return merge_times([0.0, t_final], *cuts)


def segment_steps(ta, tb, dt, delay=0.0):
    """(steps, h): the equal RK4 steps of the segment [ta, tb], each at most dt and,
    with a delay τ > 0, at most τ (so x(t − τ) is always already integrated)."""
    h_max = dt if delay <= 0 else min(dt, delay)
    steps = max(1, int(math.ceil((tb - ta) / h_max - 1e-9)))
    return steps, (tb - ta) / steps


def rk4_schedule(edges, dt, delay=0.0, control_times=()):
    """Every RK4 step of a run over the segments ``edges``, as ``simulate``'s RK4 takes them.

    Returns
    -------
    start, h, end : ndarray, shape (K,)
        Start time ta + j h of each step (where its stages are evaluated), its size h
        and the time of its end node (tb for the last step of a segment), s.
    update : ndarray of bool, shape (K,)
        The step starts a segment at a control instant (zero-order hold samples there).
    segment_start : ndarray of bool, shape (K,)
        The step is the first of its segment.
    """
    edges = np.asarray(edges, float)
    ta, tb = edges[:-1], edges[1:]
    h_max = dt if delay <= 0 else min(dt, delay)
    # segment_steps, vectorized (the same IEEE operations, so the same times to the bit)
    steps = np.maximum(1, np.ceil((tb - ta) / h_max - 1e-9).astype(np.int64))
    h = (tb - ta) / steps
    seg = np.repeat(np.arange(ta.size), steps)
    j = np.arange(seg.size) - np.repeat(np.cumsum(steps) - steps, steps)  # step index in its segment
    start = ta[seg] + j * h[seg]
    end = ta[seg] + (j + 1) * h[seg]
    last = j == steps[seg] - 1
    end[last] = tb[seg[last]]
    first = j == 0
    upd = first & member(np.asarray(control_times, float), ta)[seg]
    return start, h[seg], end, upd, first


def fixed_step_run(t_final, sample_dt, dt, control_rate=None, delay=0.0, breakpoints=()):
    """Every time grid of one fixed-step RK4 run: the one definition ``simulate``'s
    'rk4' and 'compiled' integrators and the batch engine take their steps from.

    Parameters
    ----------
    t_final, sample_dt, dt : float
        Duration, output sampling interval and largest RK4 step, s.
    control_rate : float or None
        Hz of the zero-order hold (None: continuous control, no control instants).
    delay : float
        Sensorimotor delay τ, s (steps at most τ; segments cut at kτ, k <= 8).
    breakpoints : sequence of float
        Perturbation switches, s.

    Returns
    -------
    samples : ndarray, shape (S,)
        :func:`sample_times`, s.
    control_times : ndarray, shape (C,)
        :func:`control_instants` (empty without a hold), s.
    edges : ndarray, shape (E,)
        :func:`segment_edges` (cut at the samples too), s.
    schedule : tuple
        :func:`rk4_schedule` of the edges: (start, h, end, update, segment_start).
    """
    samples = sample_times(t_final, sample_dt)
    ct = np.empty(0) if control_rate is None else control_instants(t_final, control_rate)
    edges = segment_edges(t_final, samples, ct, breakpoints, delay)
    return samples, ct, edges, rk4_schedule(edges, dt, delay, ct)
