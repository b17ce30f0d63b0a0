"""The meshcat server's lifecycle: start it on a free local port, shut it down when done.

``meshcat.Visualizer(zmq_url=None)`` starts ``python -m meshcat.servers.zmqserver`` as a
subprocess (``window.server_proc``, in its own session); the server itself moves on to
the next port when one is busy (ZeroMQ from 6000, HTTP from 7000), so a busy port is not
an error. meshcat 0.3.2's ``Visualizer.close()`` raises ``AttributeError`` (its window
has no ``close``), so :func:`shutdown` terminates the process itself. Every server
started here is also shut down at interpreter exit.
"""

from __future__ import annotations

import atexit
import contextlib
import io
import subprocess
import threading

from ._meshcat import require_meshcat

__all__ = ["start_visualizer", "shutdown", "running_servers"]

_lock = threading.Lock()
_started = []  # meshcat.Visualizer objects whose server this process started


def start_visualizer(zmq_url=None, quiet=True):
    """A ``meshcat.Visualizer`` connected to a new server (or to ``zmq_url``'s).

    Parameters
    ----------
    zmq_url : str, optional
        Connect to a server already running there (e.g. ``tcp://127.0.0.1:6000``
        from a ``meshcat-server`` you started); it is not shut down by :func:`shutdown`.
        Default: start a new server on free local ports.
    quiet : bool
        Hide meshcat's own "You can open the visualizer..." message.

    Returns
    -------
    meshcat.Visualizer
    """
    meshcat = require_meshcat()
    out = io.StringIO() if quiet else None
    with contextlib.redirect_stdout(out) if quiet else contextlib.nullcontext():
        vis = meshcat.Visualizer(zmq_url=zmq_url)
    if getattr(vis.window, "server_proc", None) is not None:
        with _lock:
            _started.append(vis)
    return vis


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
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout)
        for pipe in (proc.stdout, proc.stderr):
            if pipe is not None and not pipe.closed:
                pipe.close()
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
