"""CLI subcommands (see balance_pin.cli)."""
