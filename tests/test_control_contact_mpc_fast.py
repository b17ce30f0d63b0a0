"""contact-mpc's fast path against its Pinocchio path: the compiled rollout, linearization
and condensed QP (``balance_pin.control._mpc_kernels``, on the planar chain) against
``pin.aba`` RK4, ``pin.computeABADerivatives`` / ``pin.computeCentroidalDynamicsDerivatives``
and the numpy assembly; the QP shortcut and DAQP against OSQP; the compiled predictor
against the Pinocchio one; closed-loop runs of the two engines against each other."""

import numpy as np
import pytest

import balance_pin as bp
from balance_pin.control import _mpc_kernels as K
from balance_pin.control import make_controller
from balance_pin.control.contact_mpc import ContactMPCController
from balance_pin.control.predictor import StatePredictor
from balance_pin.errors import BalancePinError

LIMIT = (150.0, 150.0)  # N·m


@pytest.fixture(scope="module")
def case2():
    return bp.load("thesis-case2", actuation="ankle+hip")


@pytest.fixture(scope="module")
def pair(case2):
    """(compiled, Pinocchio) controllers, same options."""
    fast = ContactMPCController.from_model(case2, torque_limit=LIMIT)
    slow = ContactMPCController.from_model(case2, torque_limit=LIMIT, engine="pinocchio")
    assert fast.engine == "planar-chain" and slow.engine == "pinocchio"
    return fast, slow


def _path(c, rng):
    x0 = np.array([0.35, -0.2, 0.5, -0.8])
    U = rng.uniform(-80, 80, (c.N, c.nu))
    return x0, U


def test_rollout_equals_pinocchio_rk4(pair):
    """Compiled RK4 over 40 nodes = the Python RK4 on ``state_derivative_absolute``
    (``pin.aba``) to 1e-10 rad(/s): the chain is pin.aba's to 1e-9 relative."""
    fast, slow = pair
    x0, U = _path(fast, np.random.default_rng(0))
    np.testing.assert_allclose(fast._rollout(x0, U), slow._rollout(x0, U), rtol=0, atol=1e-10)


def test_linearization_equals_pinocchio_derivatives(pair):
    """Central differences of the compiled dynamics and wrench (step FD_STEP) against the
    analytic derivatives of ``_linearize_node``: every A_d, B_d, w, ∂w/∂x, ∂w/∂u within
    1e-7 of the largest entry of its matrix (measured 1.2e-10), at the 41 nodes of a
    rollout through large leans and rates."""
    fast, slow = pair
    x0, U = _path(fast, np.random.default_rng(1))
    X = fast._rollout(x0, U)
    f = fast._fast
    K.linearize(f["p"], X, U, fast.node_dt, K.FD_STEP, f["s"], f["Ad"], f["Bd"], f["w"], f["Wx"], f["Wu"])
    for j in range(fast.N + 1):
        ref = slow._linearize_node(X[j], U[min(j, fast.N - 1)])
        got = (f["Ad"][j], f["Bd"][j], f["w"][j], f["Wx"][j], f["Wu"][j])
        for r, g in zip(ref, got):
            np.testing.assert_allclose(g, r, rtol=0, atol=1e-7 * np.abs(r).max())


def test_condensed_qp_equals_the_numpy_assembly(pair):
    """The compiled Γ, contact rows, right-hand sides, H and g equal the numpy assembly on
    the Pinocchio linearization to 1e-7 relative (the finite differences' error)."""
    fast, slow = pair
    x0, U = _path(fast, np.random.default_rng(2))
    X = slow._rollout(x0, U)
    for a, b in zip(fast._assemble(X, U), slow._assemble(X, U)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-7 * np.abs(b).max())
    Gam = slow._assemble(X, U)[0]
    nz = fast.N * fast.nu
    H, g = np.empty((nz, nz)), np.empty(nz)
    K.condensed_cost(Gam, fast._Qblocks, fast._Rdiag, X[1:].reshape(-1).copy(), U.reshape(-1).copy(), H, g)
    Qb = np.kron(np.eye(fast.N), fast.node_dt * fast.Q)
    Qb[-4:, -4:] = fast.S
    H_ref = Gam.T @ Qb @ Gam + fast._Rdiag
    g_ref = Gam.T @ Qb @ X[1:].reshape(-1) + fast._Rdiag @ U.reshape(-1)
    np.testing.assert_allclose(H, H_ref, rtol=0, atol=1e-12 * np.abs(H_ref).max())
    np.testing.assert_allclose(g, g_ref, rtol=0, atol=1e-12 * np.abs(g_ref).max())


@pytest.mark.parametrize("limit", [LIMIT, None])
def test_qp_solvers_agree_with_osqp(case2, limit):
    """Plans from leans that load the contact rows: DAQP (or the unconstrained shortcut)
    and OSQP (eps 1e-6) give the same δU within 1e-2 N·m (OSQP's tolerance on inputs
    of ~100 N·m), and the DAQP plan satisfies its linearized rows to 1e-6; with and
    without torque limits (no box rows: the active-set bookkeeping once failed there)."""
    kw = dict(torque_limit=limit, engine="pinocchio")
    d = ContactMPCController.from_model(case2, qp_solver="daqp", **kw)
    o = ContactMPCController.from_model(case2, qp_solver="osqp", **kw)
    active = 0
    for x0 in ([0.3, 0.0, 0.0, 0.0], [-0.25, 0.4, 0.0, 0.0], [0.1, -0.5, 0.5, 0.0]):
        x0 = np.array(x0)
        U, _ = d._initial_inputs(x0)
        X = d._rollout(x0, U)
        before = d.n_unconstrained
        ok_d, dU_d = d._qp(X, U, soft=False)
        ok_o, dU_o = o._qp(X, U, soft=False)
        assert ok_d and ok_o
        np.testing.assert_allclose(dU_d, dU_o, rtol=0, atol=1e-2)
        active += d.n_unconstrained == before
        _, rows, rhs = d._assemble(X, U)
        assert np.max(rows @ dU_d.reshape(-1) - rhs) < 1e-6
    assert active >= 1  # at least one of them needed the active set


def test_compiled_predictor_equals_pinocchio(case2):
    """The compiled predictor's x̂(t) over a 150 ms window with three input switches =
    StatePredictor's (pin.aba RK4) to 1e-10."""
    fast = ContactMPCController.from_model(case2, torque_limit=LIMIT, delay=0.15).predictor
    slow = StatePredictor(case2, 0.15)
    for p in (fast, slow):
        for t, u in ((0.0, (20.0, -5.0)), (0.02, (60.0, 10.0)), (0.04, (-30.0, 40.0)), (0.06, (5.0, 5.0))):
            p.record(t, u)
    x = np.array([0.2, -0.1, 0.3, 0.4])
    assert type(fast).__name__ == "_ChainPredictor"
    np.testing.assert_allclose(fast.predict(0.16, x), slow.predict(0.16, x), rtol=0, atol=1e-10)


@pytest.mark.parametrize("delay", [0.0, 0.15])
def test_closed_loop_runs_of_both_engines_agree(case2, delay):
    """A 2-s zoh run from (0.3, 0) rad: the planar-chain and the Pinocchio engines (DAQP
    both) give the same trajectory within 1e-6 rad(/s) and the same plan count."""
    runs = []
    for engine in ("planar-chain", "pinocchio"):
        c = make_controller("contact-mpc", case2, torque_limit=LIMIT, delay=delay, engine=engine)
        r = bp.simulate(case2, c, x0=[0.3, 0, 0, 0], t_final=2.0, integrator="rk4", dt=0.005, control_mode="zoh",
                        control_rate=50, torque_limit=LIMIT, delay=delay)
        runs.append((r, c.n_solves, c.n_lqr))
    (a, sa, la), (b, sb, lb) = runs
    assert (sa, la) == (sb, lb) and sa > 10
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-6)


def test_engine_choice_and_fallback(case2, monkeypatch):
    with pytest.raises(BalancePinError, match="engine must be one of"):
        make_controller("contact-mpc", case2, engine="gpu")
    with pytest.raises(BalancePinError, match="qp_solver must be one of"):
        make_controller("contact-mpc", case2, qp_solver="cvx")
    monkeypatch.setattr(K, "chain_params", lambda model: (None, "not a planar chain"))
    assert make_controller("contact-mpc", case2, torque_limit=LIMIT).engine == "pinocchio"
    with pytest.raises(BalancePinError, match="not a planar chain"):
        make_controller("contact-mpc", case2, engine="planar-chain")
