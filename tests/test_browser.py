"""The recorded animation and the report page in a real browser (headless Chromium).

A 2 s run of experiment A and its no-network twin is recorded to HTML,
loaded from a ``file://`` URL with every host name unresolvable, seeked
and screenshot through the Chrome DevTools Protocol (over a pipe: no port is
opened). Checks: the page loads nothing but itself, the robot is drawn
(pixels change where the robot is when it is hidden), two animation times
give different images, the same time gives the same image.

The report page of ``mmnn paper``, with that animation and a full compact
table (experiments A and B x three sensor sets x every decoupler), is
opened in a 1280 x 800 window: the table and the animation are inside the
first screen, and the animation is drawn there.

Screenshots are kept in ``$MMNN_ARTIFACT_DIR/browser`` (default
``test-artifacts/browser`` at the repository root). Without Chromium the
test is skipped, unless ``MMNN_REQUIRE_BROWSER=1`` (CI), where it fails.
"""

from __future__ import annotations

import base64
import dataclasses
import io
import json
import math
import os
import select
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from mmnn.experiments import build_model, load_scenario, run_scenario
from mmnn.experiments.paper import PAPER_CASES, PAPER_SCENARIOS
from mmnn.experiments.tables import scenario_variant, table_layout
from mmnn.visualization.meshcat_recorder import Recording, record_html
from mmnn.visualization.report import write_index

pytestmark = pytest.mark.browser

WIDTH, HEIGHT = 800, 600  # [px]
SCREEN = 1280, 800  # [px]: a typical laptop window, for the report page
# What a Recording knows beside its file, as the page's config holds it.
RECORDING_FACTS = ("frames", "fps", "duration", "magnify", "ring_error", "twin")
# A pixel "differs" when a colour channel moves by more than this (of 255):
# far above anti-aliasing noise (SwiftShader renders the same frame
# bit-identically), far below the contrast of a link against the sky.
CHANNEL_TOLERANCE = 24
T_EARLY, T_LATE = 1.25, 1.75  # [s]: opposite phases of the 1 Hz disturbance


def artifact_dir() -> Path:
    root = os.environ.get("MMNN_ARTIFACT_DIR")
    base = (
        Path(root) if root else Path(__file__).resolve().parents[1] / "test-artifacts"
    )
    path = base / "browser"
    path.mkdir(parents=True, exist_ok=True)
    return path


def find_chromium() -> str | None:
    explicit = os.environ.get("MMNN_CHROMIUM")
    if explicit:
        return explicit
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


class DevTools:
    """Headless Chromium driven by the DevTools protocol over fds 3 and 4."""

    def __init__(self, executable: str, profile: Path, size=(WIDTH, HEIGHT)):
        to_chrome_read, self._write = os.pipe()
        self._read, from_chrome_write = os.pipe()
        args = [
            executable,
            "--headless",
            "--no-sandbox",  # root in CI containers
            "--disable-gpu",
            "--use-angle=swiftshader",  # software WebGL
            "--enable-unsafe-swiftshader",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-extensions",
            "--host-resolver-rules=MAP * ~NOTFOUND",  # offline, for sure
            f"--user-data-dir={profile}",
            f"--window-size={size[0]},{size[1]}",
            "--remote-debugging-pipe",
            "about:blank",
        ]
        # Chromium reads commands on fd 3 and answers on fd 4: the shell moves
        # the pipes there.
        self.process = subprocess.Popen(
            ["/bin/sh", "-c", 'exec "$0" "$@" 3<&0 4>&1 </dev/null >/dev/null', *args],
            stdin=to_chrome_read,
            stdout=from_chrome_write,
            stderr=subprocess.DEVNULL,
        )
        os.close(to_chrome_read)
        os.close(from_chrome_write)
        self.size = size
        self._buffer = b""
        self._id = 0
        self.events: list[dict] = []
        self.session: str | None = None

    def _receive(self, deadline: float) -> dict:
        while b"\0" not in self._buffer:
            remaining = deadline - time.monotonic()
            ready, _, _ = select.select([self._read], [], [], max(remaining, 0))
            if not ready:
                raise TimeoutError("Chromium did not answer in time")
            chunk = os.read(self._read, 1 << 20)
            if not chunk:
                raise RuntimeError("Chromium closed the DevTools pipe")
            self._buffer += chunk
        message, self._buffer = self._buffer.split(b"\0", 1)
        return json.loads(message)

    def call(self, method: str, timeout: float = 60.0, **params) -> dict:
        """Send one command (to the page, once attached) and wait for its reply."""
        self._id += 1
        message = {"id": self._id, "method": method, "params": params}
        if self.session is not None and not method.startswith(("Target.", "Browser.")):
            message["sessionId"] = self.session
        os.write(self._write, json.dumps(message).encode() + b"\0")
        deadline = time.monotonic() + timeout
        while True:
            reply = self._receive(deadline)
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            self.events.append(reply)

    def open(self, url: str) -> None:
        """Attach to the first tab, record its requests, size it, load ``url``."""
        targets = self.call("Target.getTargets")["targetInfos"]
        page = next(t for t in targets if t["type"] == "page")
        self.session = self.call(
            "Target.attachToTarget", targetId=page["targetId"], flatten=True
        )["sessionId"]
        self.call("Network.enable")
        self.call("Page.enable")
        self.call(
            "Emulation.setDeviceMetricsOverride",
            width=self.size[0],
            height=self.size[1],
            deviceScaleFactor=1,
            mobile=False,
        )
        self.call("Page.navigate", url=url)

    def evaluate(self, expression: str, timeout: float = 60.0):
        """Value of a JavaScript expression (promises are awaited)."""
        result = self.call(
            "Runtime.evaluate",
            timeout=timeout,
            expression=expression,
            awaitPromise=True,
            returnByValue=True,
        )
        if "exceptionDetails" in result:
            raise RuntimeError(f"{expression}: {result['exceptionDetails']}")
        return result["result"].get("value")

    def wait_for(self, expression: str, timeout: float = 60.0) -> None:
        """Poll until ``expression`` is truthy."""
        deadline = time.monotonic() + timeout
        while not self.evaluate(expression):
            if time.monotonic() > deadline:
                raise TimeoutError(f"{expression} still false after {timeout} s")
            time.sleep(0.1)

    def screenshot(self, path: Path) -> np.ndarray:
        """Save the viewport as PNG at ``path``; return it as (H, W, 3) ints."""
        from PIL import Image

        data = base64.b64decode(
            self.call("Page.captureScreenshot", format="png")["data"]
        )
        path.write_bytes(data)
        return np.asarray(Image.open(io.BytesIO(data)).convert("RGB")).astype(int)

    def requested_urls(self) -> list[str]:
        """Every URL the page requested so far."""
        return [
            e["params"]["request"]["url"]
            for e in self.events
            if e.get("method") == "Network.requestWillBeSent"
        ]

    def close(self) -> None:
        """Close the browser and reap it."""
        try:
            self.call("Browser.close", timeout=10)
        except (OSError, RuntimeError, TimeoutError):
            pass
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        os.close(self._write)
        os.close(self._read)


def differs(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Mask of pixels where some channel differs by more than the tolerance."""
    return np.abs(a - b).max(axis=2) > CHANNEL_TOLERANCE


@pytest.fixture(scope="module")
def chromium() -> str:
    executable = find_chromium()
    if executable is None:
        message = "Chromium not found (Debian: apt-get install chromium)"
        if os.environ.get("MMNN_REQUIRE_BROWSER") == "1":
            pytest.fail(f"{message}; MMNN_REQUIRE_BROWSER=1 requires it")
        pytest.skip(message)
    return executable


@pytest.fixture(scope="module")
def page(tmp_path_factory) -> tuple[Path, dict]:
    """Experiment A, 2 s, with its no-decoupler twin, recorded at 30 fps."""
    scenario = dataclasses.replace(
        load_scenario("paper_a"), duration=2.0, metrics_window=(1.0, 2.0)
    )
    model = build_model(scenario)
    result = run_scenario(scenario, model=model)
    path = tmp_path_factory.mktemp("browser") / "paper_a.html"
    recording = record_html(model, result.log, path, result.baseline.log, fps=30.0)
    text = path.read_text()
    start = text.index("const config = ") + len("const config = ")
    config = json.JSONDecoder().raw_decode(text[start:])[0]
    # rows start at 0, 1 ms, ..., 1.999 s: frames at 0, 1/30, ..., 59/30 s
    assert recording.frames == config["frames"] == 60
    shutil.copy(path, artifact_dir() / "paper_a_2s.html")
    return path, config


def seek(browser: DevTools, t: float) -> float:
    """Seek and resolve once the frame has been drawn (two animation frames)."""
    return browser.evaluate(
        f"new Promise(done => {{ const s = mmnn.seek({t}); requestAnimationFrame("
        "() => requestAnimationFrame(() => done(s))); })"
    )


def set_robots_visible(browser: DevTools, visible: bool) -> None:
    flag = "true" if visible else "false"
    browser.evaluate(
        f"new Promise(done => {{ mmnn.setVisible('main/robot', {flag}); "
        f"mmnn.setVisible('twin/robot', {flag}); requestAnimationFrame("
        "() => requestAnimationFrame(() => done(true))); })"
    )


def test_animation_renders_offline_and_moves(chromium, page, tmp_path):
    """Robot drawn, times differ, same time reproducible, nothing fetched."""
    path, config = page
    out = artifact_dir()
    browser = DevTools(chromium, tmp_path / "profile")
    try:
        browser.open(path.as_uri() + f"?t={T_EARLY}")
        browser.wait_for("Boolean(window.mmnn && window.mmnn.ready)")
        assert browser.evaluate("mmnn.time()") == pytest.approx(T_EARLY, abs=1e-9)
        early = browser.screenshot(out / f"paper_a_t{T_EARLY:g}.png")
        assert seek(browser, T_LATE) == pytest.approx(T_LATE)
        late = browser.screenshot(out / f"paper_a_t{T_LATE:g}.png")
        seek(browser, T_EARLY)
        again = browser.screenshot(out / f"paper_a_t{T_EARLY:g}_again.png")
        set_robots_visible(browser, False)
        empty = browser.screenshot(out / f"paper_a_t{T_EARLY:g}_no_robot.png")
        urls = browser.requested_urls()
    finally:
        browser.close()
    assert early.shape == (HEIGHT, WIDTH, 3)

    # Offline: the page asked for itself and nothing else (data: URIs are
    # inline content, e.g. the GUI's stylesheet images).
    fetched = [u for u in urls if not u.startswith("data:")]
    assert fetched == [path.as_uri() + f"?t={T_EARLY}"], urls

    # The robot is drawn. Expected size: the page's camera sits at distance d
    # from the scene centre with a vertical field of view of 75 deg, so near
    # the centre 1 m spans HEIGHT / (2 d tan(37.5 deg)) pixels. The two macro
    # links alone (1.0 m long, 0.08 m thick, seen from above) then cover
    # 2 x 1.0 x 0.08 x (px/m)^2 pixels; we ask for half of that (perspective
    # and the 24 deg tilt of the view change it by less).
    distance = float(np.linalg.norm(config["camera_m"]))
    px_per_m = HEIGHT / (2 * distance * math.tan(math.radians(config["fov_deg"] / 2)))
    macro_links = 2 * 1.0 * 0.08 * px_per_m**2
    robot = differs(early, empty)
    from PIL import Image

    Image.fromarray((255 * robot).astype(np.uint8)).save(out / "paper_a_robot_mask.png")
    assert robot.sum() >= 0.5 * macro_links, (robot.sum(), macro_links)
    # ... and it spans the arm: its pixels reach across at least half of the
    # arm's 1.41 m reach.
    columns = np.nonzero(robot.any(axis=0))[0]
    assert columns.max() - columns.min() >= 0.5 * 1.41 * px_per_m

    # Two times half a period of the 1 Hz disturbance apart: the macro has
    # swung by twice its 0.022 rad amplitude, moving the arms' silhouettes
    # by up to 2 x 0.022 x 1.41 m; at least 500 pixels must change (the same
    # time rendered again changes none, below).
    assert differs(early, late).sum() >= 500
    assert differs(early, again).sum() <= 0.001 * WIDTH * HEIGHT


def full_summary() -> dict:
    """A summary with every paper scenario and case (the widest table).

    The numbers only lay the page out; they span what ``mmnn paper``
    reports, from the floor's sub-nanometre errors and six-digit reductions
    to the undecoupled millimetre.
    """
    scenarios = {}
    for s, name in enumerate(PAPER_SCENARIOS):
        experiment, variant = scenario_variant(name)
        cases = {}
        for c, case in enumerate(PAPER_CASES):
            rms = 1e-3 * 10.0 ** (-0.8 * c) * (1 + 0.1 * s)  # [m]
            cases[case] = {
                "rms_error_m": rms,
                "max_error_m": 1.6 * rms,
                "reduction_factor": 1e-3 / rms,
                "macro_amplitude_rad": 0.022,
                "correction_rms_m_s2": 0.0 if case == "none" else 0.31,
                "coupling_rms_m_s2": 0.3,
                "mini_torque_rms_nm": 0.05,
                "lyapunov_inside": [],
            }
        scenarios[name] = {
            "experiment": experiment,
            "variant": variant,
            "description": f"{name}, for the layout",
            "seed": s,
            "duration_s": 20.0,
            "window_s": [10.0, 20.0],
            "cases": cases,
        }
    return {"mmnn_version": "test", "tables": table_layout(), "scenarios": scenarios}


def test_report_first_screen_shows_the_table_and_the_animation(
    chromium, page, tmp_path
):
    """At 1280 x 800: compact table and animation in view, the animation drawn."""
    path, config = page
    out = tmp_path / "paper"
    out.mkdir()
    animation = out / "animation_paper_a.html"
    shutil.copy(path, animation)
    recording = Recording(
        path=animation,
        size_bytes=animation.stat().st_size,
        **{key: config[key] for key in RECORDING_FACTS},
    )
    index = write_index(out, full_summary(), {}, recording)
    browser = DevTools(chromium, tmp_path / "profile", size=SCREEN)
    try:
        browser.open(index.as_uri())
        browser.wait_for("document.readyState === 'complete'")
        box = browser.evaluate(
            "(() => { const r = e => { const b = document.querySelector(e)"
            ".getBoundingClientRect(); return [b.left, b.top, b.right, b.bottom]; };"
            " return {table: r('#compact'), frame: r('#animation'),"
            " rows: document.querySelectorAll('#compact tbody tr').length,"
            " scroll: [window.scrollX, window.scrollY]}; })()"
        )
        # the animation has drawn its first frames once its scene is built
        time.sleep(2.0)
        shot = browser.screenshot(artifact_dir() / "report_first_screen.png")
    finally:
        browser.close()
    width, height = SCREEN
    assert shot.shape == (height, width, 3)
    assert box["scroll"] == [0, 0] and box["rows"] == len(PAPER_CASES)
    for name in ("table", "frame"):
        left, top, right, bottom = box[name]
        assert 0 <= left < right <= width and 0 <= top < bottom <= height, box
    # the animation's frame is at least 300 px wide and 300 px high
    left, top, right, bottom = box["frame"]
    assert right - left >= 300 and bottom - top >= 300, box
    # ... and it is drawn: meshcat's sky, not the blank page, fills it
    inside = shot[int(top) + 2 : int(bottom) - 2, int(left) + 2 : int(right) - 2]
    blank = (inside >= 250).all(axis=2)
    assert blank.mean() < 0.5, blank.mean()
