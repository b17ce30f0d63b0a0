"""lqr-predictor and the state predictor: exact prediction over the delay, and a loop with a
150 ms neural delay that the plain LQR cannot hold and the predictor can.

The delayed loop is written here (method of steps: the plant is integrated with fixed RK4
steps of h; the controller at each control instant t_k sees the stored state x(t_k − τ),
τ a whole number of steps; the body is held at x0 before t = 0), independent of
``simulate``.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import balance_pin as bp
from balance_pin.control import make_controller
from balance_pin.control.predictor import LQRPredictorController, StatePredictor
from balance_pin.errors import BalancePinError

H = 0.005        # s, plant RK4 step
PERIOD = 0.02    # s, control period (zero-order hold)
TAU = 0.15       # s, neural delay
LIMIT = (300.0, 300.0)  # N·m, ankle and hip


def delayed_loop(model, controller, x0, tau, t_final, h=H, period=PERIOD, fall=np.pi / 2):
    """Fixed-step delayed closed loop. Returns (t (K,), X (K, 4) absolute, U (K, nu) applied).

    Stops early (arrays shorter) when |θ| exceeds ``fall``.
    """
    m = int(round(tau / h))
    assert abs(m * h - tau) < 1e-12
    hold = int(round(period / h))
    n_steps = int(round(t_final / h))
    f = model.state_derivative_absolute
    x = np.array(x0, float)
    X, U, T = [x.copy()], [], [0.0]
    controller.reset()
    u = np.zeros(model.nu)
    for i in range(n_steps):
        t = i * h
        if i % hold == 0:
            meas = X[i - m] if i - m >= 0 else X[0]
            controller.update(t, meas)
            u = np.clip(np.asarray(controller(t, meas), float), -np.asarray(LIMIT), np.asarray(LIMIT))
        U.append(u.copy())
        k1 = f(x, u)
        k2 = f(x + 0.5 * h * k1, u)
        k3 = f(x + 0.5 * h * k2, u)
        k4 = f(x + h * k3, u)
        x = x + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
        X.append(x.copy())
        T.append(t + h)
        if np.any(np.abs(x[:2]) > fall) or not np.all(np.isfinite(x)):
            break
    U.append(u.copy())
    return np.array(T), np.array(X), np.array(U)


@pytest.fixture(scope="module")
def body():
    return bp.load("thesis-case2", actuation="ankle+hip")


def test_prediction_equals_the_plant_over_the_delay(body):
    """x̂(t) from x(t − τ) and the recorded piecewise-constant inputs equals an
    independent tight-tolerance integration (solve_ivp, rtol 1e-11) to 1e-7."""
    rng = np.random.default_rng(3)
    pred = StatePredictor(body, delay=TAU, step=0.005)
    switch = np.arange(0.0, 0.4, 0.02)
    inputs = rng.normal(scale=20.0, size=(switch.size, 2))
    for s, u in zip(switch, inputs):
        pred.record(s, u)

    def rhs(t, x):
        k = np.searchsorted(switch, t, side="right") - 1
        return body.state_derivative_absolute(x, inputs[k])

    x0 = np.array([0.05, -0.03, 0.1, 0.2])
    t_now = 0.37
    t_meas = t_now - TAU
    pieces = [t_meas] + [s for s in switch if t_meas < s < t_now] + [t_now]
    x = x0
    for a, b in zip(pieces[:-1], pieces[1:]):
        x = solve_ivp(rhs, (a, b), x, rtol=1e-11, atol=1e-12, first_step=1e-4).y[:, -1]
    xh = pred.predict(t_now, x0)
    np.testing.assert_allclose(xh, x, atol=1e-7, rtol=0)
    # τ = 0: the measurement itself
    assert np.array_equal(StatePredictor(body, 0.0).predict(1.0, x0), x0)


def test_prediction_before_the_start_is_the_held_state(body):
    """At t < τ the window reaches before the run: only [t_start, t] is integrated."""
    pred = StatePredictor(body, delay=TAU)
    x0 = np.array([0.1, 0.0, 0.0, 0.0])
    pred.record(0.0, np.zeros(2))
    assert np.array_equal(pred.predict(0.0, x0), x0)
    x_free = solve_ivp(lambda t, x: body.state_derivative_absolute(x, np.zeros(2)), (0.0, 0.1), x0,
                       rtol=1e-11, atol=1e-12).y[:, -1]
    np.testing.assert_allclose(pred.predict(0.1, x0), x_free, atol=1e-7, rtol=0)


def test_bad_delay_and_time_order(body):
    with pytest.raises(BalancePinError, match="delay"):
        StatePredictor(body, delay=-0.1)
    with pytest.raises(BalancePinError, match="delay"):
        LQRPredictorController.from_model(body, delay=5.0)
    pred = StatePredictor(body, delay=0.1)
    pred.record(1.0, np.zeros(2))
    with pytest.raises(ValueError, match="must not decrease"):
        pred.record(0.5, np.zeros(2))


def test_evaluation_is_pure(body):
    c = make_controller("lqr-predictor", body, delay=TAU)
    x = np.array([0.05, 0.0, 0.0, 0.0])
    c.update(0.0, x)
    c.update(0.02, x)
    u1, u2 = c(0.04, x), c(0.04, x)
    assert np.array_equal(u1, u2)
    assert c.predictor._t == [0.0, 0.02]


def test_plain_lqr_loses_a_150ms_delay_and_the_predictor_holds_it(body):
    """From a 0.05 rad lean with τ = 150 ms: the LQR's delayed loop falls (or oscillates
    with growing amplitude past 0.3 rad) within 10 s; lqr-predictor settles (|θ| < 1e-3 rad,
    |θ̇| < 1e-2 rad/s at 10 s). Without delay both settle."""
    x0 = [0.05, 0.0, 0.0, 0.0]
    lqr = make_controller("lqr", body)
    pred = make_controller("lqr-predictor", body, delay=TAU)
    _, X, _ = delayed_loop(body, lqr, x0, 0.0, 10.0)
    assert np.max(np.abs(X[-1])) < 1e-3
    _, X, _ = delayed_loop(body, lqr, x0, TAU, 10.0)
    assert np.max(np.abs(X[:, :2])) > 0.3
    t, X, U = delayed_loop(body, pred, x0, TAU, 10.0)
    assert t[-1] == pytest.approx(10.0)
    assert np.max(np.abs(X[-1, :2])) < 1e-3 and np.max(np.abs(X[-1, 2:])) < 1e-2
    # in the loop, the predictor's x̂(t) at the last control instant of a 1 s run (still
    # moving) equals the plant's x(t): same RK4 steps, so to rounding (1e-9)
    _, X, _ = delayed_loop(body, pred, x0, TAU, 1.0)
    k = int(round(0.98 / H))
    xh = pred.predicted_state(0.98, X[k - int(round(TAU / H))])
    assert np.max(np.abs(X[k, 2:])) > 0.01
    np.testing.assert_allclose(xh, X[k], atol=1e-9)


def test_simulate_delay_agrees(body):
    """The same claim through ``simulate``'s own delay (SimOptions.delay, history buffer,
    RK4 5 ms, 50 Hz hold): the LQR does not settle and is infeasible; lqr-predictor
    is a feasible recovery (every integrator step checked by simulate's verdict)."""
    kw = dict(x0=[0.05, 0.0, 0.0, 0.0], t_final=5.0, integrator="rk4", dt=H, control_mode="zoh",
              control_rate=1 / PERIOD, delay=TAU, torque_limit=LIMIT)
    r = bp.simulate(body, make_controller("lqr", body), **kw)
    assert r.outcome != "stabilized" and not r.summary()["feasible_recovery"]
    r = bp.simulate(body, make_controller("lqr-predictor", body, delay=TAU), **kw)
    assert r.outcome == "stabilized" and r.summary()["feasible_recovery"]


# -- continuous control mode: the window reused between updates ---------------------------

def _full_window_reference(pred, t, x_measured):
    """The whole-window prediction as ``StatePredictor.predict`` computed it before the
    reuse (kept here as the reference): RK4 on ``state_derivative_absolute`` from
    x(t − τ) over [max(t − τ, t_start), t], restarted at every recorded input switch,
    steps of at most ``pred.step``."""
    x = np.array(x_measured, float)
    ts, us = pred._t, pred._u
    t0 = max(t - pred.delay, ts[0])
    cuts = [t0] + [s for s in ts if t0 < s < t] + [t]
    f = pred.model.state_derivative_absolute
    for a, b in zip(cuts[:-1], cuts[1:]):
        u = us[max(np.searchsorted(ts, a, side="right") - 1, 0)]
        m = max(1, int(np.ceil((b - a) / pred.step - 1e-9)))
        h = (b - a) / m
        for _ in range(m):
            k1 = f(x, u)
            k2 = f(x + 0.5 * h * k1, u)
            k3 = f(x + 0.5 * h * k2, u)
            k4 = f(x + h * k3, u)
            x = x + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def test_predict_is_the_old_window_and_relative_rk4_is_the_same_steps(body):
    """``predict`` equals the reference whole-window RK4 to the bit; the relative-state RK4
    (``integrate(..., relative=True)``, used off the zoh path) equals it to 1e-13."""
    rng = np.random.default_rng(5)
    pred = StatePredictor(body, delay=TAU)
    for s in np.cumsum(rng.uniform(0.0005, 0.012, size=60)):
        pred.record(s, rng.normal(scale=30.0, size=2))
    t = pred._t[-1] + 0.003
    x = np.array([0.08, -0.05, 0.3, -0.4])
    ref = _full_window_reference(pred, t, x)
    assert np.array_equal(pred.predict(t, x), ref)
    rel = pred.integrate(x, t - TAU, t, relative=True)
    np.testing.assert_allclose(rel, ref, atol=1e-13, rtol=0)
    # the history stays pruned to the window: the first record plus those since t_last − τ
    assert len(pred._t) <= 2 + np.sum(np.asarray(pred._t) > pred._t[-1] - TAU)
    assert pred._t[1] <= pred._t[-1] - TAU < pred._t[2]


def _undelayed_and_predicted(body, integrator, **kw):
    """The undelayed LQR and lqr-predictor over τ = 150 ms, same integrator, same start."""
    kw = dict(x0=[0.05, 0.0, 0.0, 0.0], t_final=3.0, integrator=integrator, sample_dt=0.01, **kw)
    ref = bp.simulate(body, make_controller("lqr", body), **kw)
    run = bp.simulate(body, make_controller("lqr-predictor", body, delay=TAU), delay=TAU, **kw)
    assert ref.t.shape == run.t.shape
    return ref, run


def test_predictor_on_rk4_is_the_undelayed_lqr(body):
    """Continuous mode, RK4 at 1 ms (the prediction's RK4 at 5 ms): with the nominal model
    the window integrates the controller's own law along itself, so the delayed run is
    the undelayed LQR's: every sample to 1e-7 rad(/s) (measured 1.4e-9), the same settling
    time (the same instants) and peak θ2 to 1e-7 rad. Holding the accepted steps' inputs
    instead gave peak θ2 0.4622 against 0.4606 rad (issue 20)."""
    ref, run = _undelayed_and_predicted(body, "rk4")
    np.testing.assert_allclose(run.x, ref.x, atol=1e-7, rtol=0)
    assert run.outcome == ref.outcome == "stabilized"
    assert run.settling_time == pytest.approx(ref.settling_time, abs=1e-9)
    assert run.peaks["theta2"] == pytest.approx(ref.peaks["theta2"], abs=1e-7)


def test_predictor_on_the_adaptive_solver_is_the_undelayed_lqr(body):
    """The same on the adaptive default (DOP853, rtol 1e-9), whose steps (up to τ long)
    used to set the held staircase (settling 2.985 s, peak θ2 0.5505 rad against the
    undelayed 2.74 s / 0.4606 rad): every sample to 1e-5 rad(/s) (measured 5e-10), peak θ2 to
    1e-5 rad (measured 1.4e-7), the settling time to 20 ms (measured 9.6 ms: it is read on
    each run's own instants, and the undelayed run's dense instants are ~10 ms apart)."""
    ref, run = _undelayed_and_predicted(body, "adaptive")
    np.testing.assert_allclose(run.x, ref.x, atol=1e-5, rtol=0)
    assert run.outcome == ref.outcome == "stabilized"
    assert run.settling_time == pytest.approx(ref.settling_time, abs=0.02)
    assert run.peaks["theta2"] == pytest.approx(ref.peaks["theta2"], abs=1e-5)


def test_the_compiled_integrator_refuses_the_predictor(body):
    """The third integrator runs linear state feedback only: it refuses lqr-predictor in
    one line that says which integrators do (no silent different answer)."""
    from balance_pin.errors import ParameterError
    with pytest.raises(ParameterError, match="compiled"):
        bp.simulate(body, make_controller("lqr-predictor", body, delay=TAU), x0=[0.05, 0.0, 0.0, 0.0],
                    t_final=0.1, delay=TAU, integrator="compiled")


def test_reused_window_equals_the_full_window_in_a_continuous_run(body):
    """In simulate's continuous mode (adaptive, τ = 150 ms, from (0.1, 0) rad, 150 N·m,
    0.34 s): every evaluation between updates (it reuses the last update's window, read
    through its Chebyshev interpolant) against the whole window from the same
    measurement (``full_window``'s computation, with the same records): agree to 1e-6
    rad(/s) (the reading's O(step⁴) and the first-order correction)."""
    c = make_controller("lqr-predictor", body, delay=TAU, torque_limit=(150.0, 150.0))
    errors = []
    plain = c.predicted_state

    def checked(t, x):
        xh = plain(t, x)
        a = c._anchor
        if a is not None and t > a[0]:
            errors.append(np.max(np.abs(xh - c._full(t, x))))
        return xh

    c.predicted_state = checked
    bp.simulate(body, c, x0=[0.1, 0.0, 0.0, 0.0], t_final=0.34, delay=TAU, torque_limit=(150.0, 150.0))
    e = np.array(errors)
    assert e.shape[0] > 100  # the reuse did happen
    assert np.max(e) < 1e-6


def test_continuous_run_with_the_reused_window_matches_the_full_window(body):
    """A continuous-mode delayed run (adaptive DOP853 at rtol 1e-7, τ = 50 ms, 150 N·m, from
    (0.1, 0) rad, 0.25 s) with the reused window against ``full_window=True`` (every
    evaluation integrates the whole window): the same outcome, samples and final state
    to 1e-5 rad(/s) (measured 1.3e-9)."""
    kw = dict(x0=[0.1, 0.0, 0.0, 0.0], t_final=0.25, delay=0.05, torque_limit=(150.0, 150.0), rtol=1e-7)
    runs = [bp.simulate(body, make_controller("lqr-predictor", body, delay=0.05, torque_limit=(150.0, 150.0),
                                              full_window=full), **kw) for full in (False, True)]
    a, b = runs
    assert a.outcome == b.outcome
    n = min(a.t.size, b.t.size)
    np.testing.assert_allclose(a.x[:n], b.x[:n], atol=1e-5, rtol=0)
    np.testing.assert_allclose(a.x[-1], b.x[-1], atol=1e-5, rtol=0)


def test_input_model_is_validated(body):
    with pytest.raises(BalancePinError, match="input_model"):
        make_controller("lqr-predictor", body, delay=TAU, input_model="cubic")


def test_continuous_mode_predictor_holds_150ms_where_lqr_does_not(body):
    """The issue-8 claim in simulate's default continuous mode (adaptive DOP853, the reused
    window; rtol 1e-7 to keep the test short): with τ = 150 ms and 150 N·m from (0.05, 0)
    rad, lqr-predictor is a feasible recovery within 3 s (|θ| < 1e-3 rad at the end), the
    plain LQR is neither stabilized nor feasible."""
    kw = dict(x0=[0.05, 0.0, 0.0, 0.0], t_final=3.0, delay=TAU, torque_limit=(150.0, 150.0), rtol=1e-7)
    r = bp.simulate(body, make_controller("lqr", body), **kw)
    assert not r.feasible_recovery and r.outcome != "stabilized"
    r = bp.simulate(body, make_controller("lqr-predictor", body, delay=TAU, torque_limit=(150.0, 150.0)), **kw)
    assert r.outcome == "stabilized" and r.feasible_recovery
    assert np.max(np.abs(r.x[-1, :2])) < 1e-3
