#!/usr/bin/env bash
# The real-time loop's figures (a benchmark, not a test): replay -> serve -> emulator on
# loopback for a lap of Hockenheim at the emulator track run's reference scales (or $SCENARIO
# with $REPLAY_CONFIG), then serve's summary: the loop's lateness
# p50/p99/max at 100 Hz, the input-to-output latency p50/p99, and serve's CPU use.
#   [REALTIME=true] scripts/realtime-bench.sh [SECONDS] [extra mca serve arguments...]
# Run it on an idle machine; it builds the release binary first.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
secs=${1:-60}
shift || true
cargo build --release -q
mca=$PWD/target/release/mca
dir=$(mktemp -d /tmp/mca-rt-bench.XXXXXX)
port() { python3 -c 'import socket; s=socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
in=$(port); fb=$(port); plat=$(port)
cat > "$dir/serve.toml" <<TOML
[input]
listen = "127.0.0.1:$in"
[output]
to = "127.0.0.1:$plat"
bind = "127.0.0.1:$fb"
[nmpc]
leg_limits = true
[serve]
realtime = ${REALTIME:-false}
TOML
cd "$dir"
"$mca" emulator --listen "127.0.0.1:$plat" --host "127.0.0.1:$fb" --out emulator > emulator.log 2>&1 &
emu=$!
"$mca" serve --config serve.toml --out serve "$@" > serve.log 2>&1 &
srv=$!
trap 'kill $emu $srv 2>/dev/null || true' EXIT
until grep -q ",link,engaging,engaged," serve/events.csv 2>/dev/null; do sleep 0.1; done
# the lap at the reference scales of the paper's emulator track run
"$mca" replay "${SCENARIO:-hockenheim}" --duration "$secs" --lead-in 4 \
    --config "${REPLAY_CONFIG:-$root/config/emulator-track.toml}" --to "127.0.0.1:$in" > replay.log
kill -TERM $srv; wait $srv || true
kill -TERM $emu; wait $emu || true
trap - EXIT
cat serve.log | grep -v "^ *[0-9.]* s  "
echo "files in $dir"
