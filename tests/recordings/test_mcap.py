"""MCAP recordings read back with an independent reader (the `mcap` package) equal the run's
CSV files message for message, and carry Foxglove's well-known schemas for the platform.

Run: MCA_BIN=target/release/mca python3 -m pytest tests/recordings -q
"""

import csv
import json
import math
import os
import subprocess
import tempfile
from collections import Counter
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
MCA = os.environ.get("MCA_BIN", str(ROOT / "target" / "release" / "mca"))

pytestmark = pytest.mark.skipif(not Path(MCA).exists(), reason="needs the release build of mca")


def messages(path):
    from mcap.reader import make_reader

    out = {}
    with open(path, "rb") as f:
        for schema, channel, m in make_reader(f).iter_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append((schema.name, m.log_time, json.loads(m.data)))
    return out


def same_as_csv(rows, msgs):
    """Every row of the CSV is the message of the same index, field by field."""
    assert len(rows) == len(msgs), (len(rows), len(msgs))
    for k, (row, (_, log_time, m)) in enumerate(zip(rows, msgs)):
        assert list(m.keys()) == list(row.keys()), k
        for name, text in row.items():
            v = m[name]
            if text == "":
                assert v is None, (k, name, v)
            elif isinstance(v, (int, float)):
                assert v == float(text), (k, name, v, text)
            else:
                assert v == text, (k, name, v, text)
        assert log_time == round(float(row["t"]) * 1e9), k


def rotate(q, v):
    """`v` turned by the unit quaternion `q` (x, y, z, w)."""
    x, y, z, w = q["x"], q["y"], q["z"], q["w"]
    # v + 2 w (u x v) + 2 u x (u x v), u = (x, y, z)
    ux = [y * v[2] - z * v[1], z * v[0] - x * v[2], x * v[1] - y * v[0]]
    uux = [y * ux[2] - z * ux[1], z * ux[0] - x * ux[2], x * ux[1] - y * ux[0]]
    return [v[i] + 2 * w * ux[i] + 2 * uux[i] for i in range(3)]


def check_recording(out_dir, mcap_file, trace_name="trace.csv"):
    msgs = messages(mcap_file)
    with open(out_dir / trace_name) as f:
        rows = list(csv.DictReader(f))
    same_as_csv(rows, msgs["/trace"])
    for topic, schema in [("/platform/pose", "foxglove.PoseInFrame"), ("/tf", "foxglove.FrameTransform"),
                          ("/platform/scene", "foxglove.SceneUpdate")]:
        assert len(msgs[topic]) == len(rows), topic
        assert {s for s, _, _ in msgs[topic]} == {schema}
    for _, _, m in msgs["/tf"]:
        q = m["rotation"]
        assert abs(math.sqrt(q["x"] ** 2 + q["y"] ** 2 + q["z"] ** 2 + q["w"] ** 2) - 1) < 1e-9
    legs = [m for _, _, m in msgs["/legs"]]
    assert all(len(m["length_m"]) == 6 for m in legs)
    return msgs, rows


@pytest.mark.parametrize("config,scenario,ny", [("paper.toml", "multi-event", 2),
                                                ("six-dof.toml", "multi-event-6dof", 4)])
def test_a_runs_recording_equals_its_trace(config, scenario, ny):
    with tempfile.TemporaryDirectory() as tmp:
        out, rec = Path(tmp) / "run", Path(tmp) / "run.mcap"
        subprocess.run([MCA, "run", "--config", str(ROOT / "config" / config), "--scenario", scenario,
                        "--out", str(out), "--record", str(rec)], check=True, capture_output=True)
        msgs, rows = check_recording(out, rec)
        ref = [m for _, _, m in msgs["/reference"]]
        felt = [m for _, _, m in msgs["/felt"]]
        assert all(len(m["given"]) == ny and len(m["perceived"]) == ny for m in ref + felt)
        names = ["f_ref_long", "f_ref_lat", "f_ref_vert", "yaw_rate_ref"][:ny]
        for row, m in zip(rows, ref):
            assert m["given"] == [float(row[n]) for n in names]
        sup = [m for _, _, m in msgs["/supervisor"]]
        assert Counter(m["state"] for m in sup) == Counter(r["supervisor"] for r in rows)
        # the pose carries the driver's head (1 m above the platform's frame, 2 m above the base
        # at neutral: the configurations' [hexapod]) where the state puts it
        for row, (_, _, m) in zip(rows, msgs["/platform/pose"]):
            head = rotate(m["pose"]["orientation"], [0.0, 0.0, 1.0])
            p = m["pose"]["position"]
            want = [float(row["s_long"]), float(row["s_lat"]), 2.0 + float(row.get("s_vert", 0.0))]
            got = [p["x"] + head[0], p["y"] + head[1], p["z"] + head[2]]
            assert max(abs(a - b) for a, b in zip(got, want)) < 1e-9, (row["t"], got, want)
        size_per_min = rec.stat().st_size / (len(rows) * 0.01 / 60)
        print(f"{config}: {rec.stat().st_size} bytes for {len(rows) * 0.01:.0f} s: "
              f"{size_per_min / 1e6:.1f} MB per minute")
