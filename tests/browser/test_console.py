"""The operator's console in a real browser (Debian's Chromium, driven by Playwright).

The chain runs as processes on loopback: `mca emulator` (the motion computer), `mca serve
--ui` (the cueing and its console), `mca replay` (the vehicle). The page is loaded from serve;
what it plots is checked against serve's trace, its platform against a blank canvas, and its
controls: refused without the token (nothing changes), wash out and park with it, seen in the
emulator's own events. Every wait is bounded; every process is killed when the test ends.

Run: MCA_BIN=target/release/mca python3 -m pytest tests/browser -q
"""

import csv
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "recordings"))
from test_mcap import check_recording  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
MCA = os.environ.get("MCA_BIN", str(ROOT / "target" / "release" / "mca"))
CHROMIUM = os.environ.get("CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
# the longest a control may take to show in the emulator's events: the washout of the
# braking law (a few seconds) and the emulator's park descent (motion_computer.park_s, 3 s)
CONTROL_LIMIT_S = 20.0

pytestmark = pytest.mark.skipif(
    not (Path(MCA).exists() and Path(CHROMIUM).exists()),
    reason="needs the release build of mca and /usr/bin/chromium",
)


def free_port(kind=socket.SOCK_DGRAM):
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(pred, limit, what):
    t0 = time.monotonic()
    while time.monotonic() - t0 < limit:
        v = pred()
        if v:
            return v
        time.sleep(0.05)
    raise AssertionError(f"not within {limit} s: {what}")


def read_events(path):
    try:
        return Path(path).read_text()
    except FileNotFoundError:
        return ""


class Chain:
    """emulator -> serve --ui; the replay started by `drive`."""

    def __init__(self, tmp, duration=60.0, scenario="multi-event-6dof", ui=True):
        self.tmp = Path(tmp)
        self.procs = []
        self.platform, self.feedback, self.input = free_port(), free_port(), free_port()
        self.ui = free_port(socket.SOCK_STREAM)
        cfg = (ROOT / "config" / "serve.toml").read_text()
        cfg = re.sub(r'(?m)^listen = ".*"', f'listen = "127.0.0.1:{self.input}"', cfg)
        cfg = re.sub(r'(?m)^to = ".*"', f'to = "127.0.0.1:{self.platform}"', cfg)
        cfg = re.sub(r'(?m)^bind = ".*"', f'bind = "127.0.0.1:{self.feedback}"', cfg)
        self.config = self.tmp / "serve.toml"
        self.config.write_text(cfg)
        self.scenario = scenario
        self.emu_dir, self.serve_dir = self.tmp / "emulator", self.tmp / "serve"
        self.spawn("emulator", [
            "emulator", "--listen", f"127.0.0.1:{self.platform}", "--host",
            f"127.0.0.1:{self.feedback}", "--config", str(self.config),
            "--duration", str(duration + 30), "--out", str(self.emu_dir),
            "--record", str(self.tmp / "emulator.mcap")])
        self.serve = self.spawn("serve", [
            "serve", "--config", str(self.config), "--duration", str(duration),
            "--out", str(self.serve_dir), "--record", str(self.tmp / "serve.mcap"),
            *(["--ui", f"127.0.0.1:{self.ui}"] if ui else [])])
        if not ui:
            return
        log = self.tmp / "serve.log"
        m = wait_for(lambda: re.search(r"the token ([0-9a-f]{32})", log.read_text()), 20,
                     "serve prints the console's token")
        self.token = m.group(1)
        self.url = f"http://127.0.0.1:{self.ui}/"

    def spawn(self, name, args):
        f = open(self.tmp / f"{name}.log", "w")
        p = subprocess.Popen([MCA, *args], stdout=f, stderr=subprocess.STDOUT, cwd=ROOT)
        self.procs.append(p)
        return p

    def drive(self, lead_in=2.0):
        self.spawn("replay", [
            "replay", self.scenario, "--config", str(ROOT / "config" / "six-dof.toml"),
            "--lead-in", str(lead_in), "--to", f"127.0.0.1:{self.input}"])

    def events(self):
        return read_events(self.serve_dir / "events.csv")

    def emulator_events(self):
        return read_events(self.emu_dir / "events.csv")

    def stop(self):
        self.serve.send_signal(signal.SIGTERM)
        self.serve.wait(timeout=30)
        emulator = self.procs[0]
        emulator.send_signal(signal.SIGTERM)
        emulator.wait(timeout=30)

    def close(self):
        for p in self.procs:
            if p.poll() is None:
                p.kill()
                p.wait(timeout=10)


@pytest.fixture
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        yield b
        b.close()


def open_page(browser, url):
    page = browser.new_page(viewport={"width": 1400, "height": 900})
    errors = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url)
    page.wait_for_function("window.mca && window.mca.ready === true", timeout=20000)
    return page, errors


def trace_rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def coloured_pixels(page, canvas_id):
    """Pixels of a canvas that are not its background (a blank canvas has none)."""
    return page.evaluate(
        """(id) => { const c = document.getElementById(id);
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
        let n = 0; for (let i = 0; i < d.length; i += 4) if (d[i + 3] > 0) n++; return n; }""",
        canvas_id,
    )


def test_the_console_plots_the_stream_as_the_trace_and_draws_the_platform(browser):
    with tempfile.TemporaryDirectory() as tmp:
        c = Chain(tmp, duration=25.0)
        try:
            page, errors = open_page(browser, c.url)
            closing, _ = open_page(browser, c.url)
            c.drive()
            wait_for(lambda: ",supervisor,engaging,engaged," in c.events(), 30, "engaged")
            # a page closed while the run goes on: dropped (counted), nothing else
            closing.close()
            # the plotted values move with the stream
            t1 = page.evaluate("window.mca.latest[0].t")
            f1 = page.evaluate("window.mca.latest[0].f")
            wait_for(lambda: page.evaluate("window.mca.latest[0].t") > t1 + 2.0, 10, "frames go on")
            f2 = page.evaluate("window.mca.latest[0].f")
            assert f1 != f2
            frames = page.evaluate("window.mca.runs[0].map(f => [f.t, f.r, f.f])")
            plotted = page.evaluate("window.mca.plotted")
            assert len(plotted) == 4, plotted  # 6-DoF: long, lat, vert, yaw
            shot = Path(tmp) / "console.png"
            page.screenshot(path=str(shot))
            assert shot.stat().st_size > 20_000
            assert coloured_pixels(page, "hex0") > 2000, "the platform's canvas is blank"
            assert coloured_pixels(page, "plot0") > 2000, "the plot is blank"
            if os.environ.get("MCA_SCREENSHOTS"):
                page.screenshot(path=os.path.join(os.environ["MCA_SCREENSHOTS"], "console.png"))
            c.stop()
            assert serve_summary(c)["console_clients_dropped"] >= 1
            rows = {round(float(r["t"]), 4): r for r in trace_rows(c.serve_dir / "trace.csv")}
            matched = 0
            for t, r, f in frames:
                row = rows.get(round(t, 4))
                if row is None:
                    continue
                matched += 1
                for i, name in enumerate(["f_ref_long", "f_ref_lat", "f_ref_vert", "yaw_rate_ref"]):
                    assert abs(r[i] - float(row[name])) < 1e-6, (t, name, r[i], row[name])
                for i, name in enumerate(["f_long", "f_lat", "f_vert", "yaw_rate"]):
                    assert abs(f[i] - float(row[name])) < 1e-6, (t, name, f[i], row[name])
            assert matched > 100, f"only {matched} frames found in the trace"
            # both ends' MCAP recordings equal their CSV files message for message
            check_recording(c.serve_dir, Path(tmp) / "serve.mcap")
            check_recording(c.emu_dir, Path(tmp) / "emulator.mcap", "executed.csv")
            # the last plotted point of each channel is a frame's value
            assert all("f0" in p for p in plotted), plotted
            assert errors == [], errors
        finally:
            c.close()


def test_controls_need_the_token_and_wash_out_and_park_reach_the_emulator(browser):
    with tempfile.TemporaryDirectory() as tmp:
        c = Chain(tmp, duration=60.0, scenario="multi-event-6dof")
        try:
            page, errors = open_page(browser, c.url)
            c.drive()
            wait_for(lambda: ",supervisor,engaging,engaged," in c.events(), 30, "engaged")
            # another site's page may not read the stream
            s = socket.create_connection(("127.0.0.1", c.ui), timeout=5)
            s.sendall(
                f"GET /api/stream HTTP/1.1\r\nHost: 127.0.0.1:{c.ui}\r\nOrigin: http://evil.example\r\n"
                "Upgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
                "Sec-WebSocket-Version: 13\r\n\r\n".encode())
            assert s.recv(64).startswith(b"HTTP/1.1 403"), "a cross-origin stream was served"
            s.close()
            # without the token: refused, logged, nothing changes
            status = page.evaluate(
                "fetch('/api/control/washout', {method: 'POST'}).then(r => r.status)")
            assert status == 403
            status = page.evaluate(
                "fetch('/api/control/park', {method: 'POST', headers: {'X-MCA-Token': 'not-the-token'}})"
                ".then(r => r.status)")
            assert status == 403
            wait_for(lambda: "operator,-,park,refused: wrong token" in c.events(), 5, "refusal logged")
            assert "operator,-,washout,refused: no token (127.0.0.1:" in c.events()
            time.sleep(1.0)
            assert page.evaluate("window.mca.latest[0].sup") == "engaged"
            assert ",supervisor,engaged,washing-out," not in c.events()
            # with it, through the page's own field and buttons: wash out, then park
            page.fill("#token", c.token)
            t0 = time.monotonic()
            page.click("button[data-control=washout]")
            wait_for(lambda: "operator,-,washout,console (127.0.0.1:" in c.events(), 5, "washout taken")
            wait_for(lambda: ",supervisor,engaged,washing-out," in c.events(), 5, "washing out")
            wait_for(lambda: ",supervisor,washing-out,parked," in c.events(), CONTROL_LIMIT_S, "parked")
            washout_s = time.monotonic() - t0
            # still engaged on the platform: a washout holds at neutral
            assert ",link,engaged,parking," not in c.events()
            t0 = time.monotonic()
            page.click("button[data-control=park]")
            wait_for(lambda: ",link,engaged,parking,operator park" in c.events(), 5, "parking")
            wait_for(lambda: "engaged,parking" in c.emulator_events(), CONTROL_LIMIT_S,
                     "the emulator parks")
            wait_for(lambda: "parking,idle" in c.emulator_events(), CONTROL_LIMIT_S,
                     "the emulator is parked")
            wait_for(lambda: ",link,parking,parked,platform parked" in c.events(), 5, "link parked")
            park_s = time.monotonic() - t0
            wait_for(lambda: page.evaluate("window.mca.latest[0].link") == "parked", 5,
                     "the page shows the link parked")
            # the parked platform engages again on the operator's engage
            page.click("button[data-control=engage]")
            wait_for(lambda: ",link,parked,engaging,operator engage" in c.events(), 5, "engaging")
            wait_for(lambda: c.emulator_events().count("engaging,engaged") >= 2, CONTROL_LIMIT_S,
                     "the emulator engaged again")
            print(f"washout to parked {washout_s:.1f} s, park to parked {park_s:.1f} s")
            assert "refused" not in page.inner_text("#reply"), page.inner_text("#reply")
            c.stop()
            # every command inside the platform's limits through washout, park and engage
            s = serve_summary(c)
            assert s["max_violation"] <= 1e-3 and s["max_leg_excess"] == 0.0, s
            assert s["output"]["clamped"] == 0, s
            import json
            e = json.loads((c.emu_dir / "summary.json").read_text())
            assert e["end_stop_hits"] == 0 and e["max_leg_excess_m"] == 0.0, e
            # the browser reports the refused controls' 403s as failed loads; nothing else
            assert [e for e in errors if "status of 403" not in e] == [], errors
        finally:
            c.close()


def stalled_client(port):
    """A WebSocket client that connects and never reads (a tiny receive buffer, so that the
    server's writes back up within seconds)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    s.connect(("127.0.0.1", port))
    s.sendall(
        b"GET /api/stream HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\n"
        b"Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
        b"Sec-WebSocket-Version: 13\r\n\r\n")
    return s


def serve_summary(c):
    import json

    return json.loads((c.serve_dir / "summary.json").read_text())


def reading_client(port):
    """A WebSocket client that reads everything it is sent (on a thread of its own)."""
    import threading

    s = stalled_client(port)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
    got = [0]

    def read():
        try:
            while True:
                b = s.recv(65536)
                if not b:
                    return
                got[0] += len(b)
        except OSError:
            return

    threading.Thread(target=read, daemon=True).start()
    return s, got


# The loop's lateness with the console's clients may exceed that without by this share and
# this many microseconds (the machine's own noise at the 99th percentile is of that order)
LATENESS_SHARE, LATENESS_SLACK_US = 1.10, 200.0


def test_a_stalled_and_a_reading_client_cost_the_loop_nothing():
    """Two clients, one of them stalled: the stalled one is dropped, the loop's ring to its
    logging side never overflows, and the ticks' lateness stays that of a run without
    clients (within LATENESS_SHARE and LATENESS_SLACK_US). The clients are sockets of this
    test, not a browser: a browser on this machine would measure its own rendering, which a
    control room's PC does elsewhere."""
    figures = {}
    for clients in (False, True):
        with tempfile.TemporaryDirectory() as tmp:
            c = Chain(tmp, duration=25.0)
            try:
                c.drive(lead_in=1.0)
                if clients:
                    stalled = stalled_client(c.ui)
                    reader, got = reading_client(c.ui)
                c.serve.wait(timeout=60)
                s = serve_summary(c)
                assert s["log_dropped"] == 0, s
                if clients:
                    assert s["console_clients_dropped"] >= 1, s  # the stalled one
                    assert got[0] > 100_000, got  # the reading one was served all along
                    stalled.close()
                    reader.close()
                figures[clients] = s["lateness_us"]
            finally:
                c.close()
    none, two = figures[False], figures[True]
    print(f"lateness p50/p99 us without clients {none['p50']:.0f}/{none['p99']:.0f}, "
          f"with two (one stalled) {two['p50']:.0f}/{two['p99']:.0f}")
    assert two["p99"] <= none["p99"] * LATENESS_SHARE + LATENESS_SLACK_US, (none, two)


def listening(port):
    try:
        socket.create_connection(("127.0.0.1", port), timeout=1).close()
        return True
    except OSError:
        return False


def run(out, *args):
    subprocess.run([MCA, "run", *args, "--out", str(out)], check=True, capture_output=True, cwd=ROOT)


def test_view_plays_two_recorded_runs_side_by_side(browser):
    with tempfile.TemporaryDirectory() as tmp:
        four, six = Path(tmp) / "four", Path(tmp) / "six"
        run(four)
        run(six, "--config", str(ROOT / "config" / "six-dof.toml"), "--scenario", "multi-event-6dof")
        port = free_port(socket.SOCK_STREAM)
        view = subprocess.Popen([MCA, "view", str(four), str(six), "--addr", f"127.0.0.1:{port}",
                                 "--duration", "60"], stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE, cwd=ROOT)
        try:
            wait_for(lambda: listening(port), 10, "mca view listens")
            page, errors = open_page(browser, f"http://127.0.0.1:{port}/")
            assert page.evaluate("window.mca.info.runs.map(r => r.dof)") == [4, 6]
            assert page.evaluate("window.mca.info.mode") == "recording"
            # the slider: both runs at the time asked, their values those of their traces
            page.evaluate("window.mca.seek(12.5)")
            t = page.evaluate("window.mca.latest.map(f => f.t)")
            assert all(abs(x - 12.5) < 0.05 for x in t), t
            rows = {round(float(r["t"]), 4): r for r in trace_rows(six / "trace.csv")}
            f = page.evaluate("window.mca.latest[1]")
            assert abs(f["f"][0] - float(rows[round(f["t"], 4)]["f_long"])) < 1e-6
            assert f["f"][2] is not None and page.evaluate("window.mca.latest[0].f[2]") is None
            assert coloured_pixels(page, "hex0") > 1000 and coloured_pixels(page, "hex1") > 1000
            # play, pause
            page.click("#play")
            wait_for(lambda: page.evaluate("window.mca.now") > 13.5, 10, "it plays")
            page.click("#play")
            now = page.evaluate("window.mca.now")
            time.sleep(0.5)
            assert page.evaluate("window.mca.now") == now
            if os.environ.get("MCA_SCREENSHOTS"):
                page.evaluate("window.mca.seek(10)")
                page.screenshot(path=os.path.join(os.environ["MCA_SCREENSHOTS"], "view.png"))
            assert errors == [], errors
        finally:
            view.kill()
            view.wait(timeout=10)


def test_reports_of_a_run_and_a_comparison_load_without_errors(browser):
    with tempfile.TemporaryDirectory() as tmp:
        one, cmp = Path(tmp) / "run", Path(tmp) / "compare"
        run(one, "--config", str(ROOT / "config" / "six-dof.toml"), "--scenario", "bumps")
        subprocess.run([MCA, "compare", "--grid", "quick", "--mode", "rti", "--duration", "4",
                        "--out", str(cmp)], check=True, capture_output=True, cwd=ROOT)
        for d in (one, cmp):
            subprocess.run([MCA, "report", str(d)], check=True, capture_output=True, cwd=ROOT)
            page = browser.new_page()
            errors = []
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto((d / "report.html").as_uri())
            assert page.locator("svg").count() >= 1
            assert page.locator("pre").inner_text().count("[platform]") == 1  # the configuration
            text = page.inner_text("body")
            assert ("rmse_long" in text) if d == one else ("RMSE" in text), text[:500]
            assert errors == [], errors
            # one file: nothing it refers to outside itself
            html = (d / "report.html").read_text()
            assert "src=" not in html and "href=\"http" not in html
