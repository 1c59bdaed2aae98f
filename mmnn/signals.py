"""What crosses the mini controller's boundary: the readings, and what it makes of them.

:class:`Readings` is what the hardware delivers at one control tick, one
:class:`Channel` per data path: the macro's joints through its real-time
interface, the mini's own encoders, the external end-point sensor and, if
there is one, an IMU at the mini's base. Each channel carries the newest
sample that arrived, the time it was taken and whether it is new this tick;
nothing in it is held or filtered (that is the controller's work).

:class:`Measurement` is what the controller (:class:`mmnn.Controller`) made
of them for this tick: the latest received values held, the velocities it
estimates, the macro's acceleration. Its laws and decouplers read nothing
else.

Every array has a leading environment axis (N rows, one per environment
stepped together); a single run has one row.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


class Channel:
    """One data path's delivery at a tick.

    Args:
        fields: the sample's parts and their widths, in order, e.g.
            ``(("q", 6), ("v", 6))``.
        n_env: number of environments (rows).

    Attributes:
        value: the newest delivered sample, all parts side by side,
            (N, width); meaningful where :attr:`fresh`.
        t: the time each row's sample was taken [s], (N,).
        fresh: whether each row received a sample since the last tick, (N,).
        fields: the parts' names and widths.

    Each part is also readable by name, ``channel.q`` being the (N, 6)
    view of ``value`` that holds it.
    """

    def __init__(self, fields: Sequence[tuple[str, int]], n_env: int = 1):
        self.fields = tuple((str(name), int(width)) for name, width in fields)
        width = sum(w for _, w in self.fields)
        self._own(
            np.zeros((n_env, width)), np.zeros(n_env), np.zeros(n_env, dtype=bool)
        )

    def _own(self, value, t, fresh) -> None:
        self.value, self.t, self.fresh = value, t, fresh
        views, start = {}, 0
        for name, width in self.fields:
            views[name] = value[:, start : start + width]
            start += width
        self._views = views

    def __getattr__(self, name: str) -> np.ndarray:
        views = self.__dict__.get("_views")
        if views is not None and name in views:
            return views[name]
        raise AttributeError(name)

    @property
    def n_env(self) -> int:
        """Number of environments (rows)."""
        return self.value.shape[0]

    def receive(self, t: float, **parts) -> None:
        """A sample arrived (one environment): its parts, taken at ``t`` [s].

        For a controller of one environment fed from outside a simulation
        (a real cell, a replayed log): ``readings.macro_joints.receive(t,
        q=q, v=v)``; the parts not given keep their values.
        """
        for name, values in parts.items():
            self._views[name][0] = values
        self.t[0] = t
        self.fresh[0] = True

    def rows(self, start: int, stop: int) -> Channel:
        """The rows ``start:stop`` of this channel (views, not copies)."""
        view = Channel.__new__(Channel)
        view.fields = self.fields
        view._own(self.value[start:stop], self.t[start:stop], self.fresh[start:stop])
        return view


#: The data paths of a cell, in order.
PATHS = ("macro_joints", "mini_joints", "end_point", "imu")


class Readings:
    """What the hardware delivered at one tick, one :class:`Channel` per data path.

    Args:
        n_macro: number of macro joints.
        n_mini: number of mini joints.
        task_dim: task dimension m.
        imu: whether the cell has a base IMU.
        n_env: number of environments.

    Attributes:
        macro_joints: the macro's joints through its real-time interface:
            ``q`` (n_macro) [rad] and ``v`` (n_macro) [rad/s], the velocity
            the macro's controller reports (unused where the interface
            reports none).
        mini_joints: the mini's encoders: ``q`` (n_mini) [rad] and ``v``
            [rad/s] (an exact velocity; unused where the encoders give
            positions only).
        end_point: the external end-point sensor: ``x`` (m) [m] and ``xd``
            (m) [m/s] (an ideal sensor's exact velocity; unused otherwise).
        imu: the base IMU (``accel`` (3) [m/s^2], ``gyro`` (3) [rad/s], in
            its own axes), or None.
    """

    def __init__(
        self,
        n_macro: int,
        n_mini: int,
        task_dim: int,
        imu: bool = False,
        n_env: int = 1,
    ):
        self.macro_joints = Channel((("q", n_macro), ("v", n_macro)), n_env)
        self.mini_joints = Channel((("q", n_mini), ("v", n_mini)), n_env)
        self.end_point = Channel((("x", task_dim), ("xd", task_dim)), n_env)
        self.imu = Channel((("accel", 3), ("gyro", 3)), n_env) if imu else None

    @property
    def n_env(self) -> int:
        """Number of environments."""
        return self.macro_joints.n_env

    def channels(self) -> list[Channel]:
        """The channels present, in :data:`PATHS` order."""
        return [c for c in (getattr(self, p) for p in PATHS) if c is not None]

    def consumed(self) -> None:
        """Mark every channel as read (nothing new until the next delivery)."""
        for channel in self.channels():
            channel.fresh[:] = False

    def rows(self, start: int, stop: int) -> Readings:
        """The rows ``start:stop`` (views, not copies)."""
        view = Readings.__new__(Readings)
        for path in PATHS:
            channel = getattr(self, path)
            setattr(view, path, None if channel is None else channel.rows(start, stop))
        return view


#: Column of each data path in :class:`Measurement`'s timing arrays.
PATH_INDEX = {path: i for i, path in enumerate(PATHS)}


class Measurement:
    """What the mini controller made of its readings at one tick.

    Held where nothing new arrived; velocities estimated where the hardware
    gives positions only. Owned by the controller, refreshed in place every
    tick: read it, do not keep or modify it.

    Args:
        n_macro: number of macro joints.
        n_mini: number of mini joints.
        task_dim: task dimension m.
        imu: whether the cell has a base IMU.
        n_env: number of environments.

    Attributes:
        t: time of the tick [s], (N,).
        q: joint positions, macro first, (N, nv) [rad].
        v: joint velocities, (N, nv) [rad/s].
        x: end-point position, (N, m) [m].
        xd: end-point velocity, (N, m) [m/s].
        imu: the base IMU's reading (accel, gyro), (N, 6), or None.
        fresh: per data path (columns in :data:`PATHS` order), whether a
            new sample arrived this tick, (N, 4).
        sample_t: when each path's held sample was taken [s], (N, 4).
        arrival_t: when it arrived [s], (N, 4).
        latency: how many control steps after it was taken it arrived,
            (N, 4).
        q_macro, v_macro, q_mini, v_mini: views of ``q`` and ``v``.
    """

    def __init__(
        self,
        n_macro: int,
        n_mini: int,
        task_dim: int,
        imu: bool = False,
        n_env: int = 1,
    ):
        self.n_macro = int(n_macro)
        nv = n_macro + n_mini
        paths = len(PATHS)
        self._own(
            np.zeros(n_env),
            np.zeros((n_env, nv)),
            np.zeros((n_env, nv)),
            np.zeros((n_env, task_dim)),
            np.zeros((n_env, task_dim)),
            np.zeros((n_env, 6)) if imu else None,
            np.zeros((n_env, paths), dtype=bool),
            np.zeros((n_env, paths)),
            np.zeros((n_env, paths)),
            np.zeros((n_env, paths), dtype=np.int64),
        )

    def _own(self, t, q, v, x, xd, imu, fresh, sample_t, arrival_t, latency) -> None:
        self.t, self.q, self.v, self.x, self.xd = t, q, v, x, xd
        self.imu, self.fresh = imu, fresh
        self.sample_t, self.arrival_t, self.latency = sample_t, arrival_t, latency
        nm = self.n_macro
        self.q_macro, self.q_mini = q[:, :nm], q[:, nm:]
        self.v_macro, self.v_mini = v[:, :nm], v[:, nm:]

    @classmethod
    def from_arrays(
        cls,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        x: np.ndarray,
        xd: np.ndarray,
        n_macro: int,
        imu: np.ndarray | None = None,
    ) -> Measurement:
        """One environment's measurement from unbatched arrays (copied).

        Every path reads as new this tick, on time.

        Args:
            t: time [s].
            q: joint positions, macro first, (nv,) [rad].
            v: joint velocities, (nv,) [rad/s].
            x: end-point position, (m,) [m].
            xd: end-point velocity, (m,) [m/s].
            n_macro: number of macro joints.
            imu: the IMU's (accel, gyro), (6,), or None.
        """
        q = np.asarray(q, dtype=float)
        x = np.asarray(x, dtype=float)
        out = cls(n_macro, q.size - n_macro, x.size, imu is not None)
        out.t[0] = t
        out.q[0], out.v[0], out.x[0], out.xd[0] = q, v, x, xd
        if imu is not None:
            out.imu[0] = imu
        paths = len(PATHS) if imu is not None else PATH_INDEX["imu"]
        out.fresh[:, :paths] = True
        out.sample_t[:, :paths] = t
        out.arrival_t[:, :paths] = t
        return out

    @property
    def n_env(self) -> int:
        """Number of environments."""
        return self.q.shape[0]

    def age(self, path: str) -> np.ndarray:
        """How old each environment's held sample of ``path`` is now, (N,) [s]."""
        return self.t - self.sample_t[:, PATH_INDEX[path]]

    def latency_steps(self, path: str) -> int:
        """The delivery latency of ``path``'s held sample [control steps].

        As it arrived (its arrival time minus its sample time), in the first
        environment: every environment stepped together shares its data
        paths' timing.
        """
        return int(self.latency[0, PATH_INDEX[path]])

    def take(self, rows: np.ndarray) -> Measurement:
        """A copy of the rows ``rows`` (indices, in order): what they hold now."""
        return self._select(np.asarray(rows, dtype=np.int64))

    def rows(self, start: int, stop: int) -> Measurement:
        """The rows ``start:stop`` (views, not copies)."""
        return self._select(slice(start, stop))

    def _select(self, index) -> Measurement:
        """These rows by ``index``: views for a slice, copies for indices."""
        out = Measurement.__new__(Measurement)
        out.n_macro = self.n_macro
        out._own(
            self.t[index],
            self.q[index],
            self.v[index],
            self.x[index],
            self.xd[index],
            None if self.imu is None else self.imu[index],
            self.fresh[index],
            self.sample_t[index],
            self.arrival_t[index],
            self.latency[index],
        )
        return out
