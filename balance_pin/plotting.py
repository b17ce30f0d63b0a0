"""Figures of a simulation result: state and floor forces vs time, like the thesis's.

Uses matplotlib's object API (``matplotlib.figure.Figure`` with the Agg canvas), so
it needs no display and never touches pyplot's global state. Any number of joints:
the state is the ABSOLUTE (θ_1…θ_n, θ̇_1…θ̇_n) of the result.
"""

from __future__ import annotations

from . import glossary as G
from .io import atomic_write

__all__ = ["plot_result", "result_figure"]


def result_figure(result, title=None, joint_names=None):
    """The figure of :func:`plot_result`: absolute state (top), input and external joint
    torques (middle), floor forces grf_x and grf_z (bottom).

    Parameters
    ----------
    result : SimulationResult
        Any number of joints n: ``result.x`` has shape (N, 2n), ABSOLUTE angles (rad) and
        rates (rad/s); ``result.tau_dist`` (N, n) N·m on the RELATIVE joints.
    title : str, optional
    joint_names : sequence of str, optional
        n joint names for the external-torque legend (default 'joint 1' …).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    n = result.x.shape[1] // 2
    joints = list(joint_names) if joint_names is not None else [f"joint {j + 1}" for j in range(n)]
    fig = Figure(figsize=(8, 9), layout="constrained")
    ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True)
    t = result.t
    labels = [f"θ{i + 1} [rad]" for i in range(n)] + [f"dθ{i + 1}/dt [rad/s]" for i in range(n)]
    for i, lab in enumerate(labels):
        ax1.plot(t, result.x[:, i], label=lab)
    ax1.set_ylabel("state (absolute angles)")
    ax1.legend(loc="upper right", fontsize=8)
    for i, name in enumerate(G.input_names(result.nu)):
        ax2.plot(t, result.u[:, i], label=f"{name} [N·m]")
    for j, joint in enumerate(joints):
        if result.tau_dist[:, j].any():
            ax2.plot(t, result.tau_dist[:, j], "--", label=f"external torque on the {joint} joint [N·m]")
    ax2.set_ylabel("input")
    ax2.legend(loc="upper right", fontsize=8)
    ax3.plot(t, result.grf[:, 0], label=f"horizontal {G.GRF_X} [N]")
    ax3.plot(t, result.grf[:, 1], label=f"vertical {G.GRF_Z} [N] (up)")
    bad = ~result.feasibility.feasible  # judged at the integrator's own instants
    if bad.any():
        st = result.steps
        ax3.plot(st.t[bad], st.grf[bad, 1], "rx", ms=3, label="infeasible contact")
    ax3.set_ylabel("floor force on the legs")
    ax3.set_xlabel("time [s]")
    ax3.legend(loc="upper right", fontsize=8)
    for ax in (ax1, ax2, ax3):
        ax.grid(True, alpha=0.3)
    mode = "linear" if result.linear else "nonlinear"
    head = title or f"{result.model_name} ({mode}, {result.integrator}, {result.control_mode})"
    fig.suptitle(f"{head}: {result.outcome}")
    return fig


def plot_result(result, path, force=False, title=None, joint_names=None):
    """Write a PNG with the absolute state (top), input (middle) and floor forces (bottom).

    Parameters
    ----------
    result : SimulationResult
        Any number of joints (see :func:`result_figure`).
    path : str or Path
        Output PNG, written atomically; an existing file is replaced only with ``force``.
    title : str, optional
    joint_names : sequence of str, optional
        Names of the n joints for the legend (``model.joint_names``).

    Returns
    -------
    Path
    """
    fig = result_figure(result, title=title, joint_names=joint_names)
    return atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=100), force=force, binary=True)
