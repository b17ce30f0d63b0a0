"""lqr-predictor's real-time factor against the undelayed LQR, and how far their runs differ.

The run (issue 19/20's): ``simulate(model, 'lqr-predictor', x0=(θ1 0.05 rad, 0, …), delay=0.15)``
on the model's default actuation, continuous control mode, with each integrator
('adaptive' DOP853 rtol 1e-9, the default, and 'rk4' at 1 ms), against the undelayed LQR
on the same integrator (with the nominal model an exact predictor gives the undelayed
run). Each configuration runs ``--reps`` times, interleaved; printed per run: wall and CPU
time (median), the real-time factor (simulated s per wall s, and per CPU s: the machine is
shared, CPU time is the steadier figure), the ratio predictor / LQR of the CPU times, and
the largest difference of the sampled states, the settling times and peak θ2.

    nice -n 10 python tools/bench_predictor.py [--t-final 10] [--reps 3] [--models thesis-case2,sagittal-3link]
        [--integrators adaptive,rk4]

``--full-window`` adds ``full_window=True`` (every evaluation integrates the whole window:
slow, about a whole window of RK4 per integrator stage).
"""

from __future__ import annotations

import argparse
import os
import pathlib
import statistics
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import balance_pin as bp  # noqa: E402
from balance_pin.control import make_controller  # noqa: E402

TAU = 0.15  # s


def run(model, name, integrator, t_final, **ctrl):
    n = model.n_joints
    x0 = np.zeros(2 * n)
    x0[0] = 0.05
    delay = TAU if name == "lqr-predictor" else 0.0
    c = make_controller(name, model, **({"delay": TAU, **ctrl} if delay else {}))
    t0, c0 = time.perf_counter(), time.process_time()
    r = bp.simulate(model, c, x0=x0, t_final=t_final, delay=delay, integrator=integrator, sample_dt=0.01)
    return time.perf_counter() - t0, time.process_time() - c0, r


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-final", type=float, default=10.0, help="s, simulated time per run")
    ap.add_argument("--reps", type=int, default=3, help="runs per configuration (median reported)")
    ap.add_argument("--models", default="thesis-case2,sagittal-3link")
    ap.add_argument("--integrators", default="adaptive,rk4")
    ap.add_argument("--full-window", action="store_true", help="also time full_window=True")
    args = ap.parse_args(argv)
    print(f"lqr-predictor (tau = {TAU} s) against the undelayed LQR, continuous mode, x0 = (0.05, 0, ...) rad, "
          f"t_final = {args.t_final} s, {args.reps} reps (median); load {os.getloadavg()[0]:.2f}")
    configs = [("lqr", {}), ("lqr-predictor", {})] + ([("lqr-predictor", {"full_window": True})]
                                                        if args.full_window else [])
    for name in args.models.split(","):
        model = bp.load(name)
        for integ in args.integrators.split(","):
            wall, cpu, res = {}, {}, {}
            for _ in range(args.reps):
                for ctrl, kw in configs:
                    key = ctrl + ("(full)" if kw else "")
                    w, c, r = run(model, ctrl, integ, args.t_final, **kw)
                    wall.setdefault(key, []).append(w)
                    cpu.setdefault(key, []).append(c)
                    res[key] = r
            ref = res["lqr"]
            for key in wall:
                w, c = statistics.median(wall[key]), statistics.median(cpu[key])
                r = res[key]
                dx = float(np.max(np.abs(r.x - ref.x))) if r.x.shape == ref.x.shape else float("nan")
                st = (r.settling_time or float("nan")) - (ref.settling_time or float("nan"))
                print(f"{name} {integ:8s} {key:20s} wall {w:7.2f} s  cpu {c:7.2f} s  RTF {args.t_final / w:6.2f} "
                      f"(cpu {args.t_final / c:6.2f})  cpu/lqr {c / statistics.median(cpu['lqr']):6.1f}  "
                      f"{r.outcome}; max|dx| {dx:.1e}, settling {st:+.4f} s, "
                      f"peak theta2 {r.peaks['theta2'] - ref.peaks['theta2']:+.1e} rad vs lqr")
    print(f"load {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
