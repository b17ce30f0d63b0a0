"""The feasible share of a run is a share of its time, not of the integrator's instants,
and its text never says 100 % of an infeasible run (issue 20)."""

import numpy as np
import pytest

import balance_pin as bp
from balance_pin.control import make_controller
from balance_pin.sim.result import feasible_time_share, share_text


def test_time_share_is_the_trapezoid_of_the_indicator():
    # feasible on [0, 1], infeasible instant at 1.5, feasible at 2 and 4: by hand
    # (1·1 + 0.5·0.5 + 0.5·0.5 + 1·2) / 4 = 0.875
    t = [0.0, 1.0, 1.5, 2.0, 4.0]
    f = [True, True, False, True, True]
    assert feasible_time_share(t, f) == pytest.approx(0.875, abs=1e-15)
    # the same run sampled 100 times more densely where it is feasible: the share of
    # instants moves (to 0.996), the share of time does not
    t2 = np.concatenate([np.linspace(0, 1, 101), [1.5], np.linspace(2, 4, 201)])
    f2 = np.concatenate([np.ones(101, bool), [False], np.ones(201, bool)])
    assert feasible_time_share(t2, f2) == pytest.approx(0.875, abs=1e-15)
    assert np.mean(f2) > 0.99


def test_share_text_never_rounds_to_the_boundaries():
    assert share_text(0.99894, False) == "99.9 %"  # printed "100 %" beside "NOT feasible" before
    assert share_text(0.99996, False) == "> 99.9 %"
    assert share_text(1.0, True) == "100 %"
    assert share_text(0.0004, False) == "< 0.1 %"
    assert share_text(0.0, False) == "0.0 %"


def test_the_share_does_not_depend_on_the_integrator():
    """lqr-predictor over 150 ms from (0.05, 0) rad, thesis actuation, 5 s: the adaptive
    solver and RK4 at 1 ms place very different instants (the share of instants was 93.7
    against 99.4 % for such a run) but give the same share of time to 1e-3."""
    m = bp.load("thesis-case2")
    kw = dict(x0=[0.05, 0.0, 0.0, 0.0], t_final=5.0, delay=0.15)
    shares = [bp.simulate(m, make_controller("lqr-predictor", m, delay=0.15), integrator=i, **kw)
              .summary()["feasibility"]["feasible_time_share"] for i in ("adaptive", "rk4")]
    assert shares[0] == pytest.approx(shares[1], abs=1e-3)
    assert 0.5 < shares[0] < 1.0
