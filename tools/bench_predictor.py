"""lqr-predictor in continuous control mode: the reused window against the full window, in one run.

The run: ``simulate(model, 'lqr-predictor', x0=(0.1, 0, 0, 0), delay=0.15,
torque_limit=(150, 150))`` with actuation 'ankle+hip' and the default continuous control
mode (adaptive DOP853, rtol 1e-9), on thesis-case2 and subject-prisms. "full" is the
controller with ``full_window=True`` (every evaluation integrates the whole 150 ms
window from the delayed measurement: the implementation before this bench); "reused"
is the default (the window integrated at the last update, continued; see
``LQRPredictorController``). Each configuration runs ``--reps`` times, interleaved; the
median wall time is reported and the ratio full / reused, with the two runs' outcomes,
final states and the largest difference of their sampled states.

    nice -n 10 python tools/bench_predictor.py [--t-final 1.0] [--reps 3] [--models thesis-case2,subject-prisms]

The full window costs about 150 s per simulated second on a loaded 2-core machine:
keep ``--t-final`` short. Note that the continuous-mode prediction depends on the
integrator's steps (the recorded inputs are held between accepted steps): the full
window at rtol 1e-9 and at 1e-10 differ by about 1e-2 rad over 0.6 s from this start,
more than full and reused differ (``--rtol-spread`` measures it).
"""

from __future__ import annotations

import argparse
import pathlib
import statistics
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import balance_pin as bp  # noqa: E402
from balance_pin.control import make_controller  # noqa: E402

TAU = 0.15                # s
LIMIT = (150.0, 150.0)    # N·m, ankle and hip
X0 = (0.1, 0.0, 0.0, 0.0)  # rad, rad/s, absolute


def run(model, full, t_final, rtol=1e-9):
    c = make_controller("lqr-predictor", model, delay=TAU, torque_limit=LIMIT, full_window=full)
    t0 = time.perf_counter()
    r = bp.simulate(model, c, x0=X0, t_final=t_final, delay=TAU, torque_limit=LIMIT, rtol=rtol)
    return time.perf_counter() - t0, r


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-final", type=float, default=1.0, help="s, simulated time per run")
    ap.add_argument("--reps", type=int, default=3, help="runs per configuration (median reported)")
    ap.add_argument("--models", default="thesis-case2,subject-prisms")
    ap.add_argument("--rtol-spread", action="store_true",
                    help="also run the full window at rtol 1e-10 and report its difference from rtol 1e-9")
    args = ap.parse_args(argv)
    print(f"lqr-predictor, continuous mode, tau = {TAU} s, limits {LIMIT} N·m, x0 = {X0}, "
          f"t_final = {args.t_final} s, {args.reps} reps (median)")
    for name in args.models.split(","):
        model = bp.load(name, actuation="ankle+hip")
        times = {"full": [], "reused": []}
        res = {}
        for _ in range(args.reps):
            for key in ("full", "reused"):
                dt, r = run(model, key == "full", args.t_final)
                times[key].append(dt)
                res[key] = r
        a, b = res["full"], res["reused"]
        med = {k: statistics.median(v) for k, v in times.items()}
        n = min(a.t.size, b.t.size)
        dx = float(np.max(np.abs(a.x[:n] - b.x[:n])))
        print(f"{name}: full {med['full']:.2f} s ({', '.join(f'{v:.2f}' for v in times['full'])}), "
              f"reused {med['reused']:.2f} s ({', '.join(f'{v:.2f}' for v in times['reused'])}), "
              f"ratio {med['full'] / med['reused']:.1f}x")
        print(f"  outcomes {a.outcome} / {b.outcome}; feasible {a.feasible_recovery} / {b.feasible_recovery}; "
              f"final |dx| {np.max(np.abs(a.x[-1] - b.x[-1])):.2e}; max |dx| over samples {dx:.2e} rad(/s)")
        if args.rtol_spread:
            _, c = run(model, True, args.t_final, rtol=1e-10)
            m = min(a.t.size, c.t.size)
            print(f"  full at rtol 1e-10 vs 1e-9: final |dx| {np.max(np.abs(a.x[-1] - c.x[-1])):.2e}; "
                  f"max |dx| over samples {np.max(np.abs(a.x[:m] - c.x[:m])):.2e}")


if __name__ == "__main__":
    main()
