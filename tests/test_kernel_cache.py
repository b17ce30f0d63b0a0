"""Where the compiled kernels are cached, that one compiled specialisation serves every
caller, and what the user is told while they compile (issue 19 §2, issue 20 §2).

1. The cache folder is ``$BALANCE_PIN_CACHE_DIR/numba/<hash of the compiled sources>``
   (the user's cache directory by default), never the installed package: a changed
   source byte gives another folder, so stale compiled code is never loaded.
2. Read-only arrays (``BalanceModel`` keeps S and the spring matrices read-only) and
   writable ones reach the kernels as the same numba types: a run of each compiles
   the n = 2 kernel once (one signature per dispatcher), with the same results.
3. ``kernels.announce_compile`` puts "compiling (first run only)" in the progress bar
   only when the kernel is neither compiled nor in the cache.
"""

import dataclasses
import pathlib

import numpy as np

import balance_pin as bp
from balance_pin.control import make_controller
from balance_pin.sim import batch, kernels, nbcache

PACKAGE = pathlib.Path(bp.__file__).resolve().parent


def test_cache_dir_follows_the_environment_and_the_sources(monkeypatch, tmp_path):
    monkeypatch.setenv(nbcache.ENV, str(tmp_path / "c"))
    assert nbcache.cache_root() == tmp_path / "c"
    key = nbcache.source_key()
    assert nbcache.cache_dir() == tmp_path / "c" / "numba" / key and len(key) == 16
    # the key covers every compiled source: one changed byte in any of them, another folder
    copies = []
    for p in nbcache.SOURCES:
        q = tmp_path / p.parent.name / p.name
        q.parent.mkdir(exist_ok=True)
        q.write_bytes(p.read_bytes())
        copies.append(q)
    monkeypatch.setattr(nbcache, "SOURCES", tuple(copies))
    assert nbcache.source_key() == key
    for q in copies:
        b = q.read_bytes()
        q.write_bytes(b + b"\n")
        assert nbcache.source_key() != key, q
        q.write_bytes(b)
    monkeypatch.delenv(nbcache.ENV)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    if nbcache.sys.platform.startswith("linux"):
        assert nbcache.cache_root() == tmp_path / "xdg" / "balance-pin"


def _package_numba_files():
    return {p: p.stat().st_mtime_ns for p in PACKAGE.rglob("*.nb[ic]")}


def test_read_only_and_writable_inputs_share_one_compiled_kernel():
    before = _package_numba_files()  # (a checkout may hold those of older versions)
    model = bp.load("thesis-case2")
    ctrl = make_controller("lqr", model)
    dyn = batch.BatchDynamics(model)
    c = dyn.chain
    assert not c.S.flags.writeable  # BalanceModel's actuation matrix is read-only
    x0 = np.array([[0.05, -0.02, 0.0, 0.0], [0.3, 0.3, 0.0, 0.0]])
    a = batch.simulate_batch(model, x0, ctrl, 0.5, dynamics=dyn)
    dyn.chain = dataclasses.replace(c, **{name: np.array(getattr(c, name))  # writable copies
                                          for name in ("S", "K_spring", "D_spring", "E_spring", "gravity")})
    assert dyn.chain.S.flags.writeable
    b = batch.simulate_batch(model, x0, ctrl, 0.5, dynamics=dyn)
    ks = kernels.kernels_for(2)
    assert len(ks.closed_loop_batch.signatures) == 1, ks.closed_loop_batch.signatures
    np.testing.assert_array_equal(a.x_final, b.x_final)  # the same code: bit for bit
    np.testing.assert_array_equal(a.outcome, b.outcome)
    # the compiled code went to the cache folder, nothing into the package
    assert _package_numba_files() == before
    assert not kernels.needs_compile("closed_loop_batch", 2)


class _Bar:
    def __init__(self):
        self.desc = "batch planar-chain"

    def set_description(self, desc, refresh=True):
        self.desc = desc


def test_the_bar_says_compiling_only_when_it_compiles(monkeypatch):
    bar = _Bar()
    monkeypatch.setattr(kernels, "needs_compile", lambda name, n: True)
    assert kernels.announce_compile("closed_loop_batch", 2, bar) == "batch planar-chain"
    assert bar.desc == "batch planar-chain: compiling (first run only)"
    bar = _Bar()
    monkeypatch.setattr(kernels, "needs_compile", lambda name, n: False)
    assert kernels.announce_compile("closed_loop_batch", 2, bar) is None
    assert bar.desc == "batch planar-chain"
