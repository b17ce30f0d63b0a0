"""Run the command line in this process and capture what it printed (shared by the CLI tests)."""

from balance_pin.cli import main


def run(argv, capsys):
    """``balance-pin ARGV`` through :func:`balance_pin.cli.main`: (exit status, stdout, stderr)."""
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own errors exit from parse_args
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err
