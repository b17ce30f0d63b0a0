"""Findings of the feasible-control study (issue 8 §3–4), read from measured data.

The maps behind them take hours of MPC (``tools/reference_set.py``,
``tools/bench_feasible.py``); the report does not re-run them. It reads the JSON they
wrote into ``docs/data/`` (with the command that produced each and when), and re-runs a
handful of recorded cells live through :func:`feasible_run` — the one definition of a
feasible-balance run, used by the bench too — to show the data still agree with the
library; if a cell disagrees the findings say the data are stale.

Every state here is ABSOLUTE (θ1 legs, θ2 upper body from the upward vertical, rad;
rates rad/s); torque limits N·m per input (ankle, hip); times s.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from .. import glossary as G

__all__ = ["DATA_DIR", "BODIES", "GRID", "TORQUE_LIMIT", "CONFIGS", "feasible_run", "make_feasible_controller",
           "FeasibleFindings", "feasible_findings", "recheck_cells", "draw_feasible_figures", "load_body"]

#: docs/data of the checkout (an installed package without the repository has no data).
DATA_DIR = Path(__file__).resolve().parents[2] / "docs" / "data"
DATA_DIR = DATA_DIR if DATA_DIR.is_dir() else Path(__file__).with_name("data")  # else the wheel's copy (report/data)
#: Bodies of the study (actuation 'ankle+hip').
BODIES = ("thesis-case2", "subject-prisms")
#: The issue's grid: GRID × GRID starts over ±RANGE rad, zero velocity, T_FINAL s.
GRID, RANGE, T_FINAL = 21, 0.6, 5.0
#: N·m at ankle and hip (test values of the study, the same for every controller and the reference).
TORQUE_LIMIT = (150.0, 150.0)
#: Controller configurations 'name:delay_s' in the order of the tables.
CONFIGS = ("lqr:0", "mpc:0", "contact-mpc:0", "lqr:0.15", "lqr-predictor:0.15", "mpc:0.15", "contact-mpc:0.15")
#: Integrator step (s) and the zero-order-hold rate (Hz) of every run.
STEP, RATE = 0.005, 50.0


def make_feasible_controller(model, name, delay, torque_limit=TORQUE_LIMIT):
    """The study's controller ``name`` for ``model``, designed with the torque limit; the
    predictor-based ones (lqr-predictor, contact-mpc) predict over ``delay`` s."""
    from ..control import make_controller  # noqa: PLC0415 - the report imports controllers lazily

    opts = {}
    if name in ("contact-mpc", "lqr-predictor"):
        opts["torque_limit"] = tuple(torque_limit)
    elif name == "mpc":
        opts["torque_limit"] = float(min(torque_limit))
    if name == "lqr-predictor" or (name == "contact-mpc" and delay > 0):
        opts["delay"] = float(delay)
    return make_controller(name, model, **opts)


def feasible_run(model, name, delay, x0, torque_limit=TORQUE_LIMIT, t_final=T_FINAL, dt=STEP):
    """One run of the study through :func:`balance_pin.simulate`.

    ``simulate(model, controller, x0, t_final, integrator='rk4', dt=dt,
    control_mode='zoh', control_rate=50, torque_limit=torque_limit, delay=delay)``:
    the controller sees the ABSOLUTE state x(t − delay) (rad, rad/s); its verdict
    ``result.feasible_recovery`` (stabilized AND unilateral, friction, CoP and torque
    held at every integrator step) is the study's.

    Returns
    -------
    (SimulationResult, Controller)
    """
    from ..sim.simulate import simulate  # noqa: PLC0415

    c = make_feasible_controller(model, name, delay, torque_limit)
    r = simulate(model, c, x0=np.asarray(x0, float), t_final=t_final, integrator="rk4", dt=dt,
                 control_mode="zoh", control_rate=RATE, torque_limit=tuple(torque_limit), delay=float(delay))
    return r, c


@dataclasses.dataclass(frozen=True)
class ControllerBasin:
    """One controller's feasible basin on a body's grid."""

    config: str
    controller: str
    delay: float  # s
    feasible: tuple  # (grid, grid) of bool, [i][j] from (theta[i], theta[j])
    n_feasible: int
    in_reference: int | None
    fraction_of_reference: float | None
    outside_reference: int | None
    soft_runs: int  # runs whose contact-mpc used the soft fallback at least once
    feasible_soft_runs: int
    disagreements: int  # cells where the fast screen and simulate's verdict differ
    wall_time_s: float
    runs: int


@dataclasses.dataclass(frozen=True)
class BodyFeasible:
    model: str
    grid: int
    range: float
    theta: tuple
    torque_limit: tuple
    t_final: float
    reference: tuple | None  # (grid, grid) of bool
    reference_cells: int | None
    reference_wall_s: float | None
    reference_solves: int | None
    reference_command: str | None
    reference_created: str | None
    basins: tuple  # ControllerBasin
    command: str | None
    created: str | None
    files: tuple


@dataclasses.dataclass(frozen=True)
class PushCurve:
    model: str
    heights_m: tuple
    curves: dict  # config -> tuple of N·s
    command: str | None
    created: str | None
    identity_error: float | None  # max relative error of the impulse-energy identity
    j_max: float = 200.0  # N·s, upper end of the bisection
    steps: int = 7  # halvings


@dataclasses.dataclass(frozen=True)
class Recheck:
    model: str
    config: str
    start: tuple  # (θ1, θ2) rad
    stored: bool
    live: bool
    outcome: str
    wall_s: float

    @property
    def agree(self):
        return self.stored == self.live


@dataclasses.dataclass(frozen=True)
class FeasibleFindings:
    bodies: tuple  # BodyFeasible
    pushes: tuple  # PushCurve
    rechecks: tuple  # Recheck
    figures: tuple  # file names in figures/
    data_dir: str
    missing: tuple  # data files not found

    @property
    def stale(self):
        return any(not r.agree for r in self.rechecks)


def _read(path):
    with open(path) as fh:
        return json.load(fh)


def _grid(rows):
    return tuple(tuple(bool(v) for v in row) for row in rows)


def load_body(model, grid=GRID, data_dir=DATA_DIR):
    """:class:`BodyFeasible` of ``model`` from docs/data (None if the basin file is missing)."""
    data_dir = Path(data_dir)
    bp_ = data_dir / f"basins-{model}-{grid}x{grid}.json"
    rp = data_dir / f"reference-{model}-{grid}x{grid}.json"
    if not bp_.exists():
        return None
    b = _read(bp_)
    r = _read(rp) if rp.exists() else None
    ref = np.array(r["feasible"], bool) if r else None
    basins = []
    for cfg in CONFIGS:
        e = b["results"].get(cfg)
        if e is None:
            continue
        name, tau = cfg.split(":")
        feas = np.array(e["feasible"], bool)
        cells = e.get("cells", [])
        basins.append(ControllerBasin(
            config=cfg, controller=name, delay=float(tau), feasible=_grid(feas), n_feasible=int(feas.sum()),
            in_reference=None if ref is None else int((feas & ref).sum()),
            fraction_of_reference=None if ref is None else float((feas & ref).sum() / max(ref.sum(), 1)),
            outside_reference=None if ref is None else int((feas & ~ref).sum()),
            soft_runs=int(e.get("runs_with_soft_fallback", 0)),
            feasible_soft_runs=int(e.get("feasible_runs_with_soft_fallback", 0)),
            disagreements=int(e.get("screen_disagreements", 0)), wall_time_s=float(e["wall_time_s"]),
            runs=int(e.get("runs", len(cells)))))
    return BodyFeasible(
        model=model, grid=int(b["grid"]), range=float(b["range"]), theta=tuple(b["theta"]),
        torque_limit=tuple(b["torque_limit"]), t_final=float(b["t_final"]),
        reference=None if ref is None else _grid(ref), reference_cells=None if ref is None else int(ref.sum()),
        reference_wall_s=None if r is None else float(r["wall_time_s"]),
        reference_solves=None if r is None else r.get("solves"),
        reference_command=None if r is None else r.get("command"),
        reference_created=None if r is None else r.get("created_utc"),
        basins=tuple(basins), command=b.get("command"), created=b.get("created_utc"),
        files=tuple(p.name for p in (bp_, rp) if p.exists()))


def load_push(model, data_dir=DATA_DIR):
    p = Path(data_dir) / f"push-{model}.json"
    if not p.exists():
        return None
    d = _read(p)
    return PushCurve(model=model, heights_m=tuple(d["heights_m"]),
                     curves={k: tuple(v) for k, v in d["largest_push_Ns"].items()},
                     command=d.get("command"), created=d.get("created_utc"),
                     identity_error=d.get("impulse_energy_identity_max_rel_error"),
                     j_max=float(d.get("bisection", {}).get("j_max_Ns", 200.0)),
                     steps=int(d.get("bisection", {}).get("steps", 7)))


def recorded_cells(data_dir, model, config, grid=GRID):
    """[(θ1, θ2, stored feasible?, record)] of every cell of ``config`` in the stored map."""
    b = _read(Path(data_dir) / f"basins-{model}-{grid}x{grid}.json")
    th, g = b["theta"], int(b["grid"])
    cells = b["results"][config]["cells"]
    return [(th[k // g], th[k % g], bool(c["feasible"]), c) for k, c in enumerate(cells)]


def pick_cells(data_dir, model, config, grid=GRID):
    """A recorded feasible recovery (the one farthest from upright) and a recorded failure
    (the farthest from upright: it falls fast, the cheapest to re-run), or fewer."""
    cells = recorded_cells(data_dir, model, config, grid)
    far = sorted(cells, key=lambda c: -(c[0] ** 2 + c[1] ** 2))
    ok = [c for c in far if c[2]]
    bad = [c for c in far if not c[2]]
    return [c[:3] for c in (ok[:1] + bad[:1])]


def recheck_cells(model_name, config, cells, torque_limit=TORQUE_LIMIT):
    """Re-run (θ1, θ2, stored) cells live with :func:`feasible_run`; tuple of :class:`Recheck`."""
    from ..body.registry import load  # noqa: PLC0415

    model = load(model_name, actuation="ankle+hip")
    name, tau = config.split(":")
    out = []
    for a, b, stored in cells:
        t0 = time.perf_counter()
        r, _ = feasible_run(model, name, float(tau), (a, b, 0.0, 0.0), torque_limit)
        out.append(Recheck(model_name, config, (float(a), float(b)), bool(stored), bool(r.feasible_recovery),
                           r.outcome, time.perf_counter() - t0))
    return tuple(out)


#: Controllers re-run live by the report (quick: the LQR only).
RECHECK_CONFIGS = {"quick": ("lqr:0",), "default": ("lqr:0", "contact-mpc:0")}


def feasible_findings(data_dir=DATA_DIR, recheck="default", grid=None):
    """:class:`FeasibleFindings` from the JSON in ``data_dir`` (maps on ``grid``, default
    :data:`GRID`); ``recheck`` 'quick', 'default' or None (no live runs)."""
    data_dir = Path(data_dir)
    grid = GRID if grid is None else grid
    bodies, pushes, missing, checks = [], [], [], []
    for m in BODIES:
        push = load_push(m, data_dir)
        if push is None:
            missing.append(f"push-{m}.json")
        else:
            pushes.append(push)
        body = load_body(m, grid, data_dir)
        if body is None:
            missing.append(f"basins-{m}-{grid}x{grid}.json")
            continue
        if body.reference is None:
            missing.append(f"reference-{m}-{grid}x{grid}.json")
        bodies.append(body)
        if recheck:
            for cfg in RECHECK_CONFIGS[recheck]:
                if any(bs.config == cfg for bs in body.basins):
                    checks.extend(recheck_cells(m, cfg, pick_cells(data_dir, m, cfg, grid), body.torque_limit))
    return FeasibleFindings(tuple(bodies), tuple(pushes), tuple(checks), (), str(data_dir), tuple(missing))


def figure_name(model):
    return f"feasible_basins_{model}.png"


PUSH_FIGURE = "feasible_push.png"


def draw_feasible_figures(ff, fig_dir):
    """One figure per body (a panel per controller, the reference outlined) and the push
    curve; returns ``ff`` with the file names written into ``fig_dir``."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    from ..io import atomic_write  # noqa: PLC0415

    fig_dir = Path(fig_dir)
    names = []
    for body in ff.bodies:
        n = len(body.basins)
        cols = min(4, n)
        rows = -(-n // cols)
        fig, axes = plt.subplots(rows, cols, figsize=(max(3.1 * cols, 5.6), 3.0 * rows + 0.4), squeeze=False)
        th = np.asarray(body.theta)
        step = th[1] - th[0] if th.size > 1 else 1.0
        ext = (th[0] - step / 2, th[-1] + step / 2) * 2
        for ax, bs in zip(axes.flat, body.basins):
            feas = np.array(bs.feasible, float)
            ax.imshow(feas.T, origin="lower", extent=ext, cmap="Greens", vmin=0, vmax=1.3, interpolation="nearest")
            if body.reference is not None:
                ax.contour(th, th, np.array(body.reference, float).T, levels=[0.5], colors="k", linewidths=1.2,
                           linestyles="--")
            frac = "" if bs.fraction_of_reference is None else f", {100 * bs.fraction_of_reference:.0f} % of ref."
            ax.set_title(f"{bs.controller}, τ = {1000 * bs.delay:.0f} ms\n{bs.n_feasible} cells{frac}", fontsize=8)
            ax.set_xlabel("θ1 (rad)", fontsize=8)
            ax.set_ylabel("θ2 (rad)", fontsize=8)
            ax.tick_params(labelsize=7)
        for ax in list(axes.flat)[n:]:
            ax.axis("off")
        fig.suptitle(f"{body.model}: feasible recoveries (green) on {body.grid}×{body.grid}\n"
                     "dashed: the trajectory-optimization reference set", fontsize=9)
        fig.tight_layout()
        name = figure_name(body.model)
        atomic_write(fig_dir / name, lambda fh, fig=fig: fig.savefig(fh, format="png", dpi=110), force=True,
                     binary=True)
        plt.close(fig)
        names.append(name)
    if ff.pushes:
        fig, axes = plt.subplots(1, len(ff.pushes), figsize=(4.6 * len(ff.pushes), 3.4), squeeze=False)
        for ax, pc in zip(axes.flat, ff.pushes):
            for cfg, curve in pc.curves.items():
                name, tau = cfg.split(":")
                ax.plot(pc.heights_m, curve, "o-" if float(tau) == 0 else "s--",
                        label=f"{name}, τ = {1000 * float(tau):.0f} ms")
            ax.set_xlabel("push height above the ankle (m)")
            ax.set_ylabel("largest feasible impulse (N·s)")
            ax.set_title(pc.model, fontsize=9)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
        fig.tight_layout()
        atomic_write(fig_dir / PUSH_FIGURE, lambda fh: fig.savefig(fh, format="png", dpi=110), force=True,
                     binary=True)
        plt.close(fig)
        names.append(PUSH_FIGURE)
    return dataclasses.replace(ff, figures=tuple(names))


def delay_label(tau):
    return "none" if tau == 0 else f"{1000 * tau:.0f} ms"


SETTLE = (G.SETTLE_ANGLE, G.SETTLE_RATE, G.SETTLE_HOLD)
