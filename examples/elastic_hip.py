"""The elastic hip: LQR on the body with a torsion spring at the hip (thesis §5.2, Fig. 5.23).

The thesis adds a hip spring of stiffness K = 2.0 N·m/rad (Table 5.8) and redesigns the
LQR on that model; it starts from the same lateral lean of the legs (θ1 = 0.1 rad,
θ2 = 0, absolute angles). ``--hip-spring thesis`` (default) is the spring exactly as the
thesis's linearized equations put it; ``physical`` is a torsion spring on the hip angle
θ2 - θ1 (see docs/errata.md). Try a stiffer physical hip with ``--hip-spring physical
--hip-stiffness 300 --hip-damping 20``.

    python examples/elastic_hip.py                 # live viewer in the browser
    python examples/elastic_hip.py --no-browser    # writes elastic_hip.html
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
    p.add_argument("--hip-stiffness", type=float, default=2.0, help="K, N·m/rad (default 2.0, Table 5.8)")
    p.add_argument("--hip-spring", choices=bp.HIP_SPRINGS, default="thesis", help="spring form (default thesis)")
    p.add_argument("--hip-damping", type=float, default=0.0, help="D, N·m·s/rad (physical spring only)")
    p.add_argument("--no-browser", action="store_true", help="no live viewer: only write the HTML page")
    p.add_argument("--html", default=None, help="write the page here (default elastic_hip.html with --no-browser)")
    p.add_argument("--force", action="store_true", help="overwrite an existing HTML file")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed, times real time (default 1)")
    args = p.parse_args(argv)

    model = bp.load("thesis-case2", hip_stiffness=args.hip_stiffness, hip_spring=args.hip_spring,
                    hip_damping=args.hip_damping)
    lqr = make_controller("lqr", model)  # designed on the elastic model's linearization
    result = simulate(model, lqr, x0=(0.1, 0.0, 0.0, 0.0), t_final=args.t_final,
                      settle_hold=min(1.0, args.t_final))
    print(f"{result.t.size} samples over {result.t[-1]:.2f} s: {result.outcome}, "
          f"settling time {settling(result)}, peak θ2 {result.peaks['theta2']:.3f} rad")
    html = args.html or ("elastic_hip.html" if args.no_browser else None)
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
