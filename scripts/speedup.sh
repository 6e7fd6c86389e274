#!/usr/bin/env bash
# This build against another build's binary, run after run on the same machine: per supervised
# step the median of each run's p50 and p99, and "x real time" (the simulated time over the run's
# whole wall time), medians over RUNS alternating runs, with the ratio new / baseline. For the
# figures of a change on a machine whose speed drifts: the ratios hold where the absolute
# figures move with the machine. Prints a Markdown table.
# Run with nothing else on the machine:
#   cargo build --release -p mca-cli && scripts/speedup.sh BASELINE_MCA [RUNS]
set -euo pipefail
cd "$(dirname "$0")/.."
MCA=target/release/mca
BASE=${1:?usage: scripts/speedup.sh BASELINE_MCA [RUNS]}
RUNS=${2:-5}
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT
SIX=config/six-dof.toml
NOLEGS="$OUT/six-no-legs.toml"
sed 's/^leg_limits = true /leg_limits = false/' "$SIX" > "$NOLEGS"
# the baseline reads the same files less the keys it does not know (a setting added since runs
# as the baseline's behaviour: its default)
"$BASE" config show --keys | awk '{print $1}' > "$OUT/base-keys"
for f in "$SIX" "$NOLEGS"; do
    python3 - "$f" "$OUT/base-keys" "$OUT/base-$(basename "$f")" <<'PY'
import re, sys
src, keys, dst = sys.argv[1:4]
known = set(open(keys).read().split())
section, out = "", []
for line in open(src):
    m = re.match(r"\s*\[([^\]]+)\]", line)
    if m:
        section = m.group(1)
    k = re.match(r"\s*([A-Za-z0-9_]+)\s*=", line)
    if k and not m and f"{section}.{k.group(1)}" not in known:
        continue
    out.append(line)
open(dst, "w").write("".join(out))
PY
done

figure() { # binary args... -> "p50 p99 xrt"
    local bin=$1; shift
    local t0 t1
    t0=$(date +%s.%N)
    "$bin" run "$@" --out "$OUT/r" >/dev/null 2>&1
    t1=$(date +%s.%N)
    python3 -c "import json; s=json.load(open('$OUT/r/summary.json')); print(s['solve_us']['p50'], s['solve_us']['p99'], s['steps'] * 0.01 / ($t1 - $t0))"
}

echo "| run | p50, us: new / baseline | p99, us: new / baseline | x real time: new / baseline | p50 new / baseline |"
echo "|---|---|---|---|---|"
while IFS='|' read -r name runs args; do
    : > "$OUT/n"; : > "$OUT/b"
    base_args=${args//$SIX/$OUT/base-six-dof.toml}
    base_args=${base_args//$NOLEGS/$OUT/base-six-no-legs.toml}
    for _ in $(seq "$runs"); do
        # shellcheck disable=SC2086
        figure "$MCA" $args >> "$OUT/n"
        # shellcheck disable=SC2086
        figure "$BASE" $base_args >> "$OUT/b"
    done
    python3 - "$OUT/n" "$OUT/b" "$name" <<'PY'
import statistics, sys
n, b = ([tuple(map(float, l.split())) for l in open(f)] for f in sys.argv[1:3])
med = lambda xs, i: statistics.median(x[i] for x in xs)
print(f"| {sys.argv[3]} | {med(n, 0):.0f} / {med(b, 0):.0f} | {med(n, 1):.0f} / {med(b, 1):.0f} "
      f"| {med(n, 2):.1f} / {med(b, 2):.1f} | {med(n, 0) / med(b, 0):.3f} |")
PY
done <<EOF
multi-event rti|$RUNS|--mode rti
multi-event sqp|$RUNS|--mode sqp
multi-event-6dof rti, no legs|$RUNS|--config $NOLEGS --scenario multi-event-6dof --mode rti
multi-event-6dof sqp, no legs|$RUNS|--config $NOLEGS --scenario multi-event-6dof --mode sqp
multi-event-6dof rti|$RUNS|--config $SIX --scenario multi-event-6dof --mode rti
hockenheim lap 6-DoF rti, no legs|$(( (RUNS + 1) / 2 ))|--config $NOLEGS --scenario hockenheim --mode rti
hockenheim lap 6-DoF rti|$(( (RUNS + 1) / 2 ))|--config $SIX --scenario hockenheim --mode rti
EOF
