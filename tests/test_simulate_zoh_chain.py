"""``simulate``'s 'rk4' in 'zoh' mode steps on the compiled planar chain
(``balance_pin.sim.rollout``) when the batch engine accepts the body: against the same
runs stepped on ``pin.aba`` (``simulate.ZOH_ON_CHAIN = False``) the states agree within
1e-9 rad(/s) over 5 s and the outcome, settling time, event time and feasibility verdict
are the same; perturbed, continuous and linear runs keep the pin.aba steps."""

import numpy as np
import pytest

import balance_pin as bp
from balance_pin.control import make_controller
from balance_pin.sim import simulate as S
from balance_pin.sim.perturbations import Disturbances

LIMIT = (150.0, 150.0)
ZOH = dict(integrator="rk4", dt=0.005, control_mode="zoh", control_rate=50.0, torque_limit=LIMIT)


@pytest.fixture(scope="module")
def case2():
    return bp.load("thesis-case2", actuation="ankle+hip")


def _both(monkeypatch, model, name, x0, t_final=5.0, delay=0.0, copts=None):
    out = []
    for on_chain in (True, False):
        monkeypatch.setattr(S, "ZOH_ON_CHAIN", on_chain)
        c = None if name is None else make_controller(name, model, **(copts or {}))
        out.append(S.simulate(model, c, x0=x0, t_final=t_final, delay=delay, **ZOH))
    return out


@pytest.mark.parametrize("name, delay, opts", [("lqr", 0.0, {}), ("contact-mpc", 0.0, {"torque_limit": LIMIT}),
                                               ("lqr-predictor", 0.15, {"torque_limit": LIMIT, "delay": 0.15})])
def test_zoh_runs_equal_the_pin_aba_steps(case2, monkeypatch, name, delay, opts):
    a, b = _both(monkeypatch, case2, name, [0.3, 0.0, 0.0, 0.0], delay=delay, copts=opts)
    assert a.outcome == b.outcome and a.feasible_recovery == b.feasible_recovery
    assert a.steps.t.shape == b.steps.t.shape
    np.testing.assert_allclose(a.steps.x, b.steps.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.steps.grf, b.steps.grf, rtol=0, atol=1e-6)  # N, from pin.rnea on both
    assert (a.settling_time is None) == (b.settling_time is None)
    if a.settling_time is not None:
        assert a.settling_time == pytest.approx(b.settling_time, abs=1e-12)


def test_a_fall_has_the_same_event_time(case2, monkeypatch):
    a, b = _both(monkeypatch, case2, None, [0.2, 0.1, 0.0, 0.0], t_final=3.0)
    assert a.outcome == b.outcome == "fell"
    assert a.event_time == pytest.approx(b.event_time, abs=1e-9)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-9)


def test_which_runs_step_on_the_chain(case2):
    none = Disturbances(case2, (), ())
    assert S._Plant(case2, False, none, zoh_rk4=True).chain is not None
    assert S._Plant(case2, False, none, zoh_rk4=False).chain is None  # continuous or adaptive
    assert S._Plant(case2, True, none, zoh_rk4=True).chain is None  # linear
    pushed = Disturbances(case2, (), [(50.0, 0.5, 0.1, 0.5)])
    assert S._Plant(case2, False, pushed, zoh_rk4=True).chain is None
