#!/usr/bin/env python3
"""Writes a drive log (`t,a_long,a_lat`) as a car's data logger would record the built-in
Hockenheim lap: the vehicle's accelerations (before the perception model) sampled at 20 Hz with
seeded sensor noise. For comparisons on a drive log where no lab's own log is at hand.

    python3 scripts/drive-log.py OUT.csv [--duration 60] [--noise 0.05] [--seed 1]
"""

import argparse
import csv
import os
import random
import subprocess
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MCA = os.environ.get("MCA_BIN", str(ROOT / "target" / "release" / "mca"))

ap = argparse.ArgumentParser()
ap.add_argument("out")
ap.add_argument("--duration", type=float, default=60.0)
ap.add_argument("--noise", type=float, default=0.05, help="sensor noise, m/s^2 (standard deviation)")
ap.add_argument("--seed", type=int, default=1)
a = ap.parse_args()

with tempfile.TemporaryDirectory() as d:
    cfg = Path(d) / "raw.toml"
    cfg.write_text("[perception]\nenabled = false\n")
    subprocess.run(
        [MCA, "run", "--controller", "washout", "--scenario", "hockenheim", "--duration", str(a.duration),
         "--config", str(cfg), "--out", str(Path(d) / "run")],
        check=True, capture_output=True,
    )
    rows = list(csv.DictReader(open(Path(d) / "run" / "trace.csv")))
rng = random.Random(a.seed)
with open(a.out, "w", newline="") as f:
    w = csv.writer(f)
    w.writerow(["t", "a_long", "a_lat"])
    for row in rows[::5]:  # 100 Hz -> 20 Hz
        w.writerow([row["t"], f"{float(row['f_ref_long']) + rng.gauss(0, a.noise):.4f}",
                    f"{float(row['f_ref_lat']) + rng.gauss(0, a.noise):.4f}"])
print(f"{a.out}: {len(rows[::5])} samples at 20 Hz")
