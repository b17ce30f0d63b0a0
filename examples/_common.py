"""Plumbing the example scripts share: the viewer options, showing a run, input errors.

Not an example itself; each script in this folder imports it (the folder is on
``sys.path`` when a script runs).
"""

import argparse
import sys
from pathlib import Path

from balance_pin.viewer import play, to_html


def parser(doc, script, t_final):
    """An ArgumentParser with --t-final, --no-browser, --html, --force and --rate."""
    p = argparse.ArgumentParser(description=doc.splitlines()[0])
    p.add_argument("--t-final", type=float, default=t_final, help=f"simulated time, s (default {t_final:g})")
    p.add_argument("--no-browser", action="store_true", help="no live viewer: only write the HTML page")
    p.add_argument("--html", default=None,
                   help=f"write the page here (default {Path(script).stem}.html with --no-browser)")
    p.add_argument("--force", action="store_true", help="overwrite an existing HTML file")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed, times real time (default 1)")
    return p


def settling(result):
    """The settling time as text."""
    return "n/a" if result.settling_time is None else f"{result.settling_time:.2f} s"


def show(result, model, args, script):
    """Write the page (--html, or <script>.html with --no-browser) and/or play it live."""
    html = args.html or (f"{Path(script).stem}.html" if args.no_browser else None)
    if html:
        print(f"wrote {to_html(result, model, html, rate=args.rate, com_trace=True, force=args.force)}")
    if not args.no_browser:
        play(result, model, rate=args.rate, com_trace=True)


def run(main):
    """Run ``main()``; balance-pin's input errors (ValueErrors) end in one line, exit 1."""
    try:
        sys.exit(main())
    except (ValueError, FileExistsError) as exc:
        sys.exit(f"error: {exc}")
