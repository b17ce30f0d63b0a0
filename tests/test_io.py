"""Atomic output files."""

import os
import stat

import pytest

from balance_pin.io import atomic_write


def test_atomic_write_permissions_and_overwrite(tmp_path):
    p = tmp_path / "out.csv"
    atomic_write(p, lambda f: f.write("a,b\n"))
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~umask
    with pytest.raises(FileExistsError, match="--force"):
        atomic_write(p, lambda f: f.write("x"))
    atomic_write(p, lambda f: f.write("c,d\n"), force=True)
    assert p.read_text() == "c,d\n"


def test_failed_write_leaves_no_file(tmp_path):
    def boom(f):
        f.write("half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_write(tmp_path / "x.csv", boom)
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError, match="does not exist"):
        atomic_write(tmp_path / "missing" / "x.csv", lambda f: None)
