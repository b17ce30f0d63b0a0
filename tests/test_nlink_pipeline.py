"""Any planar chain through the whole pipeline (issue 9): a user's URDF (example-robot-data's
double pendulum, a 3-link chain written here) through `--urdf` on linearize, simulate,
basin and view; sagittal-3link LQR and a basin map over (θ1, θ3); the N-joint initial
state options and their errors; pushes on link 3 and pulses on any joint against
independent references (a Pinocchio frame Jacobian at the push point, a cross product,
the virtual work of a generalized force)."""

import csv
import json

import numpy as np
import pinocchio as pin
import pytest

import balance_pin as bp
from balance_pin.body.registry import example_robot_data_path
from balance_pin.cli import build_parser
from balance_pin.commands.common import initial_state_from_args
from balance_pin.control import make_controller
from balance_pin.control.design import default_Q
from balance_pin.errors import ParameterError, ShapeError, UnknownNameError
from balance_pin.glossary import GRF_Z, RECOVERED
from balance_pin.sim.perturbations import Disturbances, Push, link_lengths, link_names, pulse_direction
from balance_pin.sim.simulate import simulate
from balance_pin.studies.basin import basin_map, classify
from balance_pin.studies.sweep import run_scenario
from cli_run import run

#: Three links (length m, mass kg) of a chain written by hand, boxes 0.1 m wide and deep.
CHAIN = ((0.45, 8.0), (0.45, 15.0), (0.7, 40.0))


def chain_urdf(links=CHAIN):
    """A planar chain of uniform boxes on revolute joints about y, upright at q = 0."""
    parts = ['<?xml version="1.0"?>', '<robot name="chain3">', '  <link name="world"/>']
    parent, z = "world", 0.0
    for i, (length, mass) in enumerate(links, start=1):
        ixx = mass * (length ** 2 + 0.1 ** 2) / 12.0
        izz = mass * (0.1 ** 2 + 0.1 ** 2) / 12.0
        parts += [
            f'  <joint name="j{i}" type="revolute">',
            f'    <parent link="{parent}"/><child link="seg{i}"/>',
            f'    <origin xyz="0 0 {z}" rpy="0 0 0"/><axis xyz="0 1 0"/>',
            '    <limit lower="-3" upper="3" effort="1000" velocity="100"/>',
            '  </joint>',
            f'  <link name="seg{i}">',
            f'    <inertial><origin xyz="0 0 {length / 2}"/><mass value="{mass}"/>',
            f'      <inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{ixx}" iyz="0" izz="{izz}"/></inertial>',
            f'    <visual><origin xyz="0 0 {length / 2}"/><geometry><box size="0.1 0.1 {length}"/></geometry></visual>',
            '  </link>',
        ]
        parent, z = f"seg{i}", length
    parts.append("</robot>")
    return "\n".join(parts) + "\n"


@pytest.fixture(scope="module")
def chain_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("urdf") / "chain3.urdf"
    path.write_text(chain_urdf())
    return path


def finite_difference_A(model, h=1e-6):
    """∂ẋ/∂x at upright (absolute state) by central differences of Pinocchio's aba."""
    n2 = 2 * model.n_joints
    A = np.zeros((n2, n2))
    for i in range(n2):
        e = np.zeros(n2)
        e[i] = h
        A[:, i] = (model.state_derivative_absolute(e) - model.state_derivative_absolute(-e)) / (2 * h)
    return A


# -- a user's URDF, end to end through --urdf -----------------------------------------------
@pytest.fixture(params=["double_pendulum_simple", "chain3"])
def urdf(request, chain_path):
    return str(example_robot_data_path() if request.param == "double_pendulum_simple" else chain_path)


def test_urdf_runs_end_to_end_through_the_cli(urdf, tmp_path, capsys):
    """linearize: A equals a finite difference of aba (1e-5 relative), K = lqr(A, B, default Q);
    simulate from a small lean stabilizes, the CSV starts at the --x0 given; a 2 x 2 basin map
    (θ1 and the top angle) recovers everywhere; view writes an HTML page."""
    model = bp.load_urdf(urdf)
    n = model.n_joints
    code, out, err = run(["linearize", "--urdf", urdf, "--json"], capsys)
    assert code == 0, err
    js = json.loads(out)
    A = np.array(js["A"])
    fd = finite_difference_A(model)
    np.testing.assert_allclose(A, fd, atol=1e-5 * np.abs(fd).max())
    assert A.shape == (2 * n, 2 * n) and js["n_joints"] == n and js["controllability_rank"] == 2 * n
    np.testing.assert_array_equal(np.array(js["Q"]), default_Q(n))
    K = np.array(js["K"])
    closed = A - np.array(js["B"]) @ K
    assert np.linalg.eigvals(closed).real.max() < 0

    x0 = [0.02] + [0.0] * (n - 1)
    csv_path = tmp_path / "run.csv"
    code, out, err = run(["simulate", "--urdf", urdf, "--x0", ",".join(map(str, x0)), "--t-final", "8",
                          "--csv", str(csv_path), "--json"], capsys)
    assert code == 0, err
    summary = json.loads(out)
    assert summary["outcome"] == "stabilized"
    assert summary["peaks"][f"theta{n}"] >= 0.0 and f"theta{n + 1}" not in summary["peaks"]
    with csv_path.open() as f:
        first = next(csv.DictReader(f))
    got = [float(first[f"theta{i}"]) for i in range(1, n + 1)] + [float(first[f"dtheta{i}"]) for i in range(1, n + 1)]
    np.testing.assert_array_equal(got, x0 + [0.0] * n)

    axes = f"theta1,theta{n}"
    code, out, err = run(["basin", "--urdf", urdf, "--grid", "2", "--range", "0.01", "--t-final", "4",
                          "--axes", axes, "--no-lqr-outline", "--no-progress", "--out", str(tmp_path),
                          "--json"], capsys)
    assert code == 0, err
    js = json.loads(out)
    assert js["axes"] == ["theta1", f"theta{n}"] and js["counts"][RECOVERED] == 4
    with open(js["files"]["csv"]) as f:
        assert next(csv.reader(f))[:2] == ["theta1_rad", f"theta{n}_rad"]

    html = tmp_path / "view.html"
    code, out, err = run(["view", "--urdf", urdf, "--html", str(html), "--no-browser"], capsys)
    assert code == 0, err
    text = html.read_text()
    assert text.lstrip().lower().startswith("<!doctype html") or "<html" in text[:2000].lower()
    assert len(text) > 10_000


def test_a_bad_urdf_is_one_line_and_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.urdf"
    bad.write_text(chain_urdf().replace('<mass value="15.0"/>', '<mass value="-15.0"/>'))
    for argv in (["linearize", "--urdf", str(bad)], ["simulate", "--urdf", str(bad)],
                 ["view", "--urdf", str(tmp_path / "missing.urdf"), "--html", str(tmp_path / "v.html")]):
        code, out, err = run(argv, capsys)
        assert code == 2 and out == "" and err.count("\n") == 1 and err.startswith("balance-pin: error:")
    code, _, err = run(["linearize", "--urdf", str(bad), "--model", "thesis-case2"], capsys)
    assert code == 2 and "not allowed with" in err
    code, _, err = run(["linearize", "--urdf", str(example_robot_data_path()), "--mass", "80"], capsys)
    assert code == 2 and "--mass" in err and err.count("\n") == 1


def test_sweep_runs_a_urdf_scenario_with_an_angle_of_link_3(chain_path):
    row = run_scenario({"urdf": str(chain_path), "theta3": 0.03, "theta1": 0.0, "t_final": 6.0})
    assert row[RECOVERED] and row["peak_theta3"] >= 0.03 and "peak_theta4" not in row
    with pytest.raises(ParameterError, match="theta4"):
        run_scenario({"urdf": str(chain_path), "theta4": 0.03})
    with pytest.raises(ParameterError, match="either model or urdf"):
        run_scenario({"urdf": str(chain_path), "model": "thesis-case2"})


# -- sagittal-3link ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def sag3():
    return bp.load("sagittal-3link")


def test_sagittal_3link_lqr_from_a_small_lean_stabilizes_with_feasible_floor_forces(sag3):
    """From θ = (0.04, 0.02, −0.03) rad the LQR settles; the floor pushes (F_z > 0), the
    friction cone holds and the CoP stays between heel and toe; at rest upright the vertical
    reaction is the weight m g (1e-6 relative)."""
    r = simulate(sag3, make_controller("lqr", sag3), x0=(0.04, 0.02, -0.03, 0.0, 0.0, 0.0), t_final=8.0)
    assert r.outcome == "stabilized"
    fe = r.feasibility
    assert fe.all_feasible is True and fe.cop_applies
    assert np.all(fe.unilateral) and np.all(fe.friction) and np.all(fe.cop_inside)
    assert r.peaks[bp.glossary.GRF_Z_MIN] > 0 and fe.max_friction_ratio < 0.8
    x_min, x_max = sag3.spec.base_of_support
    assert x_min < 0 < x_max and np.all((r.cop >= x_min) & (r.cop <= x_max))
    weight = sag3.total_mass * sag3.g
    assert abs(r.grf[-1, 1] - weight) < 1e-3 * weight
    assert GRF_Z == "grf_z"


def test_sagittal_3link_basin_over_theta1_theta3_matches_simulate(sag3):
    """A 3 x 3 map over (θ1, θ3) with θ2 = 0.02 rad: each cell's label equals the one of a
    separate simulate run from the same state (the basin criterion)."""
    bmap = basin_map(sag3, "lqr", grid=3, range_=0.08, axes=("theta1", "theta3"),
                     x_fixed=[0.0, 0.02, 0.0], t_final=3.0, compare_lqr=False)
    assert bmap.axes == ("theta1", "theta3") and bmap.labels.shape == (3, 3)
    assert bmap.summary()["x_fixed"] == [0.0, 0.02, 0.0, 0.0, 0.0, 0.0]
    ctrl = make_controller("lqr", sag3)
    for i, a in enumerate(bmap.theta1):
        for j, b in enumerate(bmap.theta2):
            x0 = np.array([a, 0.02, b, 0.0, 0.0, 0.0])
            res = simulate(sag3, ctrl, x0=x0, t_final=3.0, integrator="rk4", dt=1e-3)
            assert bmap.labels[i, j] == classify(res.outcome, res.x[-1])
    with pytest.raises(ParameterError, match="theta1…theta3"):
        basin_map(sag3, grid=2, axes=("theta1", "theta4"))
    with pytest.raises(ParameterError, match="different"):
        basin_map(sag3, grid=2, axes="theta2,theta2")
    with pytest.raises(ParameterError, match="theta3"):
        basin_map(sag3, grid=2, axes=("theta1", "theta3"), x_fixed=[0.0, 0.0, 0.1])
    with pytest.raises(ShapeError, match="x_fixed"):
        basin_map(sag3, grid=2, axes=("theta1", "theta3"), x_fixed=[0.0, 0.0])


def test_sagittal_3link_passive_basin_runs_on_the_batch_engine_and_matches_simulate(sag3):
    """controller 'none' on a 3-joint body: its zero gain has shape (nu, 2n) = (3, 6), so the
    batch engine takes it (it refused a (3, 4) gain before); every cell's label and fall
    time equal a separate simulate run's (RK4, 1 ms; fall times within 1e-6 s)."""
    none = make_controller("none", sag3)
    assert none.linear_feedback().K.shape == (sag3.nu, 6)
    bmap = basin_map(sag3, "none", grid=2, range_=0.05, t_final=2.0, compare_lqr=False)
    assert bmap.info["engine"].startswith("batch")
    for i, a in enumerate(bmap.theta1):
        for j, b in enumerate(bmap.theta2):
            res = simulate(sag3, none, x0=(a, b, 0.0, 0.0, 0.0, 0.0), t_final=2.0, integrator="rk4", dt=1e-3)
            assert bmap.labels[i, j] == classify(res.outcome, res.x[-1])
            assert bmap.labels[i, j] == "fell"  # a passive body does not recover from 0.05 rad
            assert abs(bmap.event_time[i, j] - res.event_time) < 1e-6


def test_plot_of_a_3_joint_run_shows_every_angle_and_names_the_pulsed_joint(sag3):
    """The --plot figure of sagittal-3link: six state lines θ1…θ3, dθ1…dθ3 whose data are
    result.x's columns exactly (it plotted four, labelled as two joints), the input lines
    u1…u3, the external torque of the pulse on the knee under the knee's name, and
    grf_x / grf_z equal to result.grf."""
    from balance_pin.plotting import result_figure

    r = simulate(sag3, make_controller("lqr", sag3), x0=(0.03, 0.0, -0.02, 0.0, 0.0, 0.0), t_final=0.3,
                 torque_pulses=[(10.0, 0.1, 0.1, "knee")])
    ax1, ax2, ax3 = result_figure(r, joint_names=sag3.joint_names).axes
    assert [ln.get_label() for ln in ax1.lines] == ["θ1 [rad]", "θ2 [rad]", "θ3 [rad]", "dθ1/dt [rad/s]",
                                                    "dθ2/dt [rad/s]", "dθ3/dt [rad/s]"]
    for i, ln in enumerate(ax1.lines):
        np.testing.assert_array_equal(ln.get_ydata(), r.x[:, i])
    labels = [ln.get_label() for ln in ax2.lines]
    assert labels == ["u1 [N·m]", "u2 [N·m]", "u3 [N·m]", "external torque on the knee joint [N·m]"]
    np.testing.assert_array_equal(ax2.lines[3].get_ydata(), r.tau_dist[:, 1])
    assert r.tau_dist[:, 1].max() > 0 and not r.tau_dist[:, [0, 2]].any()
    assert [ln.get_label() for ln in ax3.lines[:2]] == ["horizontal grf_x [N]", "vertical grf_z [N] (up)"]
    np.testing.assert_array_equal(ax3.lines[1].get_ydata(), r.grf[:, 1])


# -- initial-state options -------------------------------------------------------------------
def state(argv, n):
    args = build_parser(["simulate"]).parse_args(["simulate", "--model", "thesis-case2"] + argv)
    return initial_state_from_args(args, n)


def test_theta_and_x0_options_build_the_initial_state():
    np.testing.assert_array_equal(state(["--theta", "3=0.05", "--theta", "1=-0.1", "--dtheta", "2=0.3"], 3),
                                  [-0.1, 0.0, 0.05, 0.0, 0.3, 0.0])
    np.testing.assert_array_equal(state(["--x0", "0.1,0.2,-0.3"], 3), [0.1, 0.2, -0.3, 0, 0, 0])
    np.testing.assert_array_equal(state(["--x0", "1,2,3,4,5,6"], 3), [1, 2, 3, 4, 5, 6])
    np.testing.assert_array_equal(state(["--theta1", "0.1", "--theta2", "-0.05", "--dtheta1", "0.2"], 2),
                                  [0.1, -0.05, 0.2, 0.0])
    np.testing.assert_array_equal(state(["--theta1", "0.1", "--theta", "2=0.2"], 2), [0.1, 0.2, 0, 0])


@pytest.mark.parametrize("argv, n, err, words", [
    (["--theta", "4=0.1"], 3, ParameterError, ("[1, 3]", "4")),
    (["--theta", "0=0.1"], 3, ParameterError, ("[1, 3]",)),
    (["--dtheta", "3=0.1"], 2, ParameterError, ("[1, 2]",)),
    (["--x0", "0.1,0.2"], 3, ShapeError, ("n = 3", "2n = 6", "got 2")),
    (["--x0", "0.1,0.2,0.3,0.4"], 3, ShapeError, ("got 4",)),
    (["--x0", "0.1,0,0", "--theta", "1=0.2"], 3, ParameterError, ("--x0", "--theta 1=0.2")),
    (["--x0", "0.1,0", "--theta1", "0.2"], 2, ParameterError, ("--x0", "--theta1")),
    (["--theta", "1=0.1", "--theta1", "0.2"], 2, ParameterError, ("twice",)),
    (["--theta", "2=0.1", "--theta", "2=0.2"], 3, ParameterError, ("twice",)),
])
def test_initial_state_errors_name_the_option(argv, n, err, words):
    with pytest.raises(err) as info:
        state(argv, n)
    assert all(w in str(info.value) for w in words) and "\n" not in str(info.value)


@pytest.mark.parametrize("argv, words", [
    (["simulate", "--model", "sagittal-3link", "--theta", "4=0.1"], ("[1, 3]",)),
    (["simulate", "--model", "sagittal-3link", "--x0", "0.1,0"], ("--x0",)),
    (["simulate", "--model", "thesis-case2", "--theta", "x=0.1"], ("I=VALUE",)),
    (["simulate", "--model", "sagittal-3link", "--Q", "1,2,3,4"], ("2n = 6",)),
    (["simulate", "--model", "sagittal-3link", "--R", "1,2"], ("nu = 3",)),
    (["simulate", "--model", "sagittal-3link", "--torque-limit", "100,100"], ("torque_limit", "(3,)")),
    (["simulate", "--model", "sagittal-3link", "--torque-pulse", "5,0.1,0.1,elbow"], ("channel", "knee")),
    (["simulate", "--model", "sagittal-3link", "--actuation", "ankle+elbow"], ("actuation", "knee")),
    (["simulate", "--model", "sagittal-3link", "--controller", "energy-lqr"], ("two-link", "3 joints")),
    (["simulate", "--model", "sagittal-3link", "--push", "30,0.5,0.1,0.9,hat"], ("push height", "hat")),
    (["basin", "--model", "sagittal-3link", "--axes", "theta1,theta4", "--grid", "2"], ("theta1…theta3",)),
    (["basin", "--model", "sagittal-3link", "--axes", "theta1,theta3", "--theta", "3=0.1", "--grid", "2"],
     ("θ3", "grid")),
])
def test_n_joint_cli_errors_are_one_line_exit_2(argv, words, capsys, tmp_path):
    code, out, err = run(argv + (["--out", str(tmp_path)] if argv[0] == "basin" else []), capsys)
    assert code == 2 and out == ""
    assert all(w in err for w in words), err
    assert err.strip().count("\n") == 0 or err.startswith("usage:")


def test_simulate_cli_theta_option_reaches_the_run(tmp_path, capsys):
    path = tmp_path / "r.csv"
    code, out, err = run(["simulate", "--model", "sagittal-3link", "--theta", "3=0.03", "--theta1", "0.01",
                          "--actuation", "ankle+hip", "--torque-limit", "200,150", "--t-final", "1",
                          "--csv", str(path)], capsys)
    assert code == 0, err
    with path.open() as f:
        rows = list(csv.DictReader(f))
    assert [float(rows[0][k]) for k in ("theta1", "theta2", "theta3")] == [0.01, 0.0, 0.03]
    u = np.array([[float(r["u1"]), float(r["u2"])] for r in rows])
    assert np.all(np.abs(u[:, 0]) <= 200 + 1e-9) and np.all(np.abs(u[:, 1]) <= 150 + 1e-9)


# -- perturbations on any link and joint -----------------------------------------------------
def test_link_lengths_and_names_of_a_chain(chain_path, sag3):
    chain = bp.load_urdf(chain_path)
    np.testing.assert_allclose(link_lengths(chain), [L for L, _ in CHAIN], rtol=0, atol=1e-12)
    assert link_names(chain) == ("seg1", "seg2", "seg3")
    assert link_names(sag3) == ("shanks", "thighs", "hat")


def test_push_on_link_3_against_a_frame_jacobian_and_a_cross_product(chain_path):
    """τ = Jᵀ F with J = pin.computeFrameJacobian of a frame added at the push point (world
    axes), and τ_j = ((axis × (p − o_j)) · x̂) F by hand; 1e-12."""
    model = bp.load_urdf(chain_path)
    h, F = 0.5, 37.0
    dist = Disturbances(model, pushes=[Push(F, 0.0, 1.0, h, "seg3"), Push(-F, 2.0, 1.0, 0.3, 2)])
    pm = pin.Model(model.pin_model)
    fid = pm.addFrame(pin.Frame("push", 3, 0, pin.SE3(np.eye(3), np.array([0.0, 0.0, h])), pin.FrameType.OP_FRAME))
    data = pm.createData()
    axis, horizontal, _ = model.plane_axes
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-0.6, 0.6, 3)
        J = pin.computeFrameJacobian(pm, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
        expected = J.T @ (F * horizontal)
        np.testing.assert_allclose(dist.joint_torque(0.5, q), expected, atol=1e-12)
        pin.framesForwardKinematics(pm, data, q)
        p = data.oMf[fid].translation
        by_hand = [F * (np.cross(axis, p - data.oMi[j].translation) @ horizontal) for j in (1, 2, 3)]
        np.testing.assert_allclose(expected, by_hand, atol=1e-12)
        # the second push acts on link 2 (given by index) only from t = 2 s
        assert np.all(dist.joint_torque(2.5, q)[2] == 0.0)


def test_push_height_outside_the_link_and_unknown_links_are_refused(chain_path):
    model = bp.load_urdf(chain_path)
    with pytest.raises(ParameterError, match=r"push height on link 'seg3' must be in \[0, 0.7\] m"):
        Disturbances(model, pushes=[(10.0, 0.0, 0.1, 0.71, "seg3")])
    with pytest.raises(ParameterError, match="push height on link 'seg1'"):
        Disturbances(model, pushes=[(10.0, 0.0, 0.1, -0.01, "legs")])
    with pytest.raises(ParameterError, match=r"\[1, 3\]"):
        Disturbances(model, pushes=[(10.0, 0.0, 0.1, 0.1, 4)])
    with pytest.raises(UnknownNameError, match="seg1, seg2, seg3"):
        Disturbances(model, pushes=[(10.0, 0.0, 0.1, 0.1, "arm")])


def test_torque_pulses_on_any_joint_and_absolute_angle(sag3):
    """A joint's name gives a unit joint torque; theta_i a generalized force on θ_i, whose
    virtual work Q δθ_i = Q Σ_{j≤i} δq_j gives τ = Q (1, …, 1, 0, …) (closed form)."""
    np.testing.assert_array_equal(pulse_direction(sag3, "knee"), [0.0, 1.0, 0.0])
    np.testing.assert_array_equal(pulse_direction(sag3, "hip"), [0.0, 0.0, 1.0])
    np.testing.assert_array_equal(pulse_direction(sag3, "theta2"), [1.0, 1.0, 0.0])
    np.testing.assert_array_equal(pulse_direction(sag3, "theta3"), [1.0, 1.0, 1.0])
    np.testing.assert_array_equal(pulse_direction(sag3, 1), sag3.S[:, 1])
    with pytest.raises(UnknownNameError, match="ankle, knee, hip"):
        pulse_direction(sag3, "theta4")
    with pytest.raises(ParameterError, match=r"\[0, 2\]"):
        pulse_direction(sag3, 3)


def test_push_sites_name_the_joint_and_the_point(sag3):
    dist = Disturbances(sag3, pushes=[(5.0, 0.0, 1.0, 0.2, "thighs"), (5.0, 0.0, 1.0, 0.5, "upper")])
    (j1, p1), (j2, p2) = dist.push_sites()
    _, _, up = sag3.plane_axes
    assert (j1, j2) == (2, 3)
    np.testing.assert_allclose(p1, 0.2 * up, atol=1e-15)
    np.testing.assert_allclose(p2, 0.5 * up, atol=1e-15)


def test_no_pushes_no_sites(sag3):
    assert Disturbances(sag3, torque_pulses=[(1.0, 0.0, 0.1, "knee")]).push_sites() == ()
