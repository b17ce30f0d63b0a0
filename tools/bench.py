"""Benchmark: the 101 x 101 LQR basin map on the batch engine against naive loops.

The map: thesis-case2, LQR (thesis Q, R), initial absolute (θ1, θ2) on a 101 x 101
grid over [-0.6, 0.6] rad, zero velocity, 5 s, RK4 at 1 ms, continuous-time
feedback (10,201 closed-loop runs). In the same run it times, on a sample of the
same grid points (stratified by the map's outcome, then extrapolated to all
10,201 runs with the map's outcome counts):

(a) a naive loop of ``scipy.integrate.solve_ivp`` runs (a terminal event at the
    fall limit) on ``pin.aba``: RK45 with rtol 1e-6, atol 1e-9, and DOP853 with
    rtol 1e-9, atol 1e-11 (``simulate``'s adaptive defaults);
(b) one-run-at-a-time RK4 stepping at 1 ms with ``pin.aba`` per stage (Python loop);
(c) the library's own ``simulate(..., integrator='rk4')`` per point (what a basin
    map of a non-linear controller costs per point).

And one 10-s run (thesis-case2, LQR, x0 = (0.1, 0, 0, 0)) of ``simulate`` with each
integrator: the adaptive default (DOP853, rtol 1e-9, atol 1e-11), the Python 'rk4' and
the 'compiled' path (:mod:`balance_pin.sim.fastpath`, the same RK4 steps), ms per run
(warm, median), their ratios, and the largest angle differences on the sample grid.

``--physiological``: instead, the 21 x 21 ``basin`` map of subject-prisms with
``preset='physiological'`` (ankle+hip, cited torque limits with saturation, the cited
double-exponential passive ankle and hip moments, the 150 ms delay; LQR, ±0.6 rad, 5 s,
RK4 at 1 ms) on the batch engine, against the per-cell ``simulate(integrator='rk4')``
path the map took before the compiled engines knew the exponential moments (timed on a
sample of cells stratified by the map's labels, extrapolated with the map's counts), and
a few single runs with ``integrator='compiled'`` against 'rk4'. Both measured in the same
run; the ratio is printed.

Every figure and every ratio is printed; no timed test depends on it.

Usage: ``python tools/bench.py [--grid 101] [--samples 20] [--repeats 3] [--single-only] [--json]``
``python tools/bench.py --physiological [--grid 21] [--simulate-samples 3] [--repeats 3] [--json]``
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import time

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

import balance_pin as bp
from balance_pin.sim import batch
from balance_pin.studies.basin import basin_map
from balance_pin.control import make_controller
from balance_pin.sim.simulate import simulate

T_FINAL, DT, FALL = 5.0, 1e-3, math.pi / 2


def aba_rk4_run(model, K, x0):
    """One run: RK4 at 1 ms, pin.aba at every stage, stop at the fall limit."""
    pm, data = model.pin_model, model.pin_model.createData()
    S, Kq, Dq = model.S, model._K_spring, model._D_spring
    from balance_pin.dynamics import coordinates
    Tm, Ti = coordinates.T, coordinates.T_INV

    def f(x):
        q, v = Ti @ x[:2], Ti @ x[2:]
        tau = S @ (-K @ x) - Kq @ q - Dq @ v
        return np.concatenate([x[2:], Tm @ pin.aba(pm, data, q, v, tau)])

    x = np.asarray(x0, float)
    for _ in range(round(T_FINAL / DT)):
        k1 = f(x)
        k2 = f(x + 0.5 * DT * k1)
        k3 = f(x + 0.5 * DT * k2)
        k4 = f(x + DT * k3)
        x = x + DT / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if np.any(np.abs(x[:2]) >= FALL):
            return "fell"
    ok = np.all(np.abs(x[:2]) < 0.01) and np.all(np.abs(x[2:]) < 0.05)
    return "recovered" if ok else "not settled"


def solve_ivp_run(model, K, x0, method="RK45", rtol=1e-6, atol=1e-9):
    def rhs(t, x):
        return model.state_derivative_absolute(x, -K @ x)

    def fall1(t, x):
        return FALL - abs(x[0])

    def fall2(t, x):
        return FALL - abs(x[1])

    fall1.terminal = fall2.terminal = True
    sol = solve_ivp(rhs, (0.0, T_FINAL), np.asarray(x0, float), method=method, rtol=rtol, atol=atol,
                    events=[fall1, fall2])
    if sol.status == 1:
        return "fell"
    x = sol.y[:, -1]
    ok = np.all(np.abs(x[:2]) < 0.01) and np.all(np.abs(x[2:]) < 0.05)
    return "recovered" if ok else "not settled"


def simulate_run(model, ctrl, x0):
    from balance_pin.studies.basin import classify

    r = simulate(model, ctrl, x0=x0, t_final=T_FINAL, integrator="rk4", dt=DT)
    return classify(r.outcome, r.x[-1])


def timed_sample(fn, points, expected):
    """Seconds per run for each point, and how many agree with the map's label."""
    times, agree = [], 0
    for x0, lab in zip(points, expected):
        t0 = time.perf_counter()
        got = fn(x0)
        times.append(time.perf_counter() - t0)
        agree += got == lab
    return times, agree


def single_run(model, ctrl, repeats=5, x0=(0.1, 0.0, 0.0, 0.0), t_final=10.0):
    """ms per 10-s run of ``simulate`` (the whole result: samples, floor forces, feasibility
    on every integrator instant) with integrator='adaptive' (DOP853 1e-9/1e-11), 'rk4' and
    'compiled' (dt 1 ms), warm (after a first compiled call), median of ``repeats``
    (interleaved, so load changes hit all three alike); their ratios and the largest
    angle differences on the sample grid."""
    kw = dict(x0=x0, t_final=t_final)
    t0 = time.perf_counter()
    simulate(model, ctrl, integrator="compiled", **kw)
    first = time.perf_counter() - t0
    times = {"adaptive": [], "rk4": [], "compiled": []}
    runs = {}
    for _ in range(repeats):
        for name in times:
            t0 = time.perf_counter()
            runs[name] = simulate(model, ctrl, integrator=name, **kw)
            times[name].append(time.perf_counter() - t0)
    med = {k: statistics.median(v) for k, v in times.items()}
    ref, rk4, comp = runs["adaptive"], runs["rk4"], runs["compiled"]
    err = float(np.max(np.abs(ref.x[:, :2] - comp.x[:, :2])))
    err_rk4 = float(np.max(np.abs(rk4.x - comp.x)))
    load = os.getloadavg()[0]
    print(f"\none {t_final:g}-s run of simulate (thesis-case2, LQR, x0 = {x0}), median of {repeats} "
          f"(load average {load:.1f} on {os.cpu_count()} CPUs):")
    print(f"  adaptive (DOP853 1e-9/1e-11):   {1e3 * med['adaptive']:8.2f} ms/run")
    print(f"  rk4 (Python, dt 1 ms):          {1e3 * med['rk4']:8.2f} ms/run")
    print(f"  compiled (numba, dt 1 ms):      {1e3 * med['compiled']:8.2f} ms/run (best "
          f"{1e3 * min(times['compiled']):.2f}; first call incl. load/compile {first:.2f} s); target <= 5 ms")
    print(f"  ratios: adaptive / compiled {med['adaptive'] / med['compiled']:.1f} x, "
          f"rk4 / compiled {med['rk4'] / med['compiled']:.1f} x")
    print(f"  max |Δθ| compiled vs adaptive on the sample grid {err:.2e} rad (target <= 1e-8); "
          f"compiled vs rk4 (same steps) {err_rk4:.2e}")
    return {"adaptive_ms": 1e3 * med["adaptive"], "rk4_ms": 1e3 * med["rk4"], "compiled_ms": 1e3 * med["compiled"],
            "compiled_best_ms": 1e3 * min(times["compiled"]), "ratio_adaptive": med["adaptive"] / med["compiled"],
            "ratio_rk4": med["rk4"] / med["compiled"], "max_angle_diff_adaptive_rad": err,
            "max_state_diff_rk4": err_rk4, "compiled_first_call_s": first, "load_average": load,
            "repeats": repeats}


def physiological(grid, k, repeats, as_json):
    """The grid x grid physiological map (batch engine) against per-cell simulate rk4, k
    sampled cells per outcome class (see the module docstring); returns the figures."""
    from balance_pin.sim.options import body_options
    from balance_pin.studies.basin import DEFAULT_OPTIONS, basin_options, classify

    model = bp.load("subject-prisms", preset="physiological")
    opts = basin_options(body_options(model, DEFAULT_OPTIONS))
    ctrl = make_controller("lqr", model)
    n_runs = grid ** 2
    print(f"map: subject-prisms preset=physiological ({model.options()}), LQR, {grid} x {grid} = {n_runs} runs, "
          f"±0.6 rad, {opts.t_final:g} s, RK4 dt = {opts.dt:g} s, delay {opts.delay:g} s, "
          f"torque limit {opts.torque_limit} N·m (saturated)")
    t0 = time.perf_counter()
    basin_map(model, "lqr", grid=2, range_=0.6, options=opts.replace(t_final=0.02), compare_lqr=False)
    first = time.perf_counter() - t0
    walls = []
    for _ in range(repeats):
        bmap = basin_map(model, "lqr", grid=grid, range_=0.6, options=opts, compare_lqr=False)
        walls.append(bmap.wall_time_s)
    best, med = min(walls), statistics.median(walls)
    counts = bmap.counts()
    print(f"\nbatch map, engine {bmap.info['engine']}:")
    print(f"  kernel load/compile on first call: {first:.2f} s")
    print(f"  map wall time over {repeats} repeats: best {best:.3f} s, median {med:.3f} s")
    print(f"  counts {counts}, feasible recovery {100 * bmap.fraction:.2f} %")

    # the old path: each cell through simulate (rk4, with the delay), a stratified sample;
    # the same cells once more with integrator='compiled'
    rng = np.random.default_rng(0)
    T1, T2 = np.meshgrid(bmap.theta1, bmap.theta2, indexing="ij")
    labels = bmap.labels.ravel()
    pts = np.column_stack([T1.ravel(), T2.ravel(), np.zeros(n_runs), np.zeros(n_runs)])
    total, per_class, agree, rk4_times, comp_times, comp_err = 0.0, {}, 0, [], [], 0.0
    for lab, cnt in counts.items():
        if not cnt:
            continue
        times = []
        for i in rng.choice(np.flatnonzero(labels == lab), size=min(k, cnt), replace=False):
            t0 = time.perf_counter()
            r = simulate(model, ctrl, x0=tuple(pts[i]), options=opts)
            times.append(time.perf_counter() - t0)
            agree += classify(r.outcome, r.x[-1]) == lab
            t0 = time.perf_counter()
            rc = simulate(model, ctrl, x0=tuple(pts[i]), options=opts.replace(integrator="compiled"))
            comp_times.append(time.perf_counter() - t0)
            comp_err = max(comp_err, float(np.max(np.abs(rc.x - r.x))))
        per_class[lab] = statistics.mean(times)
        total += per_class[lab] * cnt
        rk4_times += times
    n_done = len(rk4_times)
    detail = ", ".join(f"{lab}: {t:.2f} s/run" for lab, t in per_class.items())
    print("\nper-cell simulate(integrator='rk4') (the map's old path with this body):")
    print(f"  sampled {n_done} cells ({detail}); labels agree with the batch map on {agree}/{n_done}")
    print(f"  extrapolated to {n_runs} cells (x outcome counts): {total:.1f} s = {total / 60:.2f} min")
    print(f"\nratio (extrapolated per-cell time / best batch map time, same process): {total / best:.0f} x")
    print(f"single runs on the sampled cells: integrator='compiled' {1e3 * statistics.mean(comp_times):.1f} ms/run, "
          f"'rk4' {1e3 * statistics.mean(rk4_times):.0f} ms/run (means; ratio "
          f"{statistics.mean(rk4_times) / statistics.mean(comp_times):.0f} x); max |Δx| compiled vs rk4 {comp_err:.1e}")
    out = {"runs": n_runs, "batch_best_s": best, "batch_median_s": med, "batch_first_call_s": first,
           "counts": counts, "feasible_recovery_fraction": bmap.fraction, "engine": bmap.info["engine"],
           "simulate_rk4_per_class_s": per_class, "simulate_rk4_extrapolated_s": total, "ratio": total / best,
           "sample_agreement": [agree, n_done], "compiled_single_run_mean_s": statistics.mean(comp_times),
           "rk4_single_run_mean_s": statistics.mean(rk4_times),
           "compiled_vs_rk4_max_state_diff": comp_err, "load_average": os.getloadavg()[0]}
    if as_json:
        print(json.dumps(out, indent=2))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--grid", type=int, default=None, help="points per axis (default 101; 21 with --physiological)")
    ap.add_argument("--range", type=float, default=0.6)
    ap.add_argument("--samples", type=int, default=20, help="sampled runs per outcome class for (a), (b)")
    ap.add_argument("--simulate-samples", type=int, default=None,
                    help="sampled runs per class for (c) (default 8; 3 with --physiological)")
    ap.add_argument("--repeats", type=int, default=3, help="timed repeats of the batch map")
    ap.add_argument("--single-only", action="store_true", help="only the one-run comparison")
    ap.add_argument("--single-repeats", type=int, default=11, help="timed repeats of the one-run comparison")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--physiological", action="store_true",
                    help="the 21 x 21 subject-prisms physiological map (delay) against per-cell simulate")
    args = ap.parse_args(argv)
    if args.physiological:
        physiological(args.grid or 21, args.simulate_samples or 3, args.repeats, args.json)
        return 0
    args.grid = args.grid or 101
    args.simulate_samples = args.simulate_samples or 8

    model = bp.load("thesis-case2")
    ctrl = make_controller("lqr", model)
    K = ctrl.K
    n_runs = args.grid ** 2
    import numba

    print(f"machine: {os.cpu_count()} CPUs, {platform.processor() or platform.machine()}, "
          f"numba {numba.__version__} ({numba.config.NUMBA_NUM_THREADS} threads), pin {pin.__version__}")
    print(f"map: thesis-case2, LQR K = {np.round(K[0], 1).tolist()}, {args.grid} x {args.grid} = {n_runs} runs, "
          f"(θ1, θ2) in [-{args.range}, {args.range}] rad, {T_FINAL:g} s, RK4 dt = {DT:g} s, continuous feedback")
    single = single_run(model, ctrl, args.single_repeats)
    if args.single_only:
        if args.json:
            print(json.dumps({"single_run": single}, indent=2))
        return 0

    t0 = time.perf_counter()
    basin_map(model, "lqr", grid=3, range_=args.range, t_final=0.01, compare_lqr=False)
    first = time.perf_counter() - t0
    walls = []
    for _ in range(args.repeats):
        bmap = basin_map(model, "lqr", grid=args.grid, range_=args.range, t_final=T_FINAL, compare_lqr=False)
        walls.append(bmap.wall_time_s)
    best, med = min(walls), statistics.median(walls)
    counts = bmap.counts()
    print(f"\nbatch map ({bmap.info['engine']}, numba threading layer {numba.threading_layer()}):")
    print(f"  kernel load/compile on first call: {first:.2f} s (once per process; compiled code cached on disk)")
    print(f"  map wall time over {args.repeats} repeats: best {best:.3f} s, median {med:.3f} s "
          f"({n_runs / best:,.0f} runs/s); target <= 2 s")
    print(f"  recovered {100 * bmap.recovered_fraction:.2f} %, counts {counts}")

    # stratified sample of grid points by the map's outcome
    rng = np.random.default_rng(0)
    T1, T2 = np.meshgrid(bmap.theta1, bmap.theta2, indexing="ij")
    labels = bmap.labels.ravel()
    pts = np.column_stack([T1.ravel(), T2.ravel(), np.zeros(n_runs), np.zeros(n_runs)])

    def sample(k):
        chosen = {}
        for lab, cnt in counts.items():
            if cnt:
                idx = np.flatnonzero(labels == lab)
                chosen[lab] = rng.choice(idx, size=min(k, cnt), replace=False)
        return chosen

    def extrapolate(name, fn, k):
        chosen = sample(k)
        total, n_done, agree, per_class = 0.0, 0, 0, {}
        for lab, idx in chosen.items():
            times, ok = timed_sample(fn, pts[idx], labels[idx])
            per_class[lab] = statistics.mean(times)
            total += per_class[lab] * counts[lab]
            n_done += len(idx)
            agree += ok
        detail = ", ".join(f"{lab}: {1e3 * t:.1f} ms/run" for lab, t in per_class.items())
        print(f"\n{name}:\n  sampled {n_done} runs ({detail}); labels agree with the map on {agree}/{n_done}")
        print(f"  extrapolated to {n_runs} runs (x outcome counts): {total:.1f} s = {total / 60:.2f} min")
        return total, per_class, agree, n_done

    t_ivp, ivp_cls, ivp_ok, ivp_n = extrapolate(
        "(a) naive loop of solve_ivp (RK45, rtol 1e-6, atol 1e-9, fall event) on pin.aba",
        lambda x0: solve_ivp_run(model, K, x0), args.samples)
    t_dop, dop_cls, dop_ok, dop_n = extrapolate(
        "(a') naive loop of solve_ivp (DOP853, rtol 1e-9, atol 1e-11, fall event) on pin.aba",
        lambda x0: solve_ivp_run(model, K, x0, "DOP853", 1e-9, 1e-11), args.samples)
    t_aba, aba_cls, aba_ok, aba_n = extrapolate(
        "(b) one run at a time, RK4 at 1 ms with pin.aba per stage (Python loop)",
        lambda x0: aba_rk4_run(model, K, x0), args.samples)
    t_sim, sim_cls, sim_ok, sim_n = extrapolate(
        "(c) balance_pin.sim.simulate(integrator='rk4', dt=1 ms) per point",
        lambda x0: simulate_run(model, ctrl, tuple(x0)), args.simulate_samples)

    print("\nratios (extrapolated loop time / best batch map time, same process):")
    print(f"  (a) solve_ivp RK45 1e-6 loop  : {t_ivp / best:8.0f} x")
    print(f"  (a') solve_ivp DOP853 1e-9 loop: {t_dop / best:8.0f} x")
    print(f"  (b) pin.aba RK4 loop           : {t_aba / best:8.0f} x")
    print(f"  (c) simulate rk4               : {t_sim / best:8.0f} x")
    if args.json:
        print(json.dumps({"runs": n_runs, "batch_best_s": best, "batch_median_s": med, "batch_first_call_s": first,
                          "recovered_fraction": bmap.recovered_fraction, "counts": counts,
                          "solve_ivp_extrapolated_s": t_ivp, "solve_ivp_dop853_extrapolated_s": t_dop,
                          "aba_rk4_extrapolated_s": t_aba,
                          "simulate_rk4_extrapolated_s": t_sim,
                          "ratio_solve_ivp": t_ivp / best, "ratio_solve_ivp_dop853": t_dop / best,
                          "ratio_aba_rk4": t_aba / best,
                          "ratio_simulate_rk4": t_sim / best, "single_run": single,
                          "sample_agreement": {"solve_ivp": [ivp_ok, ivp_n], "solve_ivp_dop853": [dop_ok, dop_n],
                                               "aba_rk4": [aba_ok, aba_n],
                                               "simulate_rk4": [sim_ok, sim_n]}}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
