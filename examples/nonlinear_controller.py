"""A nonlinear controller where the LQR alone fails: a lean of both links (thesis §5.1.1).

From θ1 = θ2 = 0.1 rad (absolute angles) the thesis's LQR lets the body fall. This
example runs a nonlinear controller from balance_pin.control instead:

- 'mpc' (default): model-predictive control with crocoddyl on Pinocchio's dynamics,
  sampled at 50 Hz (zero-order hold); it recovers the body.
- 'energy-lqr': an energy-shaping law after Fantoni, Lozano & Spong handing over to
  the LQR near upright; it only brings the body in along its homoclinic orbit, and
  from this lean the body falls (see tests/test_control_energy.py).

    python examples/nonlinear_controller.py                   # live viewer in the browser
    python examples/nonlinear_controller.py --no-browser      # writes nonlinear_controller.html
    python examples/nonlinear_controller.py --controller energy-lqr
"""

import argparse
import sys

import balance_pin as bp
from balance_pin.control import CONTROLLERS, make_controller
from balance_pin.simulate import simulate
from balance_pin.viewer import play, to_html

NONLINEAR = ("mpc", "energy-lqr")
#: How each controller runs: the MPC is a sampled controller (as in tests/test_control_mpc.py).
SAMPLING = {"mpc": dict(integrator="rk4", control_mode="zoh", control_rate=50.0), "energy-lqr": {}}


def settling(result):
    return "n/a" if result.settling_time is None else f"{result.settling_time:.2f} s"


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--controller", choices=NONLINEAR, default="mpc", help="default mpc")
    p.add_argument("--t-final", type=float, default=8.0, help="simulated time, s (default 8)")
    p.add_argument("--no-browser", action="store_true", help="no live viewer: only write the HTML page")
    p.add_argument("--html", default=None, help="write the page here (default nonlinear_controller.html with --no-browser)")
    p.add_argument("--force", action="store_true", help="overwrite an existing HTML file")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed, times real time (default 1)")
    args = p.parse_args(argv)

    if args.controller not in CONTROLLERS:
        print(f"error: controller {args.controller!r} is not available in this balance-pin; "
              f"balance_pin.control provides: {', '.join(CONTROLLERS)}", file=sys.stderr)
        return 2
    model = bp.load("thesis-case2")
    x0 = (0.1, 0.1, 0.0, 0.0)
    hold = min(1.0, args.t_final)  # settling needs the angles in the band this long
    lqr_only = simulate(model, make_controller("lqr", model), x0=x0, t_final=args.t_final, settle_hold=hold)
    result = simulate(model, make_controller(args.controller, model), x0=x0, t_final=args.t_final,
                      settle_hold=hold, **SAMPLING[args.controller])
    print(f"LQR alone: {lqr_only.outcome}; {args.controller}: {result.t.size} samples over "
          f"{result.t[-1]:.2f} s, {result.outcome}, settling time {settling(result)}")
    html = args.html or ("nonlinear_controller.html" if args.no_browser else None)
    if html:
        print(f"wrote {to_html(result, model, html, rate=args.rate, com_trace=True, force=args.force)}")
    if not args.no_browser:
        play(result, model, rate=args.rate, com_trace=True)
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except (ValueError, FileExistsError) as exc:  # balance-pin's input errors are ValueErrors
        sys.exit(f"error: {exc}")
