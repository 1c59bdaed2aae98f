r"""Record a run as a meshcat animation in one self-contained HTML file.

The file holds meshcat's viewer (its JavaScript is inlined by
``Visualizer.static_html()``), the robot's shapes and meshes and the
animation, so it plays offline in any browser, without a server.

What is drawn:

- the robot, in its URDF colours (meshes with their own materials);
- its no-decoupler twin, when given: a red copy beside it (``"side"``) or
  over it, semi-transparent (``"ghost"``);
- the reference point (white sphere) and a trail of the end-point;
- the *magnified error*: a marker at :math:`x_r + k\,(x - x_r)`, i.e. the
  end-point as it would be if its error were ``k`` times larger, with its own
  trail and a ring of radius :math:`k\,r` around the reference for scale. A
  1 mm error is invisible at arm scale; the marker makes it visible, and ``k``
  is written in the page's legend and title.

Frames are sub-sampled to ``fps``. The page understands ``?t=SECONDS``
(pause and seek) and ``?hide=main/robot,twin/robot`` (hide scene paths)
and exposes ``window.mmnn`` (``seek(t)``, ``play()``, ``pause()``,
``setVisible(path, visible)``, ``ready``) for scripted screenshots.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..outputs import write_text_atomic
from ..simulation import SimulationLog
from .meshcat_frames import TWIN_LAYOUTS, prepare_run, sample_frames
from .meshcat_page import RecordingError, finish_html, legend_html
from .meshcat_scene import CAMERA_FOV, build_scene, nice_floor
from .meshcat_server import MeshcatServer
from .result_dir import read_result_dir

__all__ = [
    "TWIN_LAYOUTS",
    "Recording",
    "RecordingError",
    "nice_floor",
    "record_html",
    "record_result_dir",
    "recording_html",
    "sample_frames",
]


@dataclass(frozen=True)
class Recording:
    """What :func:`record_html` wrote.

    Attributes:
        path: the HTML file.
        size_bytes: its size [B].
        frames: number of animation frames.
        fps: frame rate [1/s].
        duration: animated time [s].
        magnify: the error magnification k [1].
        ring_error: error that the scale ring's radius stands for [m].
        twin: True when a twin run is shown.
    """

    path: Path
    size_bytes: int
    frames: int
    fps: float
    duration: float
    magnify: float
    ring_error: float
    twin: bool

    @property
    def size_mb(self) -> float:
        """File size [MB] (10^6 bytes)."""
        return self.size_bytes / 1e6

    def describe(self) -> str:
        """One line for the command line."""
        return (
            f"{self.path} ({self.size_mb:.2f} MB, {self.frames} frames at "
            f"{self.fps:g} fps, error markers x{self.magnify:g})"
        )


def record_html(
    model,
    log: SimulationLog,
    path: str | Path,
    twin: SimulationLog | None = None,
    *,
    fps: float = 30.0,
    magnify: float | None = None,
    trail: float | None = 2.0,
    twin_layout: str = "side",
    title: str | None = None,
) -> Recording:
    """Write ``log`` (and its twin) as a self-contained meshcat HTML page.

    Args:
        model: the :class:`~mmnn.model.MacroMiniModel` the log was run on.
        log: the run to show.
        path: output ``.html`` file.
        twin: the same scenario without decoupler (or any run on the same
            arm and time grid), shown in red beside or over ``log``.
        fps: animation frame rate [1/s]; the log is sub-sampled to it.
        magnify: error magnification k [1]; by default the largest
            1-2-5 number that keeps the largest magnified error within 15 %
            of the scene's size.
        trail: trail length [s]; None keeps the whole path, 0 draws none.
        twin_layout: ``"side"`` (twin shifted along +y) or ``"ghost"``
            (twin over the run, semi-transparent).
        title: page title; by default the scenario and cases.

    Returns:
        The :class:`Recording` (path, size, frames, k).

    Raises:
        InvalidParameter: a bad option, or a twin on another arm or grid.
        ModelLoadError: the arm's visuals cannot be read.
        MeshcatServerError: meshcat's server failed.
        RecordingError: meshcat's HTML was not in the expected form.
    """
    page, info = recording_html(
        model,
        log,
        twin,
        fps=fps,
        magnify=magnify,
        trail=trail,
        twin_layout=twin_layout,
        title=title,
    )
    path = write_text_atomic(path, page)  # atomically: a whole page or none
    return Recording(path=path, size_bytes=path.stat().st_size, **info)


def record_result_dir(
    result_dir: str | Path,
    path: str | Path,
    twin: str | Path | None = None,
    **options,
) -> Recording:
    """Record the run an ``mmnn run --out DIR`` wrote.

    The run, its twin and its arm are read by
    :func:`~mmnn.visualization.result_dir.read_result_dir`: the arm is
    rebuilt from ``DIR/metrics.json`` once its URDF files are found
    unchanged since the run.

    Args:
        result_dir: the run's output directory.
        path: output ``.html`` file.
        twin: another run to show as the twin: a directory holding
            ``timeseries.npz`` or an ``.npz`` file (e.g. the ``none`` case
            of ``mmnn paper``); overrides the baseline.
        **options: keyword options of :func:`record_html`.

    Raises:
        MmnnError: no time series in the directory, or no way to know the arm.
        ModelFileChanged: a file the arm was built from changed since the run.
    """
    from ..experiments import build_model

    result = read_result_dir(result_dir, twin)
    model = build_model(result.scenario)
    return record_html(model, result.log, path, result.twin, **options)


def recording_html(
    model,
    log: SimulationLog,
    twin: SimulationLog | None = None,
    *,
    fps: float = 30.0,
    magnify: float | None = None,
    trail: float | None = 2.0,
    twin_layout: str = "side",
    title: str | None = None,
) -> tuple[str, dict]:
    """The page of :func:`record_html` as a string, and its facts.

    Returns:
        The HTML text and a dict with ``frames``, ``fps``, ``duration``,
        ``magnify``, ``ring_error`` and ``twin``.
    """
    run = prepare_run(
        model,
        log,
        twin,
        fps=fps,
        magnify=magnify,
        trail=trail,
        twin_layout=twin_layout,
    )
    runs, scene = run.runs, run.layout
    if title is None:
        cases = " vs ".join(r.label for r in runs)
        title = f"{run.scenario} [{cases}], error markers x{scene['magnify']:g}"
    with MeshcatServer() as server:
        vis = server.visualizer()
        clones = build_scene(
            vis, run.geometry.shapes, runs, scene, run.fps, run.trail_frames
        )
        raw = vis.static_html()
    info = {
        "frames": run.frames,
        "fps": run.fps,
        "duration": (run.frames - 1) / run.fps,
        "magnify": scene["magnify"],
        "ring_error": scene["ring_error"],
        "twin": twin is not None,
    }
    legend = legend_html(run.scenario, runs, scene, trail, twin_layout)
    page_config = {
        **info,
        "title": title,
        "clones": clones,
        # camera position relative to the scene's centre, and the twin offset,
        # world frame [m]: lets a test predict how large the robot appears
        "camera_m": [float(c) for c in scene["camera"]],
        "twin_offset_m": [float(c) for c in scene["offset"]],
        "fov_deg": CAMERA_FOV,
    }
    return finish_html(raw, title, legend, page_config), info
