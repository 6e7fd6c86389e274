"""The Python package against the CLI and the library: run equals mca run's summary,
Controller.step equals the run's steps, a bad config raises with the key named."""

import json
import os
import pathlib
import subprocess
import tempfile

import numpy as np
import pytest

import mca

ROOT = pathlib.Path(__file__).resolve().parents[2]
MCA = os.environ.get("MCA_BIN", str(ROOT / "target" / "release" / "mca"))


def cli_summary(*args):
    out = tempfile.mkdtemp()
    subprocess.run([MCA, "run", *args, "--out", out], check=True, capture_output=True)
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)


def test_run_equals_the_cli():
    s, trace = mca.run("multi-event", duration=5.0, config={"nmpc": {"horizon": 40}})
    toml = tempfile.mktemp(suffix=".toml")
    with open(toml, "w") as f:
        f.write("[nmpc]\nhorizon = 40\n")
    c = cli_summary("--scenario", "multi-event", "--duration", "5", "--config", toml)
    for k in ("steps", "rmse_long", "rmse_lat", "corr_long", "corr_lat", "max_violation", "fallbacks"):
        assert s[k] == c[k], k
    assert s["iterations"]["mean"] == c["iterations"]["mean"]
    assert s["qp_iterations"]["max"] == c["qp_iterations"]["max"]
    assert len(trace["t"]) == s["steps"] == 500
    assert isinstance(trace["f_long"], np.ndarray) and trace["f_long"].dtype == float
    assert set(trace["supervisor"]) == {"engaged"}


def test_controller_step_equals_the_runs_step():
    s, trace = mca.run("multi-event", duration=2.0)
    ref = mca.reference("multi-event", duration=2.0)
    c = mca.Controller(strategy="shift")
    x = [0.0] * 12
    names = ["a_cmd_long_tran", "a_cmd_long_rot", "a_cmd_lat_tran", "a_cmd_lat_rot"]
    for k in range(len(ref)):
        u, rep = c.step(x, ref[k:k + c.window])
        for i, n in enumerate(names):
            want = trace[n][k]
            assert abs(u[i] - want) <= 1e-8 * max(1.0, abs(want)), (k, n, u[i], want)
        assert rep["fallback"] == trace["fallback"][k]
        assert rep["supervisor"] == "engaged"
        x, _ = mca.model_step(x, u)
    c.reset()


def test_errors_are_mca_errors_with_the_key_named():
    with pytest.raises(mca.McaError, match="nmpc.horizon"):
        mca.run("multi-event", config={"nmpc": {"horizon": -3}})
    with pytest.raises(mca.McaError, match="no_such_key"):
        mca.Controller(config={"nmpc": {"no_such_key": 1}})
    with pytest.raises(mca.McaError, match="unknown scenario"):
        mca.run("no-such-scenario")
    with pytest.raises(mca.McaError, match="strategy `bogus`"):
        mca.Controller(strategy="bogus")
    c = mca.Controller()
    with pytest.raises(mca.McaError, match="reference samples: 0"):
        c.step([0.0] * 12, [])


def test_compare_runs_every_strategy_on_every_scenario():
    rows = mca.compare(["multi-event", "sine"], ["cold", "shift"], mode="rti", duration=1.0)
    assert [(r["scenario"], r["strategy"]) for r in rows][:2] == [("multi-event", "cold"), ("multi-event", "shift")]
    assert len(rows) == 4 and all(r["max_commanded_violation"] <= 1e-3 for r in rows)


def test_six_degrees_of_freedom_take_18_states_and_4_value_references():
    six = {"platform": {"dof": 6}}
    ref = mca.reference("multi-event-6dof", config=six, duration=6.0)
    assert len(ref[0]) == 4 and max(abs(r[3]) for r in ref) > 0.1
    assert len(mca.reference("multi-event", duration=1.0)[0]) == 2
    c = mca.Controller(strategy="shift", config=six)
    x = [0.0] * 18
    psi = 0.0
    for k in range(len(ref)):
        u, rep = c.step(x, ref[k:k + c.window])
        assert len(u) == 6 and rep["supervisor"] == "engaged"
        x, f = mca.model_step(x, u, config=six)
        assert len(x) == 18 and len(f) == 4
        psi = max(psi, abs(x[15]))
    assert psi > 0.02
    # a 4-DoF controller refuses a state with heave or yaw, and a sample of 3 values
    c4 = mca.Controller()
    with pytest.raises(mca.McaError, match="heave and yaw"):
        c4.step([0.0] * 12 + [0.01] + [0.0] * 5, [[0.0, 0.0]])
    with pytest.raises(mca.McaError, match="reference sample 0 has 3 values"):
        c4.step([0.0] * 12, [[0.0, 0.0, 0.0]])


def test_version_kinds_of_error_reprs_and_names():
    assert mca.__version__ == "0.1.0"
    assert issubclass(mca.ConfigError, mca.McaError) and issubclass(mca.InputError, mca.McaError)
    assert issubclass(mca.SolverError, mca.McaError)
    with pytest.raises(mca.ConfigError, match="nmpc.horizon"):
        mca.Controller(config={"nmpc": {"horizon": -3}})
    with pytest.raises(mca.InputError, match="unknown scenario"):
        mca.run("no-such-scenario")
    with pytest.raises(mca.InputError, match="strategy `bogus`"):
        mca.Controller(strategy="bogus")
    with pytest.raises(mca.InputError, match="state names"):
        mca.Controller().step({"s_sideways": 1.0}, [[0.0, 0.0]])
    c = mca.Controller(mode="rti")
    assert repr(c) == f"Controller('nmpc', mode='rti', dof=4, window={c.window})"
    assert mca.Controller(config={"platform": {"dof": 6}}).dof == 6
    # the state and the reference by name are the same step as by position
    x = [0.0] * 12
    x[mca.STATE_NAMES.index("s_long")] = 0.05
    a = mca.Controller(mode="rti")
    u1, _ = a.step(x, [[0.5, -0.2]])
    b = mca.Controller(mode="rti")
    u2, _ = b.step({"s_long": 0.05}, [{"f_long": 0.5, "f_lat": -0.2}])
    assert u1 == u2
    s, trace = mca.run("multi-event", duration=1.0)
    assert repr(s).startswith("Summary(scenario='multi-event'") and "rmse_long=" in repr(s)
    assert repr(trace).startswith("Trace(100 rows")
    # the summary carries the configuration it ran: it runs the same run again
    assert "[nmpc]" in s["config"] and s["config"] == mca.effective_config(None)
    s2, _ = mca.run("multi-event", duration=1.0, config=s["config"])
    assert s2["rmse_long"] == s["rmse_long"]
    import importlib.resources
    assert (importlib.resources.files("mca") / "py.typed").is_file()
