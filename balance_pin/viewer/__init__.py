"""Browser viewer (meshcat): watch a simulation live or as a self-contained HTML page.

- :class:`Viewer` — a meshcat scene of a model (body from the URDF visuals through
  ``pinocchio.visualize.MeshcatVisualizer``, floor, feet, base of support, overlays),
  with its own meshcat server on free local ports; a context manager.
- :func:`play` — play a ``SimulationResult`` at real time or ``rate`` times it.
- :func:`to_html` — write a page that plays the result offline from ``file://``.
- :func:`show` — the model standing (``balance-pin view``).

Without meshcat, importing this module raises an ``ImportError`` naming
``pip install meshcat``; nothing else in balance-pin imports it, so the rest works.
Angle convention: the result's ``q`` and :meth:`Viewer.display` use Pinocchio's RELATIVE
joint angles q = (θ1, θ2 - θ1) in rad. Frontal-plane camera by default: looking along
the sagittal axis y, x (lateral lean) to the right, z up.
"""

from ._meshcat import INSTALL_HINT, require_meshcat

require_meshcat()  # fail here, with the install hint, rather than deep inside a call

from .playback import build_animation, load_animation, play, samples_of, show, to_html
from .scene import SceneLayout, overlay_poses
from .server import running_servers, shutdown, start_visualizer
from .visualizer import CAMERAS, COLORS, Viewer

__all__ = ["Viewer", "play", "to_html", "show", "SceneLayout", "overlay_poses", "CAMERAS",
           "COLORS", "INSTALL_HINT", "require_meshcat", "build_animation", "load_animation",
           "samples_of", "running_servers", "shutdown", "start_visualizer"]
