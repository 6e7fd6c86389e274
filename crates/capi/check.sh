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
same_as_mca_run() {
  python3 - "$1" "$dir/run/summary.json" "$2" <<'PY'
import json, sys
c = dict(l.split(" ", 1) for l in open(sys.argv[1]) if " " in l)
s = json.load(open(sys.argv[2]))
for k in ("rmse_long", "rmse_lat"):
    a, b = float(c[k]), s[k]
    assert abs(a - b) <= 1e-9, f"{k}: {sys.argv[3]} {a!r} against mca run {b!r}"
    print(f"{k}: {sys.argv[3]} {a:.12f}, mca run {b:.12f}: equal to 1e-9")
assert int(c["steps"]) == s["steps"]
PY
}
same_as_mca_run "$dir/c.txt" C

# the Simulink S-function and the CarMaker sketch, compiled against stand-ins of their hosts'
# headers and stepped as those hosts call them
hosts=crates/capi/hosts
cc -O2 -Wall -Wextra -Werror -I$hosts/standin -I$hosts/simulink -Icrates/capi/include \
   $hosts/simulink/simulink_host.c -L"$lib" -lmca -lm -o "$dir/simulink_host"
LD_LIBRARY_PATH="$lib" "$dir/simulink_host" > "$dir/sfun.txt"
same_as_mca_run "$dir/sfun.txt" "the S-function"
cc -O2 -Wall -Wextra -Werror -I$hosts/standin -Icrates/capi/include $hosts/carmaker/mca_user.c \
   $hosts/carmaker/carmaker_host.c -L"$lib" -lmca -lm -o "$dir/carmaker_host"
LD_LIBRARY_PATH="$lib" "$dir/carmaker_host" > "$dir/carmaker.txt" 2> /dev/null
same_as_mca_run "$dir/carmaker.txt" "the CarMaker sketch"
grep -E '^parked' "$dir/sfun.txt" "$dir/carmaker.txt"

# installed, found by pkg-config and by CMake's find_package, the same example the same run
for tool in pkg-config cmake; do
  if ! command -v "$tool" > /dev/null; then
    apt-get update -q && apt-get install -y -q pkg-config cmake
  fi
done
bash crates/capi/install.sh "$dir/prefix" > /dev/null
export PKG_CONFIG_PATH="$dir/prefix/lib/pkgconfig"
test "$(pkg-config --modversion mca)" = "$(sed -n 's/^version \(.*\)/\1/p' "$dir/c.txt")"
# shellcheck disable=SC2046
cc -O2 -Wall -Wextra -Werror crates/capi/examples/closed_loop.c $(pkg-config --cflags --libs mca) \
   -lm -o "$dir/closed_loop_pc"
LD_LIBRARY_PATH="$dir/prefix/lib" "$dir/closed_loop_pc" > "$dir/pc.txt"
cmake -S crates/capi/examples/cmake -B "$dir/cmake" -DCMAKE_PREFIX_PATH="$dir/prefix" > /dev/null
cmake --build "$dir/cmake" > /dev/null
LD_LIBRARY_PATH="$dir/prefix/lib" "$dir/cmake/closed_loop" > "$dir/cm.txt"
for f in pc cm; do
  diff <(grep -E '^(steps|rmse|pose|legs|parked|version)' "$dir/c.txt") \
       <(grep -E '^(steps|rmse|pose|legs|parked|version)' "$dir/$f.txt")
done
echo "pkg-config and CMake (find_package(mca)) builds against the installed library: the same run"
