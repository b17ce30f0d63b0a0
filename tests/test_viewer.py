"""Viewer: scene geometry, the exported page's animation, the server lifecycle, the CLI.

References: closed forms of the scene geometry (foot sizes from Drillis & Contini's
fractions, the arrow tip = CoP + scale · F), Pinocchio's own geometry placements for
every keyframe of the body (the thesis body and a 3-link chain written in
tests/planar_chain.py), the meshcat page decoded as meshcat's JavaScript does, and the
server's listening sockets as the operating system reports them.
"""

import os
import re
import signal
import socket
import subprocess
import sys
import textwrap
import types
from pathlib import Path

import numpy as np
import pinocchio as pin
import psutil
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import balance_pin as bp
from balance_pin.cli import main
from balance_pin.errors import BalancePinError, ParameterError, ShapeError, UnknownNameError
from balance_pin.viewer import SceneLayout, Viewer, check_page_path, overlay_poses, play, to_html
from balance_pin.viewer.scene import FOOT_BREADTH_FRACTION, FOOT_LENGTH_FRACTION, grf_rotation
from meshcat_page import assert_servers_stopped, page_animation, page_commands, tagged_meshcat_servers
from planar_chain import LENGTHS, MASSES, ChainModel, relative, sway

N_ANIMATED_NODES = 12  # 7 body visuals + com + cop + grf arrow (frame, shaft, head)


@pytest.fixture(scope="module")
def model():
    return bp.load("thesis-case2")


def fake_result(model, t_final=1.0, dt=0.01):
    """A result-like object with known arrays: a decaying sway, forces not equal to the weight."""
    t = np.arange(0.0, t_final + dt / 2, dt)
    th1 = 0.1 * np.exp(-t) * np.cos(3 * t)
    th2 = -0.05 * np.exp(-t)
    q = np.stack([th1, th2 - th1], axis=1)
    x = np.stack([th1, th2, np.gradient(th1, t), np.gradient(th2, t)], axis=1)  # absolute state
    com = np.array([model.center_of_mass(qi) for qi in q])
    grf = np.stack([40 * np.sin(2 * t), model.total_mass * model.g + 25 * np.cos(t)], axis=1)
    cop = 0.05 * np.sin(2 * t)
    return types.SimpleNamespace(t=t, x=x, q=q, com=com, grf=grf, cop=cop, outcome="stabilized")


def geometry_placements(model, q):
    g = pin.buildGeomFromUrdfString(model.pin_model, model.urdf, pin.GeometryType.VISUAL)
    d, gd = model.pin_model.createData(), g.createData()
    pin.forwardKinematics(model.pin_model, d, np.asarray(q, float))
    pin.updateGeometryPlacements(model.pin_model, d, g, gd)
    return {o.name: M.copy() for o, M in zip(g.geometryObjects, gd.oMg)}


# -- scene geometry (no server) ----------------------------------------------------------

def test_layout_from_description(model):
    """Top of the head = l1 + torso + head lengths; feet by Drillis & Contini's fractions."""
    L = SceneLayout.from_model(model)
    v = model.description.visual
    height = model.description.l1 + v["torso_length"] + v["head_length"]
    assert L.body_height == pytest.approx(height, abs=1e-12)
    breadth = FOOT_BREADTH_FRACTION * height
    # two feet of breadth 0.055 H centred stance_width apart, 0.152 H long (along y)
    np.testing.assert_allclose(L.feet, [(-v["stance_width"] / 2 - breadth / 2, -v["stance_width"] / 2 + breadth / 2),
                                        (v["stance_width"] / 2 - breadth / 2, v["stance_width"] / 2 + breadth / 2)],
                               atol=1e-12)
    assert L.foot_depth == pytest.approx(FOOT_LENGTH_FRACTION * height, abs=1e-12)
    x0, x1 = L.base_of_support
    assert x1 == -x0 == pytest.approx(v["stance_width"] / 2 + breadth / 2, abs=1e-12)
    # overlays are drawn in front of the body's front faces (depth/2) and of the feet
    assert L.overlay_y < -v["depth"] / 2
    assert L.weight == pytest.approx(70.0 * 9.81, rel=1e-3)
    # default arrow: 0.4 body heights for the weight
    assert L.weight * L.force_scale == pytest.approx(0.4 * height, abs=1e-12)


def test_layout_of_a_model_without_description():
    """example-robot-data's double pendulum: layout from its visuals alone (0.3 m tall)."""
    m = bp.load("double-pendulum")
    L = SceneLayout.from_model(m)
    assert L.body_height == pytest.approx(0.3, abs=1e-9)  # link2 box top: 0.2 + 0.1
    (a0, a1), (b0, b1) = L.feet
    assert a1 < b0 and a0 == pytest.approx(-b1) and L.overlay_y < 0


def test_layout_rejects_bad_force_scale(model):
    with pytest.raises(ParameterError, match="force_scale"):
        SceneLayout.from_model(model, force_scale=-1.0)


@settings(max_examples=60, deadline=None)
@given(fx=st.floats(-2000, 2000), fz=st.floats(-2000, 2000), cop=st.floats(-1, 1))
def test_grf_arrow_points_along_the_force(model, fx, fz, cop):
    """Tip of the shaft = (CoP + s Fx, y, s Fz); the frame is a proper rotation."""
    L = SceneLayout.from_model(model)
    R = grf_rotation((fx, fz))
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
    poses = overlay_poses(L, (0.1, 0.9), (fx, fz), cop)
    tip = poses["grf"] @ poses["grf_shaft"] @ np.array([0.0, 0.5, 0.0, 1.0])  # unit cylinder's top
    if np.hypot(fx, fz) * L.force_scale > 1e-6:
        np.testing.assert_allclose(tip[:3], [cop + L.force_scale * fx, L.overlay_y, L.force_scale * fz],
                                   atol=1e-9)
    base = poses["grf"] @ poses["grf_shaft"] @ np.array([0.0, -0.5, 0.0, 1.0])
    np.testing.assert_allclose(base[:3], [cop, L.overlay_y, 0.0], atol=1e-9)
    np.testing.assert_allclose(poses["com"][:3, 3], [0.1, L.overlay_y, 0.9])
    np.testing.assert_allclose(poses["cop"][:3, 3], [cop, L.overlay_y, 0.0])


def test_weight_arrow_is_vertical(model):
    """Standing still: the arrow's local +y (meshcat's cylinder axis) is turned onto +z,
    a quarter turn about x."""
    L = SceneLayout.from_model(model)
    quarter_turn_x = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
    np.testing.assert_array_equal(grf_rotation((0.0, L.weight)) + 0.0, quarter_turn_x)
    np.testing.assert_array_equal(grf_rotation((0.0, 0.0)) + 0.0, quarter_turn_x)  # no force: up


def test_overlay_shapes_checked(model):
    with pytest.raises(ShapeError, match=r"\(2,\)"):
        overlay_poses(SceneLayout.from_model(model), (0.1, 0.2, 0.3), (0.0, 1.0), 0.0)


# -- the exported page -----------------------------------------------------------------------

def test_html_animation_matches_pinocchio(model, tmp_path):
    """One keyframe per sample, at t·fps; every body node where Pinocchio places it; the arrow
    and the COM where the result says."""
    r = fake_result(model, t_final=0.5)
    r.cop[20] = np.nan  # undefined centre of pressure (no upward floor reaction)
    r.cop[21] = 69.5  # far beyond the floor (vertical reaction near zero)
    path = to_html(r, model, tmp_path / "run.html")
    page = path.read_text()
    anim, options = page_animation(page)
    assert options["play"] is True
    assert len(anim) == N_ANIMATED_NODES
    n = len(r.t)
    for node, clip in anim.items():
        fps = clip.fps
        assert fps == pytest.approx(100.0, rel=1e-9)
        for name, (times, values) in clip.tracks.items():
            assert len(times) == len(values) == n, node
            np.testing.assert_allclose(times, r.t * fps, atol=1e-9)
    # body: the node of each visual geometry follows pin.updateGeometryPlacements
    for i in (0, 17, n - 1):
        placements = geometry_placements(model, r.q[i])
        for gname, M in placements.items():
            times, values = anim[f"/meshcat/body/visuals/{gname}"][".position"]
            np.testing.assert_allclose(values[i], M.translation, atol=1e-12)
            qx, qy, qz, qw = anim[f"/meshcat/body/visuals/{gname}"][".quaternion"][1][i]
            np.testing.assert_allclose(pin.Quaternion(qw, qx, qy, qz).toRotationMatrix(), M.rotation,
                                       atol=1e-12)
    # overlays: COM position, arrow length and direction from the result's arrays
    L = SceneLayout.from_model(model)
    for i in (0, 33, n - 1):
        np.testing.assert_allclose(anim["/meshcat/overlays/com"][".position"][1][i],
                                   [r.com[i, 0], L.overlay_y, r.com[i, 1]], atol=1e-12)
        length = np.hypot(*r.grf[i]) * L.force_scale
        np.testing.assert_allclose(anim["/meshcat/overlays/grf/shaft"][".scale"][1][i], [1, length, 1],
                                   atol=1e-12)
        np.testing.assert_allclose(anim["/meshcat/overlays/grf"][".position"][1][i],
                                   [r.cop[i], L.overlay_y, 0.0], atol=1e-12)
    visible = anim["/meshcat/overlays/cop"][".visible"][1]
    assert visible == [i not in (20, 21) for i in range(n)]
    for i in (20, 21):  # drawn at O, the ankle
        np.testing.assert_allclose(anim["/meshcat/overlays/grf"][".position"][1][i], [0.0, L.overlay_y, 0.0])
    assert "<title>balance-pin: thesis-case2 · stabilized</title>" in page


def test_html_page_is_self_contained(model, tmp_path):
    """No script or stylesheet is loaded from anywhere: everything is inlined."""
    page = to_html(fake_result(model, 0.1), model, tmp_path / "run.html").read_text()
    assert re.search(r"<script[^>]*\bsrc\s*=", page, re.I) is None
    assert re.search(r"<link[^>]*\bhref\s*=", page, re.I) is None
    assert "new MeshCat.Viewer" in page
    kinds = {c["type"] for c in page_commands(page)}
    assert {"set_object", "set_transform", "set_property", "set_animation"} <= kinds


def test_html_resampled_at_fps_and_rate(model, tmp_path):
    r = fake_result(model, t_final=1.0)
    page = to_html(r, model, tmp_path / "a.html", fps=25, rate=0.5).read_text()
    anim, _ = page_animation(page)
    times, values = anim["/meshcat/overlays/cop"][".position"]
    assert len(times) == 26  # 0, 0.04, ..., 1.0 s
    fps = anim["/meshcat/overlays/cop"].fps
    assert fps == pytest.approx(25.0)
    # half speed: 1 s of simulation lasts 2 s in the browser
    assert times[-1] / fps == pytest.approx(2.0, abs=1e-9)
    t = np.arange(26) / 25
    np.testing.assert_allclose([v[0] for v in values], np.interp(t, r.t, r.cop), atol=1e-12)


def test_html_size_for_a_5_s_run(model, tmp_path):
    """A 5 s run sampled at 100 Hz (501 frames) stays under 3 MB."""
    from balance_pin.control import make_controller
    from balance_pin.sim.simulate import simulate

    r = simulate(model, make_controller("lqr", model), x0=(0.1, 0.0, 0.0, 0.0), t_final=5.0)
    assert len(r.t) == 501
    path = to_html(r, model, tmp_path / "five.html", com_trace=True)
    size = path.stat().st_size
    print(f"5 s run, 501 frames: {size / 1e6:.2f} MB")
    assert size < 3e6


def test_html_written_atomically_and_only_with_force(model, tmp_path):
    path = tmp_path / "run.html"
    path.write_text("keep me")
    with pytest.raises(FileExistsError, match="--force"):
        to_html(fake_result(model, 0.1), model, path)
    assert path.read_text() == "keep me"
    to_html(fake_result(model, 0.1), model, path, force=True)
    assert "MeshCat.Viewer" in path.read_text()
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask  # as a new file, not the temp file's 0600
    assert [p.name for p in tmp_path.iterdir()] == ["run.html"]  # no temp file left


@pytest.mark.parametrize("name, error, message", [
    (None, BalancePinError, "the HTML page: needs a file name, got ''"),
    ("", BalancePinError, "the HTML page: needs a file name, got ''"),
    (".", BalancePinError, "the HTML page: needs a file name, got '.'"),
    ("adir", BalancePinError, "adir is a folder; name the file to write (for the page adir)"),
    ("..", BalancePinError, ".. is a folder; name the file to write (for the HTML page)"),
    ("missing/p.html", BalancePinError, "output folder missing does not exist (for the page missing/p.html)"),
    ("/proc/p.html", BalancePinError, "output folder /proc is not writable (No such file or directory; "
                                      "for the page /proc/p.html)"),
    ("old.html", FileExistsError, "old.html exists; pass --force to overwrite"),
])
def test_page_path_checked_by_the_io_helper(tmp_path, monkeypatch, name, error, message):
    """check_page_path is io.check_output_path naming "the page": every refusal is one
    message (a ValueError subclass, or FileExistsError without force), and nothing is
    written; with force an existing file is accepted, returned as a Path."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "adir").mkdir()
    (tmp_path / "old.html").write_text("keep")
    with pytest.raises(error) as exc:
        check_page_path(name)
    assert str(exc.value) == message
    assert issubclass(BalancePinError, ValueError)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["adir", "old.html"]
    assert check_page_path("old.html", force=True) == Path("old.html")


@pytest.mark.parametrize("bad, error, match", [
    (dict(rate=0.0), ParameterError, "rate"),
    (dict(rate=1e3), ParameterError, "rate"),
    (dict(fps=0.0), ParameterError, "fps"),
])
def test_html_rejects_bad_options(model, tmp_path, bad, error, match):
    with pytest.raises(error, match=match):
        to_html(fake_result(model, 0.1), model, tmp_path / "x.html", **bad)
    assert not (tmp_path / "x.html").exists()


def test_result_shapes_checked(model, tmp_path):
    r = fake_result(model, 0.1)
    r.x = r.x[:, :3]
    with pytest.raises(ShapeError, match=r"result.x: expected shape \(11, 4\).*found \(11, 3\)"):
        to_html(r, model, tmp_path / "x.html")
    # a 3-joint state (N, 6) on the 2-joint body is refused, and a 2-joint one on the chain
    r.x = np.zeros((11, 6))
    with pytest.raises(ShapeError, match=r"\(11, 4\).*2-joint"):
        to_html(r, model, tmp_path / "x.html")
    chain = ChainModel()
    with pytest.raises(ShapeError, match=r"\(11, 6\).*3-joint"):
        to_html(fake_result(model, 0.1), chain, tmp_path / "x.html")
    assert not (tmp_path / "x.html").exists()


def test_unknown_camera(model):
    with pytest.raises(UnknownNameError, match="camera"):
        Viewer(model, camera="top", quiet=True)


# -- server lifecycle ----------------------------------------------------------------------

def test_viewer_starts_and_stops_its_server(model, capsys):
    with Viewer(model) as v:
        pid = v.server_pid
        proc = psutil.Process(pid)
        assert "balance_pin/viewer/_server_main.py" in " ".join(proc.cmdline())
        assert v.url.startswith("http://127.0.0.1:") and v.url.endswith("/static/")
        assert v.url in capsys.readouterr().out  # the URL is printed
        v.display([0.1, -0.1])
    assert not psutil.pid_exists(pid) or psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
    v.close()  # idempotent


def test_meshcat_close_raises_attribute_error_and_is_handled(model):
    """meshcat 0.3.2's Visualizer.close() raises AttributeError; Viewer.close() handles it."""
    v = Viewer(model, quiet=True)
    pid = v.server_pid
    with pytest.raises(AttributeError):
        v.vis.close()
    v.close()
    assert not psutil.pid_exists(pid)


@pytest.mark.parametrize("sig", ["SIGKILL", "SIGTERM"])
def test_server_dies_with_a_killed_parent(sig):
    """No exit hook runs when the process is killed; the server still stops (parent-death signal)."""
    code = textwrap.dedent("""
        import time, balance_pin as bp
        from balance_pin.viewer import Viewer
        v = Viewer(bp.load("thesis-case2"), quiet=True)
        print(v.server_pid, flush=True)
        time.sleep(120)
    """)
    parent = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        pid = int(parent.stdout.readline())
        server = psutil.Process(pid)
        assert server.ppid() == parent.pid
        parent.send_signal(getattr(signal, sig))
        parent.wait(30)
        server.wait(10)  # raises TimeoutExpired if it outlives its parent
    finally:
        parent.kill()
        parent.wait()
    assert not psutil.pid_exists(pid)


def test_busy_port_picks_another(model):
    """With a viewer on one port and a plain socket on the next, a new viewer still starts."""
    with Viewer(model, quiet=True) as a:
        port_a = int(a.url.rsplit(":", 1)[1].split("/")[0])
        blocker = socket.socket()
        try:
            try:
                blocker.bind(("", port_a + 1))
                blocker.listen()
            except OSError:
                pass  # already taken by someone else: busy either way
            with Viewer(model, quiet=True) as b:
                port_b = int(b.url.rsplit(":", 1)[1].split("/")[0])
                assert port_b not in (port_a, port_a + 1)
                b.display([0.05, 0.0])
                assert "MeshCat.Viewer" in b.static_html()
        finally:
            blocker.close()


def test_play_loads_the_animation_at_the_rate(model):
    r = fake_result(model, t_final=0.4)
    with Viewer(model, quiet=True) as v:
        n = play(r, model, rate=2.0, viewer=v, open_browser=False, block=False, com_trace=True)
        assert n == len(r.t)
        anim, options = page_animation(v.static_html())
        times, _ = anim["/meshcat/overlays/com"][".position"]
        assert times[-1] / anim["/meshcat/overlays/com"].fps == pytest.approx(0.2, abs=1e-9)
        assert options["repetitions"] == 1
        assert v.server_pid in bp.viewer.running_servers()


def test_play_blocks_then_stops_its_server(model, capsys):
    r = fake_result(model, t_final=0.2)
    assert play(r, model, rate=4.0, open_browser=False, hold=0.0) == len(r.t)
    out = capsys.readouterr().out
    assert "balance-pin viewer: http://127.0.0.1:" in out and "at 4x real time" in out
    assert bp.viewer.running_servers() == []


def test_without_meshcat_the_rest_works():
    """meshcat blocked: balance-pin imports, loads and linearizes; the viewer names the pip command."""
    code = textwrap.dedent("""
        import sys
        sys.modules["meshcat"] = None  # import meshcat -> ImportError
        import balance_pin as bp
        import balance_pin.sim.simulate, balance_pin.control
        from balance_pin.cli import main
        assert main(["linearize", "--model", "thesis-case2"]) == 0
        m = bp.load("thesis-case2")
        try:
            import balance_pin.viewer
        except ImportError as exc:
            print("IMPORT-ERROR:", exc)
        assert main(["view", "--model", "thesis-case2", "--no-browser", "--seconds", "0"]) == 1
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "IMPORT-ERROR:" in out.stdout and "pip install meshcat" in out.stdout
    assert "pip install meshcat" in out.stderr


# -- CLI -----------------------------------------------------------------------------------

def test_cli_view_html(tmp_path, capsys):
    path = tmp_path / "subject.html"
    assert main(["view", "--model", "subject", "--height", "1.5", "--mass", "50",
                 "--html", str(path), "--no-browser"]) == 0
    assert f"wrote {path}" in capsys.readouterr().out
    page = path.read_text()
    kinds = [c["type"] for c in page_commands(page)]
    assert "set_animation" not in kinds
    # the head (upper_body_1) stands where Pinocchio puts it for the 1.5 m subject at q = 0
    m = bp.load("subject", height_m=1.5, mass_kg=50)
    head = geometry_placements(m, [0.0, 0.0])["upper_body_1"].translation
    T = [c for c in page_commands(page) if c["type"] == "set_transform"
         and c["path"] == "/meshcat/body/visuals/upper_body_1"][-1]["matrix"]
    np.testing.assert_allclose(np.array(T).reshape(4, 4).T[:3, 3], head, atol=1e-12)
    # an existing file is an input error without --force
    assert main(["view", "--model", "thesis-case2", "--html", str(path), "--no-browser"]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["view", "--model", "thesis-case2", "--html", str(path), "--no-browser", "--force"]) == 0


def test_cli_view_live(capsys):
    assert main(["view", "--model", "thesis-case1", "--no-browser", "--seconds", "0.2"]) == 0
    assert "balance-pin viewer: http://127.0.0.1:" in capsys.readouterr().out
    assert bp.viewer.running_servers() == []


def test_no_meshcat_server_left_running(model, tmp_path):
    """Everything in this module that starts a server stops it: a page, a blocking play, the
    CLI's live view, a viewer left by an exception."""
    def action():
        to_html(fake_result(model, 0.1), model, tmp_path / "a.html")
        play(fake_result(model, 0.1), model, rate=4.0, open_browser=False, hold=0.0)
        assert main(["view", "--model", "thesis-case1", "--no-browser", "--seconds", "0.2"]) == 0
        with pytest.raises(RuntimeError, match="inside"):
            with Viewer(ChainModel(), quiet=True):
                raise RuntimeError("inside the with block")

    assert len(assert_servers_stopped(action)) == 4


def test_leftover_server_is_detected(model):
    """The check above can fail: a viewer not closed is reported by PID, and an action that
    starts no server is refused (it would check nothing)."""
    leaked = []
    try:
        with pytest.raises(AssertionError, match=r"left running: \[(\d+)\]") as err:
            assert_servers_stopped(lambda: leaked.append(Viewer(model, quiet=True)))
        assert err.match(str(leaked[0].server_pid))
    finally:
        for v in leaked:
            v.close()
    with pytest.raises(AssertionError, match="started no meshcat server"):
        assert_servers_stopped(lambda: None)


# -- any number of links -------------------------------------------------------------------

def chain_top_centre(theta):
    """Closed form: centre of the trunk box (the 3rd segment) at absolute angles θ (3,):
    Σ_{i<3} l_i (sin θ_i, 0, cos θ_i) + l_3 / 2 (sin θ_3, 0, cos θ_3)."""
    l = np.array(LENGTHS)
    s, c = np.sin(theta), np.cos(theta)
    return np.array([l[:2] @ s[:2] + l[2] / 2 * s[2], 0.0, l[:2] @ c[:2] + l[2] / 2 * c[2]])


def test_chain_page_matches_pinocchio_and_the_closed_form(tmp_path):
    """A 3-link chain (URDF written in the test, no BalanceModel): one keyframe per sample on
    3 body nodes + 5 overlay nodes; bodies where Pinocchio places them at q = first differences
    of θ; the trunk where the planar-chain closed form puts it; the centre of mass (the result
    has none) is Pinocchio's."""
    chain = ChainModel()
    r = sway(t_final=0.5)
    anim, _ = page_animation(to_html(r, chain, tmp_path / "chain.html").read_text())
    n = len(r.t)
    assert len(anim) == 3 + 5
    assert {len(times) for clip in anim.values() for times, _ in clip.tracks.values()} == {n}
    layout = SceneLayout.from_model(chain)
    assert layout.body_height == pytest.approx(sum(LENGTHS), abs=1e-12)
    assert layout.weight == pytest.approx(sum(MASSES) * 9.81, abs=1e-9)
    data = chain.pin_model.createData()
    for i in (0, 13, n - 1):
        theta = r.x[i, :3]
        q = relative(theta)
        for gname, M in geometry_placements(chain, q).items():
            np.testing.assert_allclose(anim[f"/meshcat/body/visuals/{gname}"][".position"][1][i],
                                       M.translation, atol=1e-12)
        np.testing.assert_allclose(anim["/meshcat/body/visuals/trunk_0"][".position"][1][i],
                                   chain_top_centre(theta), atol=1e-12)
        c = pin.centerOfMass(chain.pin_model, data, q)
        np.testing.assert_allclose(anim["/meshcat/overlays/com"][".position"][1][i],
                                   [c[0], layout.overlay_y, c[2]], atol=1e-12)
        np.testing.assert_allclose(anim["/meshcat/overlays/grf"][".position"][1][i],
                                   [r.cop[i], layout.overlay_y, 0.0], atol=1e-12)
        length = np.hypot(*r.grf[i]) * layout.force_scale
        np.testing.assert_allclose(anim["/meshcat/overlays/grf/shaft"][".scale"][1][i], [1, length, 1],
                                   atol=1e-12)


@pytest.mark.parametrize("n_links", [1, 2, 3])
def test_chain_of_any_length_is_displayed(n_links):
    """display(θ) with θ of the chain's length, absolute angles: the top segment's box stands
    at the closed form; the wrong number of angles is a ShapeError naming the length."""
    from planar_chain import WIDTHS, chain_urdf

    chain = ChainModel(chain_urdf(LENGTHS[:n_links], MASSES[:n_links], WIDTHS[:n_links],
                                  ("shank", "thigh", "trunk")[:n_links]))
    theta = np.array([0.2, -0.3, 0.4])[:n_links]
    l = np.array(LENGTHS[:n_links])
    top = l[:-1] @ np.sin(theta[:-1]) + l[-1] / 2 * np.sin(theta[-1]), l[:-1] @ np.cos(theta[:-1]) + l[-1] / 2 * np.cos(theta[-1])
    name = ("shank", "thigh", "trunk")[n_links - 1]
    with Viewer(chain, quiet=True) as v:
        v.display(theta)
        T = [c for c in page_commands(v.static_html()) if c["type"] == "set_transform"
             and c["path"] == f"/meshcat/body/visuals/{name}_0"][-1]["matrix"]
        np.testing.assert_allclose(np.array(T).reshape(4, 4).T[[0, 2], 3], top, atol=1e-12)
        with pytest.raises(ShapeError, match=rf"expected shape \({n_links},\)"):
            v.display(np.zeros(n_links + 1))


def test_base_of_support_from_the_model():
    """A model that states its base of support (heel to toe, asymmetric) gets one foot spanning
    it; a reversed interval is refused."""
    chain = ChainModel()
    chain.base_of_support = (-0.05, 0.20)
    L = SceneLayout.from_model(chain)
    assert L.feet == ((-0.05, 0.20),) and L.base_of_support == (-0.05, 0.20)
    chain.base_of_support = (0.20, -0.05)
    with pytest.raises(ParameterError, match="base_of_support"):
        SceneLayout.from_model(chain)


# -- where the server listens --------------------------------------------------------------

def non_loopback_addresses():
    """(family, address) of this machine's interfaces that are not loopback (nor IPv6 link-local,
    which needs a scope to connect to)."""
    out = []
    for addrs in psutil.net_if_addrs().values():
        for a in addrs:
            if a.family in (socket.AF_INET, socket.AF_INET6):
                ip = a.address.split("%")[0]
                if not (ip.startswith("127.") or ip == "::1" or ip.lower().startswith("fe80")):
                    out.append((a.family, ip))
    return out


def reachable(family, address, port):
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.settimeout(3.0)
        try:
            s.connect((address, port))
            return True
        except OSError:
            return False


def web_port(viewer):
    return int(viewer.url.rsplit(":", 1)[1].split("/")[0])


def listening(pid):
    return {(c.laddr.ip, c.laddr.port) for c in psutil.Process(pid).net_connections("inet")
            if c.status == psutil.CONN_LISTEN}


def test_server_listens_on_loopback_only(model):
    """By default the HTTP/WebSocket and ZeroMQ sockets are bound to 127.0.0.1 (as the OS
    reports them), the page is served there, and no other address of this machine answers."""
    with Viewer(model, quiet=True) as v:
        port = web_port(v)
        bound = listening(v.server_pid)
        assert len(bound) == 2 and {ip for ip, _ in bound} == {"127.0.0.1"}, bound
        assert (("127.0.0.1", port)) in bound
        import urllib.request

        with urllib.request.urlopen(v.url, timeout=10) as page:
            assert page.status == 200 and b"MeshCat" in page.read()
        others = non_loopback_addresses()
        print(f"non-loopback addresses tried: {others}")
        for family, address in others:
            assert not reachable(family, address, port), f"port {port} answers on {address}"


def test_host_opts_in_with_a_warning(model, capsys):
    """--host 0.0.0.0: the web socket is bound to every IPv4 interface, answers on this machine's
    other addresses (so the check above can fail), and a one-line warning says so; ZeroMQ
    stays on 127.0.0.1."""
    with Viewer(model, quiet=True, host="0.0.0.0") as v:
        port = web_port(v)
        bound = listening(v.server_pid)
        assert ("0.0.0.0", port) in bound and len(bound) == 2
        assert {ip for ip, p in bound if p != port} == {"127.0.0.1"}
        for family, address in non_loopback_addresses():
            if family == socket.AF_INET:
                assert reachable(family, address, port), f"port {port} does not answer on {address}"
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"balance-pin: warning: the viewer listens on 0.0.0.0 port {port}: anyone who can "
                   f"reach this machine there can watch the scene"]


def test_cli_view_host(capsys):
    assert main(["view", "--model", "thesis-case1", "--no-browser", "--seconds", "0.1", "--host", "0.0.0.0"]) == 0
    out = capsys.readouterr()
    assert "balance-pin viewer: http://127.0.0.1:" in out.out
    assert len(out.err.strip().splitlines()) == 1 and "warning: the viewer listens on 0.0.0.0" in out.err
    assert main(["view", "--model", "thesis-case1", "--no-browser", "--seconds", "0", "--host", "anywhere"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["balance-pin: error: host must be an IP address (e.g. 127.0.0.1, 0.0.0.0, ::) or "
                   "'localhost', got 'anywhere'"]


@pytest.mark.parametrize("make, match", [
    (lambda d: d, "is a folder"),
    (lambda d: d / "missing" / "p.html", "does not exist"),
    (lambda d: "/proc/p.html", "output folder /proc is not writable"),
])
def test_cli_view_html_path_checked_first(tmp_path, capsys, make, match):
    assert main(["view", "--model", "thesis-case2", "--no-browser", "--html", str(make(tmp_path))]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and match in err[0]
