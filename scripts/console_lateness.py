"""The loop's lateness with and without the operator's console's clients, and the size of an
MCAP recording per minute: rows of docs/performance.md (scripts/performance.sh runs it).

Each case is the loopback chain of tests/browser/test_console.py (mca emulator, mca serve
--ui with config/serve.toml, mca replay multi-event-6dof) for 25 s.
"""

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "browser"))
sys.path.insert(0, str(ROOT / "tests" / "recordings"))
import test_console as tc  # noqa: E402


def case(name, clients, ui=True):
    with tempfile.TemporaryDirectory() as tmp:
        c = tc.Chain(tmp, duration=25.0, ui=ui)
        extra = []
        try:
            c.drive(lead_in=1.0)
            if clients == "sockets":
                extra = [tc.stalled_client(c.ui), tc.reading_client(c.ui)[0]]
            elif clients == "chromium":
                from playwright.sync_api import sync_playwright

                pw = sync_playwright().start()
                b = pw.chromium.launch(executable_path=tc.CHROMIUM, args=tc.CHROMIUM_ARGS)
                page = b.new_page(viewport={"width": 1400, "height": 900})
                page.goto(c.url)
                extra = [(pw, b)]
            c.serve.wait(timeout=60)
            s = tc.serve_summary(c)
            late = s["lateness_us"]
            print(f"| {name} | {late['p50']:.0f} | {late['p99']:.0f} | {late['max']:.0f} "
                  f"| {s['deadline_misses']} | {s.get('console_clients_dropped')} |")
        finally:
            for e in extra:
                if isinstance(e, tuple):
                    e[1].close()
                    e[0].stop()
                else:
                    e.close()
            c.close()


def mcap_size():
    with tempfile.TemporaryDirectory() as tmp:
        out, rec = Path(tmp) / "lap", Path(tmp) / "lap.mcap"
        subprocess.run([tc.MCA, "run", "--config", str(ROOT / "config" / "six-dof.toml"),
                        "--scenario", "hockenheim", "--out", str(out), "--record", str(rec)],
                       check=True, capture_output=True)
        rows = sum(1 for _ in open(out / "trace.csv")) - 1
        minutes = rows * 0.01 / 60
        print(f"MCAP recording of the 6-DoF Hockenheim lap ({minutes:.1f} min at 100 Hz): "
              f"{rec.stat().st_size / 1e6:.1f} MB, {rec.stat().st_size / 1e6 / minutes:.1f} MB per minute.")


print("| clients of the console | lateness p50, us | p99 | max | deadline misses | clients dropped |")
print("|---|---|---|---|---|---|")
case("no console", None, ui=False)
case("console, no client", "none")
case("two sockets, one of them stalled", "sockets")
if Path(tc.CHROMIUM).exists() and os.environ.get("MCA_NO_BROWSER") is None:
    case("a Chromium page on the same machine", "chromium")
print()
mcap_size()
