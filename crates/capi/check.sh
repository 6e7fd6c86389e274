#!/usr/bin/env bash
# The C example against the library, compiled by the system C compiler, and its RMSE against
# `mca run`'s on the same scenario (to 1e-9); run by .ci/run after the tests.
set -euo pipefail
cd "$(dirname "$0")/../.."
for tool in cc python3; do
  if ! command -v "$tool" > /dev/null; then
    apt-get update -q && apt-get install -y -q gcc python3
  fi
done
cargo build --release -q -p mca-capi -p mca-cli
dir=$(mktemp -d /tmp/mca-capi.XXXXXX)
lib=${CARGO_TARGET_DIR:-target}/release
cc -O2 -Wall -Wextra -Werror -Icrates/capi/include crates/capi/examples/closed_loop.c \
   -L"$lib" -lmca -lm -o "$dir/closed_loop"
LD_LIBRARY_PATH="$lib" "$dir/closed_loop" > "$dir/c.txt"
cat "$dir/c.txt"
"$lib/mca" run --out "$dir/run" > /dev/null
python3 - "$dir/c.txt" "$dir/run/summary.json" <<'PY'
import json, sys
c = dict(l.split(" ", 1) for l in open(sys.argv[1]) if " " in l and not l.startswith("bad"))
s = json.load(open(sys.argv[2]))
for k in ("rmse_long", "rmse_lat"):
    a, b = float(c[k]), s[k]
    assert abs(a - b) <= 1e-9, f"{k}: C {a!r} against mca run {b!r}"
    print(f"{k}: C {a:.12f}, mca run {b:.12f}: equal to 1e-9")
assert int(c["steps"]) == s["steps"]
PY
