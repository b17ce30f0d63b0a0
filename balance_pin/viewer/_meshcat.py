"""The guarded import of meshcat: the rest of balance-pin works without it."""

from __future__ import annotations

import importlib
import warnings

__all__ = ["INSTALL_HINT", "require_meshcat"]

#: What to run when meshcat is missing.
INSTALL_HINT = "pip install meshcat"


def require_meshcat():
    """Import and return the ``meshcat`` package, or raise ``ImportError`` with the install hint.

    Imported at call time, never at module import, so ``import balance_pin`` and the
    CLI work on an installation without meshcat.
    """
    try:
        with warnings.catch_warnings():  # meshcat 0.3.2 imports zmq.eventloop.ioloop (deprecated)
            warnings.filterwarnings("ignore", "zmq.eventloop.ioloop is deprecated", DeprecationWarning)
            meshcat = importlib.import_module("meshcat")
        importlib.import_module("meshcat.geometry")
        importlib.import_module("meshcat.animation")
        importlib.import_module("meshcat.transformations")
    except ImportError as exc:
        raise ImportError(
            f"the balance-pin viewer needs meshcat, which is not installed: {INSTALL_HINT} "
            f"({exc})") from exc
    return meshcat
