"""Double-exponential passive joint moments (Riener & Edrich 1999 form, shifted to vanish at
upright): derivative against finite differences, energy conservation in a passive run,
the linearization against the equivalent linear spring, validation."""

import numpy as np
import pytest

import balance_pin as bp
from balance_pin.dynamics.linearize import linearize
from balance_pin.errors import ParameterError, ShapeError, UnknownNameError
from balance_pin.sim.simulate import simulate

COEF = [(2.0, 5.0, 3.0, 4.0), (1.0, 6.0, 1.5, 5.0)]  # N·m, 1/rad, N·m, 1/rad (test values)


@pytest.fixture(scope="module")
def model():
    return bp.load("subject-prisms", actuation="ankle+hip", joint_exponential=COEF)


def test_torque_closed_form_and_derivative_against_finite_differences(model):
    rng = np.random.default_rng(3)
    h = 1e-6
    for _ in range(10):
        q, v = rng.uniform(-0.4, 0.4, 2), rng.uniform(-2, 2, 2)
        ref = [-k1 * (np.exp(k2 * qj) - 1) + k3 * (np.exp(-k4 * qj) - 1) for (k1, k2, k3, k4), qj in zip(COEF, q)]
        np.testing.assert_allclose(model.spring_torque(q, v), ref, rtol=1e-14, atol=1e-14)
        dq, dv = model.spring_jacobian(q, v)
        fd = np.column_stack([(model.spring_torque(q + h * e, v) - model.spring_torque(q - h * e, v)) / (2 * h)
                              for e in np.eye(2)])
        np.testing.assert_allclose(dq, fd, rtol=1e-8, atol=1e-8)
        np.testing.assert_array_equal(dv, np.zeros((2, 2)))
    assert np.all(model.spring_torque(np.zeros(2), np.zeros(2)) == 0.0)  # upright stays an equilibrium


def test_elastic_energy_is_the_potential_of_the_moment(model):
    # −dE/dq = τ: the potential energy's finite difference minus gravity's (pin) is the spring torque
    plain = bp.load("subject-prisms", actuation="ankle+hip")
    q = np.array([0.3, -0.2])
    h = 1e-6
    for j in range(2):
        e = np.eye(2)[j] * h
        d = ((model.potential_energy(q + e) - plain.potential_energy(q + e))
             - (model.potential_energy(q - e) - plain.potential_energy(q - e))) / (2 * h)
        assert -d == pytest.approx(model.spring_torque(q, np.zeros(2))[j], rel=1e-7)


@pytest.mark.parametrize("integrator", ["adaptive", "rk4"])
def test_energy_conserved_in_a_passive_run(model, integrator):
    r = simulate(model, None, x0=(0.05, -0.1, 0.0, 0.5), t_final=1.5, integrator=integrator,
                 **({'dt': 1e-4} if integrator == 'rk4' else {}),  # adaptive: its own steps
                 fall_limit=None)
    E = np.array([model.kinetic_energy(q, v) + model.potential_energy(q) for q, v in zip(r.q, r.v)])
    elastic = E - np.array([bp.load("subject-prisms").potential_energy(q) + model.kinetic_energy(q, v)
                            for q, v in zip(r.q, r.v)])
    assert np.abs(elastic).max() > 0.05  # the exponential springs store real energy in this run
    assert np.abs(E - E[0]).max() < 1e-6 * max(1.0, np.abs(E).max())


def test_linearization_takes_the_derivative_at_upright(model):
    k0 = [k1 * k2 + k3 * k4 for k1, k2, k3, k4 in COEF]  # stiffness at q = 0, N·m/rad
    lin = bp.load("subject-prisms", actuation="ankle+hip", joint_stiffness=k0)
    a, b = linearize(model), linearize(lin)
    np.testing.assert_allclose(a.A, b.A, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(a.B, b.B, rtol=1e-12)


def test_validation_and_round_trip(model):
    again = bp.load(model.name, **model.options())
    assert again.spec == model.spec
    with pytest.raises(ShapeError, match="joint_exponential"):
        bp.load("subject-prisms", joint_exponential=[(1.0, 2.0, 3.0, 4.0)])
    with pytest.raises(ParameterError, match="k2"):
        bp.load("subject-prisms", joint_exponential=[(1.0, -2.0, 3.0, 4.0), None])


# -- the cited coefficients (balance_pin.body.anthropometry.passive_moment) ---------------------------------
# The references below are typed from the sources, independently of the library's tables:
# Riener & Edrich (1999) in the paper's units (degrees, N·m, one leg), reconstructed from the
# implementation read (gurchiek/nms-dyn, which works in radians with dorsiflexion positive), and
# Anderson & Pandy (1999) as PredSim evaluates it (radians, N·m, one leg).
DEG = 180.0 / np.pi


def riener_ankle(phi_a, phi_k):
    """M_A (N·m, + plantarflexing), φ in degrees (+ plantarflexion, + knee flexion)."""
    return np.exp(2.1016 - 0.0843 * phi_a - 0.0176 * phi_k) - np.exp(-7.9763 + 0.1949 * phi_a + 0.0008 * phi_k) - 1.792


def riener_hip(phi_k, phi_h):
    """M_H (N·m, + flexing), φ in degrees (+ flexion)."""
    return np.exp(1.4655 - 0.0034 * phi_k - 0.0750 * phi_h) - np.exp(1.3403 - 0.0226 * phi_k + 0.0305 * phi_h) + 8.072


def nms_dyn_ankle(ankle_rad, knee_rad):
    """The implementation read, verbatim in form: dorsiflexion moment, angles in rad (+ dorsiflexion)."""
    return (np.exp(-7.9763 - 0.1949 * ankle_rad * DEG + 0.0008 * knee_rad * DEG)
            - np.exp(2.1016 + 0.0843 * ankle_rad * DEG - 0.0176 * knee_rad * DEG) + 1.792)


def anderson_pandy(q, K, theta):
    """PredSim's limit torque: K1 e^{K2 (q − θ2)} + K3 e^{K4 (q − θ1)}, rad → N·m."""
    return K[0] * np.exp(K[1] * (q - theta[1])) + K[2] * np.exp(K[3] * (q - theta[0]))


@pytest.fixture(scope="module")
def sagittal():
    return bp.load("sagittal-2link", ankle_spring="exponential", hip_spring="exponential")


def test_cited_sagittal_moments_against_the_papers_formula_in_degrees(sagittal):
    # model joints: ankle q_a (+ dorsiflexion: φ_A = −q_a in degrees, τ = −M_A), hip q_h (+ flexion, τ = +M_H);
    # knee straight (φ_K = 0); both legs; shifted by the upright moment. Tolerance 1e-12 relative.
    for qa, qh in [(-0.2, -0.3), (-0.05, 0.1), (0.1, 0.25), (0.3, 0.5)]:
        tau = sagittal.spring_torque(np.array([qa, qh]), np.zeros(2))
        ref_a = -2 * (riener_ankle(-qa * DEG, 0.0) - riener_ankle(0.0, 0.0))
        ref_h = 2 * (riener_hip(0.0, qh * DEG) - riener_hip(0.0, 0.0))
        assert tau[0] == pytest.approx(ref_a, rel=1e-12, abs=1e-12)
        assert tau[1] == pytest.approx(ref_h, rel=1e-12, abs=1e-12)
        # and against the implementation read, in its own radians and signs
        assert tau[0] == pytest.approx(2 * (nms_dyn_ankle(qa, 0.0) - nms_dyn_ankle(0.0, 0.0)), rel=1e-12)
    # the shifts (N·m, both legs) the model removes so that upright stays an equilibrium
    pm = sagittal.passive_moments
    assert pm["ankle"].shift == pytest.approx(-2 * riener_ankle(0, 0), rel=1e-14)  # -12.774 N·m
    assert pm["hip"].shift == pytest.approx(2 * riener_hip(0, 0), rel=1e-14)  # +17.163 N·m
    assert round(pm["ankle"].shift, 3) == -12.774 and round(pm["hip"].shift, 3) == 17.163
    assert np.all(sagittal.spring_torque(np.zeros(2), np.zeros(2)) == 0.0)


def test_cited_frontal_limit_torques_against_anderson_pandy_in_radians():
    m = bp.load("subject-prisms", actuation="ankle+hip", ankle_spring="exponential", hip_spring="exponential")
    sub = ((-60.21, 16.32, 60.21, -16.32), (-0.65, 0.65))
    add = ((-0.03, 14.94, 0.03, -14.94), (-0.5, 0.5))
    for q in [(-0.6, -0.45), (-0.2, 0.1), (0.3, 0.4), (0.62, 0.55)]:
        tau = m.spring_torque(np.array(q), np.zeros(2))
        assert tau[0] == pytest.approx(2 * anderson_pandy(q[0], *sub), rel=1e-12)  # shift 0: odd-symmetric
        assert tau[1] == pytest.approx(2 * anderson_pandy(q[1], *add), rel=1e-12)
    assert m.passive_moments["ankle"].shift == 0.0 and m.passive_moments["hip"].shift == 0.0


def test_cited_sagittal_knee_against_anderson_pandy_in_radians():
    # the model's knee angle θ_thigh − θ_shank is + for hyperextension, the sense of OpenSim's knee_angle
    m = bp.load("sagittal-3link", knee_spring="exponential")
    knee = ((-6.09, 33.94, 11.03, -11.33), (-2.4, 0.13))
    ref0 = 2 * anderson_pandy(0.0, *knee)  # the upright moment the model removes, N·m (both legs)
    assert m.passive_moments["knee"].shift == pytest.approx(ref0, rel=1e-12) and round(ref0, 4) == -0.1477
    for qk in (-1.5, -0.5, 0.05, 0.12, 0.2):
        tau = m.spring_torque(np.array([0.0, qk, 0.0]), np.zeros(3))
        assert tau[1] == pytest.approx(2 * anderson_pandy(qk, *knee) - ref0, rel=1e-12, abs=1e-12)
        assert tau[0] == 0.0 and tau[2] == 0.0
    assert m.spring_torque(np.array([0.0, 0.2, 0.0]), np.zeros(3))[1] < -10.0  # N·m: the hyperextension stop
    with pytest.raises(ParameterError, match="joint named 'knee'"):
        bp.load("sagittal-2link", knee_spring="exponential")


@pytest.mark.parametrize("name", ["sagittal-2link", "sagittal-3link", "frontal-2link"])
def test_cited_torque_derivative_against_finite_differences(name):
    knee = "exponential" if name == "sagittal-3link" else "linear"
    m = bp.load(name, ankle_spring="exponential", hip_spring="exponential", knee_spring=knee, hip_stiffness=3.0,
                hip_damping=0.5)
    n, h = m.n_joints, 1e-6
    rng = np.random.default_rng(7)
    for _ in range(5):
        q, v = rng.uniform(-0.4, 0.4, n), rng.uniform(-1, 1, n)
        dq, dv = m.spring_jacobian(q, v)
        fq = np.column_stack([(m.spring_torque(q + h * e, v) - m.spring_torque(q - h * e, v)) / (2 * h) for e in np.eye(n)])
        fv = np.column_stack([(m.spring_torque(q, v + h * e) - m.spring_torque(q, v - h * e)) / (2 * h) for e in np.eye(n)])
        np.testing.assert_allclose(dq, fq, rtol=1e-7, atol=1e-7)
        np.testing.assert_allclose(dv, fv, rtol=1e-7, atol=1e-7)


@pytest.mark.parametrize("integrator", ["adaptive", "rk4"])
def test_energy_conserved_in_a_passive_run_with_the_cited_springs(sagittal, integrator):
    r = simulate(sagittal, None, x0=(0.04, -0.06, 0.0, 0.3), t_final=1.0, integrator=integrator,
                 **({'dt': 1e-4} if integrator == 'rk4' else {}),  # adaptive: its own steps
                 fall_limit=None)
    plain = bp.load("sagittal-2link")
    E = np.array([sagittal.kinetic_energy(q, v) + sagittal.potential_energy(q) for q, v in zip(r.q, r.v)])
    elastic = np.array([sagittal.potential_energy(q) - plain.potential_energy(q) for q in r.q])
    assert np.abs(elastic).max() > 0.05  # J: the cited springs store real energy in this run
    assert np.abs(E - E[0]).max() < 1e-6 * max(1.0, np.abs(E).max())


def test_linearization_takes_the_cited_stiffness_at_upright(sagittal):
    pm = sagittal.passive_moments
    k = [pm["ankle"].stiffness, pm["hip"].stiffness]  # N·m/rad, = −dτ/dq at 0
    # closed form of the stiffness from the paper's exponents (1/deg → 1/rad, both legs)
    assert k[0] == pytest.approx(2 * DEG * (0.0843 * np.exp(2.1016) + 0.1949 * np.exp(-7.9763)), rel=1e-12)
    assert k[1] == pytest.approx(2 * DEG * (0.0750 * np.exp(1.4655) + 0.0305 * np.exp(1.3403)), rel=1e-12)
    lin = bp.load("sagittal-2link", joint_stiffness=k)
    np.testing.assert_allclose(linearize(sagittal).A, linearize(lin).A, rtol=1e-10, atol=1e-10)
    assert not np.allclose(linearize(sagittal).A, linearize(bp.load("sagittal-2link")).A, rtol=1e-3)


def test_spring_forms_round_trip_and_provenance(sagittal):
    opts = sagittal.options()
    assert opts["ankle_spring"] == "exponential" and opts["hip_spring"] == "exponential"
    assert bp.load("sagittal-2link", **opts).spec == sagittal.spec
    r = simulate(sagittal, None, x0=(0.01, 0, 0, 0), t_final=0.05)
    assert r.summary()["options"]["model_options"]["ankle_spring"] == "exponential"
    # linear stays the default and is not written
    assert "ankle_spring" not in bp.load("sagittal-2link").options()


def test_spring_form_errors():
    with pytest.raises(ParameterError, match="both joint_exponential"):
        bp.load("sagittal-2link", ankle_spring="exponential", joint_exponential=[(1, 2, 3, 4), None])
    with pytest.raises(ParameterError, match="plane"):
        bp.load("double-pendulum", ankle_spring="exponential")
    with pytest.raises(UnknownNameError, match="ankle_spring must be one of 'linear', 'exponential', got 'cubic'"):
        bp.load("sagittal-2link", ankle_spring="cubic")


def test_the_conventions_table_is_the_library_table():
    # docs/conventions.md prints the cited coefficients; they must be the ones the model uses (6 digits)
    from pathlib import Path

    from balance_pin.body.anthropometry import passive_moment
    text = (Path(__file__).parents[1] / "docs" / "conventions.md").read_text()
    rows = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 8 and cells[0] in ("sagittal ankle", "sagittal knee", "sagittal hip", "frontal ankle",
                                            "frontal hip"):
            rows[cells[0]] = [float(c.replace("−", "-")) for c in cells[2:]]
    assert len(rows) == 5
    for key, vals in rows.items():
        p = passive_moment(*key.split())
        np.testing.assert_allclose(vals[:4], p.coefficients, rtol=5e-6)
        assert vals[4] == pytest.approx(p.shift, abs=5e-3) and vals[5] == pytest.approx(p.stiffness, rel=5e-4)
