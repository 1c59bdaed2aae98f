"""A run (and its twin) at the animation's frames, with the scene planned.

What the recorded page and the live viewer share: the options checked, the
log sub-sampled to the frame rate, every visual's world pose and the
end-point, reference and error at each frame, and the layout (scale,
magnification k, twin offset, camera) of :func:`~.meshcat_scene.plan_layout`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidParameter, NonFiniteValue
from ..model.geometry import VisualGeometry
from ..simulation import SimulationLog
from .meshcat_scene import RunFrames, plan_layout

TWIN_LAYOUTS = ("side", "ghost")


@dataclass
class PreparedRun:
    """A run ready to be drawn.

    Attributes:
        geometry: the arm's visuals.
        runs: the run, then its twin if any, at the frames.
        layout: :func:`~.meshcat_scene.plan_layout`'s plan.
        fps: frame rate [1/s].
        trail: trail length [s], or None for the whole path.
        trail_frames: the same in frames, or None.
        twin_layout: ``"side"`` or ``"ghost"``.
        scenario: the scenario's name, as the log records it.
    """

    geometry: VisualGeometry
    runs: list[RunFrames]
    layout: dict
    fps: float
    trail: float | None
    trail_frames: int | None
    twin_layout: str
    scenario: str

    @property
    def frames(self) -> int:
        """Number of frames."""
        return int(self.runs[0].poses.shape[0])


def sample_frames(t: np.ndarray, fps: float) -> np.ndarray:
    """Row indices of a log closest to the frame times ``k / fps``.

    Args:
        t: the log's times, increasing, (steps,) [s].
        fps: frame rate [1/s]; at most one frame per row.

    Returns:
        Increasing unique indices, the first being 0, (frames,).

    Raises:
        InvalidParameter: ``fps`` is not positive.
    """
    t = np.asarray(t, dtype=float)
    if not (np.isfinite(fps) and fps > 0):
        raise InvalidParameter("fps", fps, "must be a positive frame rate [1/s]")
    if t.size == 0:
        return np.zeros(0, dtype=int)
    span = float(t[-1] - t[0])
    wanted = t[0] + np.arange(math.floor(span * fps + 1e-9) + 1) / fps
    index = np.clip(np.searchsorted(t, wanted), 0, t.size - 1)
    before = np.clip(index - 1, 0, t.size - 1)
    closer = np.abs(t[before] - wanted) <= np.abs(t[index] - wanted)
    return np.unique(np.where(closer, before, index))


def _resample(model, geometry, log, index, label) -> RunFrames:
    q = log.q[index]
    m = log.x.shape[1]
    end_point = np.array([model.frame_placement(qk, model.end_effector)[1] for qk in q])
    reference = end_point.copy()
    reference[:, :m] = log.x_ref[index]
    error = np.zeros_like(end_point)
    error[:, :m] = log.x[index] - log.x_ref[index]
    return RunFrames(label, geometry.transforms_along(q), end_point, reference, error)


def prepare_run(
    model,
    log: SimulationLog,
    twin: SimulationLog | None = None,
    *,
    fps: float = 30.0,
    magnify: float | None = None,
    trail: float | None = 2.0,
    twin_layout: str = "side",
) -> PreparedRun:
    """Check the options, sample the frames, plan the scene.

    Args: as :func:`~mmnn.visualization.meshcat_recorder.record_html`.

    Raises:
        InvalidParameter: a bad option, or a twin on another arm or grid.
        ModelLoadError: the arm's visuals cannot be read.
    """
    steps = _check(model, log, twin, fps, magnify, trail, twin_layout)
    index = sample_frames(log.t[:steps], fps)
    if index.size < 2:
        raise InvalidParameter(
            "fps", fps, f"gives {index.size} frame(s) for a {log.duration:g} s run"
        )
    geometry = VisualGeometry(model)
    label = str(log.meta.get("decoupler", "run"))
    runs = [_resample(model, geometry, log, index, label)]
    if twin is not None:
        twin_label = str(twin.meta.get("decoupler", "twin"))
        runs.append(_resample(model, geometry, twin, index, twin_label))
    layout = plan_layout(runs, magnify, twin_layout)
    return PreparedRun(
        geometry=geometry,
        runs=runs,
        layout=layout,
        fps=float(fps),
        trail=trail,
        trail_frames=None if trail is None else round(trail * fps),
        twin_layout=twin_layout,
        scenario=str(log.meta.get("scenario", "mmnn run")),
    )


def _finite(log, name: str) -> None:
    """Refuse a log whose positions are not all finite (a damaged file)."""
    for column in ("q", "x", "x_ref"):
        values = log.arrays.get(column)
        if values is None:
            continue
        bad = ~np.isfinite(values)
        if bad.any():
            row = int(np.flatnonzero(bad.any(axis=-1) if bad.ndim > 1 else bad)[0])
            raise NonFiniteValue(
                f"{name} {column} (first at t = {float(log.t[row]):g} s)",
                values[row],
            )


def _check(model, log, twin, fps, magnify, trail, twin_layout) -> int:
    if not (np.isfinite(fps) and fps > 0):
        raise InvalidParameter("fps", fps, "must be a positive frame rate [1/s]")
    if fps > 1.0 / log.dt + 1e-9:
        raise InvalidParameter(
            "fps", fps, f"exceeds the log's rate of {1.0 / log.dt:g} rows per second"
        )
    if magnify is not None and not (np.isfinite(magnify) and magnify > 0):
        raise InvalidParameter("magnify", magnify, "must be a positive factor")
    if trail is not None and not (np.isfinite(trail) and trail >= 0):
        raise InvalidParameter("trail", trail, "must be >= 0 [s] or None")
    if twin_layout not in TWIN_LAYOUTS:
        raise InvalidParameter(
            "twin_layout", twin_layout, f"must be one of {', '.join(TWIN_LAYOUTS)}"
        )
    if tuple(log.joint_names) != tuple(model.joint_names):
        raise InvalidParameter(
            "log",
            list(log.joint_names),
            f"joints differ from the model's {list(model.joint_names)}",
        )
    if log.steps < 2:
        raise InvalidParameter("log", log.steps, "needs at least two steps")
    for name, run in (("log", log), ("twin", twin)):
        if run is not None:
            _finite(run, name)
    steps = log.steps
    if twin is not None:
        if tuple(twin.joint_names) != tuple(log.joint_names):
            raise InvalidParameter(
                "twin", list(twin.joint_names), "is not a run of the same arm"
            )
        if not math.isclose(twin.dt, log.dt, rel_tol=1e-9):
            raise InvalidParameter(
                "twin", twin.dt, f"has another step than the run's {log.dt:g} s"
            )
        steps = min(steps, twin.steps)
    return steps
