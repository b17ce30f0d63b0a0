"""Every script in examples/ runs headless (--no-browser, short --t-final) and writes its page.

The page must hold one keyframe per simulation sample: t_final / sample_dt + 1 = 51 for
0.5 s at the default 0.01 s sampling. No meshcat server may be left running afterwards.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from balance_pin.control import CONTROLLERS
from meshcat_page import page_animation, tagged_meshcat_servers

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SCRIPTS = sorted(p.name for p in EXAMPLES.glob("*.py") if not p.name.startswith("_"))


def run_example(name, *args, cwd):
    return subprocess.run([sys.executable, str(EXAMPLES / name), *args], cwd=cwd, capture_output=True,
                          text=True, timeout=300, env=dict(os.environ))


def frames(page):
    anim, _ = page_animation(page)
    counts = {len(times) for clip in anim.values() for times, _ in clip.tracks.values()}
    assert len(counts) == 1, counts
    return counts.pop()


def test_every_example_is_listed():
    assert SCRIPTS == ["elastic_hip.py", "lqr_lateral_lean.py", "nonlinear_controller.py",
                       "subject_height_mass.py"]


@pytest.mark.parametrize("name", ["lqr_lateral_lean.py", "elastic_hip.py", "subject_height_mass.py"])
def test_example_writes_its_page(name, tmp_path):
    out = run_example(name, "--no-browser", "--t-final", "0.5", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "51 samples over 0.50 s" in out.stdout
    page = tmp_path / name.replace(".py", ".html")  # the default name with --no-browser
    assert f"wrote {page.name}" in out.stdout
    assert frames(page.read_text()) == 51


def test_example_overwrites_only_with_force(tmp_path):
    page = tmp_path / "lqr.html"
    page.write_text("keep me")
    again = run_example("lqr_lateral_lean.py", "--no-browser", "--t-final", "0.2", "--html", "lqr.html", cwd=tmp_path)
    assert again.returncode == 1 and "exists" in again.stderr and "--force" in again.stderr
    assert page.read_text() == "keep me"
    forced = run_example("lqr_lateral_lean.py", "--no-browser", "--t-final", "0.2", "--html", "lqr.html",
                         "--force", cwd=tmp_path)
    assert forced.returncode == 0, forced.stderr
    assert frames(page.read_text()) == 21


@pytest.mark.parametrize("controller", ["mpc", "energy-lqr"])
def test_nonlinear_controller_example(tmp_path, controller):
    assert controller in CONTROLLERS  # registered by balance_pin.control
    out = run_example("nonlinear_controller.py", "--no-browser", "--t-final", "0.5", "--controller", controller,
                      "--html", "nl.html", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert f"{controller}: 51 samples over 0.50 s" in out.stdout
    assert frames((tmp_path / "nl.html").read_text()) == 51


def test_example_input_error_is_one_line(tmp_path):
    out = run_example("subject_height_mass.py", "--no-browser", "--height", "3.2", cwd=tmp_path)
    assert out.returncode == 1
    assert out.stderr.strip() == "error: height_m must be in [1.0, 2.5] m, got 3.2"


def test_no_meshcat_server_left_running():
    assert tagged_meshcat_servers() == []
