"""contact-mpc: its floor wrench and linearization against Pinocchio's RNEA and finite
differences, recovered runs re-checked by the independent floor-force code
(``dynamics.forces.floor_forces`` + ``feasibility``), its fallback, its delay, and a small
basin map."""

import numpy as np
import pytest

import balance_pin as bp
from balance_pin.control import make_controller
from balance_pin.control.contact_mpc import ContactMPCController
from balance_pin.dynamics import coordinates as coords
from balance_pin.dynamics.forces import feasibility, floor_forces
from balance_pin.errors import BalancePinError
from balance_pin.studies.basin import basin_map

from test_control_predictor import delayed_loop

LIMIT = (150.0, 150.0)  # N·m, ankle and hip (test limits)


@pytest.fixture(scope="module")
def case2():
    return bp.load("thesis-case2", actuation="ankle+hip")


@pytest.fixture(scope="module")
def prisms():
    return bp.load("subject-prisms", actuation="ankle+hip")


def run(model, controller, x0, t_final=5.0):
    return bp.simulate(model, controller, x0=x0, t_final=t_final, control_mode="zoh", control_rate=50,
                       torque_limit=LIMIT)


def check(model, r):
    """Feasibility of a simulated run by the RNEA floor-force code, on its samples."""
    ddq = np.array([coords.T_INV @ a for a in r.ddtheta])
    return feasibility(floor_forces(model, r.q, r.v, ddq), model=model, t=r.t)


def test_wrench_equals_rnea_floor_force(case2, prisms):
    """The controller's wrench (centroidal Newton balance + ankle torque) equals RNEA's
    transmitted force at the ankle at random states and inputs, to 1e-9 N (rel.)."""
    rng = np.random.default_rng(7)
    for model in (case2, prisms):
        c = ContactMPCController.from_model(model, torque_limit=LIMIT)
        for _ in range(5):
            x = rng.normal(scale=(0.4, 0.4, 1.0, 1.0))
            u = rng.normal(scale=60.0, size=2)
            q, v, a, _ = c.wrench.accel(x, u)
            ref = floor_forces(model, q, v, a)
            w = c.wrench(x, u)
            np.testing.assert_allclose(w[:2], ref.force[0], rtol=1e-9, atol=1e-9)
            assert w[2] == pytest.approx(ref.moment[0], rel=1e-9, abs=1e-9)


def test_linearization_matches_finite_differences(case2):
    """Analytic ∂w/∂(x, u) equal central differences (5e-7 rel.). A_d, B_d (the continuous
    Jacobian at the node start, Taylor to third order) differ from the finite-difference
    Jacobian of the RK4 node map by O(node_dt²) in A_d (the Jacobian's change along the
    step): below 2e-3 at 0.02 s, and a quarter of that (ratio in [2.5, 6]) at 0.01 s; B_d
    within 2 % of its size."""
    rng = np.random.default_rng(1)
    states = [(rng.normal(scale=(0.3, 0.3, 0.8, 0.8)), rng.normal(scale=40.0, size=2)) for _ in range(3)]
    err = {}
    for dt in (0.02, 0.01):
        c = ContactMPCController.from_model(case2, torque_limit=LIMIT, node_dt=dt)
        err[dt] = []
        for x, u in states:
            Ad, Bd, w, Wx, Wu = c._linearize_node(x, u)
            w_fd, Wx_fd, Wu_fd = c.wrench.jacobians(x, u)
            np.testing.assert_allclose(w, w_fd, rtol=1e-12, atol=1e-9)
            np.testing.assert_allclose(Wx, Wx_fd, rtol=5e-7, atol=5e-7 * np.abs(Wx_fd).max())
            np.testing.assert_allclose(Wu, Wu_fd, rtol=1e-9, atol=1e-9)
            e = 1e-6
            Ad_fd = np.column_stack([(c._rk4(x + e * d, u) - c._rk4(x - e * d, u)) / (2 * e) for d in np.eye(4)])
            Bd_fd = np.column_stack([(c._rk4(x, u + e * d) - c._rk4(x, u - e * d)) / (2 * e) for d in np.eye(2)])
            err[dt].append(np.abs(Ad - Ad_fd).max())
            assert np.abs(Bd - Bd_fd).max() < 0.02 * np.abs(Bd_fd).max()  # relative O(node_dt)
    assert max(err[0.02]) < 2e-3
    for big, small in zip(err[0.02], err[0.01]):
        assert 2.5 < big / small < 6.0


def test_recovers_where_lqr_asks_the_floor_too_much(case2):
    """From (0.2, 0) rad the LQR stabilizes but its CoP leaves the feet (> 0.167 m);
    contact-mpc stabilizes with every sample feasible, CoP ≤ 0.9 × half-width + 5 mm,
    |u| ≤ the limits, no fallback."""
    x0 = [0.2, 0.0, 0.0, 0.0]
    r = bp.simulate(case2, make_controller("lqr", case2), x0=x0, t_final=5.0, torque_limit=LIMIT)
    fe = check(case2, r)
    assert r.outcome == "stabilized" and not fe.all_feasible and fe.max_abs_cop > 0.2
    c = make_controller("contact-mpc", case2, torque_limit=LIMIT)
    r = run(case2, c, x0)
    fe = check(case2, r)
    assert r.outcome == "stabilized"
    assert fe.all_feasible, fe.summary()
    assert fe.max_abs_cop <= 0.9 * 0.167125 + 0.005
    assert np.all(np.abs(r.u) <= np.asarray(LIMIT) + 1e-9)
    assert c.fallbacks == [] and c.n_solves > 0


@pytest.mark.parametrize("x0", [[0.2, -0.1, 0.0, 0.0], [-0.15, 0.25, 0.0, 0.0]])
def test_recovered_runs_of_subject_prisms_are_feasible(prisms, x0):
    c = make_controller("contact-mpc", prisms, torque_limit=LIMIT)
    r = run(prisms, c, x0)
    fe = check(prisms, r)
    assert r.outcome == "stabilized"
    assert fe.all_feasible, fe.summary()
    assert fe.min_vertical > 0.5 * prisms.total_mass * prisms.g
    assert not any(kind == "soft" for _, kind in c.fallbacks)


def test_infeasible_start_is_flagged(case2):
    """From (0.5, 0) rad no plan keeps the CoP on the feet: the QP is infeasible within
    0.3 s and the fallback is recorded."""
    c = make_controller("contact-mpc", case2, torque_limit=LIMIT)
    run(case2, c, [0.5, 0.0, 0.0, 0.0], t_final=0.3)
    assert c.fallbacks and c.fallbacks[0][0] <= 0.3
    assert {kind for _, kind in c.fallbacks} <= {"tail", "soft"}


def test_with_150ms_delay(case2):
    """In the delayed loop (τ = 150 ms) contact-mpc with the predictor recovers from 0.1 rad
    feasibly (RNEA re-check on the loop's steps, accelerations from the applied input);
    the same MPC designed without the delay does not settle."""
    tau = 0.15
    c = make_controller("contact-mpc", case2, torque_limit=LIMIT, delay=tau)
    t, X, U = delayed_loop(case2, c, [0.1, 0.0, 0.0, 0.0], tau, 5.0)
    assert t[-1] == pytest.approx(5.0) and np.max(np.abs(X[-1])) < 1e-3
    xr = X @ coords.P_INV.T
    a = np.array([case2.forward_dynamics(xr[i, :2], xr[i, 2:], U[i]) for i in range(len(t))])
    fe = feasibility(floor_forces(case2, xr[:, :2], xr[:, 2:], a), model=case2, t=t)
    assert fe.all_feasible, fe.summary()
    blind = make_controller("contact-mpc", case2, torque_limit=LIMIT)
    _, X, _ = delayed_loop(case2, blind, [0.1, 0.0, 0.0, 0.0], tau, 2.0)
    assert np.max(np.abs(X[:, :2])) > 0.3


def test_small_basin_map(case2):
    """A 2 × 2 map of the corners (±0.15, ±0.15) rad: contact-mpc recovers every cell
    (the LQR too, dynamically); one corner re-simulated is feasible."""
    bm = basin_map(case2, "contact-mpc", grid=2, range_=0.15, t_final=3.0, control_mode="zoh",
                   control_rate=50, torque_limit=LIMIT, compare_lqr=True)
    assert bm.labels.shape == (2, 2) and np.all(bm.labels == "recovered")
    assert np.all(bm.lqr_recovered)
    r = run(case2, make_controller("contact-mpc", case2, torque_limit=LIMIT), [0.15, -0.15, 0, 0], t_final=3.0)
    assert r.outcome == "stabilized" and check(case2, r).all_feasible


def test_bad_options(case2):
    with pytest.raises(BalancePinError, match="margin"):
        make_controller("contact-mpc", case2, margin=2.0)
    with pytest.raises(BalancePinError, match="node_dt"):
        make_controller("contact-mpc", case2, node_dt=0.0)
    with pytest.raises(BalancePinError, match="torque_limit"):
        make_controller("contact-mpc", case2, torque_limit=(1.0, 2.0, 3.0))
    with pytest.raises(BalancePinError, match=r"hold_end_margin.*1\.5"):
        make_controller("contact-mpc", case2, hold_end_margin=1.5)
    with pytest.raises(BalancePinError, match=r"angle_bound.*4"):
        make_controller("contact-mpc", case2, angle_bound=4.0)


def _end_row_values(c, model, x0, U, k, end=True):
    """C_end w + d_end at the end of hold k, (x_{k+1}, u_k) (``end``; else the node rows
    C w + d at (x_k, u_k)), with the floor wrench from RNEA (``floor_forces``,
    accelerations from ``pin.aba``) on the controller's RK4 rollout."""
    x = c._rollout(x0, U)[k + 1 if end else k]
    xr = coords.absolute_to_relative(x, n=2)
    ff = floor_forces(model, xr[:2], xr[2:], model.forward_dynamics(xr[:2], xr[2:], U[k]))
    w = np.array([ff.force[0][0], ff.force[0][1], ff.moment[0]])
    return c._C_end @ w + c._d_end if end else c._C @ w + c._d


def test_hold_end_rows_against_rnea_and_finite_differences(case2):
    """The contact rows at each hold's end (x_{k+1}, u_k): at δU = 0 they are the RNEA
    floor wrench's rows (to 1e-8 N); their coefficients on δu_{k−1}, δu_k (node k + 1's
    state Jacobian, the wrench affine in u) match central differences of the rolled-out
    RNEA rows to 1 % of their largest entry with ~20 N·m node-to-node input jumps
    (measured 0.28 %), and that error is first order in the jump (halving the jumps:
    ratio in [1.5, 2.5], measured 1.94). The node rows' coefficients match to 1e-4
    (measured 5e-6)."""
    c = ContactMPCController.from_model(case2, torque_limit=LIMIT)
    assert c.hold_end_margin == 0.03
    x0 = np.array([0.3, 0.18, 0.0, 0.0])
    U0, _ = c._initial_inputs(x0)
    jumps = np.random.default_rng(3).normal(size=U0.shape)
    N, nu, k = c.N, c.nu, 20
    r = slice((2 * k + 1) * 5, (2 * k + 2) * 5)  # node k's block, then hold k's end
    cols = range((k - 1) * nu, (k + 1) * nu)       # δu_{k−1}, δu_k
    rn = slice(2 * k * 5, (2 * k + 1) * 5)
    err, err_node = [], []
    for scale in (20.0, 10.0):
        U = U0 + scale * jumps
        _, rows, rhs = c._assemble(c._rollout(x0, U), U)
        assert rows.shape == (2 * 5 * N, N * nu)
        np.testing.assert_allclose(_end_row_values(c, case2, x0, U, k), -rhs[r], atol=1e-8)
        for end, rr, out in ((True, r, err), (False, rn, err_node)):
            J = np.empty((5, len(cols)))
            for col, i in enumerate(cols):
                d = np.zeros(N * nu)
                d[i] = 1e-3
                J[:, col] = (_end_row_values(c, case2, x0, U + d.reshape(N, nu), k, end)
                             - _end_row_values(c, case2, x0, U - d.reshape(N, nu), k, end)) / 2e-3
            out.append(np.abs(J - rows[rr][:, list(cols)]).max() / np.abs(J).max())
    assert err[0] < 0.01
    assert 1.5 < err[0] / err[1] < 2.5, err
    assert max(err_node) < 1e-4, err_node


def test_pure_ankle_lean_recovered_by_a_trunk_swing_past_1_2_rad(case2):
    """From (0.36, 0) rad (lost with the old 1.2 rad fall bound at the nodes: contact lost
    at 1.42 s) contact-mpc recovers feasibly by simulate's verdict, the trunk swinging to
    |θ2| > 1.2 rad (measured 1.55 rad, as the IPOPT reference swings it to 1.23 rad from
    the mirror start); every integrator step re-checked by RNEA (``floor_forces``, q̈ from
    ``pin.aba`` at the step's state and applied input): grf_z > 0, friction, CoP inside
    ±0.167 m, |u| ≤ 150 N·m."""
    from balance_pin.report.feasible_findings import feasible_run
    r, c = feasible_run(case2, "contact-mpc", 0.0, (0.36, 0.0, 0.0, 0.0), LIMIT)
    assert r.outcome == "stabilized" and r.feasible_recovery, r.violation
    s = r.steps
    assert np.abs(s.x[:, 1]).max() > 1.2
    assert np.abs(s.x[:, 1]).max() < np.pi / 2
    xr = s.x @ coords.P_INV.T
    acc = np.array([case2.forward_dynamics(xr[i, :2], xr[i, 2:], s.u[i]) for i in range(len(s.t))])
    fe = feasibility(floor_forces(case2, xr[:, :2], xr[:, 2:], acc), model=case2, t=s.t)
    assert fe.all_feasible, fe.summary()
    assert fe.max_abs_cop <= 0.167125
    assert np.all(np.abs(s.u) <= np.asarray(LIMIT) + 1e-9)
    assert not any(k == "soft" for _, k in c.fallbacks)
