"""The FMU (`mca fmu build`) run by an independent importer, FMPy: its model description
validated, multi-event simulated through it in 4 and 6 degrees of freedom against `mca run`
(RMSE and every step to 1e-9), its parameters, its requests, and its refusals.

Run: MCA_BIN=target/release/mca python3 -m pytest tests/fmu -q
(needs `cargo build --release -p mca-cli -p mca-fmu`, `pip install fmpy`, and the wheel for the
exact reference: `pip install mca-motion-cueing` or the wheel of `maturin build`).
"""

import csv
import json
import math
import os
import subprocess
import zipfile
from pathlib import Path

import pytest

if os.environ.get("CI"):
    # CI installs them: a missing one is a failure there, not a skip
    import fmpy
    import mca
    import numpy as np
else:
    fmpy = pytest.importorskip("fmpy")
    np = pytest.importorskip("numpy")
    mca = pytest.importorskip("mca")

ROOT = Path(__file__).resolve().parents[2]
MCA = os.environ.get("MCA_BIN", str(ROOT / "target" / "release" / "mca"))

pytestmark = pytest.mark.skipif(not Path(MCA).exists(), reason="needs the release build of mca")


def build(tmp, config, *extra):
    out = tmp / (Path(config).stem + "".join(extra).replace("-", "") + ".fmu")
    p = subprocess.run(
        [MCA, "fmu", "build", "--config", str(ROOT / config), "--out", str(out), *extra],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 0, p.stderr
    return out


def mca_run(tmp, config, scenario, *extra):
    out = tmp / ("run-" + scenario + "".join(extra).replace("-", ""))
    p = subprocess.run(
        [MCA, "run", "--config", str(ROOT / config), "--scenario", scenario, "--out", str(out), *extra],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 0, p.stderr
    rows = list(csv.DictReader(open(out / "trace.csv")))
    return json.load(open(out / "summary.json")), rows


def inputs(reference, names, ts):
    """FMPy's input signal: sample k at t = k Ts (held over the step by the FMU)."""
    dtype = [("time", float)] + [(n, float) for n in names]
    return np.array(
        [(k * ts, *s[: len(names)]) for k, s in enumerate(reference)], dtype=dtype
    )


def simulate(fmu, reference, names, outputs, start_values=None, ts=0.01):
    n = len(reference)
    r = fmpy.simulate_fmu(
        str(fmu),
        stop_time=n * ts,
        step_size=ts,
        output_interval=ts,
        input=inputs(reference, names, ts),
        output=outputs,
        start_values=start_values or {},
    )
    # the outputs at t = k Ts are those of the state step k starts from (as trace.csv's rows)
    return r[:n]


def rmse(a, b):
    return math.sqrt(sum((x - y) ** 2 for x, y in zip(a, b)) / len(a))


def test_the_model_description_is_valid_and_names_the_configuration(tmp_path):
    from fmpy.validation import validate_fmu

    for config in ("config/paper.toml", "config/six-dof.toml"):
        fmu = build(tmp_path, config)
        assert validate_fmu(str(fmu)) == []
        md = fmpy.read_model_description(str(fmu))
        assert md.fmiVersion == "2.0" and md.coSimulation.modelIdentifier == "mca"
        names = {v.name: v for v in md.modelVariables}
        six = "six" in config
        assert ("f_vert" in names) == six and ("omega_yaw" in names) == six
        for n in ["f_long", "f_lat", "request", "pose.x", "pose.yaw", "leg[6]", "felt.f_long",
                  "supervisor", "rung", "status", "admissible", "nmpc.mode", "nmpc.horizon"]:
            assert n in names, n
        assert names["nmpc.horizon"].start == "50"
        assert names["nmpc.mode"].start == "rti"
        assert md.defaultExperiment.stepSize == "0.01"
        with zipfile.ZipFile(fmu) as z:
            assert "binaries/linux64/mca.so" in z.namelist()
            assert "resources/config.toml" in z.namelist()


def test_multi_event_through_fmpy_equals_mca_run(tmp_path):
    fmu = build(tmp_path, "config/paper.toml")
    s, rows = mca_run(tmp_path, "config/paper.toml", "multi-event")
    ref = mca.reference("multi-event")
    assert len(ref) == s["steps"] == len(rows)
    r = simulate(fmu, ref, ["f_long", "f_lat"],
                 ["felt.f_long", "felt.f_lat", "x[4]", "command[1]", "supervisor", "rung"])
    got = {
        "rmse_long": rmse(r["felt.f_long"], [x[0] for x in ref]),
        "rmse_lat": rmse(r["felt.f_lat"], [x[1] for x in ref]),
    }
    for k, v in got.items():
        assert abs(v - s[k]) <= 1e-9, (k, v, s[k])
        print(f"{k}: FMU through FMPy {v:.12f}, mca run {s[k]:.12f}")
    # every step, against trace.csv's 10 significant digits
    for k, row in enumerate(rows):
        assert abs(r["felt.f_long"][k] - float(row["f_long"])) <= 1e-9 + 1e-9 * abs(float(row["f_long"])), k
        assert abs(r["x[4]"][k] - float(row["s_long"])) <= 1e-9, k
        # the command of step k is the one the outputs after that step report
        if k + 1 < len(rows):
            u = float(row["a_cmd_long_tran"])
            assert abs(r["command[1]"][k + 1] - u) <= 1e-9 + 1e-9 * abs(u), k
    assert set(r["supervisor"]) == {2} and set(r["rung"]) == {0}


def test_multi_event_6dof_through_fmpy_equals_mca_run(tmp_path):
    fmu = build(tmp_path, "config/six-dof.toml")
    s, rows = mca_run(tmp_path, "config/six-dof.toml", "multi-event-6dof")
    cfg = open(ROOT / "config/six-dof.toml").read()
    ref = mca.reference("multi-event-6dof", cfg)
    assert len(ref) == s["steps"] and len(ref[0]) == 4
    # mca run's multi-event-6dof is the vehicle's signal without the canal model: the FMU's is
    # switched off to take the same
    r = simulate(fmu, ref, ["f_long", "f_lat", "f_vert", "omega_yaw"],
                 ["felt.f_long", "felt.f_lat", "felt.f_vert", "felt.omega_yaw", "pose.z", "pose.yaw"],
                 start_values={"perception.enabled": False})
    for i, (key, name) in enumerate([("rmse_long", "felt.f_long"), ("rmse_lat", "felt.f_lat")]):
        v = rmse(r[name], [x[i] for x in ref])
        assert abs(v - s[key]) <= 1e-9, (key, v, s[key])
    six = s["six_dof"]
    for i, key, name in [(2, "rmse_vert", "felt.f_vert"), (3, "rmse_yaw", "felt.omega_yaw")]:
        v = rmse(r[name], [x[i] for x in ref])
        assert abs(v - six[key]) <= 1e-9, (key, v, six[key])
    for k, row in enumerate(rows):
        assert abs(r["felt.f_vert"][k] - float(row["f_vert"])) <= 1e-9 + 1e-9 * abs(float(row["f_vert"])), k
        assert abs(r["felt.omega_yaw"][k] - float(row["omega_yaw"])) <= 1e-9 + 1e-9 * abs(float(row["omega_yaw"])), k
    assert max(abs(v) for v in r["pose.z"]) > 1e-3 and max(abs(v) for v in r["pose.yaw"]) > 1e-3


def test_a_parameter_runs_the_configuration_it_names(tmp_path):
    fmu = build(tmp_path, "config/paper.toml")
    s, _ = mca_run(tmp_path, "config/paper.toml", "multi-event", "--mode", "sqp")
    ref = mca.reference("multi-event")
    r = simulate(fmu, ref, ["f_long", "f_lat"], ["felt.f_long", "felt.f_lat", "status"],
                 start_values={"nmpc.mode": "sqp"})
    v = rmse(r["felt.f_long"], [x[0] for x in ref])
    assert abs(v - s["rmse_long"]) <= 1e-9, (v, s["rmse_long"])
    # the washout filter, by the controller parameter
    w, _ = mca_run(tmp_path, "config/paper.toml", "multi-event", "--controller", "washout")
    r = simulate(fmu, ref, ["f_long", "f_lat"], ["felt.f_long"], start_values={"controller": "washout"})
    v = rmse(r["felt.f_long"], [x[0] for x in ref])
    assert abs(v - w["rmse_long"]) <= 1e-9, (v, w["rmse_long"])


def test_a_park_request_washes_out_and_parks_inside_the_strokes(tmp_path):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    fmu = build(tmp_path, "config/six-dof.toml")
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzip = extract(str(fmu))
    f = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier="mca", instanceName="park")
    f.instantiate()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    legs = [vr[f"leg[{i}]"] for i in range(1, 7)]
    neutral = f.getReal(legs)
    states, poses = [], []
    for k in range(1500):
        t = k * 0.01
        f.setReal([vr["f_long"], vr["f_lat"], vr["f_vert"], vr["omega_yaw"]],
                  [2.0, -1.5, 0.5 * math.sin(6 * t), 0.3 * math.sin(t)])
        if k == 300:
            f.setInteger([vr["request"]], [3])
        f.doStep(currentCommunicationPoint=t, communicationStepSize=0.01)
        states.append(f.getInteger([vr["supervisor"]])[0])
        poses.append(f.getReal(legs + [vr["pose.x"], vr["pose.yaw"]]))
    assert states[:300] == [2] * 300
    assert 3 in states[300:] and states[-1] == 4, sorted(set(states))
    # every leg inside its stroke (neutral +- 0.325 m), and parked at neutral
    for p in poses:
        for l, l0 in zip(p[:6], neutral):
            assert abs(l - l0) <= 0.325 + 1e-9
    assert all(abs(v) < 1e-3 for v in poses[-1][6:]), poses[-1]
    # engage again
    f.setInteger([vr["request"]], [1])
    for k in range(1500, 1800):
        f.doStep(currentCommunicationPoint=k * 0.01, communicationStepSize=0.01)
    assert f.getInteger([vr["supervisor"]])[0] in (1, 2)
    f.terminate()
    f.freeInstance()


def test_refusals_name_the_problem(tmp_path, capsys):
    # FMPy's default logger prints the FMU's messages (a logger of one's own passed to
    # simulate_fmu stays in FMPy's logging proxy after the call, and a later FMU's message
    # would reach it freed)
    fmu = build(tmp_path, "config/paper.toml")
    ref = mca.reference("multi-event")[:100]

    def refused(**kw):
        capsys.readouterr()
        with pytest.raises(Exception):
            fmpy.simulate_fmu(str(fmu), stop_time=0.5, **kw)
        return capsys.readouterr().out

    # a communication step that is no whole number of controller steps
    out = refused(step_size=0.015, output_interval=0.015, input=inputs(ref, ["f_long", "f_lat"], 0.01))
    assert "communication step 0.015 s: a whole number of the controller's steps of 0.01 s" in out, out
    out = refused(step_size=0.01, start_values={"controller": "bogus"})
    assert '"bogus" is neither nmpc nor washout' in out, out
    out = refused(step_size=0.01, start_values={"nmpc.horizon": -3})
    assert "nmpc.horizon" in out and "-3" in out, out
    out = refused(step_size=0.01, start_values={"request": 7})
    assert "request 7" in out, out
    # a model description of another configuration: the library refuses its GUID
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    other = fmpy.read_model_description(str(build(tmp_path, "config/six-dof.toml")))
    f = FMU2Slave(guid=other.guid, unzipDirectory=extract(str(fmu)), modelIdentifier="mca",
                  instanceName="x")
    capsys.readouterr()
    with pytest.raises(Exception):
        f.instantiate()
    assert "a model description of another build" in capsys.readouterr().out
