"""Delay compensation: a state predictor over the neural delay, and an LQR that uses it.

With a sensorimotor transport delay τ (s) the controller measures x(t − τ), not
x(t). :class:`StatePredictor` integrates the nonlinear Pinocchio model
(``BalanceModel.state_derivative_absolute``, i.e. ``pin.aba``) from the delayed
measurement over [t − τ, t] with the inputs the controller itself applied in that
window (which it remembers), giving x̂(t) — the finite-spectrum-assignment /
Smith-predictor idea with the nonlinear model instead of the linear one. With an
exact model and the inputs held piecewise constant (zero-order hold) the
prediction is exact up to the RK4 step error.

:class:`LQRPredictorController` ('lqr-predictor') applies the LQR to the
prediction: u(t) = sat(u_eq − K (x̂(t) − x_eq)).

The run starts at the controller's first :meth:`~StatePredictor.record` after a
reset (t_start): the body was held before it, so the prediction integrates over
[max(t − τ, t_start), t] only (a delayed measurement from before the start is the
held initial state).

Angle convention: ABSOLUTE states x = (θ, θ̇) (rad, rad/s), shape (2n,); inputs u in
N·m, shape (nu,).
"""

from __future__ import annotations

import bisect

import numpy as np

from ..dynamics import coordinates as coords
from ..dynamics.linearize import linearize
from ..errors import check_range
from .base import Controller, register
from .design import lqr
from .supervisor import saturate

__all__ = ["StatePredictor", "LQRPredictorController", "MAX_DELAY"]

#: s, the longest delay a predictor accepts.
MAX_DELAY = 2.0


class StatePredictor:
    """Predict x(t) from x(t − τ) and the inputs applied in between.

    Parameters
    ----------
    model : BalanceModel
    delay : float
        τ, s, in [0, 2].
    step : float
        s, largest RK4 step of the prediction (default 5 ms), in (0, 0.1].

    Notes
    -----
    Inputs are piecewise constant: ``record(t, u)`` means u is applied from t until
    the next record. ``predict`` is pure; only ``record`` and ``reset`` change state.
    """

    def __init__(self, model, delay, step=0.005):
        self.model = model
        self.delay = check_range("delay", delay, 0.0, MAX_DELAY, unit="s")
        self.step = check_range("step", step, 1e-6, 0.1, unit="s")
        self.reset()

    def reset(self):
        """Forget the applied inputs (a new run starts at the next record)."""
        self._t = []
        self._u = []

    @property
    def t_start(self):
        """s, the time of the first record since the reset (None before it)."""
        return self._t[0] if self._t else None

    def record(self, t, u):
        """Remember that u (N·m, shape (nu,)) is applied from time t (s) on."""
        t = float(t)
        if self._t and t < self._t[-1]:
            raise ValueError(f"record times must not decrease: got t = {t:g} s after {self._t[-1]:g} s")
        if self._t and t == self._t[-1]:
            self._u[-1] = np.array(u, float)
        else:
            self._t.append(t)
            self._u.append(np.array(u, float))
        # drop inputs that ended before the oldest time a prediction can need
        keep = bisect.bisect_right(self._t, t - self.delay) - 1
        if keep > 1:
            self._t[1:keep] = []  # keep the first (t_start) and the one in force at t - τ
            self._u[1:keep] = []

    def _input_at(self, s):
        i = bisect.bisect_right(self._t, s) - 1
        return self._u[max(i, 0)]

    def predict(self, t, x_measured):
        """x̂(t), shape (2n,): x_measured = x(t − τ) integrated over the delay window.

        Parameters
        ----------
        t : float
            s, now.
        x_measured : array_like, shape (2n,)
            The ABSOLUTE state measured at t − τ (rad, rad/s).
        """
        x = np.array(x_measured, float)
        if self.delay == 0.0 or not self._t:
            return x
        t = float(t)
        return self.integrate(x, max(t - self.delay, self._t[0]), t)

    def integrate(self, x, t0, t1, relative=False):
        """The model integrated from the ABSOLUTE state x (rad, rad/s, shape (2n,)) at t0
        to t1 (s) with the recorded inputs: RK4, one run of equal steps of at most
        ``step`` s between consecutive input switches. Returns shape (2n,), ABSOLUTE.

        ``relative=True`` takes the same RK4 steps on the RELATIVE state (q, v) with
        ``BalanceModel.forward_dynamics``, skipping two conversions per evaluation:
        RK4 commutes with the linear change of variables, so the result is the same to
        rounding (about 2.5 times faster).

        t0 must not be older than the oldest input kept (the one in force at
        t_last − τ, t_last the latest record); x itself is returned when t1 ≤ t0.
        """
        x = np.array(x, float)
        if t1 <= t0 or not self._t:
            return x
        # breakpoints: input switches inside (t0, t1)
        i0 = bisect.bisect_right(self._t, t0)
        i1 = bisect.bisect_left(self._t, t1)
        cuts = [t0] + self._t[i0:i1] + [t1]
        model = self.model
        if relative:
            n = model.n_joints
            P, P_inv = coords.state_transform(n)
            x = P_inv @ x
            fd = model.forward_dynamics
            S = model.S
        else:
            f = model.state_derivative_absolute
        for a, b in zip(cuts[:-1], cuts[1:]):
            if b <= a:
                continue
            u = self._input_at(a)
            if relative:
                tau = S @ u

                def f(y, _u, tau=tau):
                    return np.concatenate([y[n:], fd(y[:n], y[n:], None, tau)])
            m = max(1, int(np.ceil((b - a) / self.step - 1e-9)))
            h = (b - a) / m
            for _ in range(m):
                k1 = f(x, u)
                k2 = f(x + 0.5 * h * k1, u)
                k3 = f(x + 0.5 * h * k2, u)
                k4 = f(x + h * k3, u)
                x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        return P @ x if relative else x


@register("lqr-predictor")
class LQRPredictorController(Controller):
    """LQR on the predicted state: u = sat(u_eq − K (x̂(t) − x_eq)), x̂ from :class:`StatePredictor`.

    Called as ``u = controller(t, x)`` with x the DELAYED absolute measurement
    x(t − τ) (rad, rad/s, shape (2n,)); returns u (N·m, shape (nu,)). ``update(t, x)``
    records the input it applies from t on (use a zero-order hold, ``control_mode='zoh'``,
    so that the recorded inputs are the applied ones; in continuous mode the
    prediction uses the inputs at the accepted steps, held in between).

    At ``update(t_k, x_k)`` the whole window is integrated: x̂(t_k) from x_k = x(t_k − τ)
    (:meth:`StatePredictor.predict`). An evaluation at a later t before the next update
    (the integrator's stages and dense points in continuous mode) reuses it instead of
    integrating the whole window again (the window holds an input switch per accepted
    step: about 500 ``pin.aba`` calls per evaluation at 1 ms steps)::

        x̂(t) = Φ(t; t_k, x̂(t_k)) + E (x − z(t − τ))

    Φ the model integrated from the update's prediction with the input recorded at t_k
    (held since), z the update's window trajectory (from x_k with the recorded inputs)
    at the new measurement's time t − τ, and E = exp(A τ) the sensitivity of a window's
    end to its start on the open-loop linearization at upright (A on the absolute state;
    the term is used only once t − τ is past the run's start: before it x = x0 = z).
    Without the term this is the update's window continued (the flow property); the
    term carries what the new measurement adds, to first order: what the plant did over
    [t_k − τ, t − τ] with its continuous input that the held records do not say.
    Against the whole window from x (``full_window=True``): at most 0.32 % of that
    innovation, 6.3e-5 rad(/s), on tests/test_control_predictor.py's run (E is the
    linearization at upright: the error grows with the lean). In 'zoh' mode every
    evaluation is at an update's (t, x), so 'zoh' runs are unchanged (to the bit at
    control rates up to 1/step = 200 Hz; above it the update's window runs on the
    relative state, equal to rounding).

    Parameters
    ----------
    design : LQRDesign
        On the absolute state.
    model : BalanceModel
        The model the predictor integrates.
    delay : float
        τ, s.
    torque_limit : float or array_like, shape (nu,), optional
        N·m; the applied (and remembered) input is clipped to it.
    step : float
        s, RK4 step of the prediction.
    full_window : bool
        Integrate the whole window at every evaluation (the reference; slow in
        continuous mode), default False.
    """

    name = "lqr-predictor"

    def __init__(self, design, model, delay, torque_limit=None, step=0.005, full_window=False):
        self.design = design
        self.K = np.asarray(design.K, float)
        self.x_eq = np.asarray(design.system.x_eq, float)
        self.u_eq = np.asarray(design.system.u_eq, float)
        self.nu = self.K.shape[0]
        self.torque_limit = torque_limit
        self.predictor = StatePredictor(model, delay, step=step)
        self.full_window = bool(full_window)
        self._E = None  # exp(A τ), built on first use
        self._last = None
        self._anchor = None

    @classmethod
    def from_model(cls, model, delay=0.15, Q=None, R=None, torque_limit=None, step=0.005, full_window=False):
        """LQR designed at upright (thesis Q, R = I by default) plus a predictor over ``delay`` s."""
        return cls(lqr(linearize(model), Q, R), model, delay, torque_limit=torque_limit, step=step,
                   full_window=full_window)

    @property
    def delay(self):
        """τ, s."""
        return self.predictor.delay

    def reset(self):
        self.predictor.reset()
        self._last = None
        self._anchor = None

    def _sensitivity(self):
        if self._E is None:
            from scipy.linalg import expm
            self._E = expm(np.asarray(self.design.system.A, float) * self.delay)
        return self._E

    def predicted_state(self, t, x):
        """x̂(t), shape (2n,), from the delayed measurement x = x(t − τ) (ABSOLUTE, rad, rad/s)."""
        t = float(t)
        x = np.asarray(x, float)
        a = self._anchor
        pred = self.predictor
        if self.full_window or a is None or not t > a[0] or pred.delay == 0.0:
            return pred.predict(t, x)
        t_a, x_a, xh_a, _ = a
        xh = pred.integrate(xh_a, t_a, t, relative=True)
        t0_a = max(t_a - pred.delay, pred.t_start)
        t0 = max(t - pred.delay, pred.t_start)
        if t0 > t0_a:
            z = pred.integrate(x_a, t0_a, t0, relative=True)
            xh = xh + self._sensitivity() @ (x - z)
        return xh

    def _u(self, xh):
        return saturate(self.u_eq - self.K @ (xh - self.x_eq), self.torque_limit)

    def __call__(self, t, x):
        x = np.asarray(x, float)
        last = self._last
        if last is not None and last[0] == t and np.array_equal(last[1], x):
            return last[2].copy()  # the input recorded at this (t, x): same value, no re-prediction
        return self._u(self.predicted_state(t, x))

    def update(self, t, x):
        t = float(t)
        x = np.array(x, float)
        pred = self.predictor
        a = self._anchor
        if not self.full_window and a is not None and a[3]:  # dense records: the same window, faster
            xh = pred.integrate(x, max(t - pred.delay, pred.t_start), t, relative=True)
        else:
            xh = pred.predict(t, x)
        u = self._u(xh)
        pred.record(t, u)
        self._last = (t, x, u)
        # records closer than ``step`` (the short steps of an adaptive integrator; never
        # 'zoh' at 50 Hz): the next update integrates its window on the relative state
        dense = pred.delay > 0.0 and len(pred._t) - bisect.bisect_right(pred._t, t - pred.delay) > pred.delay / pred.step
        self._anchor = (t, x, xh, dense)
