"""Recording runs as self-contained meshcat pages (:mod:`mmnn.visualization`).

Sizes are measured on 20 s logs with the same frames and objects as a real
run (the page's size depends on frame count, shapes and meshes, not on the
values: every number is a fixed-width msgpack float). The meshcat server is
checked to listen on 127.0.0.1 only and to be gone afterwards, also when
recording fails.
"""

from __future__ import annotations

import base64
import json
import os
import re
from pathlib import Path

import numpy as np
import pytest
import umsgpack

from mmnn.cli import main
from mmnn.errors import InvalidParameter
from mmnn.experiments import build_model, load_scenario
from mmnn.simulation import SimulationLog
from mmnn.visualization import meshcat_recorder
from mmnn.visualization.meshcat_recorder import (
    nice_floor,
    record_html,
    sample_frames,
)
from mmnn.visualization.meshcat_server import MeshcatServer

PLANAR_LIMIT = 5e6  # [B], planar arm, 20 s
UR5_LIMIT = 30e6  # [B], UR5 + mini, 20 s


def synthetic_log(model, q0, duration=20.0, dt=0.005, error=1e-3, case="rbf"):
    """A run-like log: macro swaying at 1 Hz, end-point error of ``error`` [m]."""
    t = np.arange(round(duration / dt)) * dt
    q = np.tile(np.asarray(q0, float), (t.size, 1))
    q[:, 0] += 0.02 * np.sin(2 * np.pi * t)
    x = np.array([model.task_position(qk) for qk in q])
    x_ref = x.copy()
    x_ref[:, 0] += error * np.sin(2 * np.pi * t + 0.3)  # |x - x_ref| <= error
    log = SimulationLog(
        dt,
        model.joint_names,
        model.n_macro,
        tuple("xyz"[: x.shape[1]]),
        {"t": t, "q": q, "x": x, "x_ref": x_ref},
        t.size,
    )
    log.meta = {"scenario": "synthetic", "decoupler": case}
    return log


def commands(page: str) -> list[dict]:
    """The scene commands embedded in a page, decoded."""
    blobs = re.findall(r'mmnn_command\("([A-Za-z0-9+/=]*)"\)', page)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def page_config(page: str) -> dict:
    start = page.index("const config = ") + len("const config = ")
    return json.JSONDecoder().raw_decode(page[start:])[0]


def test_sample_frames_are_the_rows_nearest_the_frame_times():
    """Frame k is the row closest to k / fps; fps = 1/dt keeps every row."""
    dt = 0.001
    t = np.arange(2000) * dt
    index = sample_frames(t, 30.0)
    assert index.size == 60  # 0 .. 59/30 s within the 1.999 s of rows
    np.testing.assert_allclose(t[index], np.arange(60) / 30.0, atol=dt / 2 + 1e-12)
    np.testing.assert_array_equal(sample_frames(t, 1000.0), np.arange(2000))
    assert np.all(np.diff(sample_frames(t, 7.3)) > 0)
    with pytest.raises(InvalidParameter, match="fps"):
        sample_frames(t, 0.0)


def test_nice_floor_gives_1_2_5_numbers():
    """Largest 1-2-5 number below the value."""
    assert nice_floor(211.5) == 200.0
    assert nice_floor(0.0049) == pytest.approx(0.002)
    assert nice_floor(5.0) == 5.0
    assert nice_floor(9.99) == 5.0
    assert nice_floor(0.0) == 1.0


def test_planar_20s_page_is_self_contained_and_small(model, q0, tmp_path):
    """Planar 20 s with its twin at 30 fps: < 5 MB, offline, 600 frames."""
    log = synthetic_log(model, q0)
    twin = synthetic_log(model, q0, error=2e-3, case="none")
    recording = record_html(model, log, tmp_path / "planar.html", twin, fps=30.0)
    print(f"planar 20 s: {recording.describe()}")
    assert recording.size_bytes < PLANAR_LIMIT
    assert recording.frames == 600 and recording.duration == pytest.approx(599 / 30)
    page = recording.path.read_text()

    # self-contained: the viewer is inlined, nothing is fetched
    assert "new MeshCat.Viewer" in page and 'fetch("data:' not in page
    assert not re.search(r"<script[^>]+src=|<link[^>]+href=|<img[^>]+src=", page)
    assert set(re.findall(r"https?://[^\s\"'<>]+", page)) <= {
        "http://www.w3.org/1999/xhtml"  # an XML namespace name in three.js
    }
    # k is written in the title and the legend; 0.15 x 1.41 m / 2 mm -> 100
    assert recording.magnify == 100.0
    assert "x100</title>" in page and "k = 100</b>" in page

    # the animation has exactly the sub-sampled frames, at 30 fps
    (animation,) = [c for c in commands(page) if c["type"] == "set_animation"]
    clips = {a["path"]: a["clip"] for a in animation["animations"]}
    moving = [p for p in clips if "/robot/" in p]
    assert len(moving) == 2 * 3  # 3 moving links (the base is fixed), and twin
    for path in moving:
        clip = clips[path]
        assert clip["fps"] == 30.0
        (position,) = [tr for tr in clip["tracks"] if tr["name"] == ".position"]
        assert [k["time"] for k in position["keys"]] == list(range(600))
    # every clip spans the whole run, so seeking treats them alike
    assert {
        max(k["time"] for tr in c["tracks"] for k in tr["keys"]) for c in clips.values()
    } == {599}
    config = page_config(page)
    assert config["frames"] == 600 and config["twin_offset_m"][1] > 0


def test_ur5_20s_page_embeds_each_mesh_once(tmp_path):
    """UR5 + mini, 20 s with its twin: < 30 MB; the twin reuses the meshes."""
    scenario = load_scenario("ur5_spatial_sinusoid")
    model = build_model(scenario)
    log = synthetic_log(model, scenario.initial.q, error=5e-4)
    twin = synthetic_log(model, scenario.initial.q, error=5e-3, case="none")
    recording = record_html(model, log, tmp_path / "ur5.html", twin, fps=30.0)
    print(f"UR5 20 s: {recording.describe()}")
    assert recording.size_bytes < UR5_LIMIT
    page = recording.path.read_text()
    meshes = [
        c
        for c in commands(page)
        if c["type"] == "set_object"
        and c["object"]["object"]["type"] == "_meshfile_object"
    ]
    assert len(meshes) == 7 and all("/main/robot/" in c["path"] for c in meshes)
    clones = page_config(page)["clones"]
    assert sorted(c["to"].replace("/twin/", "/main/") for c in clones) == sorted(
        c["path"] for c in meshes
    )


def listening_sockets(pid: int) -> list[tuple[str, str, int]]:
    """(table, address, port) of the TCP sockets ``pid`` listens on (/proc)."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    found = []
    for table in ("tcp", "tcp6"):
        lines = Path(f"/proc/net/{table}").read_text().splitlines()[1:]
        for line in lines:
            fields = line.split()
            local, state, inode = fields[1], fields[3], fields[9]
            if state == "0A" and inode in inodes:  # 0A: LISTEN
                address, port = local.split(":")
                if table == "tcp":  # little-endian IPv4
                    address = ".".join(
                        str(int(address[i : i + 2], 16)) for i in (6, 4, 2, 0)
                    )
                found.append((table, address, int(port, 16)))
    return found


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux /proc")
def test_server_listens_on_loopback_only_and_exits():
    """ZeroMQ and web ports on 127.0.0.1 (no IPv6, no 0.0.0.0); reaped on exit."""
    with MeshcatServer() as server:
        pid = server.pid
        sockets = listening_sockets(pid)
        assert server.running
    assert len(sockets) >= 2, sockets  # ZeroMQ and the web server
    assert all(s[:2] == ("tcp", "127.0.0.1") for s in sockets), sockets
    ports = {s[2] for s in sockets}
    assert int(server.zmq_url.rsplit(":", 1)[1]) in ports
    assert server.returncode is not None and not server.running
    assert not Path(f"/proc/{pid}").exists()  # exited and reaped


def test_recording_stops_the_server_even_when_it_fails(
    model, q0, tmp_path, monkeypatch
):
    """An error while building the scene still shuts the server down."""
    servers = []

    class Recorded(MeshcatServer):
        def __enter__(self):
            servers.append(self)
            return super().__enter__()

    def broken(*args, **kwargs):
        raise RuntimeError("scene failed")

    monkeypatch.setattr(meshcat_recorder, "MeshcatServer", Recorded)
    log = synthetic_log(model, q0, duration=1.0)
    record_html(model, log, tmp_path / "ok.html", fps=10.0)
    monkeypatch.setattr(meshcat_recorder, "build_scene", broken)
    with pytest.raises(RuntimeError, match="scene failed"):
        record_html(model, log, tmp_path / "broken.html", fps=10.0)
    assert len(servers) == 2
    for server in servers:
        assert server.returncode is not None and not server.running
        assert not Path(f"/proc/{server.pid}").exists()
    assert not (tmp_path / "broken.html").exists()


def test_bad_options_are_refused(model, q0, tmp_path):
    """fps, k, layout, and a twin from another arm raise InvalidParameter."""
    log = synthetic_log(model, q0, duration=1.0)
    path = tmp_path / "x.html"
    for options, name in [
        ({"fps": 0.0}, "fps"),
        ({"fps": 500.0}, "fps"),  # the log has 200 rows per second
        ({"magnify": -1.0}, "magnify"),
        ({"twin_layout": "above"}, "twin_layout"),
        ({"trail": -1.0}, "trail"),
    ]:
        with pytest.raises(InvalidParameter, match=name):
            record_html(model, log, path, **options)
    other = SimulationLog(
        log.dt, ("a", "b", "c"), 1, ("x", "y"), dict(log.arrays), log.steps
    )
    with pytest.raises(InvalidParameter, match="twin"):
        record_html(model, log, path, other)
    assert not path.exists()


def test_ghost_layout_overlays_the_twin(model, q0, tmp_path):
    """``ghost`` draws the twin at the run's place; k can be given."""
    log = synthetic_log(model, q0, duration=1.0)
    twin = synthetic_log(model, q0, duration=1.0, case="none")
    recording = record_html(
        model, log, tmp_path / "g.html", twin, fps=10, magnify=50, twin_layout="ghost"
    )
    config = page_config(recording.path.read_text())
    assert config["twin_offset_m"] == [0.0, 0.0, 0.0]
    assert recording.magnify == 50.0 and recording.frames == 10


def test_cli_run_html_then_view(tmp_path, capsys):
    """``mmnn run --html`` and ``mmnn view`` write pages and print their size."""
    out = tmp_path / "run"
    args = ["run", "paper_a", "--duration", "1", "--out", str(out), "--no-progress"]
    assert main([*args, "--html", str(out / "a.html"), "--fps", "10"]) == 0
    printed = capsys.readouterr().out
    assert re.search(
        r"animation: .*a\.html \(\d+\.\d\d MB, 10 frames at 10 fps", printed
    )
    assert (
        main(["view", str(out), "--html", str(tmp_path / "v.html"), "--magnify", "50"])
        == 0
    )
    assert "MB" in capsys.readouterr().out
    page = (tmp_path / "v.html").read_text()
    assert "k = 50</b>" in page and "red twin" in page  # baseline found
    assert main(["view", str(tmp_path), "--html", str(tmp_path / "w.html")]) == 1
    assert "no timeseries.npz" in capsys.readouterr().err
