"""Play a run live in meshcat's viewer, served on 127.0.0.1 only.

The scene is the recorded page's: the same frames and layout
(:func:`~.meshcat_frames.prepare_run`), the same objects
(:func:`~.meshcat_scene.build_objects`) and the same per-frame changes
(:func:`~.meshcat_scene.scene_timeline`). Where the page stores those
changes as an animation, the live viewer sends each frame's changes when
the frame is due, so a browser on this machine that opens the viewer's
address sees the run play, looping until interrupted (Ctrl-C). The
server is then terminated and reaped (:class:`~.meshcat_server.MeshcatServer`).

meshcat's server keeps every property it is sent, to replay them to a
browser that connects later, but only the last transform of each object;
a trail segment is therefore hidden by moving it out of sight (a transform)
rather than by its ``visible`` property, so that looping does not grow
what the server holds.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidParameter
from ..simulation import SimulationLog
from .meshcat_frames import prepare_run
from .meshcat_scene import build_objects, scene_timeline
from .meshcat_server import MeshcatServer
from .plots import case_label

#: Where a hidden trail segment goes: beyond the camera's far plane [m].
_OUT_OF_SIGHT = np.eye(4)
_OUT_OF_SIGHT[:3, 3] = (0.0, 0.0, 1e6)
#: Pause on the last frame before playing again [s].
HOLD = 1.0


@dataclass(frozen=True)
class LiveViewer:
    """A live viewer, once its scene is built.

    Attributes:
        url: the page to open in a browser (``http://127.0.0.1:PORT/static/``).
        server_pid: process id of meshcat's server.
        frames: frames per pass.
        fps: frame rate [1/s].
        magnify: the error magnification k [1].
        ring_error: error the scale ring's radius stands for [m].
        legend: what the scene shows, in words (meshcat's own page has no
            legend box).
    """

    url: str
    server_pid: int
    frames: int
    fps: float
    magnify: float
    ring_error: float
    legend: str


def _legend(run) -> str:
    """The recorded page's legend, as plain text lines."""
    layout = run.layout
    lines = [f"robot: {case_label(run.runs[0].label)}"]
    if len(run.runs) > 1:
        where = (
            f"shifted {layout['offset'][1]:.2f} m along +y"
            if run.twin_layout == "side"
            else "drawn over it"
        )
        lines.append(f"red twin: {case_label(run.runs[1].label)}, {where}")
    lines += [
        "white sphere: reference point; dark line: end-point trail",
        f"coloured marker: reference + k = {layout['magnify']:g} x (end-point - "
        f"reference); ring: {layout['ring_error'] * 1e6:g} um error (x k)",
    ]
    return "\n".join(lines)


def _send(vis, commands) -> None:
    for path, kind, value in commands:
        if kind == "transform":
            vis[path].set_transform(value)
        else:  # a trail segment (see the module's docstring)
            vis[path].set_transform(np.eye(4) if value else _OUT_OF_SIGHT)


def play_live(
    model,
    log: SimulationLog,
    twin: SimulationLog | None = None,
    *,
    fps: float = 30.0,
    magnify: float | None = None,
    trail: float | None = 2.0,
    twin_layout: str = "side",
    loops: int | None = None,
    ready: Callable[[LiveViewer], None] | None = None,
) -> int:
    """Serve ``log`` (and its twin) in meshcat's viewer and play it in real time.

    Args:
        model: the :class:`~mmnn.model.MacroMiniModel` the log was run on.
        log: the run to show.
        twin: the same scenario without decoupler, shown in red.
        fps: frame rate [1/s].
        magnify: error magnification k [1]; automatic by default.
        trail: trail length [s]; None keeps the whole path, 0 draws none.
        twin_layout: ``"side"`` or ``"ghost"``.
        loops: passes to play; None plays until interrupted.
        ready: called with the :class:`LiveViewer` once the scene is built,
            before the first frame (e.g. to print its address).

    Returns:
        The number of frames sent.

    Raises:
        InvalidParameter: a bad option (as :func:`record_html`), or
            ``loops`` < 1.
        MeshcatServerError: meshcat's server failed.
        KeyboardInterrupt: when interrupted; the server is stopped first.
    """
    if loops is not None and loops < 1:
        raise InvalidParameter("loops", loops, "must be >= 1, or None for no end")
    run = prepare_run(
        model,
        log,
        twin,
        fps=fps,
        magnify=magnify,
        trail=trail,
        twin_layout=twin_layout,
    )
    shapes = run.geometry.shapes
    timeline = scene_timeline(shapes, run.runs, run.layout, run.fps, run.trail_frames)
    sent = 0
    with MeshcatServer() as server:
        vis = server.visualizer()
        build_objects(
            vis,
            shapes,
            run.runs,
            run.layout,
            run.fps,
            run.trail_frames,
            clone_meshes=False,
        )
        if ready is not None:
            ready(
                LiveViewer(
                    url=server.web_url,
                    server_pid=server.pid,
                    frames=run.frames,
                    fps=run.fps,
                    magnify=run.layout["magnify"],
                    ring_error=run.layout["ring_error"],
                    legend=_legend(run),
                )
            )
        passes = 0
        while loops is None or passes < loops:
            start = time.monotonic()
            for frame, commands in enumerate(timeline):
                delay = start + frame / run.fps - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                _send(vis, commands)
                sent += 1
            passes += 1
            if loops is None or passes < loops:
                time.sleep(HOLD)
    return sent


def play_result_dir(result_dir, twin=None, **options) -> int:
    """Play the run an ``mmnn run --out DIR`` wrote (see :func:`play_live`).

    The run, its twin and its arm are read as ``mmnn view`` reads them
    (:func:`~mmnn.visualization.result_dir.read_result_dir`: the arm's
    files are checked against their recorded hashes).
    """
    from ..experiments import build_model
    from .result_dir import read_result_dir

    result = read_result_dir(result_dir, twin)
    model = build_model(result.scenario)
    return play_live(model, result.log, result.twin, **options)
