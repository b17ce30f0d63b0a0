"""Nonlinear MPC (crocoddyl box-FDDP on Pinocchio's dynamics).

References: pin.aba and central finite differences for the node dynamics; the
thesis's LQR failure case (0.1, 0.1) (§5.1.1); the saturated LQR's outcome as
the comparison for the torque-limited cases. Runs are short (5 s, 50 Hz ZOH,
0.6 s horizon, Euler nodes of 20 ms).
"""

import numpy as np
import pytest

import balance_pin as bp
from balance_pin.control import LQRController, make_controller
from balance_pin.control.mpc import BalanceDynamics, MPCController, _costs
from balance_pin.errors import ParameterError, ShapeError, UnknownNameError
from balance_pin.sim.simulate import simulate

ZOH = dict(integrator="rk4", control_mode="zoh", control_rate=50.0)


@pytest.fixture(scope="module")
def case2():
    return bp.load("thesis-case2")


@pytest.fixture(scope="module")
def mpc(case2):
    return make_controller("mpc", case2)


@pytest.fixture(scope="module")
def mpc300(case2):
    return make_controller("mpc", case2, torque_limit=300.0)


@pytest.mark.parametrize("name, opts", [
    ("thesis-case2", {}),
    ("thesis-case1", {"hip_stiffness": 2.7}),                      # the thesis's spring form
    ("subject-rods", {"hip_stiffness": 40.0, "hip_damping": 3.0}),  # physical spring-damper
    ("subject-prisms", {"actuation": "ankle+hip"}),
    ("sagittal-3link", {"joint_stiffness": [5.0, 10.0, 20.0], "joint_damping": [1.0, 2.0, 3.0]}),
    ("sagittal-3link", {"actuation": "ankle+hip"}),
])
def test_node_dynamics_are_pinocchios(name, opts):
    """ẋ of the crocoddyl node = the model's absolute-state ẋ (pin.aba) to 1e-12, and
    Fx, Fu = central finite differences of it to 1e-6 (relative), for 2 and 3 joints."""
    model = bp.load(name, **opts)
    n = model.n_joints
    dam = BalanceDynamics(model, _costs(n, model.nu, np.ones(2 * n), np.ones(model.nu), 1.4, 1.0, True))
    rng = np.random.default_rng(11)
    h = 1e-6
    for _ in range(5):
        x = rng.uniform(-0.8, 0.8, 2 * n)
        u = rng.uniform(-100, 100, model.nu)
        d = dam.createData()
        dam.calc(d, x, u)
        dam.calcDiff(d, x, u)
        np.testing.assert_allclose(np.asarray(d.xout), model.state_derivative_absolute(x, u)[n:],
                                   rtol=1e-12, atol=1e-12)
        Fx = np.zeros((n, 2 * n))
        for i in range(2 * n):
            e = np.zeros(2 * n)
            e[i] = h
            Fx[:, i] = (model.state_derivative_absolute(x + e, u)[n:]
                        - model.state_derivative_absolute(x - e, u)[n:]) / (2 * h)
        Fu = np.zeros((n, model.nu))
        for j in range(model.nu):
            e = np.zeros(model.nu)
            e[j] = 1e-3  # ẍ is affine in u: a larger step has no truncation error, less round-off
            Fu[:, j] = (model.state_derivative_absolute(x, u + e)[n:]
                        - model.state_derivative_absolute(x, u - e)[n:]) / 2e-3
        scale = max(1.0, np.abs(Fx).max())
        np.testing.assert_allclose(np.asarray(d.Fx), Fx, atol=1e-6 * scale)
        np.testing.assert_allclose(np.asarray(d.Fu).reshape(n, model.nu), Fu, atol=1e-9)


def test_mpc_stabilizes_the_thesis_lqr_failure_case(case2, mpc):
    """(0.1, 0.1) rad on the base model: the thesis's LQR falls (§5.1.1), the MPC
    recovers and hands over to the LQR near upright."""
    x0 = (0.1, 0.1, 0.0, 0.0)
    assert simulate(case2, LQRController.from_model(case2), x0, 5.0, integrator="rk4").outcome == "fell"
    r = simulate(case2, mpc, x0, 5.0, **ZOH)
    assert r.outcome == "stabilized"
    assert np.abs(r.x[-1, :2]).max() < 0.01
    assert mpc.switches and mpc.switches[0][1] == "lqr"
    assert mpc.n_solves > 10


@pytest.mark.parametrize("x0", [(0.1, 0.1, 0.0, 0.0), (0.12, 0.0, 0.0, 0.0)])
def test_mpc_with_torque_limit_recovers_where_saturated_lqr_falls(case2, mpc300, x0):
    lqr = LQRController.from_model(case2)
    assert simulate(case2, lqr, x0, 5.0, torque_limit=300.0, **ZOH).outcome == "fell"
    r = simulate(case2, mpc300, x0, 5.0, torque_limit=300.0, **ZOH)
    assert r.outcome == "stabilized"
    assert np.abs(r.u).max() <= 300.0 + 1e-9
    # the plan itself respects the bound (box-FDDP), not only the simulator's clip
    assert max(abs(p[2]).max() for p in mpc300.plans) <= 300.0 + 1e-9


def test_mpc_continuous_mode_and_pure_evaluation(case2, mpc):
    """Continuous-time feedback (re-solve at 50 Hz on update, local policy between)
    also recovers (0.1, 0.1); re-solves happen only on update, at least 1/rate apart;
    calling the controller re-solves nothing and returns the latest plan's policy."""
    r = simulate(case2, mpc, (0.1, 0.1, 0.0, 0.0), 5.0, integrator="rk4")
    assert r.outcome == "stabilized"
    n = mpc.n_solves
    assert n == len(mpc.plans) and n <= 5.0 * mpc.rate + 2
    times = np.array([p[0] for p in mpc.plans])
    assert times[0] == 0.0 and np.all(np.diff(times) >= 1.0 / mpc.rate - 1e-9)
    x = np.array([0.1, 0.1, 0.0, 0.0])
    u_a = mpc(0.01, x)
    u_b = mpc(0.01, x)
    assert mpc.n_solves == n
    np.testing.assert_array_equal(u_a, u_b)
    if mpc.mode == "mpc":  # the policy u_0 - K_0 (x - x_0) of the last plan, saturated
        _, x0, u0, K0 = mpc.plans[-1]
        np.testing.assert_allclose(u_a, u0 - K0 @ (x - x0), rtol=1e-12)
    else:
        np.testing.assert_allclose(u_a, mpc.lqr(0.01, x), rtol=1e-12)


def test_mpc_input_errors(case2):
    with pytest.raises(UnknownNameError, match="integrator"):
        MPCController.from_model(case2, integrator="midpoint")
    with pytest.raises(ParameterError, match="horizon"):
        MPCController.from_model(case2, horizon=-1.0)
    with pytest.raises(ParameterError, match=r"torque_limit must be in \[1e-09, 1000000.0\] N·m, got 0"):
        MPCController.from_model(case2, torque_limit=0.0)
    # the simulator's rule (sim.options.check_torque_limit): one number or one per input
    with pytest.raises(ShapeError, match=r"torque_limit: expected a number or shape \(1,\) \(one per input\), "
                                         r"found \(2,\)"):
        MPCController.from_model(case2, torque_limit=(100.0, 200.0))


def test_mpc_records_convergence_and_falls_back_to_the_lqr_on_an_unusable_plan(case2):
    """Every solve records box-FDDP's convergence. One iteration from a 0.3 rad lean does
    not converge but lowers the cost below the cold start's (the saturated LQR input held),
    so the plan is applied; a non-finite plan (a NaN warm start) is not: the controller
    falls back to the LQR, whose law the plan entry then holds (u = lqr(x) to 1e-12)."""
    mpc = MPCController.from_model(case2, torque_limit=300.0, n_samples=300, max_iter=1, max_iter_first=1)
    x = np.array([0.3, 0.1, 0.0, 0.0])
    solver = mpc._solve(x, None)
    assert solver.converged is False and solver.iter == 1
    assert solver.cost < mpc._cold_cost(x) and mpc.usable(solver, x)
    mpc.update(0.0, x)
    assert mpc.converged == [False] and mpc.n_unconverged == 1 and mpc.n_fallbacks == 0
    np.testing.assert_allclose(mpc.plans[-1][2], np.asarray(solver.us[0]), rtol=1e-12)
    mpc._xs = [np.full(4, np.nan)] * (mpc.T + 1)  # a diverged warm start: the next plan is NaN
    mpc._us = [np.full(1, np.nan)] * mpc.T
    mpc.update(0.02, x)
    assert mpc.n_solves == 2 and mpc.n_fallbacks == 1 and mpc.converged == [False, False]
    _, x0, u0, K0 = mpc.plans[-1]
    np.testing.assert_array_equal(K0, mpc.lqr.K)
    y = np.array([0.05, -0.02, 0.1, 0.0])
    expected = np.clip(mpc.lqr(0.03, y), -300.0, 300.0)
    np.testing.assert_allclose(mpc._mpc(0.03, y), expected, rtol=1e-12, atol=1e-9)
    # the next solve starts cold (max_iter_first) and is finite again
    mpc.update(0.04, x)
    assert np.all(np.isfinite(mpc.plans[-1][2]))
    well = MPCController.from_model(case2, torque_limit=300.0, region=mpc.region)
    assert well._solve(np.array([0.05, 0.0, 0.0, 0.0]), None).converged is True


def test_mpc_refuses_q_of_the_wrong_size(case2):
    with pytest.raises(ParameterError, match="angle weights"):
        MPCController.from_model(case2, Q=np.ones(3), region=None, n_samples=100)


def test_mpc_on_a_three_joint_chain_stabilizes_within_its_torque_limit():
    """sagittal-3link, every joint actuated, |u| ≤ 150 N·m, zero-order hold at 50 Hz from
    θ = (0.15, 0, 0.1) rad: stabilized, inputs and plans within the bound, one convergence
    record per solve."""
    m3 = bp.load("sagittal-3link")
    mpc = MPCController.from_model(m3, torque_limit=150.0, n_samples=300)
    r = simulate(m3, mpc, x0=(0.15, 0.0, 0.1, 0.0, 0.0, 0.0), t_final=3.0, control_mode="zoh", control_rate=50.0)
    assert r.outcome == "stabilized"
    assert r.u.shape[1] == 3 and np.abs(r.u).max() <= 150.0 + 1e-9
    assert mpc.n_solves >= 1 and len(mpc.converged) == mpc.n_solves == len(mpc.plans)
    assert max(abs(p[2]).max() for p in mpc.plans) <= 150.0 + 1e-9
