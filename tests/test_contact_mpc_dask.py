"""A contact-mpc feasible-basin map on a Dask cluster (a LocalCluster of 2 worker
processes): the same cells as the run in this process, through the API's ``executor`` and
the CLI's ``--scheduler``, and the same verdicts as the stored 21 × 21 study map at the
3 × 3 grid's points (θ = −0.6, 0, 0.6 rad are the 21 × 21 grid's columns 0, 10, 20).
The CLI's ``--scheduler`` run is the 2 × 2 map of the corners."""

import json

import numpy as np
import pytest

import balance_pin as bp
from balance_pin.cli import main
from balance_pin.report.feasible_findings import DATA_DIR
from balance_pin.studies.basin import basin_map

distributed = pytest.importorskip("distributed")

#: The study's runs (tools/bench_feasible.py): 5 s, RK4 5 ms, 50 Hz hold, 150 N·m.
OPTS = dict(t_final=5.0, dt=0.005, control_mode="zoh", control_rate=50.0, torque_limit=(150.0, 150.0))
#: The CLI's map on the 2 × 2 grid of the 3 × 3 map's corners (±0.6 rad), to keep the test short.
CLI = ["basin", "--model", "thesis-case2", "--actuation", "ankle+hip", "--controller", "contact-mpc", "--grid", "2",
       "--range", "0.6", "--t-final", "5", "--dt", "0.005", "--torque-limit", "150,150", "--control-mode", "zoh",
       "--control-rate", "50", "--no-lqr-outline", "--no-progress", "--json", "--force"]


@pytest.fixture(scope="module")
def case2():
    return bp.load("thesis-case2", actuation="ankle+hip")


@pytest.fixture(scope="module")
def local(case2):
    return basin_map(case2, "contact-mpc", grid=3, range_=0.6, compare_lqr=False, **OPTS)


def test_local_map_has_the_stored_verdicts(local):
    """The 3 × 3 map's feasible recoveries are the stored 21 × 21 map's at the same starts."""
    stored = json.load(open(DATA_DIR / "basins-thesis-case2-21x21.json"))
    cells = np.array(stored["results"]["contact-mpc:0"]["feasible"], bool)[np.ix_([0, 10, 20], [0, 10, 20])]
    np.testing.assert_array_equal(local.feasible_recovered, cells)
    assert cells.any() and not cells.all()  # both verdicts occur on these 9 cells


def test_dask_cluster_map_equals_the_local_run(case2, local, tmp_path, capsys):
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        remote = basin_map(case2, "contact-mpc", grid=3, range_=0.6, compare_lqr=False, executor=client, **OPTS)
        assert main(CLI + ["--scheduler", cluster.scheduler_address, "--out", str(tmp_path / "dask")]) == 0
        via_cli = json.loads(capsys.readouterr().out)
    np.testing.assert_array_equal(remote.labels, local.labels)
    np.testing.assert_array_equal(remote.feasible_recovered, local.feasible_recovered)
    np.testing.assert_array_equal(remote.event_time, local.event_time)
    assert "executor" in remote.info["engine"]
    corners = np.ix_([0, 2], [0, 2])
    assert via_cli["n_feasible_recovery"] == int(local.feasible_recovered[corners].sum())
    labels, n = np.unique(local.labels[corners], return_counts=True)
    assert {k: v for k, v in via_cli["counts"].items() if v} == dict(zip(labels.tolist(), n.tolist()))
