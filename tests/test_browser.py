"""The reports in a real headless browser: each page loads, every figure loads, no console
errors; the drive page's summary sits in the first viewport (1400 x 900) without horizontal
scroll; every ``<a href>`` of every page resolves (in-page anchors to an element, files over
HTTP). Structure, not pixels.

One module fixture runs the pipeline for one sample drive in a temporary copy of the repository
(``run --drive``, then ``stage fleet``) and serves ``reports/`` over HTTP on 127.0.0.1 (a
``http.server`` in a thread of the test process, on a port the system picks). Chromium is
driven over the DevTools protocol on a pipe (``--remote-debugging-pipe``: null-terminated JSON
on file descriptors 3 and 4), so no websocket client is needed.

Skipped only when /usr/bin/chromium is missing outside CI; in CI (``CI`` set) it must run.
"""

from __future__ import annotations

import functools
import http.server
import json
import os
import queue
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import pytest
import yaml

from pipeline.io.workspace import copy_repository

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = Path("/usr/bin/chromium")
DRIVE = "sample-rural-c"

if not CHROMIUM.is_file() and not os.environ.get("CI"):
    pytest.skip("/usr/bin/chromium is not installed (required in CI)", allow_module_level=True)


def _python(args: list[str], cwd: Path) -> None:
    env = {**os.environ, "DVC_NO_ANALYTICS": "1", "MPLBACKEND": "Agg"}
    done = subprocess.run(
        [sys.executable, "-m", "pipeline", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stdout + done.stderr


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    """(base URL, reports folder) of a pipeline run of one drive, served over HTTP."""
    work = tmp_path_factory.mktemp("browser") / "repo"
    copy_repository(ROOT, work, commit=False)
    # one drive and one tyre model keep the run short; the pages are the same kind
    params = yaml.safe_load((work / "params.yaml").read_text())
    params["drives"] = [DRIVE]
    params["simulation"]["tyre_models"] = [params["comparison"]["reference_tyre_model"]]
    (work / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    _python(["run", "--drive", DRIVE], work)
    _python(["stage", "fleet"], work)
    reports = work / "reports"
    # port 0: the system picks a free port as the server binds (no race with parallel tests)
    handler = functools.partial(_QuietHandler, directory=str(reports))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}", reports
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=10)


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format, *args) -> None:  # no access log on stderr
        pass


class DevTools:
    """A minimal DevTools client of headless Chromium over ``--remote-debugging-pipe``."""

    def __init__(self, profile: Path) -> None:
        to_chrome_r, self._to_chrome_w = os.pipe()
        self._from_chrome_r, from_chrome_w = os.pipe()
        args = [
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-extensions",
            f"--user-data-dir={profile}",
            "--remote-debugging-pipe",
            "about:blank",
        ]
        # the pipe protocol reads commands on fd 3 and writes replies on fd 4
        script = f'exec "$0" "$@" 3<&{to_chrome_r} 4>&{from_chrome_w}'
        self._process = subprocess.Popen(
            ["bash", "-c", script, str(CHROMIUM), *args],
            pass_fds=(to_chrome_r, from_chrome_w),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        os.close(to_chrome_r)
        os.close(from_chrome_w)
        self._messages: queue.Queue = queue.Queue()
        self._events: list[dict] = []
        self._next_id = 0
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        buffer = b""
        while chunk := os.read(self._from_chrome_r, 65536):
            buffer += chunk
            while b"\0" in buffer:
                message, buffer = buffer.split(b"\0", 1)
                self._messages.put(json.loads(message))

    def _pump(self, until, timeout_s: float) -> dict:
        deadline = time.monotonic() + timeout_s
        while True:
            remaining = deadline - time.monotonic()
            assert remaining > 0, "DevTools: timed out"
            message = self._messages.get(timeout=remaining)
            if "method" in message:
                self._events.append(message)
            if until(message):
                return message

    def send(self, method: str, params: dict | None = None, session: str | None = None) -> dict:
        self._next_id += 1
        command = {"id": self._next_id, "method": method, "params": params or {}}
        if session:
            command["sessionId"] = session
        os.write(self._to_chrome_w, json.dumps(command).encode() + b"\0")
        reply = self._pump(lambda m: m.get("id") == command["id"], 60.0)
        assert "error" not in reply, reply
        return reply["result"]

    def open(
        self, url: str, probe: str = "null", viewport: tuple[int, int] = (1400, 900)
    ) -> tuple[dict, list[str]]:
        """Load ``url`` in a new tab of ``viewport`` (CSS px); return the page's image states,
        the value of the JavaScript expression ``probe`` (key ``probe``) and its errors."""
        target = self.send("Target.createTarget", {"url": "about:blank"})["targetId"]
        session = self.send("Target.attachToTarget", {"targetId": target, "flatten": True})[
            "sessionId"
        ]
        for domain in ("Runtime", "Log", "Page", "Network"):
            self.send(f"{domain}.enable", session=session)
        self.send(
            "Emulation.setDeviceMetricsOverride",
            {
                "width": viewport[0],
                "height": viewport[1],
                "deviceScaleFactor": 1,
                "mobile": False,
            },
            session=session,
        )
        self._events.clear()
        self.send("Page.navigate", {"url": url}, session=session)
        self._pump(
            lambda m: m.get("method") == "Page.loadEventFired" and m.get("sessionId") == session,
            60.0,
        )
        expression = (
            "JSON.stringify({title: document.title,"
            " headings: Array.from(document.querySelectorAll('h2')).map(h => h.textContent),"
            " images: Array.from(document.images).map(i =>"
            " ({alt: i.alt, complete: i.complete, width: i.naturalWidth})),"
            f" probe: ({probe})}})"
        )
        value = self.send(
            "Runtime.evaluate", {"expression": expression, "returnByValue": True}, session=session
        )["result"]["value"]
        errors = []
        for event in self._events:
            if event.get("sessionId") != session:
                continue
            method, params = event["method"], event.get("params", {})
            if method == "Runtime.exceptionThrown":
                errors.append(json.dumps(params["exceptionDetails"])[:300])
            elif method == "Runtime.consoleAPICalled" and params["type"] in ("error", "assert"):
                errors.append(json.dumps(params["args"])[:300])
            elif method == "Log.entryAdded" and params["entry"]["level"] == "error":
                errors.append(
                    params["entry"].get("text", "") + " " + params["entry"].get("url", "")
                )
            elif method == "Network.loadingFailed":
                errors.append("loading failed: " + params.get("errorText", ""))
        self.send("Target.closeTarget", {"targetId": target})
        return json.loads(value), errors

    def close(self) -> None:
        try:
            self.send("Browser.close")
        except (AssertionError, OSError, queue.Empty):
            pass
        try:
            self._process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self._process.kill()
            self._process.wait()
        os.close(self._to_chrome_w)


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    client = DevTools(tmp_path_factory.mktemp("chromium-profile"))
    yield client
    client.close()


def _assert_clean(page: dict, errors: list[str], min_images: int) -> None:
    assert not errors, errors
    assert len(page["images"]) >= min_images, page
    broken = [i["alt"] for i in page["images"] if not (i["complete"] and i["width"] > 0)]
    assert not broken, broken


@pytest.mark.slow
def test_drive_report_loads_with_every_figure(served, browser):
    base, reports = served
    page, errors = browser.open(f"{base}/drives/{DRIVE}/index.html")
    _assert_clean(page, errors, min_images=11)
    assert page["title"] == f"Drive report: {DRIVE}"
    # the sections in the order an engineer asks
    order = ["Loads", "Road", "Comparison", "Durability", "Calibration", "Data quality"]
    found = [h for h in page["headings"] if h in order]
    assert found == order
    # every figure is a PNG beside the page
    pngs = sorted(p.name for p in (reports / "drives" / DRIVE).glob("*.png"))
    assert len(pngs) == len(page["images"])


SUMMARY_PROBE = """(() => {
  const box = e => e ? e.getBoundingClientRect() : null;
  const summary = document.getElementById('summary');
  const table = summary && summary.querySelector('table');
  const warnings = summary && summary.querySelector('.warnings b, .ok');
  const root = document.documentElement;
  return {table: box(table), warnings: box(warnings),
          warningsText: warnings ? warnings.textContent : null,
          header: table ? Array.from(table.querySelectorAll('th')).map(h => h.textContent) : [],
          cells: table ? Array.from(table.querySelectorAll('tbody tr')).map(
            r => Array.from(r.cells).map(c => c.textContent)) : [],
          scrollWidth: root.scrollWidth, clientWidth: root.clientWidth,
          innerHeight: window.innerHeight};
})()"""


@pytest.mark.slow
def test_the_summary_answers_in_the_first_viewport_without_horizontal_scroll(served, browser):
    base, _ = served
    page, errors = browser.open(f"{base}/drives/{DRIVE}/index.html", SUMMARY_PROBE)
    assert not errors, errors
    probe = page["probe"]
    assert probe["innerHeight"] == 900
    assert probe["scrollWidth"] <= probe["clientWidth"], probe
    table, warnings = probe["table"], probe["warnings"]
    assert table["bottom"] <= 900 and table["right"] <= 1400, table
    assert warnings["bottom"] <= 900, warnings
    assert "warnings" in probe["warningsText"]
    # what a reader of that screen can state: DLC at 80 km/h measured and simulated (by the
    # identified car, the nominal one beside it), IRI, lift-off in %
    header = probe["header"]
    for column in (
        "speed class [km/h]",
        "IRI [m/km]",
        "DLC measured [-]",
        "DLC simulated, identified [-]",
        "DLC simulated, nominal [-]",
        "lift-off measured [%]",
        "lift-off simulated [%]",
    ):
        assert column in header, header
    row = next(r for r in probe["cells"] if r[0] == "80")
    for column in ("DLC measured [-]", "DLC simulated, identified [-]", "IRI [m/km]"):
        assert 0 < float(row[header.index(column)]) < 30


LINKS_PROBE = """Array.from(document.querySelectorAll('a[href]')).map(a => ({
  raw: a.getAttribute('href'), url: a.href,
  target: a.getAttribute('href').startsWith('#')
    ? document.getElementById(a.getAttribute('href').slice(1)) !== null : null}))"""


@pytest.mark.slow
@pytest.mark.parametrize(
    "page_path", [f"drives/{DRIVE}/index.html", "fleet/index.html", "calibration/index.html"]
)
def test_every_link_resolves_and_no_page_scrolls_sideways(served, browser, page_path):
    base, _ = served
    page, errors = browser.open(f"{base}/{page_path}", LINKS_PROBE)
    assert not errors, errors
    links = page["probe"]
    assert links, "a page without links"
    for link in links:
        if link["raw"].startswith("#"):
            assert link["target"], link
            continue
        assert link["url"].startswith(base), link  # nothing leaves the reports
        address, _, fragment = link["url"].partition("#")
        with urllib.request.urlopen(address, timeout=10) as reply:
            assert reply.status == 200, link
            if fragment:  # a link into another page names an element there
                assert f'id="{fragment}"' in reply.read().decode("utf-8"), link
    width, _ = browser.open(
        f"{base}/{page_path}",
        "[document.documentElement.scrollWidth, document.documentElement.clientWidth]",
    )
    scroll, client = width["probe"]
    assert scroll <= client, (page_path, scroll, client)


@pytest.mark.slow
def test_fleet_report_loads_with_every_figure(served, browser):
    base, _ = served
    page, errors = browser.open(f"{base}/fleet/index.html")
    _assert_clean(page, errors, min_images=1)
    assert page["title"] == "Fleet report"


@pytest.mark.slow
def test_the_check_detects_a_broken_figure_and_a_console_error(served, browser):
    base, reports = served
    (reports / "broken.html").write_text(
        '<!DOCTYPE html><html><head><link rel="icon" href="data:,"></head><body>'
        '<img src="missing.png" alt="missing"><img src="data:image/png;base64,AAAA" alt="bad">'
        '<a href="#nowhere">x</a><div style="width:3000px">wide</div>'
        "<script>console.error('boom')</script></body></html>"
    )
    page, errors = browser.open(f"{base}/broken.html", LINKS_PROBE)
    assert page["probe"] == [
        {"raw": "#nowhere", "url": f"{base}/broken.html#nowhere", "target": False}
    ]
    wide, _ = browser.open(
        f"{base}/broken.html",
        "[document.documentElement.scrollWidth, document.documentElement.clientWidth]",
    )
    assert wide["probe"][0] > wide["probe"][1]  # the sideways-scroll check can fail
    assert [i["width"] for i in page["images"]] == [0, 0]
    assert any("boom" in e for e in errors)
    assert any("404" in e for e in errors)
