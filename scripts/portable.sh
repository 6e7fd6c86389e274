#!/usr/bin/env bash
# The portable build (the default: no target-cpu, the x86-64 baseline, whose solvers' loops run
# their AVX2 copy where the CPU has AVX2, docs/decisions.md D77) against one for
# x86-64-v3 (AVX2 and FMA) and one for this machine's CPU (target-cpu=native): multi-event and
# the 6-DoF multi-event in rti and sqp, medians of alternating runs, and the sizes. Prints a
# Markdown table for docs/performance.md.
# Run with nothing else on the machine:  scripts/portable.sh [RUNS]
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${1:-5}
NATIVE_DIR=${NATIVE_DIR:-target/native}
V3_DIR=${V3_DIR:-target/v3}
cargo build --release -p mca-cli -q
RUSTFLAGS="-C target-cpu=native" CARGO_TARGET_DIR="$NATIVE_DIR" cargo build --release -p mca-cli -q
RUSTFLAGS="-C target-cpu=x86-64-v3" CARGO_TARGET_DIR="$V3_DIR" cargo build --release -p mca-cli -q
PORT=target/release/mca
NAT="$NATIVE_DIR/release/mca"
V3="$V3_DIR/release/mca"
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT
figure() { # binary name args... -> "p50 p99" in us
    local bin=$1; shift
    "$bin" run "$@" --out "$OUT/r" >/dev/null 2>&1
    python3 -c "import json,sys; s=json.load(open('$OUT/r/summary.json')); print(s['solve_us']['p50'], s['solve_us']['p99'])"
}
echo "| run | portable p50 / p99, us | x86-64-v3 p50 / p99, us | native p50 / p99, us | portable / native (p50) | v3 / native (p50) |"
echo "|---|---|---|---|---|---|"
while read -r name args; do
    : > "$OUT/p"; : > "$OUT/v"; : > "$OUT/n"
    for _ in $(seq "$RUNS"); do
        # shellcheck disable=SC2086
        figure "$PORT" $args >> "$OUT/p"
        # shellcheck disable=SC2086
        figure "$V3" $args >> "$OUT/v"
        # shellcheck disable=SC2086
        figure "$NAT" $args >> "$OUT/n"
    done
    python3 - "$OUT/p" "$OUT/v" "$OUT/n" "$name" <<'PY'
import statistics, sys
p, v, n = ([tuple(map(float, l.split())) for l in open(f)] for f in sys.argv[1:4])
med = lambda xs, i: statistics.median(x[i] for x in xs)
print(f"| {sys.argv[4]} | {med(p,0):.0f} / {med(p,1):.0f} | {med(v,0):.0f} / {med(v,1):.0f} | {med(n,0):.0f} / {med(n,1):.0f} | {med(p,0)/med(n,0):.3f} | {med(v,0)/med(n,0):.3f} |")
PY
done <<'RUNS'
multi-event-rti --mode rti
multi-event-sqp --mode sqp
multi-event-rti-active-set --mode rti --qp active-set
multi-event-6dof-rti --config config/six-dof.toml --scenario multi-event-6dof --mode rti
multi-event-6dof-sqp --config config/six-dof.toml --scenario multi-event-6dof --mode sqp
RUNS
echo
cargo build --release -p mca-fmu -q
"$PORT" fmu build --config config/six-dof.toml --out "$OUT/mca.fmu" > /dev/null
size() { echo "$(du -h "$1" | cut -f1) ($(stat -c %s "$1") bytes)"; }
echo "Sizes: the portable release binary $(size "$PORT"), no debug information; the FMU $(size "$OUT/mca.fmu")."
