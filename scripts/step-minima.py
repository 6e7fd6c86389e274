#!/usr/bin/env python3
"""Per-step minimum step time over several runs of one configuration.

On a shared machine a run's p99 carries the time other guests took; the minimum over runs of
each step's `solve_us` is what the step costs without that interference (docs/decisions.md D54).

    python3 scripts/step-minima.py RUN_DIR [RUN_DIR ...]

Each RUN_DIR is the `--out` directory of one `mca run` of the same scenario and settings (its
`trace.csv`). Prints p50, p99 and the largest of the per-step minima, in microseconds, and each
run's own p99 (the percentiles as `summary.json` takes them: the value at rank `floor(q n)`).
"""

import csv
import sys


def step_times(run_dir):
    with open(f"{run_dir}/trace.csv", newline="") as f:
        return [float(row["solve_us"]) for row in csv.DictReader(f)]


def at(sorted_values, q):
    return sorted_values[min(int(len(sorted_values) * q), len(sorted_values) - 1)]


def main(dirs):
    if not dirs:
        sys.exit(__doc__)
    runs = [step_times(d) for d in dirs]
    lengths = {len(r) for r in runs}
    if len(lengths) != 1:
        sys.exit(f"the runs have different step counts: {sorted(lengths)}")
    minima = sorted(min(steps) for steps in zip(*runs))
    own = sorted(at(sorted(r), 0.99) for r in runs)
    print(
        f"per-step minima over {len(runs)} runs: p50 {at(minima, 0.5):.0f} us, "
        f"p99 {at(minima, 0.99):.0f} us, largest {minima[-1]:.0f} us; "
        f"the runs' p99: {', '.join(f'{v:.0f}' for v in own)} us"
    )


if __name__ == "__main__":
    main(sys.argv[1:])
