"""Benchmark: each controller's real-time factor on the issue-19 run, beside the physical
floor of contact-mpc's pieces, measured in the same run.

The run (issue 19 §1, the feasible-balance study's cell): thesis-case2 with ankle+hip
torques limited to 150 N·m, 5 s from the ABSOLUTE start (0.3, 0) rad at rest, through
:func:`balance_pin.report.feasible_findings.feasible_run`, i.e. ``simulate(...,
integrator='rk4', dt=0.005, control_mode='zoh', control_rate=50, torque_limit=(150, 150),
delay=τ)`` — the call ``tools/bench_feasible.py`` re-runs a cell with. Per controller
(``lqr``, ``lqr-predictor`` τ = 0.15 s, ``mpc``, ``contact-mpc`` τ = 0 and 0.15 s): one
warm-up run (it also builds and compiles), then ``--repeats`` timed runs with the same
controller object (``simulate`` resets it); the median wall time, the real-time factor
(simulated s per wall s) and µs per 20-ms control step (wall / 250).

The floor, in the same process: the same run with ``lqr`` is what ``simulate`` itself
costs (its Python RK4 and the floor-force verdict); for contact-mpc's plan at (0.3, 0)
rad, one compiled rollout (40 RK4 nodes), one linearization of the 41 nodes (dynamics
and floor wrench), one condensed assembly (Γ, contact rows, H, g), one hard QP (the
unconstrained check, and DAQP on the same QP), and one plan through
the Pinocchio path (``engine='pinocchio'``) and through OSQP (``qp_solver='osqp'``) for
the ratio. ``--cold`` also times, in a child process with an empty numba cache directory,
the first contact-mpc plan (the compile of :mod:`balance_pin.control._mpc_kernels`).

Every figure and ratio is printed (``--json``: one JSON object); no test depends on them.
The load (``os.getloadavg``) is printed with them, and the CPU time of this process beside
each wall time: on the 2-core machine shared by several jobs, wall times scale with the load.

Usage: ``python tools/bench_controllers.py [--repeats 3] [--controllers lqr:0,...] [--cold] [--json]``
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

try:  # run as python tools/bench_controllers.py: tools/ is sys.path[0]
    import _common as C
except ModuleNotFoundError as exc:
    if exc.name != "_common":
        raise
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import _common as C

from balance_pin.report.feasible_findings import feasible_run, make_feasible_controller

BODY = "thesis-case2"
X0 = (0.3, 0.0, 0.0, 0.0)
T_FINAL, H, RATE = 5.0, 0.005, 50.0
LIMIT = (150.0, 150.0)
CONFIGS = "lqr:0,lqr-predictor:0.15,mpc:0,contact-mpc:0,contact-mpc:0.15"


def _median_time(fn, repeats):
    """(median wall s, wall times, median CPU s of this process) over ``repeats`` calls."""
    times, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(times), times, statistics.median(cpu)


def time_controller(model, name, tau, repeats):
    """(figures dict, controller) of the 5-s run of ``name`` with delay ``tau``."""
    c = make_feasible_controller(model, name, tau, LIMIT)
    t0 = time.perf_counter()
    r, _ = feasible_run(model, name, tau, X0, LIMIT, T_FINAL, H, controller=c)
    first = time.perf_counter() - t0
    wall, times, cpu = _median_time(lambda: feasible_run(model, name, tau, X0, LIMIT, T_FINAL, H, controller=c),
                                    repeats)
    steps = int(round(T_FINAL * RATE))
    out = {"config": f"{name}:{tau:g}", "outcome": r.outcome, "feasible_recovery": bool(r.feasible_recovery),
           "first_run_s": first, "wall_s": wall, "walls_s": times, "cpu_s": cpu, "realtime_factor": T_FINAL / wall,
           "us_per_control_step": 1e6 * wall / steps}
    for attr in ("n_solves", "n_lqr", "n_unconstrained", "engine"):
        if hasattr(c, attr):
            out[attr] = getattr(c, attr)
    return out, c


def pieces(model, repeats=200):
    """µs of contact-mpc's pieces at its first plan from X0 (and the slow paths' plan)."""
    from balance_pin.control import _mpc_kernels as K  # noqa: PLC0415
    from balance_pin.control.contact_mpc import ContactMPCController  # noqa: PLC0415

    c = ContactMPCController.from_model(model, torque_limit=LIMIT)
    x0 = np.array(X0)
    U, _ = c._initial_inputs(x0)
    X = c._rollout(x0, U)
    f = c._fast

    def each(fn, n=repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        return 1e6 * (time.perf_counter() - t0) / n

    out = {"rollout_us": each(lambda: K.rollout(f["p"], x0, U, c.node_dt, f["s"], f["k"], X)),
           "linearize_us": each(lambda: K.linearize(f["p"], X, U, c.node_dt, K.FD_STEP, f["s"], f["Ad"], f["Bd"],
                                                    f["w"], f["Wx"], f["Wu"])),
           "assemble_us": each(lambda: c._assemble(X, U))}
    # the QP: the whole _qp (assembly, cost, rows, the unconstrained check, DAQP if needed)
    out["qp_us"] = each(lambda: c._qp(X, U, soft=False)) - out["assemble_us"]
    c.n_unconstrained = 0
    c._qp(X, U, soft=False)
    out["qp_unconstrained"] = bool(c.n_unconstrained)
    # the same QP through DAQP (what the active set costs when the shortcut fails)
    import daqp  # noqa: PLC0415

    Hm, g, A, upper, lb, ub = c._qp_data(X, U)
    bu = np.concatenate([ub, upper])
    bl = np.concatenate([lb, np.full(upper.size, -1e30)])
    sense = np.zeros(bu.size, dtype=np.intc)
    out["daqp_us"] = each(lambda: daqp.solve(Hm, g, A, bu, bl, sense), n=50)
    out["plan_us"] = each(lambda: c.plan(x0), n=20)
    slow = ContactMPCController.from_model(model, torque_limit=LIMIT, engine="pinocchio", qp_solver="osqp")
    out["plan_pinocchio_osqp_us"] = each(lambda: slow.plan(x0), n=3)
    return out


def cold_compile():
    """s of the first contact-mpc plan in a child process with an empty numba cache."""
    code = ("import time, numpy as np; t0 = time.perf_counter()\n"
            "import balance_pin as bp\nfrom balance_pin.control import make_controller\n"
            "m = bp.load('thesis-case2', actuation='ankle+hip'); t1 = time.perf_counter()\n"
            "c = make_controller('contact-mpc', m, torque_limit=(150.0, 150.0)); c.plan(np.array([0.3, 0, 0, 0]))\n"
            "print(time.perf_counter() - t1, t1 - t0)")
    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ, NUMBA_CACHE_DIR=d)
        res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    plan, imports = (float(v) for v in res.stdout.split())
    return {"cold_first_plan_s": plan, "cold_imports_s": imports}


def main(argv=None):
    p = C.parser(__doc__)
    p.add_argument("--repeats", type=int, default=3, help="timed runs per controller after the warm-up (median)")
    p.add_argument("--controllers", default=CONFIGS, help="comma-separated name:delay_s")
    p.add_argument("--cold", action="store_true", help="also time the first plan with an empty numba cache")
    p.add_argument("--json", action="store_true")
    a = p.parse_args(argv)
    model = C.load_body(BODY)
    load0 = os.getloadavg()[0]
    rows = []
    for cfg in a.controllers.split(","):
        name, tau = cfg.split(":")
        rows.append(time_controller(model, name, float(tau), a.repeats)[0])
    floor = pieces(model)
    if a.cold:
        floor.update(cold_compile())
    load1 = os.getloadavg()[0]
    out = {"run": {"model": BODY, "x0": X0, "t_final": T_FINAL, "dt": H, "control_rate": RATE, "torque_limit": LIMIT},
           "controllers": rows, "floor": floor, "load_1min": [load0, load1], "cpus": os.cpu_count()}
    lqr = next((r for r in rows if r["config"] == "lqr:0"), None)
    if a.json:
        print(json.dumps(out, indent=1))
        return
    print(f"{BODY}, ankle+hip 150 N·m, 5 s from (0.3, 0) rad, RK4 5 ms, 50 Hz hold; "
          f"median of {a.repeats} after a warm-up; load {load0:.1f} → {load1:.1f} on {os.cpu_count()} CPUs")
    print(f"{'controller':20s} {'outcome':12s} {'wall s':>8s} {'CPU s':>7s} {'× real time':>11s} {'µs/step':>9s}"
          f" {'vs lqr':>7s}  first run s")
    for r in rows:
        rel = f"{r['wall_s'] / lqr['wall_s']:6.1f}×" if lqr else ""
        extra = f"  ({r['n_solves']} QPs, {r.get('n_unconstrained', 0)} unconstrained, {r['n_lqr']} LQR)" \
            if "n_solves" in r and "n_unconstrained" in r else ""
        print(f"{r['config']:20s} {r['outcome']:12s} {r['wall_s']:8.3f} {r['cpu_s']:7.3f} {r['realtime_factor']:11.1f} "
              f"{r['us_per_control_step']:9.0f} {rel:>7s}  {r['first_run_s']:.2f}{extra}")
    f = floor
    print(f"floor: simulate itself (the lqr row) {lqr['us_per_control_step']:.0f} µs/step; contact-mpc pieces at "
          f"(0.3, 0): rollout {f['rollout_us']:.0f} µs, linearization {f['linearize_us']:.0f} µs, assembly "
          f"{f['assemble_us']:.0f} µs, hard QP {f['qp_us']:.0f} µs "
          f"({'unconstrained' if f['qp_unconstrained'] else 'active set'}), DAQP on it "
          f"{f['daqp_us']:.0f} µs" if lqr else "")
    print(f"one plan: {f['plan_us']:.0f} µs; Pinocchio + OSQP path {f['plan_pinocchio_osqp_us']:.0f} µs "
          f"({f['plan_pinocchio_osqp_us'] / f['plan_us']:.0f}×)")
    if a.cold:
        print(f"cold (empty numba cache): first contact-mpc plan {f['cold_first_plan_s']:.1f} s "
              f"(imports and model {f['cold_imports_s']:.1f} s)")


if __name__ == "__main__":
    main()
