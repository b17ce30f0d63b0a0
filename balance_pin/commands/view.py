"""``balance-pin view``: the model standing in the meshcat browser viewer, or as an HTML page."""

from __future__ import annotations

import sys

from ..errors import ParameterError
from .common import add_model_options, model_from_args


def add_parser(sub):
    p = sub.add_parser(
        "view",
        help="show the model standing in the browser viewer (meshcat)",
        description=("Show the model standing upright in meshcat's browser viewer: the URDF's "
                     "visuals (any number of links), the floor, the feet and base of support, "
                     "the centre of mass and the floor reaction at the centre of pressure; "
                     "camera along the joint axis. Starts a meshcat server on a free port of "
                     "127.0.0.1 (this machine only; see --host) and prints its URL (Ctrl-C "
                     "stops it), or with --html writes a self-contained page."),
    )
    add_model_options(p)
    p.add_argument("--html", metavar="FILE", default=None,
                   help="write a self-contained HTML page (opens offline, no server) and exit")
    p.add_argument("--force", action="store_true", help="overwrite an existing --html file")
    p.add_argument("--no-browser", action="store_true", help="do not open a web browser")
    p.add_argument("--seconds", type=float, default=None, metavar="S",
                   help="keep the live viewer up for S seconds (default: until Ctrl-C)")
    p.add_argument("--host", default=None, metavar="ADDR",
                   help="address the live viewer listens on (default 127.0.0.1: this machine only; "
                        "0.0.0.0 (every IPv4 interface) or :: (IPv6) lets anyone on the network watch, "
                        "with a warning)")
    return p


def run(args):
    try:
        from ..viewer import DEFAULT_HOST, check_host, check_page_path, show
    except ImportError as exc:  # pragma: no cover - only without meshcat
        print(f"balance-pin: error: {exc}", file=sys.stderr)
        return 1
    if args.html is not None:
        ignored = [f for f, v in (("--host", args.host), ("--seconds", args.seconds)) if v is not None]
        if ignored:
            raise ParameterError(f"{' and '.join(ignored)} set the live viewer; --html writes a page and "
                                 f"starts no viewer (drop {' and '.join(ignored)} or --html)")
    args.host = DEFAULT_HOST if args.host is None else args.host
    check_host(args.host)  # bad input fails before the model is built
    if args.html is not None:
        check_page_path(args.html, args.force)
    model = model_from_args(args)
    path = show(model, open_browser=not args.no_browser, html=args.html, force=args.force,
                seconds=args.seconds, host=args.host)
    if path is not None:
        print(f"wrote {path}")
        if not args.no_browser:
            import webbrowser

            webbrowser.open(path.resolve().as_uri(), new=2)
    return 0
