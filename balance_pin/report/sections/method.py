"""Section: how the report was computed (commands, timings, simulator, files, environment)."""

from __future__ import annotations

from ...glossary import FALL_LIMIT, FRICTION_MU, GRF_X, GRF_Z, SETTLE_ANGLE, SETTLE_HOLD

__all__ = ["method_section"]


def method_section(doc, f, rep, command, env, csv_columns):
    """``csv_columns``: the per-run CSV header (``SimulationResult.columns`` names), or () if none written."""
    doc.h(1, "How this was computed")
    t = rep.timings
    nan = float("nan")
    files = ("CSV per run in `csv/` (header: " + ", ".join(csv_columns) + "; SI units, absolute angles); "
             if csv_columns else "Per-run CSVs: written with `--csv` (not in this run); ")
    doc.bullets([
        f"Command: `{command}`; wall time {rep.wall_time_s:.1f} s "
        f"(simulations {t.get('simulations', nan):.1f} s, sensitivity {t.get('sensitivity', nan):.1f} s, "
        f"figures {t.get('figures', nan):.1f} s"
        + "".join(f", {k} {v:.1f} s" for k, v in t.items() if k not in ("simulations", "sensitivity", "figures",
                                                                          "basins"))
        + f"); {len(rep.runs)} closed-loop runs and "
        f"{len(rep.sensitivity)} sensitivity variants"
        + (f"; basin maps {t.get('basins', nan):.1f} s, {sum(b.n_runs for b in f.basins.cells)} runs in "
           f"{len(f.basins.cells)} maps" if f.basins.cells else "") + ".",
        "Simulator: `balance_pin.sim.simulate.simulate`, nonlinear dynamics from Pinocchio's ABA, adaptive "
        "DOP853 (rtol 1e-9, atol 1e-11), controller evaluated at every integrator stage (continuous-time "
        "feedback, as the thesis's Simulink diagrams), samples every 0.01 s, 10 s, fall limit "
        f"{FALL_LIMIT:.4f} rad (π/2); linear runs integrate ẋ = A x + B u of the same linearization the LQR "
        "is designed on.",
        f"Stabilized: did not fall and |θ1|, |θ2| < {SETTLE_ANGLE:g} rad for the last {SETTLE_HOLD:g} s of the run.",
        "Floor forces: Pinocchio RNEA, the spatial force the ankle joint transmits to the legs; "
        f"feasibility: {GRF_Z} > 0, |{GRF_X}| ≤ {FRICTION_MU:g} {GRF_Z}, |CoP| ≤ stance/2 with the stance width = "
        "the hip breadth of the anthropometric table.",
        files + "every outcome, verdict and finding in `summary.json`.",
        "Environment: " + ", ".join(f"{k} {v}" for k, v in env.items()) + ".",
    ])
    ic = f.integrator
    if ic is not None:
        rows = [list(c) for c in ic.changed]
        doc.p(f"Integrator cross-check (`--full`): every scenario run repeated with fixed-step RK4 at 1 ms; "
              f"largest angle difference on runs with the same outcome {ic.worst_same_outcome_rad:.2e} rad; "
              f"{len(rows)} runs changed outcome, {ic.flips} of them between stabilizing and not"
              + (" (the others only between 'fell' and 'diverged': the adaptive integrator stops "
                 "when the dynamics blow up, RK4 steps on until the fall limit)" if rows and not ic.flips else "")
              + (":" if rows else "."))
        if rows:
            doc.table(["model", "scenario", "system", "RK4", "adaptive"], rows)
