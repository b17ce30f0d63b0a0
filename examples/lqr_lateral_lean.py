"""LQR recovering from a lateral lean (thesis §5.1, Fig. 5.5).

The thesis's body (Annex A1 constants, inertia case 2) starts with the legs leaning
0.1 rad to the side (θ1 = 0.1, θ2 = 0: absolute angles from the vertical) and the
nonlinear model is stabilized by the thesis's LQR (Q = diag(500, 6500, 0, 0), R = 1).
Watch the floor reaction arrow: with the thesis's actuation the centre of pressure
leaves the feet early on, the "not physically possible" forces of §5.1.3.

    python examples/lqr_lateral_lean.py                 # live viewer in the browser
    python examples/lqr_lateral_lean.py --no-browser    # writes lqr_lateral_lean.html
"""

import argparse
import sys

import balance_pin as bp
from balance_pin.control import make_controller
from balance_pin.simulate import simulate
from balance_pin.viewer import play, to_html


def settling(result):
    return "n/a" if result.settling_time is None else f"{result.settling_time:.2f} s"


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--t-final", type=float, default=6.0, help="simulated time, s (default 6)")
    p.add_argument("--lean", type=float, default=0.1, help="initial lean of the legs θ1, rad (default 0.1)")
    p.add_argument("--no-browser", action="store_true", help="no live viewer: only write the HTML page")
    p.add_argument("--html", default=None, help="write the page here (default lqr_lateral_lean.html with --no-browser)")
    p.add_argument("--force", action="store_true", help="overwrite an existing HTML file")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed, times real time (default 1)")
    args = p.parse_args(argv)

    model = bp.load("thesis-case2")
    lqr = make_controller("lqr", model)
    result = simulate(model, lqr, x0=(args.lean, 0.0, 0.0, 0.0), t_final=args.t_final,
                      settle_hold=min(1.0, args.t_final))
    print(f"{result.t.size} samples over {result.t[-1]:.2f} s: {result.outcome}, "
          f"settling time {settling(result)}, CoP within the feet: {bool(result.feasibility.cop_inside.all())}")
    html = args.html or ("lqr_lateral_lean.html" if args.no_browser else None)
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
