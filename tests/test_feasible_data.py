"""The measured feasible-balance data (docs/data/) against the library today.

The 21×21 maps of tools/bench_feasible.py take hours; here a few recorded cells per
controller (a recovered one and a failed one, the cheapest of each kind) are re-run
through ``simulate`` and must give the stored verdict; contact-mpc's recovered runs are
re-checked by the independent floor-force code (``floor_forces`` on the result's own
integrator steps, accelerations from ``pin.aba``); the push tool's impulse → velocity map
is checked against a short finite push in ``simulate`` and the impulse–energy identity.
"""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

import balance_pin as bp
from balance_pin import glossary as G
from balance_pin.dynamics import coordinates as coords
from balance_pin.dynamics.forces import feasibility, floor_forces
from balance_pin.report.feasible_findings import (
    DATA_DIR, GRID, TORQUE_LIMIT, feasible_findings, feasible_run, pick_cells, recheck_cells)

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
from bench_feasible import impulse_energy_error, push_velocity  # noqa: E402

BODY = "thesis-case2"
BASINS = DATA_DIR / f"basins-{BODY}-{GRID}x{GRID}.json"
#: configurations re-run here (mpc's runs cost 20–40 s each: the report's data cover it)
CONFIGS = ("lqr:0", "lqr:0.15", "lqr-predictor:0.15", "contact-mpc:0", "contact-mpc:0.15")


@pytest.fixture(scope="module")
def stored():
    with open(BASINS) as fh:
        return json.load(fh)


@pytest.fixture(scope="module")
def body():
    return bp.load(BODY, actuation="ankle+hip")


def test_data_files_present_with_provenance(stored):
    """The 21×21 map and its reference exist, on the issue's grid, with their command."""
    assert stored["grid"] == GRID and stored["range"] == pytest.approx(0.6) and stored["t_final"] == 5.0
    assert stored["command"].startswith("python tools/bench_feasible.py")
    ref = json.load(open(DATA_DIR / f"reference-{BODY}-{GRID}x{GRID}.json"))
    assert ref["grid"] == GRID and ref["command"].startswith("python tools/reference_set.py")
    assert ref["check_errors"][0] < 1e-8 and ref["check_errors"][1] < 1e-8  # CasADi chain vs pin.aba / RNEA
    assert np.array(ref["feasible"]).shape == (GRID, GRID)


def test_warm_started_reference_contains_the_cold_one():
    """The outward, warm-started reference (this session) on the last session's 7×7 grid
    (same problem: 50 intervals, same limits) finds every start the cold straight-line
    solves found, and more: it is a tighter lower bound, never a looser one."""
    cold = json.load(open(DATA_DIR / f"reference-{BODY}-7x7.json"))
    warm = json.load(open(DATA_DIR / f"reference-{BODY}-7x7-warm.json"))
    assert cold["intervals"] == warm["intervals"] == 50 and warm["warm"] and cold["torque_limit"] == warm["torque_limit"]
    c, w = np.array(cold["feasible"], bool), np.array(warm["feasible"], bool)
    assert not np.any(c & ~w)
    assert w.sum() > c.sum()
    # the 21×21 grid shares (θ1, θ2) ∈ {−0.6, 0, 0.6}² with the 7×7: the same verdicts as the warm 7×7
    big = np.array(json.load(open(DATA_DIR / f"reference-{BODY}-{GRID}x{GRID}.json"))["feasible"], bool)
    np.testing.assert_array_equal(big[np.ix_([0, 10, 20], [0, 10, 20])], w[np.ix_([0, 3, 6], [0, 3, 6])])


@pytest.mark.parametrize("config", CONFIGS)
def test_recorded_cells_still_agree(stored, config):
    """A recorded feasible recovery and a recorded failure of ``config`` re-run live give
    the stored verdict (exact: a boolean)."""
    if config not in stored["results"]:
        pytest.fail(f"{config} not in {BASINS.name}: re-run tools/bench_feasible.py")
    cells = pick_cells(DATA_DIR, BODY, config)
    assert any(c[2] for c in cells) and any(not c[2] for c in cells), "need one recovered and one failed cell"
    for r in recheck_cells(BODY, config, cells, stored["torque_limit"]):
        assert r.live == r.stored, f"{config} at {r.start}: stored {r.stored}, now {r.live} ({r.outcome})"


def test_contact_mpc_recovery_rechecked_by_floor_forces(body):
    """contact-mpc's recorded recovery farthest from upright, re-run: at EVERY integrator
    step, RNEA's floor force (``floor_forces`` with q̈ from ``pin.aba`` at the step's state
    and applied input, not the simulator's stored accelerations) has grf_z > 0,
    |grf_x| ≤ μ grf_z, the CoP inside the base of support, and |u| ≤ 150 N·m; it settles
    within 0.01 rad."""
    (a, b, ok), = [c for c in pick_cells(DATA_DIR, BODY, "contact-mpc:0") if c[2]]
    r, c = feasible_run(body, "contact-mpc", 0.0, (a, b, 0.0, 0.0))
    assert r.feasible_recovery
    n = body.n_joints
    s = r.steps
    xr = s.x @ coords.state_transform(n)[1].T
    q, v = xr[:, :n], xr[:, n:]
    acc = np.array([body.forward_dynamics(q[i], v[i], s.u[i]) for i in range(len(s.t))])
    ff = floor_forces(body, q, v, acc)
    assert np.all(ff.force[:, 1] > 0)
    assert np.all(np.abs(ff.force[:, 0]) <= G.FRICTION_MU * ff.force[:, 1])
    lo, hi = body.spec.base_of_support
    assert np.all((ff.cop >= lo) & (ff.cop <= hi))
    assert np.all(np.abs(s.u) <= np.asarray(TORQUE_LIMIT) + 1e-9)
    assert feasibility(ff, model=body, t=s.t).all_feasible
    # the simulator's own step trace is the same force to 1e-6 N
    np.testing.assert_allclose(ff.force, s.grf, atol=1e-6)
    assert np.all(np.abs(s.x[-1, :n]) < G.SETTLE_ANGLE)
    assert not any(k == "soft" for _, k in c.fallbacks)


@pytest.mark.parametrize("height", [0.46, 0.93, 1.18, 1.43])
def test_push_velocity_against_a_short_push(body, height):
    """Δv of an impulse J = 10 N·s at ``height`` m above the ankle equals the state after
    a 0.5 ms push of J/0.5 ms N in ``simulate`` (no control) to 1 % of |Δv| (the push's
    finite duration lets gravity and the motion act for 0.5 ms), and satisfies the
    impulse–energy identity KE = ½ J v_p to 1e-12 (relative)."""
    J, d = 10.0, 5e-4
    x_imp = push_velocity(body, height, J)
    l1 = body.description.l1
    link, h = ("legs", height) if height < l1 else ("upper", height - l1)
    r = bp.simulate(body, None, x0=np.zeros(4), t_final=d, pushes=[(J / d, 0.0, d, h, link)],
                    integrator="rk4", dt=1e-5, sample_dt=d)
    dv = x_imp[2:]
    np.testing.assert_allclose(r.x[-1, 2:], dv, atol=0.01 * np.abs(dv).max())
    assert impulse_energy_error(body, height, J) < 1e-12


def test_findings_read_the_data():
    """The report's findings read the stored maps: counts equal the JSON's, the fractions
    of the reference are recomputed from the two files."""
    ff = feasible_findings(recheck=None)
    b = next(x for x in ff.bodies if x.model == BODY)
    _, stored = merged_results(BODY)
    ref = np.array(json.load(open(DATA_DIR / f"reference-{BODY}-{GRID}x{GRID}.json"))["feasible"], bool)
    for bs in b.basins:
        feas = np.array(stored[bs.config][0]["feasible"], bool)
        assert bs.n_feasible == feas.sum() and bs.in_reference == (feas & ref).sum()
        assert bs.fraction_of_reference == pytest.approx((feas & ref).sum() / ref.sum(), abs=1e-15)


# -- every body's stored maps: consistency, mirror symmetry, live re-runs --------------------------

from balance_pin.report.feasible_findings import (  # noqa: E402
    BODIES, CONFIGS as STUDY_CONFIGS, basin_files, load_body, load_push, merged_results, push_files)
from balance_pin.report.writer import Document  # noqa: E402
from balance_pin.report.sections.feasible_control import NOT_MEASURED, feasible_control_section  # noqa: E402


def _reference(model):
    return np.array(json.load(open(DATA_DIR / f"reference-{model}-{GRID}x{GRID}.json"))["feasible"], bool)


def _mirror(a):
    """(θ1, θ2) → (−θ1, −θ2) on the grid: index (i, j) → (g−1−i, g−1−j)."""
    return np.asarray(a)[::-1, ::-1]


@pytest.mark.parametrize("model", BODIES)
def test_reference_on_the_grid_and_mirror_symmetric(model):
    """Each body's 21×21 reference exists on the issue's grid, its CasADi chain agreed with
    pin.aba / floor_forces to 1e-8, it is symmetric under (θ1, θ2) → (−θ1, −θ2) (the frontal
    body and its ±w/2 base of support are), holds upright (0, 0) and not the corner
    (0.6, −0.6) of opposite leans (a 0.6 rad lean of the legs with the trunk 0.6 rad the
    other way puts the CoM beyond any ankle torque the floor can carry)."""
    r = json.load(open(DATA_DIR / f"reference-{model}-{GRID}x{GRID}.json"))
    assert r["model"] == model and r["grid"] == GRID and r["range"] == pytest.approx(0.6)
    assert r["torque_limit"] == list(TORQUE_LIMIT) and r["t_final"] == 5.0
    assert max(r["check_errors"]) < 1e-8
    ref = np.array(r["feasible"], bool)
    assert ref.shape == (GRID, GRID)
    np.testing.assert_array_equal(ref, _mirror(ref))
    assert ref[GRID // 2, GRID // 2] and not ref[-1, 0]
    assert r["fraction"] == pytest.approx(ref.sum() / GRID ** 2, abs=1e-12)


@pytest.mark.parametrize("model", BODIES)
def test_stored_maps_consistent_with_their_cells_and_the_reference(model):
    """For every controller map of the body (every basin file, merged): the (21, 21) verdict
    grid equals the per-cell records (grid order, θ1 major), n_feasible is its count, the
    map is mirror symmetric, every recovered cell is in the reference or counted as outside
    it, and a fraction the bench stored equals the one recomputed from the two grids (1e-12)."""
    header, results = merged_results(model)
    assert header is not None, f"no basin file for {model}"
    ref = _reference(model)
    body = load_body(model)
    by_cfg = {b.config: b for b in body.basins}
    assert results, f"no controller map for {model}"
    for cfg, (e, fname) in results.items():
        feas = np.array(e["feasible"], bool)
        assert feas.shape == (GRID, GRID), (fname, cfg)
        cells = np.array([c["feasible"] for c in e["cells"]], bool).reshape(GRID, GRID)
        np.testing.assert_array_equal(cells, feas, err_msg=f"{fname} {cfg}")
        assert e["n_feasible"] == feas.sum()
        np.testing.assert_array_equal(feas, _mirror(feas), err_msg=f"{fname} {cfg}")
        # every recovered run is a stabilized one (the verdict needs both)
        assert all(c["outcome"] == G.STABILIZED for c in e["cells"] if c["feasible"]), (fname, cfg)
        inside, outside = int((feas & ref).sum()), int((feas & ~ref).sum())
        assert inside + outside == feas.sum()
        if "fraction_of_reference" in e:
            assert e["fraction_of_reference"] == pytest.approx(inside / ref.sum(), abs=1e-12)
            assert e["feasible_outside_reference"] == outside
        if cfg in by_cfg:
            b = by_cfg[cfg]
            assert (b.in_reference, b.outside_reference) == (inside, outside)
            assert b.fraction_of_reference == pytest.approx(inside / ref.sum(), abs=1e-15)


def test_mpc_maps_read_on_the_same_grid():
    """thesis-case2's box-FDDP maps (mpc, with and without delay) are read by the findings
    (from ``basins-thesis-case2-21x21-mpc.json``, or from the main file once the lead has
    merged the two ``results``), on the same grid and limits (merged_results refuses a file
    on another grid); where both files hold a configuration, the two entries are the same
    verdicts."""
    header, results = merged_results(BODY)
    assert {"mpc:0", "mpc:0.15"} <= set(results)
    b = load_body(BODY)
    assert {"mpc:0", "mpc:0.15"} <= {x.config for x in b.basins}
    assert [x.config for x in b.basins] == [c for c in STUDY_CONFIGS if c in {x.config for x in b.basins}]
    files = basin_files(BODY)
    assert files[0].name == BASINS.name
    docs = [json.load(open(f))["results"] for f in files]
    for cfg in results:
        grids = [np.array(d[cfg]["feasible"], bool) for d in docs if cfg in d]
        for g in grids[1:]:
            np.testing.assert_array_equal(g, grids[0], err_msg=cfg)


def test_merge_refuses_a_map_on_other_limits(tmp_path):
    """A second basin file of the body with another torque limit is not merged: ValueError
    naming both files and the differing key; the same file on the same grid merges, the
    main file's entry read first."""
    import shutil
    main = tmp_path / BASINS.name
    shutil.copy(BASINS, main)
    other = json.load(open(BASINS))
    other["results"] = {"lqr:0": dict(other["results"]["lqr:0"], n_feasible=-1)}
    (tmp_path / f"basins-{BODY}-{GRID}x{GRID}-x.json").write_text(json.dumps(other))
    _, res = merged_results(BODY, GRID, tmp_path)
    assert res["lqr:0"][1] == BASINS.name
    assert res["lqr:0"][0]["n_feasible"] == json.load(open(BASINS))["results"]["lqr:0"]["n_feasible"] >= 0
    other["torque_limit"] = [100.0, 100.0]
    (tmp_path / f"basins-{BODY}-{GRID}x{GRID}-x.json").write_text(json.dumps(other))
    with pytest.raises(ValueError, match=r"basins-thesis-case2-21x21-x\.json.*torque_limit"):
        merged_results(BODY, GRID, tmp_path)


@pytest.mark.parametrize("config", ["lqr:0", "lqr-predictor:0.15", "contact-mpc:0"])
def test_subject_prisms_cells_still_agree(config):
    """subject-prisms: a recorded feasible recovery and a recorded failure of ``config``
    (the ones farthest from upright), and the MIRROR image of the recovered one, re-run live
    through ``simulate``, give the stored verdict (a boolean, exact). The mirror run is the
    check of the bench's symmetry shortcut: it is not what the bench ran."""
    model = "subject-prisms"
    cells = pick_cells(DATA_DIR, model, config)
    assert any(c[2] for c in cells) and any(not c[2] for c in cells)
    ok = next(c for c in cells if c[2])
    cells = cells + [(-ok[0], -ok[1], True)]
    for r in recheck_cells(model, config, cells):
        assert r.live == r.stored, f"{config} at {r.start}: stored {r.stored}, now {r.live} ({r.outcome})"


def test_mpc_cell_rerun_with_a_fresh_controller(body):
    """The bench builds the box-FDDP mpc once per configuration and resets it between cells
    (its LQR-region estimate was most of a cell's cost). A recorded mpc recovery re-run
    through ``simulate`` with a freshly built controller gives the stored verdict, and the
    bench's cached controller gives the same trajectory to 1e-12 rad."""
    import bench_feasible as B
    (a, b, ok), = [c for c in pick_cells(DATA_DIR, BODY, "mpc:0") if c[2]]
    fresh, _ = feasible_run(body, "mpc", 0.0, (a, b, 0.0, 0.0))
    assert fresh.feasible_recovery == ok
    cached, _ = B.run_cell(body, "mpc", 0.0, [a, b, 0.0, 0.0])
    cached2, _ = B.run_cell(body, "mpc", 0.0, [a, b, 0.0, 0.0])  # the same object, reset by simulate
    for r in (cached, cached2):
        np.testing.assert_allclose(r.x, fresh.x, atol=1e-12)


# -- push curves ---------------------------------------------------------------------------------

@pytest.mark.parametrize("model", BODIES)
def test_push_files_consistent(model):
    """Every push value lies in [0, j_max − resolution] of its bisection and is a multiple of
    the resolution (bisection from 0 lands on the grid j_max/2^steps); where two files bisect
    the same push, the two agree: a narrow bracket's top value (every halving succeeded) is
    ≤ the wider one's result, and two edges found agree within the coarser resolution."""
    pc = load_push(model)
    seen = {}
    for f in push_files(model):
        d = json.load(open(f))
        jm, st = d["bisection"]["j_max_Ns"], d["bisection"]["steps"]
        res = jm / 2 ** st
        assert d["model"] == model and d["torque_limit"] == list(TORQUE_LIMIT)
        for cfg, curve in d["largest_push_Ns"].items():
            assert len(curve) == len(d["heights_m"])
            for z, v in zip(d["heights_m"], curve):
                assert 0.0 <= v <= jm - res + 1e-9 and abs(v / res - round(v / res)) < 1e-9, (f.name, cfg, z, v)
                seen.setdefault((cfg, round(z, 6)), []).append((v, jm, res))
    for key, vals in seen.items():
        for v1, jm1, r1 in vals:
            for v2, jm2, r2 in vals:
                if v1 >= jm1 - r1 - 1e-9:  # at the top of its bracket: a lower bound only
                    assert v2 >= v1 - 1e-9 or v2 >= jm2 - r2 - 1e-9, key
                elif v2 < jm2 - r2 - 1e-9:
                    assert abs(v1 - v2) <= max(r1, r2) + 1e-9, key
    # the merged curve takes the bracket that found the edge
    cm = pc.points["contact-mpc:0"][pc.heights_m.index(0.46)]
    assert not cm.at_top and cm.j_max == 128.0


def test_push_curves_with_delay_stored():
    """mpc with 150 ms delay has a push curve on both bodies at the four heights; the plain
    LQR with the delay recovers no push on thesis-case2 (0 N·s at every height)."""
    for model in BODIES:
        d = json.load(open(DATA_DIR / f"push-{model}-delay.json"))
        assert d["heights_m"] == [0.46, 0.93, 1.18, 1.43]
        assert "mpc:0.15" in d["largest_push_Ns"]
        assert all(p is not None for p in load_push(model).points["mpc:0.15"])
    assert load_push(BODY).curves["lqr:0.15"] == (0.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("model", BODIES)
def test_lqr_push_edge_rerun_live(model):
    """The LQR's stored largest push at shoulder height (1.43 m), re-run live through
    ``simulate``: the stored impulse J* is a feasible recovery and J* + resolution is not
    (the bisection's bracket, exact verdicts)."""
    pc = load_push(model)
    p = pc.points["lqr:0"][pc.heights_m.index(1.43)]
    m = bp.load(model, actuation="ankle+hip")
    yes, _ = feasible_run(m, "lqr", 0.0, push_velocity(m, 1.43, p.value))
    no, _ = feasible_run(m, "lqr", 0.0, push_velocity(m, 1.43, p.value + p.resolution))
    assert yes.feasible_recovery and not no.feasible_recovery, (p.value, yes.outcome, no.outcome)


# -- the report's section ------------------------------------------------------------------------

def test_section_lists_every_combination_and_marks_the_missing(tmp_path):
    """The section has a row for every controller × delay of every body; with a data
    directory that holds only thesis-case2's main map, its reference and one push file,
    the configurations absent from it and the whole of subject-prisms read "not measured",
    and the measured rows show the counts recomputed from the cells."""
    import shutil
    for name in (f"basins-{BODY}-{GRID}x{GRID}.json", f"reference-{BODY}-{GRID}x{GRID}.json",
                 f"push-{BODY}.json"):
        shutil.copy(DATA_DIR / name, tmp_path / name)
    ff = feasible_findings(tmp_path, recheck=None)
    doc = Document("t")
    feasible_control_section(doc, ff)
    md = doc.markdown()
    main = json.load(open(tmp_path / f"basins-{BODY}-{GRID}x{GRID}.json"))["results"]
    rows = [ln for ln in md.splitlines() if ln.startswith("| `")]
    basin_rows = [ln for ln in rows if ln.count("|") == 11]
    assert len(basin_rows) == len(STUDY_CONFIGS)  # subject-prisms has no table but a "not measured" line
    for cfg, ln in zip(STUDY_CONFIGS, basin_rows):
        if cfg in main:
            assert f"| {main[cfg]['n_feasible']} |" in ln, ln
        else:
            assert NOT_MEASURED in ln, ln
    assert f"subject-prisms: {NOT_MEASURED} on this grid" in md
    assert f"subject-prisms: largest push {NOT_MEASURED}" in md
    # with the real data directory the wider bracket is read: the value the legs file
    # stores (on [0, 128] N·s at 0.46 m), not the narrow bracket's top
    wide = json.load(open(DATA_DIR / f"push-{BODY}-legs-contact-mpc.json"))
    j_wide = wide["largest_push_Ns"]["contact-mpc:0"][0]
    assert j_wide > 64 and wide["bisection"]["j_max_Ns"] == 128
    full = Document("t")
    feasible_control_section(full, feasible_findings(recheck=None))
    assert f"| `contact-mpc:0` | {j_wide:.0f} (on [0, 128]) |" in full.markdown()
    rows = [ln for ln in full.markdown().splitlines() if ln.startswith("| `contact-mpc:0` |")]
    assert len(rows) == 2 and not any("≥" in r for r in rows)  # one per body: the narrow bracket's top is not shown where the wide one found the edge
    # the plain LQR with 150 ms delay: every halving failed, the edge is below 1 N·s
    assert "| `lqr:0.15` | < 1 | < 1 | < 1 | < 1 |" in full.markdown()
