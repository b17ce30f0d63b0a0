"""The meshcat server's lifecycle: start it on free local ports, shut it down when done.

The server is meshcat's own (``python -m meshcat.servers.zmqserver``, as
``meshcat.Visualizer(zmq_url=None)`` starts it in meshcat 0.3.2), started here so that
it cannot outlive us:

- it moves on to the next port when one is busy (ZeroMQ from 6000, HTTP from 7000), so
  a busy port is not an error;
- :func:`shutdown` terminates it (meshcat 0.3.2's ``Visualizer.close()`` raises
  ``AttributeError``: its window has no ``close``), and so does an ``atexit`` hook;
- on Linux it also gets a parent-death signal (``prctl(PR_SET_PDEATHSIG, SIGTERM)``),
  so it stops even when our process is killed (SIGKILL, a CI timeout's SIGTERM) and
  no exit hook runs. The signal follows the thread that started it: start viewers from
  a thread that lives as long as they do (normally the main thread);
- its web server listens on 127.0.0.1 only, unless another ``host`` is asked for (then a
  one-line warning goes to stderr): meshcat 0.3.2's own server listens on every
  interface, so the server run here is ``_server_main.py``, meshcat's with the address
  made explicit. ZeroMQ, which only our process talks to, is always on 127.0.0.1.
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import ctypes.util
import io
import ipaddress
import os
import signal
import subprocess
import sys
import tempfile
import threading

from ..errors import ParameterError
from ._meshcat import require_meshcat

__all__ = ["start_visualizer", "shutdown", "running_servers", "start_server", "check_host",
           "DEFAULT_HOST", "SERVER_SCRIPT"]

#: Where the viewer's web server listens by default: this machine only.
DEFAULT_HOST = "127.0.0.1"
#: The server program (meshcat's server bound to one address), run by path.
SERVER_SCRIPT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "_server_main.py")

_lock = threading.Lock()
_started = []  # meshcat.Visualizer objects whose server this process started
_PR_SET_PDEATHSIG = 1


def _die_with_parent():  # runs in the child between fork and exec
    libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)


def check_host(host):
    """``host`` as the address to listen on, and whether it is loopback-only.

    Parameters
    ----------
    host : str
        An IPv4/IPv6 address literal ('127.0.0.1', '::1', '0.0.0.0' for every IPv4
        interface, '::' for every IPv6 interface, or one of this machine's addresses)
        or 'localhost'.

    Returns
    -------
    (str, bool)
        The address and True when only this machine can connect.
    """
    if host == "localhost":
        return DEFAULT_HOST, True
    try:
        addr = ipaddress.ip_address(str(host))
    except ValueError:
        raise ParameterError(f"host must be an IP address (e.g. 127.0.0.1, 0.0.0.0, ::) or "
                             f"'localhost', got {host!r}") from None
    _check_bindable(addr)
    return str(addr), addr.is_loopback


def _check_bindable(addr):
    """Raise :class:`ParameterError` unless this machine can listen on ``addr`` (an address of
    another machine, 8.8.8.8, or a link-local one it does not have would otherwise make
    meshcat's port search fail on every port with its own exception)."""
    import socket

    family = socket.AF_INET6 if addr.version == 6 else socket.AF_INET
    try:
        with socket.socket(family, socket.SOCK_STREAM) as sock:
            sock.bind((str(addr), 0))
    except OSError as exc:
        kind = " (link-local)" if addr.is_link_local else ""
        raise ParameterError(f"host {str(addr)!r}{kind} is not an address of this machine, so the viewer "
                             f"cannot listen on it ({exc.strerror or exc}); use 127.0.0.1, 0.0.0.0 or "
                             "one of this machine's addresses") from None


def start_server(timeout=30.0, host=DEFAULT_HOST):
    """Start meshcat's server with its web side on ``host``; returns (process, zmq_url, web_url).

    The server prints ``zmq_url=...`` and ``web_url=...`` once it listens; its
    diagnostics go to a temporary file, shown if it exits before that. A ``host`` other
    machines can reach (see :func:`check_host`) prints a one-line warning on stderr.
    """
    host, loopback = check_host(host)
    # as meshcat does: PYTHONPATH names meshcat's folder, robust to sys.path tweaks
    meshcat_root = os.path.dirname(os.path.dirname(require_meshcat().__file__))
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (meshcat_root, env.get("PYTHONPATH")) if p)
    errors = tempfile.TemporaryFile()
    proc = subprocess.Popen(
        [sys.executable, "-u", SERVER_SCRIPT, "--host", host],
        stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=errors, env=env,
        start_new_session=True,  # a Ctrl-C meant for us is handled by us, then we stop it
        preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None)
    proc.errors = errors
    urls = {}
    timer = threading.Timer(timeout, proc.kill)
    timer.start()
    try:
        for raw in proc.stdout:
            key, _, value = raw.decode("utf-8").strip().partition("=")
            if key in ("zmq_url", "web_url"):
                urls[key] = value
            if len(urls) == 2:
                break
    finally:
        timer.cancel()
    if len(urls) != 2:
        proc.kill()
        proc.wait()
        errors.seek(0)
        detail = errors.read().decode("utf-8", "replace").strip()
        errors.close()
        raise RuntimeError(f"the meshcat server did not start (exit code {proc.returncode}): {detail}")
    if not loopback:
        port = urls["web_url"].rsplit(":", 1)[1].split("/")[0]
        print(f"balance-pin: warning: the viewer listens on {host} port {port}: anyone who can "
              f"reach this machine there can watch the scene", file=sys.stderr, flush=True)
    return proc, urls["zmq_url"], urls["web_url"]


def start_visualizer(zmq_url=None, quiet=True, host=DEFAULT_HOST):
    """A ``meshcat.Visualizer`` connected to a new server (or to ``zmq_url``'s).

    Parameters
    ----------
    zmq_url : str, optional
        Connect to a server already running there (e.g. ``tcp://127.0.0.1:6000``
        from a ``meshcat-server`` you started); it is not stopped by :func:`shutdown`.
        Default: start a new server on free local ports.
    quiet : bool
        Hide meshcat's own "You can open the visualizer..." message.
    host : str
        Address the new server's web side listens on (see :func:`check_host`); default
        127.0.0.1, this machine only. Not used with ``zmq_url``.

    Returns
    -------
    meshcat.Visualizer
        ``vis.window.server_proc`` is the server process (None for ``zmq_url``).
    """
    meshcat = require_meshcat()
    from meshcat.visualizer import ViewerWindow

    proc = None
    if zmq_url is None:
        proc, zmq_url, _ = start_server(host=host)
    try:
        with contextlib.redirect_stdout(io.StringIO()) if quiet else contextlib.nullcontext():
            window = ViewerWindow(zmq_url=zmq_url, start_server=False, server_args=[])
    except BaseException:
        if proc is not None:
            _stop(proc)
        raise
    window.server_proc = proc
    vis = meshcat.Visualizer(window=window)
    if proc is not None:
        with _lock:
            _started.append(vis)
    return vis


def _stop(proc, timeout=5.0):
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout)
    for f in (proc.stdout, getattr(proc, "errors", None)):
        if f is not None and not f.closed:
            f.close()


def shutdown(vis, timeout=5.0):
    """Close the client socket and stop the server ``vis`` started (idempotent).

    A server reached through a ``zmq_url`` (not started by us) is left running.
    """
    window = vis.window
    try:
        vis.close()
    except AttributeError:  # meshcat 0.3.2: ViewerWindow has no close()
        pass
    sock = getattr(window, "zmq_socket", None)
    if sock is not None and not sock.closed:
        sock.close(linger=0)
    proc = getattr(window, "server_proc", None)
    if proc is not None:
        _stop(proc, timeout)
    with _lock:
        if vis in _started:
            _started.remove(vis)


def running_servers():
    """PIDs of the meshcat servers this process started and has not shut down."""
    with _lock:
        return [v.window.server_proc.pid for v in _started if v.window.server_proc.poll() is None]


@atexit.register
def _shutdown_all():
    with _lock:
        pending = list(_started)
    for vis in pending:
        try:
            shutdown(vis, timeout=2.0)
        except Exception:  # noqa: BLE001 - best effort at exit
            pass
