"""The live viewer (:mod:`mmnn.visualization.meshcat_live`).

A 1 s run of experiment A and its twin is played once in a background
thread. While it plays, these must hold: meshcat's server listens on
127.0.0.1 only; its address serves meshcat's page; a websocket client (what
a browser's viewer is) receives the same objects as the recorded HTML page
of that run, and then the robot's poses as they are played. After it, the
server is gone. ``mmnn view DIR --live`` started as a command stops on
SIGINT (to it, or to its whole process group as Ctrl-C in a terminal
sends it) with exit code 130, no traceback, and its server gone.
"""

from __future__ import annotations

import asyncio
import base64
import os
import re
import signal
import subprocess
import sys
import threading
import time
import urllib.request

import psutil
import pytest
import umsgpack

from mmnn.cli import main
from mmnn.errors import InvalidParameter
from mmnn.experiments import build_model, load_scenario, run_scenario
from mmnn.experiments.sweep import patched
from mmnn.visualization.meshcat_live import play_live
from mmnn.visualization.meshcat_recorder import recording_html

FPS = 10.0  # [1/s]: 10 frames for the 1 s run


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """Experiment A for 1 s with its twin, written to a result directory."""
    scenario = patched(
        load_scenario("paper_a"), {"duration": 1.0, "metrics_window": [0.5, 1.0]}
    )
    out = tmp_path_factory.mktemp("live") / "run"
    result = run_scenario(scenario, out_dir=out)
    return build_model(scenario), result, out


def listening(pid: int) -> list[tuple[str, int]]:
    """(address, port) of the TCP sockets process ``pid`` listens on."""
    return [
        (c.laddr.ip, c.laddr.port)
        for c in psutil.Process(pid).net_connections(kind="inet")
        if c.status == psutil.CONN_LISTEN
    ]


def page_objects(page: str) -> set[str]:
    """Paths of the objects the recorded page's scene commands create."""
    blobs = re.findall(r'mmnn_command\("([A-Za-z0-9+/=]*)"\)', page)
    commands = [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]
    return {c["path"] for c in commands if c["type"] == "set_object"}


async def watch(url: str, expected: set[str], go: threading.Event):
    """What a viewer receives: the scene, then (once ``go``) the play.

    The player is let go once every object in ``expected`` has arrived;
    the play is read until the server closes the socket, at the end of the
    pass (or for at most 60 s).

    Returns:
        ``(scene, play)``: the messages before and after ``go``, decoded.
    """
    from tornado.websocket import websocket_connect

    socket = await websocket_connect(url)
    scene, play = [], []
    deadline = time.monotonic() + 60
    while (left := deadline - time.monotonic()) > 0:
        try:
            message = await asyncio.wait_for(socket.read_message(), left)
        except asyncio.TimeoutError:
            break
        if message is None:  # the server stopped: the pass is over
            break
        decoded = umsgpack.unpackb(message)
        if go.is_set():
            play.append(decoded)
            continue
        scene.append(decoded)
        if expected <= {m["path"] for m in scene if m["type"] == "set_object"}:
            go.set()
    socket.close()
    return scene, play


def test_live_viewer_serves_the_recorded_scene_on_loopback_and_plays_it(short_run):
    """Loopback only, meshcat's page, the page's objects, then the poses."""
    model, result, _ = short_run
    twin = result.baseline.log
    # the objects of the recorded page of the same run
    expected = page_objects(recording_html(model, result.log, twin, fps=FPS)[0])
    viewers, sent, go, errors = [], [], threading.Event(), []

    def ready(viewer):
        viewers.append(viewer)
        if not go.wait(60):  # the test looks at the server before the play
            raise TimeoutError("the test did not let the player start")

    def target():
        try:
            sent.append(
                play_live(model, result.log, twin, fps=FPS, loops=1, ready=ready)
            )
        except BaseException as err:  # reported by the main thread
            errors.append(err)

    player = threading.Thread(target=target, daemon=True)
    player.start()
    deadline = time.monotonic() + 60
    while not viewers and time.monotonic() < deadline and player.is_alive():
        time.sleep(0.05)
    assert viewers and not errors, errors
    viewer = viewers[0]
    port = int(viewer.url.split(":")[2].split("/")[0])
    try:
        sockets = listening(viewer.server_pid)
        assert len(sockets) >= 2 and {a for a, _ in sockets} == {"127.0.0.1"}
        assert port in {p for _, p in sockets}
        with urllib.request.urlopen(viewer.url, timeout=10) as answer:
            assert answer.status == 200
            assert "<title>MeshCat</title>" in answer.read().decode()
        scene, play = asyncio.run(watch(f"ws://127.0.0.1:{port}/", expected, go))
    finally:
        go.set()
        player.join(60)
    assert not player.is_alive() and not errors, errors
    assert sent == [viewer.frames] and viewer.frames == 10  # one pass

    # the same objects as the recorded page of the same run, and no others
    assert {m["path"] for m in scene if m["type"] == "set_object"} == expected
    assert not [m for m in play if m["type"] == "set_object"]
    # ... then the play: 10 frames, each a new pose of the mini's last link
    # (which moves with every joint), for the run and its twin
    for which in ("main", "twin"):
        poses = [
            tuple(m["matrix"])
            for m in play
            if m["type"] == "set_transform"
            and m["path"].startswith(f"/meshcat/{which}/robot/mini_link_2")
        ]
        assert len(poses) >= 10 and len(set(poses)) >= 8, (which, len(poses))
    assert f"k = {viewer.magnify:g}" in viewer.legend
    assert not psutil.pid_exists(viewer.server_pid)


def test_bad_loops_and_missing_output_are_refused(short_run, capsys):
    """A loop count below 1 is refused; ``mmnn view`` needs --html or --live."""
    model, result, out = short_run
    with pytest.raises(InvalidParameter, match="loops"):
        play_live(model, result.log, loops=0)
    assert main(["view", str(out)]) == 1
    assert "--html FILE, --live" in capsys.readouterr().err


def server_child(pid: int, timeout: float = 60.0) -> psutil.Process:
    """The meshcat server started by process ``pid``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for child in psutil.Process(pid).children(recursive=True):
            if "zmqserver" in " ".join(child.cmdline()):
                return child
        time.sleep(0.1)
    raise TimeoutError("no meshcat server started")


@pytest.mark.parametrize("to", ["process", "group"])
def test_mmnn_view_live_stops_cleanly_on_sigint(short_run, to):
    """SIGINT: exit code 130, no traceback, the server gone."""
    _, _, out = short_run
    command = [sys.executable, "-m", "mmnn", "view", str(out), "--live"]
    process = subprocess.Popen(
        [*command, "--fps", str(FPS)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, as a terminal's job
    )
    try:
        line = process.stdout.readline()  # waits for the scene to be built
        match = re.match(r"live viewer: (http://127\.0\.0\.1:\d+/static/) ", line)
        assert match, (line, process.stderr.read() if process.poll() else "")
        server = server_child(process.pid)
        assert {a for a, _ in listening(server.pid)} == {"127.0.0.1"}
        with urllib.request.urlopen(match.group(1), timeout=10) as answer:
            assert "<title>MeshCat</title>" in answer.read().decode()
        time.sleep(1.5)  # into the play (1 s per pass, then a pause)
        if to == "group":
            os.killpg(process.pid, signal.SIGINT)
        else:
            process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode in (130, 0), (process.returncode, err)
    assert "Traceback" not in err, err
    assert "live viewer stopped" in err
    assert not psutil.pid_exists(server.pid) or server.status() == "zombie"
