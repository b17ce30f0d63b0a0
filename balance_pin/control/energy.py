"""Energy-based controllers after Fantoni, Lozano & Spong (2000).

Two controllers live here:

- ``thesis-energy`` (:class:`ThesisEnergyController`): the thesis's law, eq. 4.75,
  exactly as printed (``variant='printed'``) or as its Simulink blocks compute it
  (``variant='simulink'``, Annex C2), with Annex C1's gains ke = 1.5, kp = 1,
  kd = 1. It is kept to reproduce the thesis's failure (§5.3) and to explain it;
  see ``docs/errata.md``, section "§4.7 and Annex C".
- ``energy-lqr`` (:class:`EnergyLQRController`): the same idea derived for the
  model's actual actuation from Pinocchio's M(q), with gains that keep it
  non-singular on the operating region (checked), handed over to the LQR inside
  an estimate of the LQR's region of attraction (:mod:`.supervisor`).

Angle convention: both controllers are called with the thesis's ABSOLUTE state
x = (θ1, θ2, θ̇1, θ̇2) (rad, rad/s) and return u in N·m for the model's actuation.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..dynamics import coordinates as coords
from ..errors import ParameterError, check_choice, check_range
from .base import Controller, register
from .lqr import LQRController
from .supervisor import LQRRegion, Supervised, SupervisedController

def _check_two_links(name, model):
    """These laws are derived for the two-link body: refuse any other chain in one line."""
    if model.n_joints != 2:
        raise ParameterError(f"{name} is derived for two-link bodies (ankle and hip); {model.name!r} has "
                             f"{model.n_joints} joints: use lqr, mpc or none")


__all__ = ["thesis_constants", "ThesisEnergyController", "EnergyShapingLaw",
           "EnergyLQRController", "THESIS_ENERGY_GAINS"]

#: Annex C1's controller constants.
THESIS_ENERGY_GAINS = {"ke": 1.5, "kp": 1.0, "kd": 1.0}


def thesis_constants(model):
    """Q1..Q5 of eq. 4.62 (and g) from the model's body description.

    Q1 = J1 + m2 l1² (kg·m², J1 about the ankle O), Q2 = m2 l1 lG2 (kg·m²),
    Q3 = m1 lG1 + m2 l1 (kg·m), Q4 = J2 + m2 lG2² (kg·m², J2 about link 2's centre
    of mass), Q5 = m2 lG2 (kg·m); g in m/s².
    """
    d = model.description
    if d is None:
        raise ParameterError(f"model {model.name!r} has no body description; the thesis's "
                             "law needs m1, m2, l1, lG1, lG2, I1, I2 (use a thesis-* or subject* model)")
    J1 = d.I1 + d.m1 * d.lG1 ** 2
    return {"Q1": J1 + d.m2 * d.l1 ** 2, "Q2": d.m2 * d.l1 * d.lG2,
            "Q3": d.m1 * d.lG1 + d.m2 * d.l1, "Q4": d.I2 + d.m2 * d.lG2 ** 2,
            "Q5": d.m2 * d.lG2, "g": model.g}


@register("thesis-energy")
class ThesisEnergyController(Controller):
    """The thesis's energy-based law, eq. 4.75, on the absolute state.

    τ = [-det·(θ̇2 + kp θ2) - kd F] / [ke Ẽ det + kd Q1],  det = Q1 Q4 - Q2² cos²(θ1-θ2)

    with τ the generalized force on θ2 (the 'thesis' actuation, u = τ in N·m).

    Parameters
    ----------
    Q : dict
        Q1..Q5 and g of eq. 4.62 (:func:`thesis_constants`).
    ke, kp, kd : float
        Gains (Annex C1: 1.5, 1, 1).
    variant : {'printed', 'simulink'}
        'printed': E = total energy (eqs. 4.63 + 4.64) and F of eq. 4.72 (Annex D3
        eq. 13). 'simulink': the Annex C2 blocks — E.T1 = ½ Q1 θ̇1² only (no θ̇2
        or cross term) and F.T2 = -Q2 Q3 g cos(θ1-θ2) - sin(θ1), a minus where eq.
        4.72 has the product; the blocks' wiring (a sum of F.T1..F.T4, d1·Ẽ + kd Q1)
        was lost in extraction and is taken as in eq. 4.75; F.T4's garbled
        "Q1*Q*g*sin(u(2))" is read as Q1 Q5 g sin θ2.

    Notes
    -----
    The law is kept exactly as printed to reproduce the thesis's failure; it is
    not a stabilizing controller (docs/errata.md, "§4.7 and Annex C").
    """

    name = "thesis-energy"
    nu = 1

    def __init__(self, Q, ke=1.5, kp=1.0, kd=1.0, variant="printed"):
        self.Q = dict(Q)
        self.ke = check_range("ke", ke, -1e9, 1e9)
        self.kp = check_range("kp", kp, -1e9, 1e9)
        self.kd = check_range("kd", kd, -1e9, 1e9)
        self.variant = check_choice("variant", variant, ("printed", "simulink"))
        q = self.Q
        self.E_top = (q["Q3"] + q["Q5"]) * q["g"]

    @classmethod
    def from_model(cls, model, ke=1.5, kp=1.0, kd=1.0, variant="printed"):
        """Build the law from the model's description (Q1..Q5 of eq. 4.62).

        The model must have the thesis's actuation (a generalized force on θ2).
        """
        _check_two_links("thesis-energy", model)
        if model.actuation != "thesis":
            raise ParameterError(f"thesis-energy is derived for actuation 'thesis' (a force on θ2), "
                                 f"got actuation={model.actuation!r}")
        return cls(thesis_constants(model), ke=ke, kp=kp, kd=kd, variant=variant)

    def terms(self, x):
        """Every term of the law at absolute state(s) ``x``, shape (4,) or (N, 4).

        Returns
        -------
        dict of ndarray, shape () or (N,)
            'E_tilde' (J, the law's Ẽ = E - E_top), 'det' (kg²·m⁴), 'F', 'numerator',
            'denominator' (ke Ẽ det + kd Q1), 'tau' (N·m), 'V_printed' (eq. 4.67 with
            K_P/2·θ̃2, as printed), 'V' (with K_P/2·θ̃2², the function whose
            derivative eq. 4.68 actually takes), 'E_total' (J, eqs. 4.63 + 4.64).
        """
        x = np.asarray(x, float)
        t1, t2, w1, w2 = (x[..., i] for i in range(4))
        q = self.Q
        Q1, Q2, Q3, Q4, Q5, g = q["Q1"], q["Q2"], q["Q3"], q["Q4"], q["Q5"], q["g"]
        c, s = np.cos(t1 - t2), np.sin(t1 - t2)
        det = Q1 * Q4 - Q2 ** 2 * c ** 2
        potential = Q3 * g * np.cos(t1) + Q5 * g * np.cos(t2)
        e_total = 0.5 * Q1 * w1 ** 2 + 0.5 * Q4 * w2 ** 2 + Q2 * w1 * w2 * c + potential
        if self.variant == "printed":
            energy = e_total
            f_t2 = -Q2 * Q3 * g * c * np.sin(t1)
        else:
            energy = 0.5 * Q1 * w1 ** 2 + potential
            f_t2 = -Q2 * Q3 * g * c - np.sin(t1)
        F = Q2 ** 2 * c * s * w2 ** 2 + f_t2 + Q1 * Q2 * s * w1 ** 2 + Q1 * Q5 * g * np.sin(t2)
        e_tilde = energy - self.E_top
        numerator = -det * (w2 + self.kp * t2) - self.kd * F
        denominator = self.ke * e_tilde * det + self.kd * Q1
        with np.errstate(divide="ignore", invalid="ignore"):
            tau = numerator / denominator
        v_sq = 0.5 * self.ke * e_tilde ** 2 + 0.5 * self.kd * w2 ** 2
        return {"E_tilde": e_tilde, "E_total": e_total, "det": det, "F": F,
                "numerator": numerator, "denominator": denominator, "tau": tau,
                "V_printed": v_sq + 0.5 * self.kp * t2, "V": v_sq + 0.5 * self.kp * t2 ** 2}

    def singular_energy(self, x):
        """Ẽ (J) at which the denominator vanishes for the angles of ``x``: -kd Q1/(ke det)."""
        x = np.asarray(x, float)
        c = np.cos(x[..., 0] - x[..., 1])
        q = self.Q
        return -self.kd * q["Q1"] / (self.ke * (q["Q1"] * q["Q4"] - q["Q2"] ** 2 * c ** 2))

    def __call__(self, t, x):
        return np.array([float(self.terms(x)["tau"])])


class EnergyShapingLaw:
    """Fantoni-Lozano-Spong energy/passivity law for any single- or multi-input actuation.

    With y = Sᵀq the actuated (collocated) coordinates (for the thesis's actuation
    S = [1, 1]ᵀ in relative coordinates, y = q1 + q2 = θ2), the energy
    E = ½ vᵀM(q)v + P(q) obeys Ė = ẏᵀu when the passive elements are
    conservative. With Ẽ = E - E_top and

        V = kE/2 Ẽ² + kD/2 |ẏ|² + kP/2 |y|²,

    V̇ = ẏᵀ(kE Ẽ u + kD ÿ + kP y), and ÿ = A(q) u + b(q, v) with A = SᵀM⁻¹S and
    b = SᵀM⁻¹(τ_passive - C v - g). Choosing

        u = -(kE Ẽ I + kD A)⁻¹ (kD b + kP y + kV ẏ)

    gives V̇ = -kV |ẏ|² ≤ 0. The law is non-singular as long as
    kE Ẽ + kD λmin(A(q)) > 0; since Ẽ ≥ P(q) - E_top, this holds on a region of
    angles R whenever

        kD · min_R λmin(A) > kE · max_R (E_top - P(q))        (gain condition)

    which :meth:`gain_condition` evaluates. Everything is from Pinocchio
    (``computeMinverse``, ``aba``, ``computeKineticEnergy``, ``computePotentialEnergy``).

    Parameters
    ----------
    model : BalanceModel
    kE, kD, kP, kV : float
        Gains, kE ≥ 0 and the others > 0. Only their ratios matter (scaling all four
        leaves u unchanged); the gain condition compares kE·Ẽ with kD·λmin(A).
    """

    def __init__(self, model, kE, kD, kP, kV):
        _check_conservative(model)
        self.model = model
        self.kE = check_range("kE", kE, 0.0, 1e12)
        self.kD = check_range("kD", kD, 1e-12, 1e12)
        self.kP = check_range("kP", kP, 0.0, 1e12)
        self.kV = check_range("kV", kV, 1e-12, 1e12)
        self.S = model.S
        self.E_top = model.potential_energy(np.zeros(2))

    # -- pieces ------------------------------------------------------------------------
    def energy_error(self, q, v):
        """Ẽ = E - E_top, J (relative coordinates)."""
        return self.model.kinetic_energy(q, v) + self.model.potential_energy(q) - self.E_top

    def input_gain(self, q):
        """A(q) = Sᵀ M⁻¹ S, shape (nu, nu): ÿ per unit u."""
        m = self.model
        Minv = pin.computeMinverse(m.pin_model, m.data, np.asarray(q, float))
        Minv = np.triu(Minv) + np.triu(Minv, 1).T
        return self.S.T @ Minv @ self.S

    def drift(self, q, v):
        """b(q, v) = Sᵀ q̈(u=0), shape (nu,): ÿ without input (rad/s²)."""
        return self.S.T @ self.model.forward_dynamics(q, v)

    def margin(self, q, v):
        """λmin(kE Ẽ I + kD A) / (kD λmin(A)): > 0 iff the law is non-singular (1 at Ẽ = 0)."""
        A = self.input_gain(q)
        e = self.energy_error(q, v)
        lam = np.linalg.eigvalsh(A).min()
        return float((self.kE * e + self.kD * lam) / (self.kD * lam))

    def lyapunov(self, q, v):
        """V (see the class docstring); y = Sᵀq, ẏ = Sᵀv."""
        y, yd = self.S.T @ q, self.S.T @ v
        e = self.energy_error(q, v)
        return 0.5 * self.kE * e ** 2 + 0.5 * self.kD * yd @ yd + 0.5 * self.kP * y @ y

    def __call__(self, q, v):
        """u (N·m), shape (nu,), and the margin, at relative (q, v)."""
        q = np.asarray(q, float)
        v = np.asarray(v, float)
        A = self.input_gain(q)
        e = self.energy_error(q, v)
        H = self.kE * e * np.eye(self.S.shape[1]) + self.kD * A
        rhs = self.kD * self.drift(q, v) + self.kP * (self.S.T @ q) + self.kV * (self.S.T @ v)
        u = -np.linalg.solve(H, rhs)
        lam = np.linalg.eigvalsh(A).min()
        margin = (self.kE * e + self.kD * lam) / (self.kD * lam)
        return u, float(margin)

    # -- the gain condition --------------------------------------------------------------
    def region_bounds(self, theta_max, n=201):
        """(min λmin(A), max(E_top - P)) over |θ1|, |θ2| ≤ theta_max (absolute, rad).

        A depends on the hip angle q2 = θ2 - θ1 only, sampled at n·4 points of
        [-2 theta_max, 2 theta_max]; P is sampled on an n×n grid of the box
        (corners included, where P is smallest for links whose centres of mass lie
        above their joints).
        """
        q2 = np.linspace(-2 * theta_max, 2 * theta_max, 4 * n + 1)
        a_min = min(np.linalg.eigvalsh(self.input_gain([0.0, h])).min() for h in q2)
        th = np.linspace(-theta_max, theta_max, n)
        de_max = 0.0
        for t1 in th:
            for t2 in th:
                q = coords.absolute_to_relative(np.array([t1, t2]))
                de_max = max(de_max, self.E_top - self.model.potential_energy(q))
        return float(a_min), float(de_max)

    def gain_condition(self, theta_max, n=201):
        """Ratio kD·min λmin(A) / (kE·max(E_top - P)) on |θ| ≤ theta_max; must exceed 1."""
        a_min, de_max = self.region_bounds(theta_max, n)
        if self.kE == 0 or de_max == 0:
            return float("inf")
        return self.kD * a_min / (self.kE * de_max)


def _check_conservative(model):
    damping = model.spec.springs.joint_damping
    nonconservative = (model.hip_damping > 0 or (damping is not None and any(d > 0 for d in damping))
                       or (model.hip_stiffness > 0 and model.hip_spring not in ("physical", "exponential")))
    if nonconservative:
        raise ParameterError(
            "energy-lqr needs conservative passive elements (Ė = ẏᵀu): got hip_spring="
            f"{model.hip_spring!r}, hip_stiffness={model.hip_stiffness:g} N·m/rad, hip_damping="
            f"{model.hip_damping:g} N·m·s/rad, joint_damping={damping}; use hip_spring='physical' or "
            "'exponential' without damping, or hip_stiffness=0")


@register("energy-lqr")
class EnergyLQRController(Supervised, Controller):
    """FLS energy law far from upright, LQR inside an estimate of its region of attraction.

    Parameters
    ----------
    law : EnergyShapingLaw
    lqr : LQRController
        The balancing controller (absolute state).
    region : LQRRegion
        x'Sx ≤ c estimate of the LQR's region of attraction; the supervisor hands
        over at x'Sx ≤ c_in and takes back at x'Sx > c_out (c_in < c_out ≤ c).
    theta_max : float
        rad; the operating region |θ1|, |θ2| ≤ theta_max on which the gain
        condition was checked.
    condition_ratio : float
        kD·min λmin(A) / (kE·max ΔE) on that region (> 1).

    Attributes
    ----------
    min_margin : float
        Smallest :meth:`EnergyShapingLaw.margin` at the accepted states (those
        passed to :meth:`update`) where the energy law was in charge, since the
        last :meth:`reset` (> 0 means it never came near its singularity).
    """

    name = "energy-lqr"

    def __init__(self, law, lqr, region, theta_max, condition_ratio, c_in, c_out):
        self.law = law
        self.lqr = lqr
        self.region = region
        self.theta_max = theta_max
        self.condition_ratio = condition_ratio
        self.nu = lqr.nu
        self.supervisor = SupervisedController(self._energy, lqr, region.S, c_in, c_out)
        self.reset()

    @classmethod
    def from_model(cls, model, kE=None, kD=1.0, kP=None, kV=None, theta_max=np.pi / 2,
                   safety=2.0, Q=None, R=None, torque_limit=None, c_in=None, c_out=None,
                   n_samples=4000, seed=0):
        """Design the law and the supervisor for ``model``.

        Parameters
        ----------
        kE : float, optional
            Energy gain (1/J² relative to kD). Default: the gain condition's bound
            divided by ``safety``.
        kD : float
            Velocity gain on ẏ (default 1).
        kP, kV : float, optional
            Position and damping gains on y = Sᵀq; default kP = 25 kD, kV = 10 kD
            (ÿ ≈ -(kP y + kV ẏ)/kD near Ẽ = 0: a 5 rad/s, ζ = 1 loop).
        theta_max : float
            rad, half-width of the operating region of absolute angles (default π/2,
            the simulator's default fall limit).
        safety : float
            > 1; factor between the gain condition's bound and the default kE.
        Q, R : array_like, optional
            LQR weights (default the thesis's).
        torque_limit : float or array_like, optional
            N·m; the region of attraction is estimated with the saturated LQR.
        c_in, c_out : float, optional
            Hand-over levels of x'Sx; default 0.5·c and 0.9·c of the estimate c.
        n_samples, seed : int
            Sampling of the region-of-attraction estimate.

        Raises
        ------
        ParameterError
            Gains violating the gain condition on the operating region, non-conservative
            hip elements, or c_in ≥ c_out.
        """
        _check_two_links("energy-lqr", model)
        theta_max = check_range("theta_max", theta_max, 1e-3, np.pi / 2, unit="rad")
        safety = check_range("safety", safety, 1.0 + 1e-9, 1e6)
        kD = check_range("kD", kD, 1e-12, 1e12)
        kP = 25.0 * kD if kP is None else kP
        kV = 10.0 * kD if kV is None else kV
        probe = EnergyShapingLaw(model, kE=0.0, kD=kD, kP=kP, kV=kV)
        a_min, de_max = probe.region_bounds(theta_max)
        bound = kD * a_min / de_max  # kE must stay below this
        if kE is None:
            kE = bound / safety
        law = EnergyShapingLaw(model, kE=kE, kD=kD, kP=kP, kV=kV)
        ratio = float("inf") if law.kE == 0 else kD * a_min / (law.kE * de_max)
        if ratio <= 1.0:
            raise ParameterError(
                f"energy-lqr gains violate the non-singularity condition kD·min λ(SᵀM⁻¹S) > kE·max(E_top - P) "
                f"on |θ| ≤ {theta_max:g} rad: kE = {law.kE:g} must be < {bound:g} for kD = {kD:g} "
                f"(min λ = {a_min:g} 1/(kg·m²), max ΔE = {de_max:g} J)")
        lqr = LQRController.from_model(model, Q=Q, R=R)
        region = LQRRegion.estimate(model, lqr, torque_limit=torque_limit, n_samples=n_samples, seed=seed)
        c_in = 0.5 * region.c if c_in is None else c_in
        c_out = 0.9 * region.c if c_out is None else c_out
        return cls(law, lqr, region, theta_max, ratio, c_in, c_out)

    def _energy(self, t, x):
        xr = coords.absolute_to_relative(np.asarray(x, float))
        return self.law(xr[:2], xr[2:])[0]

    def reset(self):
        self.min_margin = float("inf")
        self.supervisor.reset()

    def update(self, t, x):
        """Hand over at the accepted state (t, x); while the energy law is in charge,
        track its smallest margin on the operating region."""
        self.supervisor.update(t, x)
        if self.supervisor.mode != "lqr" and np.all(np.abs(np.asarray(x[:2])) <= self.theta_max):
            xr = coords.absolute_to_relative(np.asarray(x, float))
            self.min_margin = min(self.min_margin, self.law(xr[:2], xr[2:])[1])

    def __call__(self, t, x):
        return self.supervisor(t, x)
