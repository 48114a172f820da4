"""Studies and the validation report on Dask: the same numbers as in one process.

A cluster start costs seconds, so there are two small tests in the default run (a local
cluster started by the study, and a running scheduler joined by address); the quick
validation report on two workers against the serial one is slow (``pytest -m slow``).
"""

from __future__ import annotations

import warnings

import pytest
from test_study import same_table, split_study, study_dict

from cutfem.study import read_results, run_study


def test_a_local_cluster_gives_the_serial_table_bit_for_bit(tmp_path):
    path = split_study(tmp_path)
    serial = run_study(path, out=tmp_path / "serial", scheduler="serial")
    dask = run_study(path, out=tmp_path / "dask", scheduler="local", workers=2)
    assert dask.scheduler == "local cluster, 2 worker(s)"
    assert (dask.computed, dask.failed) == (4, 1)
    assert same_table(serial.rows, dask.rows)
    assert [r["status"] for r in dask.rows] == ["ok", "ok", "failed", "ok"]
    assert dask.rows[2]["error"] == serial.rows[2]["error"]


def test_joining_a_running_scheduler(tmp_path):
    from distributed import LocalCluster

    d = study_dict(vary=[{"key": "material.E", "values": [500.0, 2000.0]}])
    d["run"] = {"scheduler": "serial"}
    serial = run_study(d, out=tmp_path / "serial")
    with warnings.catch_warnings():                 # "Port 8787 is already in use"
        warnings.simplefilter("ignore", UserWarning)
        cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                               dashboard_address=None)
    with cluster:
        r = run_study(d, out=tmp_path / "joined", scheduler=cluster.scheduler_address)
    assert r.scheduler.startswith(f"scheduler {cluster.scheduler_address}")
    assert r.computed == 2 and same_table(serial.rows, r.rows)
    assert read_results(tmp_path / "joined") == [
        {**row, "values": {"material.E": row["material.E"]}} for row in r.rows]


@pytest.mark.slow
def test_the_quick_report_on_two_workers_is_the_serial_report(tmp_path):
    from cutfem.validation.compare_reports import differences
    from cutfem.validation.report import build_report

    build_report(tmp_path / "serial", quick=True, progress=False)
    build_report(tmp_path / "dask", quick=True, progress=False, scheduler="local", workers=2)
    found = differences(str(tmp_path / "serial" / "report.md"),
                        str(tmp_path / "dask" / "report.md"))
    assert found == []
    assert "local cluster, 2 worker(s)" in (tmp_path / "dask" / "report.md").read_text()
    for case in ("dcb", "cantilever"):
        assert sorted(p.name for p in (tmp_path / "dask" / case).glob("*.vtu")) == sorted(
            p.name for p in (tmp_path / "serial" / case).glob("*.vtu"))
