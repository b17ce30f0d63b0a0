"""The compiled engines with the double-exponential passive moments.

The moment of joint j is τ_j = −k1 (e^{k2 q_j} − 1) + k3 (e^{−k4 q_j} − 1) on the RELATIVE
joint angle q_j (``BalanceModel.spring_torque``). The compiled engines (the batch map's
kernel and ``simulate(..., integrator='compiled')``) must give what Python's ``rk4`` on
``pin.aba`` gives at the same steps:

1. single runs of the physiological body (cited exponential ankle and hip, the 150 ms
   delay, a 50 Hz zero-order hold, its torque limits) and of a ``joint_exponential``
   body: states <= 1e-10 rad, rad/s, the same outcome, the first violation at the same
   instant (<= 1e-12 s), same constraint (``test_fastpath.assert_same_run``);
2. a 3 × 3 map of the physiological body with the delay runs on the batch engine
   (not cell by cell) and each cell equals a separate ``simulate`` rk4 run: the same
   outcome label and verdict, final states <= 1e-9;
3. a passive run without damping conserves energy on the compiled path: kinetic and
   gravity energy from Pinocchio, the linear spring's ½ K q², and the closed-form
   integral of each exponential moment (written here, not the model's);
4. a step that becomes non-finite has the same event time on every path: the time of
   its first RK4 stage with a non-finite derivative.
"""

import math

import numpy as np
import pinocchio as pin
import pytest

import balance_pin as bp
from balance_pin import glossary as G
from balance_pin.control import make_controller
from balance_pin.dynamics.model import BalanceModel
from balance_pin.sim import batch, chain
from balance_pin.sim.options import SimOptions, body_options
from balance_pin.sim.simulate import simulate
from balance_pin.studies.basin import basin_map, classify

from test_batch import off_axis_chain
from test_fastpath import T_TOL, X_TOL, assert_same_run

#: Test coefficients (k1 N·m, k2 1/rad, k3 N·m, k4 1/rad) of the ankle and hip: strong
#: enough that the moments change the motion by far more than the tolerances.
COEF = [(2.0, 5.0, 3.0, 4.0), (1.0, 6.0, 1.5, 5.0)]
#: rad, rad/s: batch map cells vs separate simulate runs (final states).
MAP_TOL = 1e-9


@pytest.fixture(scope="module")
def physiological():
    m = bp.load("subject-prisms", preset="physiological")
    return m, make_controller("lqr", m)


def physiological_options(t_final):
    m = bp.load("subject-prisms", preset="physiological")
    opts = body_options(m, SimOptions(t_final=t_final, integrator="rk4", control_mode="zoh", control_rate=50.0))
    assert opts.delay == pytest.approx(0.15) and opts.torque_limit == m.spec.torque_limits
    return opts


def test_chain_reads_the_models_coefficients(physiological):
    """The chain carries the model's own coefficients (an (n, 4) array, zeros = none) and
    its passive torque equals spring_torque; the linear part is the model's K and D."""
    m, _ = physiological
    dyn = batch.BatchDynamics(m)
    assert dyn.fast and dyn.engine == "planar-chain", dyn.reason
    c = dyn.chain
    expected = np.array([m.passive_moments[name].coefficients for name in m.joint_names])
    np.testing.assert_array_equal(c.E_spring, expected)
    # K, D: the hip's physical spring-damper (the exponential form keeps it), nothing else
    K = np.diag([0.0, m.spec.springs.hip_stiffness])
    D = np.diag([0.0, m.spec.springs.hip_damping])
    np.testing.assert_allclose(c.K_spring, K, rtol=0, atol=1e-12)
    np.testing.assert_allclose(c.D_spring, D, rtol=0, atol=1e-12)
    rng = np.random.default_rng(5)
    q, v = rng.uniform(-0.8, 0.8, (20, 2)), rng.uniform(-3, 3, (20, 2))
    ref = np.array([m.spring_torque(a, b) for a, b in zip(q, v)])
    np.testing.assert_allclose(chain.passive_torque(c, q, v), ref, rtol=1e-13, atol=1e-13)
    assert np.abs(ref).max() > 10.0  # N·m: the exponentials are large at 0.8 rad
    # one joint with a moment, one without: a zero row
    one = bp.load("subject-prisms", actuation="ankle+hip", joint_exponential=[None, COEF[1]])
    c1 = batch.BatchDynamics(one).chain
    np.testing.assert_array_equal(c1.E_spring, [[0, 0, 0, 0], list(COEF[1])])
    # accelerations of the chain against pin.aba with τ = S u + spring_torque (1e-9 relative)
    assert dyn.residual <= batch.IDENTIFY_TOL


PHYSIOLOGICAL_CASES = {
    "small lean": (0.05, 0.0, 0.0, 0.0),
    "ankle lean, hip back": (0.2, -0.25, 0.0, 0.0),
    "large lean, falls": (0.45, 0.3, 0.0, 0.0),
}


@pytest.mark.parametrize("name", list(PHYSIOLOGICAL_CASES))
def test_compiled_run_equals_rk4_physiological(physiological, name):
    m, ctrl = physiological
    opts = physiological_options(1.5)
    x0 = PHYSIOLOGICAL_CASES[name]
    ref = simulate(m, ctrl, x0=x0, options=opts)
    got = simulate(m, ctrl, x0=x0, options=opts.replace(integrator="compiled"))
    assert_same_run(ref, got)  # states 1e-10, outcome, violation time 1e-12 s, constraint
    if name == "large lean, falls":
        assert got.outcome == G.FELL
        # the fall carries the joints where the exponential moments are large
        tau = np.array([m.spring_torque(q, v) for q, v in zip(got.q, got.v)])
        assert np.abs(tau).max() > 1.0  # N·m (0.1 N·m/rad at upright)


def test_compiled_run_equals_rk4_joint_exponential():
    """A joint_exponential body with a push, continuous control and no delay; and the
    same run without the exponential moments differs by far more than the tolerance
    (the compiled path does apply them)."""
    m = bp.load("subject-prisms", actuation="ankle+hip", joint_exponential=COEF)
    ctrl = make_controller("lqr", m)
    kw = dict(x0=(0.1, -0.05, 0.0, 0.0), t_final=2.0, torque_limit=300.0,
              pushes=[(40.0, 0.5, 0.25, 0.6, "upper")])
    ref = simulate(m, ctrl, integrator="rk4", **kw)
    got = simulate(m, ctrl, integrator="compiled", **kw)
    assert_same_run(ref, got)
    plain = simulate(bp.load("subject-prisms", actuation="ankle+hip"), ctrl, integrator="compiled", **kw)
    assert np.abs(plain.x - got.x).max() > 1e-3


def test_push_ending_off_the_float_grid_is_judged_with_its_own_state():
    """A push on [0.4, 0.4 + 0.2) ends at 0.6000000000000001 s, just after the step node
    0.6 s: at that node the push is still on, for the acceleration and for the floor
    wrench alike (the compiled path used to take the wrench of the next segment: 40 N of
    grf_x off); the whole run equals rk4 (assert_same_run)."""
    m = bp.load("subject-prisms", actuation="ankle+hip", joint_exponential=COEF)
    ctrl = make_controller("lqr", m)
    kw = dict(x0=(0.02, 0.0, 0.0, 0.0), t_final=1.0, torque_limit=400.0,
              pushes=[(40.0, 0.4, 0.2, 0.6, "upper")])
    assert 0.4 + 0.2 > 0.6
    ref = simulate(m, ctrl, integrator="rk4", **kw)
    got = simulate(m, ctrl, integrator="compiled", **kw)
    assert_same_run(ref, got)  # grf at every step node to 1e-6 N, the node at 0.6 s included
    assert np.any(np.abs(got.steps.t - 0.6) < 1e-12)


def test_batch_map_with_delay_equals_simulate_cell_by_cell(physiological):
    """The physiological map with the delay takes the batch engine; each cell is a
    simulate rk4 run: same label, same verdict and first violation, final state 1e-9."""
    m, ctrl = physiological
    opts = physiological_options(1.0)
    bm = basin_map(m, "lqr", grid=3, range_=0.6, options=opts, compare_lqr=False)
    assert bm.info["engine"] == "batch (planar-chain)" and "engine_note" not in bm.info
    T1, T2 = np.meshgrid(bm.theta1, bm.theta2, indexing="ij")
    x0s = np.column_stack([T1.ravel(), T2.ravel(), np.zeros(9), np.zeros(9)])
    res = batch.simulate_batch(m, x0s, ctrl, opts)
    assert res.engine == "planar-chain"
    labels = set()
    for k, x0 in enumerate(x0s):
        i, j = divmod(k, 3)
        r = simulate(m, ctrl, x0=tuple(x0), options=opts)
        lab = classify(r.outcome, r.x[-1])
        labels.add(lab)
        assert bm.labels[i, j] == lab and res.labels[k] == lab
        np.testing.assert_allclose(res.x_final[k], r.x[-1], rtol=0, atol=MAP_TOL)
        assert bool(bm.feasible[i, j]) == bool(r.feasible) == bool(res.feasible[k])
        v = r.violation
        assert bm.violation_constraint[i, j] == ("" if v is None else v.constraint)
        if v is not None:
            assert abs(res.violation_time[k] - v.time) <= T_TOL
            assert G.CONSTRAINTS[res.violation_constraint[k]] == v.constraint
        if r.event_time is not None:
            assert abs(res.event_time[k] - r.event_time) <= T_TOL
    assert G.FELL in labels and len(labels) >= 2  # the grid has falls and runs that stay up


def exponential_energy(coef, q):
    """∫_0^q −τ(s) ds of τ(s) = −k1 (e^{k2 s} − 1) + k3 (e^{−k4 s} − 1), J (k2, k4 > 0)."""
    k1, k2, k3, k4 = coef
    return k1 * ((math.exp(k2 * q) - 1.0) / k2 - q) + k3 * ((math.exp(-k4 * q) - 1.0) / k4 + q)


def test_passive_run_conserves_energy_on_the_compiled_path():
    """No control, no damping: E = T + V_gravity (Pinocchio) + ½ K_hip q_hip² + Σ_j
    V_exp,j(q_j) stays E(0) to 1e-8 relative over 1.5 s at dt = 1 ms (RK4's drift here
    is 3e-10 relative: 1.6e-7 J of 586 J; the body swings through 2.5 rad, where the
    moments store up to 577 J); leaving the exponential term out breaks the balance by
    > 1e-2 relative."""
    m = bp.load("subject-prisms", actuation="ankle+hip", joint_exponential=COEF, hip_damping=0.0)
    assert not np.any(m.spring_jacobian(np.zeros(2), np.zeros(2))[1])  # no damping
    r = simulate(m, None, x0=(0.05, -0.1, 0.0, 0.5), t_final=1.5, integrator="compiled", dt=1e-3,
                 fall_limit=None)
    pm, data = m.pin_model, m.pin_model.createData()
    k_hip = m.spec.springs.hip_stiffness
    mech = np.array([pin.computeKineticEnergy(pm, data, q, v) + pin.computePotentialEnergy(pm, data, q)
                     + 0.5 * k_hip * q[1] ** 2 for q, v in zip(r.q, r.v)])
    elastic = np.array([sum(exponential_energy(c, qj) for c, qj in zip(COEF, q)) for q in r.q])
    E = mech + elastic
    scale = max(1.0, np.abs(E).max())
    assert np.abs(E - E[0]).max() < 1e-8 * scale
    assert np.abs(elastic).max() > 0.05  # J: the exponential moments store real energy
    assert np.abs(mech - mech[0]).max() > 1e-2 * scale  # without them the sum is not conserved


# -- divergence: the event time of a step that became non-finite --------------------------------
#: The hip's moment overflows (e^{k2 q} > 1.8e308) for q > ln(1.8e308) / 1e4 = 0.0710 rad.
STEEP = (1e-3, 1e4, 1.0, 1.0)


def steep_model():
    return bp.load("subject-prisms", actuation="ankle+hip", joint_exponential=[None, STEEP])


DIVERGE_OPTS = dict(t_final=0.5, dt=1e-3, fall_limit=None, diverge_rate=1e12)


def test_nonfinite_step_reports_its_first_nonfinite_stage_on_every_path():
    """From hip angle 0.06 rad at 50 rad/s the first stage is finite and the second,
    at q_hip = 0.06 + (h/2)·50 = 0.085 rad, overflows: every path reports t + h/2 =
    0.5 ms (the compiled path and the batch engine used to report the step's start, 0)."""
    m = steep_model()
    x0 = np.array([0.0, 0.06, 0.0, 50.0])  # absolute: θ2 − θ1 = q_hip
    h = DIVERGE_OPTS["dt"]
    assert np.all(np.isfinite(m.spring_torque(np.array([0.0, 0.06]), np.zeros(2))))
    with np.errstate(over="ignore"):
        assert not np.all(np.isfinite(m.spring_torque(np.array([0.0, 0.06 + 0.5 * h * 50.0]), np.zeros(2))))
    rk4 = simulate(m, None, x0=tuple(x0), integrator="rk4", **DIVERGE_OPTS)
    comp = simulate(m, None, x0=tuple(x0), integrator="compiled", **DIVERGE_OPTS)
    assert rk4.outcome == comp.outcome == G.DIVERGED
    assert rk4.event_time == comp.event_time == 0.5 * h
    assert rk4.message == comp.message == f"non-finite dynamics at t = {0.5 * h:g} s"
    fb = batch.LinearFeedback(np.zeros((2, 4)), np.zeros(4), np.zeros(2))
    fast = batch.simulate_batch(m, x0[None], fb, SimOptions(**DIVERGE_OPTS))
    dyn = batch.BatchDynamics(m)
    dyn.fast = False  # the pin.abaInParallel fallback
    pool = batch.simulate_batch(m, x0[None], fb, SimOptions(**DIVERGE_OPTS), dynamics=dyn)
    assert fast.engine == "planar-chain" and pool.engine == "pin.abaInParallel"
    for res in (fast, pool):
        assert res.labels[0] == G.DIVERGED and res.event_time[0] == 0.5 * h


def test_nonfinite_later_in_a_run_agrees():
    """A run that blows up after hundreds of steps: the same diverged instant (1e-12 s) on
    rk4, compiled and the batch engine, and the same state before it."""
    m = steep_model()
    x0 = (0.0, 0.0, 0.0, 2.0)
    rk4 = simulate(m, None, x0=x0, integrator="rk4", **DIVERGE_OPTS)
    comp = simulate(m, None, x0=x0, integrator="compiled", **DIVERGE_OPTS)
    assert rk4.outcome == comp.outcome == G.DIVERGED and rk4.event_time > 0.1
    assert abs(rk4.event_time - comp.event_time) <= T_TOL
    np.testing.assert_allclose(comp.steps.x, rk4.steps.x, rtol=0, atol=X_TOL)
    fb = batch.LinearFeedback(np.zeros((2, 4)), np.zeros(4), np.zeros(2))
    fast = batch.simulate_batch(m, np.array([x0]), fb, SimOptions(**DIVERGE_OPTS))
    assert fast.labels[0] == G.DIVERGED and abs(fast.event_time[0] - rk4.event_time) <= T_TOL


def test_fallback_pool_path_stays_for_non_chain_models_with_exponential_moments():
    """A non-planar body (hip about x) is not a chain: the pin.abaInParallel path, with
    the model's exponential moments in its passive torque (against model.forward_dynamics,
    1e-9 relative), and its map with a delay runs cell by cell through simulate."""
    rng = np.random.default_rng(11)
    m = BalanceModel(off_axis_chain(rng, hip_axis="x"), name="non-planar", actuation="ankle+hip",
                     hip_stiffness=3.0, joint_exponential=COEF)
    dyn = batch.BatchDynamics(m)
    assert not dyn.fast and dyn.engine == "pin.abaInParallel" and "different axes" in dyn.reason
    q, v, u = rng.uniform(-0.5, 0.5, (30, 2)), rng.uniform(-3, 3, (30, 2)), rng.uniform(-50, 50, (30, 2))
    acc = dyn.forward_dynamics(q, v, u)
    ref = np.array([m.forward_dynamics(q[i], v[i], u[i]) for i in range(30)])
    assert np.all(np.abs(acc - ref) <= 1e-9 * (1 + np.abs(ref)))
    fb = batch.LinearFeedback(np.zeros((2, 4)), np.zeros(4), np.zeros(2))
    x0 = np.array([[0.02, 0.0, 0.0, 0.0], [0.0, 0.03, 0.0, 0.0]])
    res = batch.simulate_batch(m, x0, fb, t_final=0.3)
    assert res.engine == "pin.abaInParallel"
    for k in range(2):
        r = simulate(m, None, x0=tuple(x0[k]), t_final=0.3, integrator="rk4")
        np.testing.assert_allclose(res.x_final[k], r.x[-1], rtol=0, atol=MAP_TOL)
