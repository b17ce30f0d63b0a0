"""Command-line interface: ``balance-pin SUBCOMMAND ...``.

A thin shell: each subcommand lives in ``balance_pin/commands/<name>.py`` with
``add_parser(subparsers)`` and ``run(args) -> int``; the work is done by library
functions. Input errors print one line to stderr and exit with status 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from .errors import BalancePinError

#: Subcommand modules under balance_pin.commands, in help order.
COMMANDS = ("linearize", "urdf", "simulate", "view", "reproduce", "basin", "sweep")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage block, exit 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser():
    """The argparse parser with every subcommand."""
    parser = _Parser(
        prog="balance-pin",
        description=("Human standing balance as a double inverted pendulum (frontal plane) on "
                     "Pinocchio. Angles are the thesis's absolute angles from the upward "
                     "vertical (rad) unless stated; SI units throughout."),
    )
    from . import __version__
    parser.add_argument("--version", action="version", version=f"balance-pin {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in COMMANDS:
        mod = importlib.import_module(f".commands.{name}", __package__)
        p = mod.add_parser(sub)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv=None):
    """Entry point; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except (BalancePinError, FileExistsError) as exc:
        print(f"balance-pin: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("balance-pin: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
