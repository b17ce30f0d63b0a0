"""File output that never leaves half-written files."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from .errors import BalancePinError

__all__ = ["atomic_write"]


def atomic_write(path, write, force=False, binary=False):
    """Write ``path`` through a temp file in the same folder, then rename.

    ``write(fileobj)`` fills the file. An existing ``path`` is replaced only
    with ``force``; a failed or interrupted write leaves no partial file.
    """
    path = Path(path)
    if path.exists() and not force:
        raise FileExistsError(f"{path} exists; pass --force to overwrite")
    if path.parent and not path.parent.exists():
        raise BalancePinError(f"output folder {path.parent} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
    try:
        with os.fdopen(fd, "wb" if binary else "w") as f:
            write(f)
        # mkstemp creates 0600; give the file the permissions a plain open() would
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


