"""Playing a simulation result: meshcat animations, the live viewer and the HTML export.

A result is anything with the arrays of ``balance_pin.sim.simulate.SimulationResult``
for an n-joint chain (n = the model's ``pin_model.nq``, any n ≥ 1):

- ``t`` (N,) s, strictly increasing;
- ``x`` (N, 2n): ABSOLUTE state (θ1 … θn, θ̇1 … θ̇n), rad and rad/s (only the angles
  are drawn);
- ``grf`` (N, 2) N: floor reaction on the body at the ankle O, (x, z);
- ``cop`` (N,) m: centre of pressure along x (NaN where the vertical reaction is not
  upward: the CoP marker is hidden there);
- ``com`` (N, 2) m, optional: whole-body centre of mass (x, z); without it, the
  model's ``center_of_mass(q)`` at each sample.
"""

from __future__ import annotations

import html as _html
import time

import numpy as np

from ..dynamics.coordinates import absolute_to_relative
from ..errors import ParameterError, ShapeError, check_range
from ..io import atomic_write, check_output_path
from .server import DEFAULT_HOST
from .visualizer import Viewer

__all__ = ["Samples", "samples_of", "build_animation", "load_animation", "play", "to_html", "show",
           "check_page_path"]

RATE_RANGE = (0.01, 100.0)
FPS_RANGE = (1.0, 1000.0)


class Samples:
    """The arrays the viewer draws, checked: ``t`` (N,) s, ``theta`` (N, n) absolute angles
    rad, ``com`` (N, 2) m, ``grf`` (N, 2) N, ``cop`` (N,) m; ``q`` (N, n) is the relative
    joint angles T⁻¹ θ that Pinocchio's visualizer is given."""

    def __init__(self, t, theta, com, grf, cop):
        self.t = np.asarray(t, float).reshape(-1)
        n = len(self.t)
        if n == 0:
            raise ShapeError("result has no samples (t is empty)")
        if n > 1 and not np.all(np.diff(self.t) > 0):
            raise ParameterError("result.t must be strictly increasing")
        self.theta = np.asarray(theta, float)
        self.com = np.asarray(com, float)
        self.grf = np.asarray(grf, float)
        self.cop = np.asarray(cop, float).reshape(-1)
        if self.theta.ndim != 2 or self.theta.shape[0] != n or self.theta.shape[1] < 1:
            raise ShapeError(f"angles: expected shape ({n}, n_joints), found {self.theta.shape}")
        for name, arr, shape in (("com", self.com, (n, 2)), ("grf", self.grf, (n, 2)), ("cop", self.cop, (n,))):
            if arr.shape != shape:
                raise ShapeError(f"result.{name}: expected shape {shape}, found {arr.shape}")
        for name, arr in (("x", self.theta), ("com", self.com), ("grf", self.grf), ("cop", self.cop)):
            # the centre of pressure is NaN where undefined (no upward floor reaction)
            ok = ~np.isinf(arr) if name == "cop" else np.isfinite(arr)
            if not np.all(ok):
                raise ParameterError(f"result.{name} has non-finite values")
        self.q = absolute_to_relative(self.theta, n=self.theta.shape[1])

    def __len__(self):
        return len(self.t)

    @property
    def sample_rate(self):
        """Samples per second (1 / median step); 1 for a single sample."""
        return 1.0 / float(np.median(np.diff(self.t))) if len(self.t) > 1 else 1.0

    def resampled(self, fps):
        """Linear interpolation at ``fps`` frames per second from the first sample."""
        t0, t1 = self.t[0], self.t[-1]
        k = np.arange(int(np.floor((t1 - t0) * fps + 1e-9)) + 1)
        t = t0 + k / fps

        def interp(a):
            return np.stack([np.interp(t, self.t, a[:, j]) for j in range(a.shape[1])], axis=1)

        return Samples(t, interp(self.theta), interp(self.com), interp(self.grf), np.interp(t, self.t, self.cop))


def samples_of(result, model, fps=None):
    """:class:`Samples` of ``result`` for ``model``'s n-joint chain, resampled at ``fps``
    frames/s if given (see the module docstring for what ``result`` holds)."""
    n = model.pin_model.nq
    t = np.asarray(result.t, float).reshape(-1)
    x = np.asarray(result.x, float)
    if x.shape != (len(t), 2 * n):
        raise ShapeError(f"result.x: expected shape ({len(t)}, {2 * n}) (θ1…θ{n}, θ̇1…θ̇{n}) for the "
                         f"{n}-joint model, found {x.shape}")
    theta = x[:, :n]
    com = getattr(result, "com", None)
    if com is None:
        q = absolute_to_relative(theta, n=n)
        com = np.array([model.center_of_mass(qi) for qi in q], float).reshape(len(t), -1)
    s = Samples(t, theta, com, result.grf, result.cop)
    if fps is not None:
        s = s.resampled(check_range("fps", fps, *FPS_RANGE, unit="frames/s"))
    return s


def build_animation(viewer, samples, rate=1.0):
    """A ``meshcat.animation.Animation`` of ``samples`` with one keyframe per sample.

    Keyframe times are the sample times (from the first), divided by ``rate``: the
    browser plays the run at ``rate`` times real time.
    """
    rate = check_range("rate", rate, *RATE_RANGE)
    fps = samples.sample_rate
    anim = viewer._mc.animation.Animation(default_framerate=fps)
    for i in range(len(samples)):
        key = (samples.t[i] - samples.t[0]) * fps / rate
        with anim.at_frame(viewer.vis, key) as frame:
            viewer.place(frame, samples.q[i], samples.com[i], samples.grf[i], samples.cop[i], animated=True)
    return anim


def load_animation(viewer, result, *, fps=None, rate=1.0, play=True, loop=True, com_trace=False):
    """Put ``result``'s animation into ``viewer`` (shown at its first sample); returns the
    number of frames."""
    s = samples_of(result, viewer.model, fps)
    anim = build_animation(viewer, s, rate)
    viewer.place(viewer.vis, s.q[0], s.com[0], s.grf[0], s.cop[0])
    if com_trace:
        viewer.show_trace(s.com)
    viewer.vis.set_animation(anim, play=play, repetitions=10**6 if loop else 1)
    return len(s)


def check_page_path(path, force=False):
    """``path`` as a ``Path`` if a page can be written there, checked before any work
    (:func:`balance_pin.io.check_output_path`, the messages naming "the page").

    Raises
    ------
    FileExistsError
        An existing file without ``force``.
    BalancePinError
        (a ``ValueError``) No file name, a folder, a missing folder or one that cannot be
        written.
    """
    named = str(path if path is not None else "").strip(". ")  # not a name: "", ".", None
    return check_output_path(path, force, what=f"the page {path}" if named else "the HTML page")


def _write_page(path, page, force):
    """Write ``page`` atomically (:func:`balance_pin.io.atomic_write`: readable as a newly
    created file would be, not the private mode of its temp file)."""
    return atomic_write(path, lambda f: f.write(page), force=force)


def _titled(page, model, outcome=None):
    """``page`` with a <title> naming the model (and the run's outcome)."""
    title = f"balance-pin: {getattr(model, 'name', 'model')}" + (f" · {outcome}" if outcome else "")
    return page.replace("<title>MeshCat</title>", f"<title>{_html.escape(title)}</title>", 1)


def to_html(result, model, path, fps=None, *, rate=1.0, com_trace=False, force_scale=None,
            loop=True, force=False):
    """Write a self-contained HTML page that plays ``result`` offline (no server needed).

    Parameters
    ----------
    result : SimulationResult
        Needs ``t`` (N,) s, ``x`` (N, 2n) absolute state rad, rad/s, ``grf`` (N, 2) N,
        ``cop`` (N,) m; ``com`` (N, 2) m if it has one (see the module docstring).
    model : BalanceModel
        The model that was simulated, n = ``pin_model.nq`` joints (its URDF visuals
        are drawn; see :class:`Viewer` for what it needs).
    path : str or Path
        Output file; written atomically, an existing file replaced only with ``force``
        (checked first, see :func:`check_page_path`).
    fps : float, optional
        Frames per second of the animation in [1, 1000]; default one frame per sample.
    rate : float
        Playback speed, times real time, in [0.01, 100].
    com_trace : bool
        Draw the path of the centre of mass.
    force_scale : float, optional
        Floor reaction arrow length per newton, m/N.
    loop : bool
        Replay the animation in a loop.
    force : bool
        Overwrite an existing file.

    Returns
    -------
    pathlib.Path

    Notes
    -----
    The page is meshcat's ``static_html``: the viewer's JavaScript and every scene and
    animation command inlined, about 0.9 MB plus roughly 0.4 kB per frame.
    """
    path = check_page_path(path, force)
    with Viewer(model, force_scale=force_scale, quiet=True) as viewer:
        load_animation(viewer, result, fps=fps, rate=rate, play=True, loop=loop, com_trace=com_trace)
        page = viewer.static_html()
    return _write_page(path, _titled(page, model, getattr(result, "outcome", None)), force)


def play(result, model, rate=1.0, *, open_browser=True, com_trace=False, force_scale=None,
         viewer=None, block=True, hold=3.0, host=DEFAULT_HOST):
    """Play ``result`` in the browser viewer at ``rate`` times real time.

    The run is sent to the browser as a meshcat animation, so the browser plays it with
    exact timing (and keeps play/pause/seek controls under "Animations"). Unless a
    ``viewer`` is given, a server is started for the call and stopped when it returns.

    Parameters
    ----------
    result : SimulationResult
        See :func:`to_html` for the arrays used (``x`` in absolute angles, rad).
    model : BalanceModel
    rate : float
        Times real time, in [0.01, 100].
    open_browser : bool
        Open the viewer's URL in the default browser.
    com_trace : bool
        Draw the centre-of-mass path.
    force_scale : float, optional
        Arrow length per newton, m/N.
    viewer : Viewer, optional
        Play in this viewer (left running) instead of a new one.
    block : bool
        Wait for the playback (duration / rate + ``hold`` s, Ctrl-C stops) before returning.
    hold : float
        Extra seconds to wait, s (time for the browser to connect).
    host : str
        Address a new viewer's server listens on (default 127.0.0.1, this machine only).

    Returns
    -------
    int
        The number of frames played.
    """
    rate = check_range("rate", rate, *RATE_RANGE)
    own = viewer is None
    if own:
        viewer = Viewer(model, force_scale=force_scale, open_browser=open_browser, host=host)
    elif open_browser:
        viewer.vis.open()
    try:
        n = load_animation(viewer, result, rate=rate, play=True, loop=False, com_trace=com_trace)
        if block:
            s = samples_of(result, model)
            duration = (s.t[-1] - s.t[0]) / rate + check_range("hold", hold, 0.0, 3600.0, unit="s")
            print(f"playing {duration - hold:.1f} s at {rate:g}x real time (Ctrl-C to stop)", flush=True)
            try:
                time.sleep(duration)
            except KeyboardInterrupt:
                pass
        return n
    finally:
        if own:
            viewer.close()


def show(model, theta=None, *, open_browser=True, html=None, force=False, seconds=None,
         force_scale=None, host=DEFAULT_HOST):
    """Show ``model`` at rest at absolute angles ``theta`` (n,) rad (default upright, zeros).

    With ``html``, writes a self-contained page and returns its path. Otherwise starts a
    viewer on ``host`` (default 127.0.0.1), prints its URL and keeps it up for
    ``seconds`` (default: until Ctrl-C).
    """
    theta = np.zeros(model.pin_model.nq) if theta is None else np.asarray(theta, float)
    if html is not None:
        path = check_page_path(html, force)
        with Viewer(model, force_scale=force_scale, quiet=True) as v:
            v.display(theta)
            page = _titled(v.static_html(), model)
        return _write_page(path, page, force)
    with Viewer(model, force_scale=force_scale, open_browser=open_browser, host=host) as v:
        v.display(theta)
        try:
            if seconds is None:
                print("Ctrl-C to stop the viewer", flush=True)
                while True:
                    time.sleep(3600)
            else:
                time.sleep(check_range("seconds", seconds, 0.0, 1e6, unit="s"))
        except KeyboardInterrupt:
            pass
    return None
