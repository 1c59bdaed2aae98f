"""The meshcat scene of a recording: layout, shapes, markers, trails, animation.

Everything is in world metres. The scene is shifted so that its centre sits
at meshcat's orbit target (the origin); the camera looks at it from above
(planar arms) or from the front (spatial arms), far enough to frame the run
and its twin.
"""

from __future__ import annotations

import io
import math
import uuid
import warnings
from dataclasses import dataclass

import numpy as np

with warnings.catch_warnings():
    # meshcat 0.3.2 imports pyzmq's deprecated zmq.eventloop.ioloop
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat.animation as ma
    import meshcat.geometry as mg

from ..model.geometry import VisualShape
from .plots import case_color

CAMERA_FOV = 75.0  # [deg], meshcat's default camera


def nice_floor(value: float) -> float:
    """Largest number 1, 2 or 5 times a power of ten that is <= ``value``."""
    if not (np.isfinite(value) and value > 0):
        return 1.0
    power = 10.0 ** math.floor(math.log10(value))
    for step in (5.0, 2.0, 1.0):
        if step * power <= value * (1 + 1e-12):
            return step * power
    return power  # pragma: no cover


@dataclass
class RunFrames:
    """One log at the animation's frames, in world coordinates.

    Attributes:
        label: the case (``"rbf"``, ``"none"``, ...).
        poses: world pose of every visual, (frames, shapes, 4, 4).
        end_point: end-point position, (frames, 3) [m].
        reference: reference position, (frames, 3) [m] (the end-point's
            coordinate off the task axes).
        error: ``x - x_r`` on the task axes, zero off them, (frames, 3) [m].
    """

    label: str
    poses: np.ndarray  # (frames, shapes, 4, 4)
    end_point: np.ndarray  # (frames, 3) [m]
    reference: np.ndarray  # (frames, 3) [m]
    error: np.ndarray  # x - x_r, (frames, 3) [m]


def plan_layout(runs: list[RunFrames], magnify, twin_layout: str) -> dict:
    """Scale, magnification k, twin offset and camera, in world metres.

    Args:
        runs: the run, then its twin if any.
        magnify: k, or None to choose the largest 1-2-5 number keeping the
            largest magnified error within 15 % of the robot's size.
        twin_layout: ``"side"`` or ``"ghost"``.

    Returns:
        ``extent`` (robot size [m]), ``magnify``, ``ring_error`` [m],
        ``marker`` (sphere radius [m]), ``offset`` (twin shift, (3,) [m]),
        ``center`` (scene centre, (3,) [m]), ``camera`` (camera position
        from the centre, (3,) [m]) and ``largest_error`` [m].
    """
    main = runs[0]
    points = np.concatenate([main.poses[:, :, :3, 3].reshape(-1, 3), main.end_point])
    low, high = points.min(axis=0), points.max(axis=0)
    extent = max(float(np.max(high - low)), 0.2)  # [m]
    largest = max(float(np.max(np.linalg.norm(run.error, axis=1))) for run in runs)
    if magnify is None:
        magnify = nice_floor(0.15 * extent / largest) if largest > 0 else 1.0
    magnify = float(magnify)
    ring_error = nice_floor(0.5 * largest) if largest > 0 else 0.1 * extent / magnify
    marker = 0.012 * extent  # sphere radius [m]
    offset = np.zeros(3)
    if len(runs) > 1 and twin_layout == "side":
        reach = max(magnify * largest, magnify * ring_error) + marker
        width = float(high[1] - low[1]) + 2.0 * reach
        offset[1] = width + 0.15 * extent
    all_low = np.minimum(low, low + offset)
    all_high = np.maximum(high, high + offset)
    center = 0.5 * (all_low + all_high)
    radius = 0.5 * float(np.linalg.norm(all_high - all_low)) + 2.0 * marker
    planar = main.poses.shape[0] > 0 and np.allclose(points[:, 2], points[0, 2])
    # planar arms from above (slightly tilted), spatial ones from the front
    direction = np.array([0.0, -0.45, 1.0]) if planar else np.array([1.0, 0.0, 0.45])
    direction /= np.linalg.norm(direction)
    distance = 1.2 * radius / math.tan(math.radians(CAMERA_FOV / 2))
    return {
        "extent": extent,
        "magnify": magnify,
        "ring_error": ring_error,
        "marker": marker,
        "offset": offset,
        "center": center,
        "camera": direction * max(distance, 0.5),
        "largest_error": largest,
    }


def _translation(p) -> np.ndarray:
    out = np.eye(4)
    out[:3, 3] = p
    return out


def _hex(rgb) -> int:
    r, g, b = (round(255 * float(np.clip(c, 0.0, 1.0))) for c in rgb[:3])
    return (r << 16) | (g << 8) | b


def _hex_string(color: str) -> int:
    return int(color.lstrip("#"), 16)


def _case_color(label: str) -> int:
    return _hex_string(case_color(label))


class _MeshFileObject:
    """meshcat's ``_meshfile_object``: a Collada file with its own materials."""

    def __init__(self, text: str, path):
        self.text = text
        self.path = path

    def lower(self) -> dict:
        return {
            "type": "set_object",
            "path": self.path.lower(),
            "object": {
                "metadata": {"version": 4.5, "type": "Object"},
                "geometries": [],
                "materials": [],
                "object": {
                    "uuid": str(uuid.uuid4()),
                    "type": "_meshfile_object",
                    "format": "dae",
                    "data": self.text,
                    "resources": {},
                    "matrix": np.eye(4).flatten().tolist(),
                },
            },
        }


def _intrinsic(shape: VisualShape) -> np.ndarray:
    """The shape's frame for meshcat, in the URDF's (three.js cylinders lie along y)."""
    out = np.eye(4)
    if shape.kind == "cylinder":
        out[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]  # R_x(pi/2): y -> z
    elif shape.kind == "mesh":
        out[:3, :3] = np.diag(shape.size)
    return out


def _add_shape(node, shape: VisualShape, ghost: dict | None, cache: dict, source):
    """Draw one visual at ``node``; returns a clone request for ghost meshes.

    A ghost's mesh is not sent again: the page copies the geometry of the
    same visual of the main robot (``source``), which halves the file.
    """
    if ghost is not None:
        material = mg.MeshPhongMaterial(
            color=ghost["color"], opacity=ghost["opacity"], transparent=True
        )
    else:
        rgba = shape.rgba
        material = mg.MeshPhongMaterial(
            color=_hex(rgba), opacity=float(rgba[3]), transparent=rgba[3] < 1.0
        )
    target = node["shape"]
    target.set_transform(_intrinsic(shape))
    if shape.kind == "mesh" and ghost is not None and source is not None:
        return {"from": source.lower(), "to": target.path.lower(), **ghost}
    if shape.kind == "box":
        target.set_object(mg.Box(list(shape.size)), material)
    elif shape.kind == "cylinder":
        radius, length = shape.size
        target.set_object(mg.Cylinder(length, radius), material)
    elif shape.kind == "sphere":
        target.set_object(mg.Sphere(shape.size[0]), material)
    else:
        suffix = shape.mesh_path.suffix.lower()
        if suffix not in cache:
            cache[suffix] = {}
        files = cache[suffix]
        if shape.mesh_path not in files:
            mode = "rb" if suffix == ".stl" else "r"
            with open(shape.mesh_path, mode) as f:
                files[shape.mesh_path] = f.read()
        data = files[shape.mesh_path]
        if suffix == ".dae" and shape.mesh_material and ghost is None:
            target.window.send(_MeshFileObject(data, target.path))
        elif suffix == ".stl":
            stl = mg.StlMeshGeometry.from_stream(io.BytesIO(data))
            target.set_object(stl, material)
        else:
            target.set_object(mg.MeshGeometry(data, suffix[1:]), material)
    return None


def _segments(n_frames: int, per_segment: int):
    """(first, last) frame of each trail segment; consecutive ones share a frame."""
    start = 0
    while start < n_frames - 1:
        stop = min(start + per_segment, n_frames - 1)
        yield start, stop
        start = stop


def _trail_segments(n_frames: int, fps: float) -> list[tuple[int, int]]:
    """The segments of a trail: 0.2 s of frames each."""
    return list(_segments(n_frames, max(1, round(0.2 * fps))))


def _trail_keys(last: int, n_frames: int, trail_frames) -> list[tuple[int, bool]]:
    """When a segment ending at frame ``last`` is shown: (frame, visible) keys.

    Hidden at the start, shown once drawn, hidden ``trail_frames`` later
    (never, for None); the last key is at the last frame, so that every
    animation clip spans the whole run and seeking treats them alike.
    """
    keys = [(0, False), (last, True)]
    if trail_frames is not None and last + trail_frames < n_frames - 1:
        keys.append((last + trail_frames, False))
    keys.append((n_frames - 1, keys[-1][1]))
    return keys


def _ring(radius: float, n: int = 64) -> np.ndarray:
    angle = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return np.stack([radius * np.cos(angle), radius * np.sin(angle), 0 * angle])


def _magnified(run: RunFrames, layout) -> np.ndarray:
    """Where the magnified-error marker is: x_r + k (x - x_r), (frames, 3) [m]."""
    return run.reference + layout["magnify"] * run.error


def _trails(runs: list[RunFrames], layout):
    """(scene path, points (frames, 3) [m], colour) of every trail."""
    for which, run in zip(("main", "twin"), runs, strict=False):
        yield f"{which}/trail/end_point", run.end_point, 0x202020
        yield (
            f"{which}/trail/magnified",
            _magnified(run, layout),
            _case_color(run.label),
        )


def _draw_trails(trail_frames) -> bool:
    return trail_frames is None or trail_frames > 0


def build_objects(
    vis, shapes, runs: list[RunFrames], layout, fps, trail_frames, clone_meshes=True
) -> list:
    """The scene's objects at the first frame: robots, markers, trails, camera.

    Args:
        vis: a meshcat visualizer.
        shapes: the arm's visuals.
        runs: the run, then its twin if any.
        layout: :func:`plan_layout`'s plan.
        fps: frame rate [1/s] (the trails' segments are 0.2 s long).
        trail_frames: trail length in frames; None for the whole path.
        clone_meshes: leave the twin's meshes to the recorded page, which
            copies them from the robot's (the file holds each mesh once);
            False sends them (meshcat's own viewer has no such script).

    Returns:
        The page's clone requests (empty when ``clone_meshes`` is False).
    """
    shift = _translation(-layout["center"])
    vis.set_transform(shift)  # the orbit target (the origin) is the scene's centre
    vis["/Grid"].set_transform(shift)
    vis["/Axes"].set_transform(shift)
    camera = layout["camera"]
    # the camera sits in meshcat's y-up frame: world (x, y, z) -> (x, z, -y)
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [float(camera[0]), float(camera[2]), float(-camera[1])]
    )
    k = layout["magnify"]
    marker = layout["marker"]
    cache: dict = {}
    clones = []
    for which, run in zip(("main", "twin"), runs, strict=False):
        root = vis[which]
        ghost = None
        if which == "twin":
            root.set_transform(_translation(layout["offset"]))
            side = bool(np.any(layout["offset"]))
            ghost = {"color": _case_color("none"), "opacity": 0.55 if side else 0.3}
        case = _case_color(run.label)
        for i, shape in enumerate(shapes):
            node = root[f"robot/{shape.name}"]
            source = (
                vis[f"main/robot/{shape.name}/shape"].path if clone_meshes else None
            )
            clone = _add_shape(node, shape, ghost, cache, source)
            if clone is not None:
                clones.append(clone)
            node.set_transform(run.poses[0, i])
        reference = root["reference"]
        reference.set_object(
            mg.Sphere(0.5 * marker), mg.MeshPhongMaterial(color=0xFFFFFF)
        )
        reference["ring"].set_object(
            mg.LineLoop(
                mg.PointsGeometry(_ring(k * layout["ring_error"]).astype(np.float32)),
                mg.LineBasicMaterial(color=case),
            )
        )
        root["magnified"].set_object(
            mg.Sphere(0.7 * marker),
            mg.MeshPhongMaterial(color=case, opacity=0.7, transparent=True),
        )
        reference.set_transform(_translation(run.reference[0]))
        root["magnified"].set_transform(_translation(_magnified(run, layout)[0]))
    if _draw_trails(trail_frames):
        n = runs[0].poses.shape[0]
        for name, points, color in _trails(runs, layout):
            for k, (first, last) in enumerate(_trail_segments(n, fps)):
                geometry = mg.PointsGeometry(
                    points[first : last + 1].T.astype(np.float32)
                )
                vis[f"{name}/{k:04d}"].set_object(
                    mg.Line(geometry, mg.LineBasicMaterial(color=color))
                )
    return clones


def scene_timeline(shapes, runs: list[RunFrames], layout, fps, trail_frames):
    """What changes at each frame: ``timeline[frame]`` is a list of commands.

    A command is ``(path, "transform", matrix (4, 4))`` or ``(path,
    "visible", bool)``, for a path of :func:`build_objects`' scene. The
    recorded page stores them as animation keys, the live viewer sends them
    when their frame is due.
    """
    n = runs[0].poses.shape[0]
    timeline: list[list[tuple]] = [[] for _ in range(n)]
    for which, run in zip(("main", "twin"), runs, strict=False):
        magnified = _magnified(run, layout)
        reference_moves = np.ptp(run.reference, axis=0).max() > 1e-9
        moving = [(i, s.name) for i, s in enumerate(shapes) if not s.fixed]
        for frame in range(n):
            step = timeline[frame]
            for i, name in moving:
                step.append((f"{which}/robot/{name}", "transform", run.poses[frame, i]))
            step.append(
                (f"{which}/magnified", "transform", _translation(magnified[frame]))
            )
            if reference_moves:
                step.append(
                    (
                        f"{which}/reference",
                        "transform",
                        _translation(run.reference[frame]),
                    )
                )
    if _draw_trails(trail_frames):
        segments = _trail_segments(n, fps)
        for name, _, _ in _trails(runs, layout):
            for k, (_, last) in enumerate(segments):
                for frame, visible in _trail_keys(last, n, trail_frames):
                    timeline[frame].append((f"{name}/{k:04d}", "visible", visible))
    return timeline


def build_scene(vis, shapes, runs: list[RunFrames], layout, fps, trail_frames) -> list:
    """Objects and the animation of the recorded page; returns its clone requests."""
    clones = build_objects(vis, shapes, runs, layout, fps, trail_frames)
    anim = ma.Animation(default_framerate=fps)
    for frame, commands in enumerate(
        scene_timeline(shapes, runs, layout, fps, trail_frames)
    ):
        if not commands:
            continue
        with anim.at_frame(vis, frame) as f:
            for path, kind, value in commands:
                if kind == "transform":
                    f[path].set_transform(value)
                else:
                    f[path].set_property("visible", "boolean", value)
    vis.set_animation(anim, play=True, repetitions=1)
    return clones
