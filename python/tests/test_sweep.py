"""The sweep on Dask distributed: a two-worker LocalCluster gives the serial loop's figures."""

import csv
import math
import pathlib
import sys

import pytest
from distributed import Client, LocalCluster

import mca

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "examples"))
import sweep  # noqa: E402


def drive_logs(folder, n=3, seconds=3.0):
    """Drive logs of different braking and cornering, `t,a_long,a_lat` at 100 Hz."""
    paths = []
    for i in range(n):
        p = folder / f"log-{i}.csv"
        with open(p, "w") as f:
            f.write("t,a_long,a_lat\n")
            for k in range(int(seconds * 100) + 1):
                t = k / 100
                f.write(f"{t},{-3.0 * (i + 1) / n * math.sin(0.7 * t)},{2.0 * math.sin((0.3 + 0.2 * i) * t)}\n")
        paths.append(str(p))
    return paths


def untimed(summary):
    return {k: v for k, v in summary.items() if k not in ("solve_us", "deadline_misses")}


def test_sweep_on_a_local_cluster_equals_the_serial_loop(tmp_path):
    logs = drive_logs(tmp_path)
    todo = sweep.cases(logs, [("perception.scale", [0.5, 1.0])], mode="rti", strategy="shift")
    serial = mca.sweep(todo)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as c, \
            Client(c) as client:
        assert len(client.scheduler_info()["workers"]) == 2
        distributed = mca.sweep(todo, client)
        # a case's error comes back from its worker as the McaError it raised there
        with pytest.raises(mca.McaError, match="cannot open"):
            mca.sweep([{"scenario": f"drive:{tmp_path}/no-such-log.csv", "mode": "rti"}], client)
    assert len(serial) == len(distributed) == 6
    for a, b in zip(serial, distributed):
        assert untimed(a) == untimed(b)
    # the scale reached the reference: half the reference, a smaller error
    assert serial[0]["scenario"] == f"drive:{logs[0]}"
    assert serial[0]["rmse_long"] < serial[1]["rmse_long"]
    # inside the hard limits, to the supervisor's tolerance (1e-3 in each limit's unit)
    assert all(s["max_commanded_violation"] <= 1e-3 for s in serial)


def test_the_sweep_script_writes_the_same_table_on_both_schedulers(tmp_path):
    logs = drive_logs(tmp_path, n=2, seconds=2.0)
    tables = {}
    for scheduler in ("serial", "local"):
        out = tmp_path / f"{scheduler}.csv"
        assert sweep.main(["--logs", str(tmp_path / "log-*.csv"), "--scales", "0.5,1", "--mode", "rti",
                           "--vary", "cost.w_f=[1,1];[1,4]",
                           "--scheduler", scheduler, "--workers", "2", "--out", str(out)]) == 0
        with open(out) as f:
            tables[scheduler] = [{k: v for k, v in r.items() if k not in sweep.TIMED} for r in csv.DictReader(f)]
    assert tables["serial"] == tables["local"]
    rows = tables["serial"]
    assert [(r["scenario"], r["perception.scale"], r["cost.w_f"]) for r in rows] == [
        (f"drive:{log}", s, w) for log in logs for s in ("0.5", "1.0") for w in ("[1, 1]", "[1, 4]")]
    # the weight reached the cost: a heavier lateral weight, a smaller lateral error
    for a, b in zip(rows[0::2], rows[1::2]):
        assert float(b["rmse_lat"]) < float(a["rmse_lat"]), (a, b)


def test_a_bad_vary_is_refused_naming_it():
    with pytest.raises(ValueError, match="expected SECTION.KEY"):
        sweep.parse_vary("scale=1")
    with pytest.raises(ValueError, match="not JSON"):
        sweep.parse_vary("cost.w_f=[1,")
    assert sweep.parse_vary("cost.w_f=[1,2];[3,4]") == ("cost.w_f", [[1, 2], [3, 4]])


def test_a_bad_case_raises_with_its_message():
    with pytest.raises(mca.McaError, match="unknown argument"):
        mca.sweep([{"scenario": "multi-event", "amplitude": 2.0}])
    with pytest.raises(mca.McaError, match="unknown scenario"):
        mca.sweep([{"scenario": "no-such-scenario"}])


def test_the_slurm_cluster_asks_for_single_threaded_workers_one_per_core():
    # the cluster's job script only: nothing is submitted (this machine has no Slurm)
    args = sweep.parser().parse_args(["--logs", "x.csv", "--scheduler", "slurm", "--cores", "8",
                                      "--memory", "16GB", "--queue", "normal"])
    c = sweep.cluster(args)
    try:
        script = c.job_script()
    finally:
        c.close()
    assert "#SBATCH --cpus-per-task=8" in script and "#SBATCH -p normal" in script
    assert "--nworkers 8" in script and "--nthreads 1" in script
