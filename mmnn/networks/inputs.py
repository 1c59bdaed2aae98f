r"""Network inputs: which signals the RBF network sees, and their scaling.

The paper's network reads ten signals (Section IV-A):
:math:`\theta_1, \theta_2, \theta_3, \dot\theta_1, \dot\theta_2, \dot\theta_3,
x, y, x_r, y_r`. In general mmnn offers every joint position ``q[name]`` and
velocity ``v[name]`` (macro joints read through the robot's real-time
interface, mini joints from its own encoders), the measured task position
``x``, ``y`` (, ``z``) and the reference ``x_r``, ``y_r`` (, ``z_r``). Any
subset may be selected.

Normalisation: each selected input :math:`u_i` with declared range
:math:`[l_i, h_i]` is mapped to

.. math:: z_i = \frac{u_i - (h_i + l_i)/2}{(h_i - l_i)/2},

so the declared range becomes :math:`[-1, 1]`, where the RBF centres live.
Values outside the range are not clipped: Gaussian units simply fade.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from .._validation import positive
from ..errors import InvalidParameter
from ..signals import Measurement
from ..stacking import Stacked
from ._kernels import batch_gather_inputs

_AXES = ("x", "y", "z")

#: The base IMU's channels, in its own axes.
IMU_CHANNELS = ("acc[x]", "acc[y]", "acc[z]", "gyro[x]", "gyro[y]", "gyro[z]")

#: Placeholder initial IMU values (spans around them are meaningless: give
#: IMU inputs explicit ranges).
_AT_REST = (np.nan,) * 6


class InputSpace:
    """Every signal a decoupler may read on one arm, by name.

    Built once from the model (its joint names and task dimension); it is
    the only thing the decoupler builders take from the model.

    Names: ``q[j]``, ``v[j]`` — joint readings; ``a[j]`` — joint
    acceleration, the backward difference of the velocity readings; ``x``,
    ``y`` (, ``z``) — the measured end-point; ``x_r``, ... — the reference;
    with a base IMU, ``acc[x]``, ``acc[y]``, ``acc[z]`` (its specific force)
    and ``gyro[x]``, ... (its angular velocity), in its own axes. Groups:
    ``q[macro]``, ``v[macro]``, ``a[macro]``, ``q[mini]``, ``v[mini]``,
    ``a[mini]``, ``x`` (every task axis), ``x_r``, ``acc`` and ``gyro``.

    Args:
        macro_joints: macro joint names.
        mini_joints: mini joint names.
        task_dim: task dimension m.
        imu: whether the measurements carry a base IMU.

    Attributes:
        names: every single input, in raw-vector order.
    """

    def __init__(
        self,
        macro_joints: Sequence[str],
        mini_joints: Sequence[str],
        task_dim: int,
        imu: bool = False,
    ):
        self.macro_joints = tuple(macro_joints)
        self.mini_joints = tuple(mini_joints)
        self.task_dim = int(task_dim)
        self.imu = bool(imu)
        joints = self.macro_joints + self.mini_joints
        axes = _AXES[: self.task_dim]
        imu_names = IMU_CHANNELS if self.imu else ()
        self.names: tuple[str, ...] = tuple(
            [f"q[{j}]" for j in joints]
            + [f"v[{j}]" for j in joints]
            + [f"a[{j}]" for j in joints]
            + list(axes)
            + [f"{a}_r" for a in axes]
            + list(imu_names)
        )
        self._groups = {
            "q[macro]": [f"q[{j}]" for j in self.macro_joints],
            "v[macro]": [f"v[{j}]" for j in self.macro_joints],
            "a[macro]": [f"a[{j}]" for j in self.macro_joints],
            "q[mini]": [f"q[{j}]" for j in self.mini_joints],
            "v[mini]": [f"v[{j}]" for j in self.mini_joints],
            "a[mini]": [f"a[{j}]" for j in self.mini_joints],
            "x": list(axes),
            "x_r": [f"{a}_r" for a in axes],
            "acc": list(IMU_CHANNELS[:3]),
            "gyro": list(IMU_CHANNELS[3:]),
        }

    @classmethod
    def of(cls, arm, imu: bool = False) -> InputSpace:
        """The input space of an arm.

        Args:
            arm: anything with ``macro_joints``, ``mini_joints`` and
                ``task_dim`` (a :class:`mmnn.MacroMiniModel`).
            imu: whether a base IMU is read.
        """
        return cls(arm.macro_joints, arm.mini_joints, arm.task_dim, imu)

    def expand(self, names: Sequence[str]) -> list[str]:
        """Group names (``q[macro]``, ``x``, ...) expanded into single inputs."""
        out: list[str] = []
        for name in names:
            for single in self._groups.get(name, [name]):
                if single not in out:
                    out.append(single)
        return out

    def paper_inputs(self) -> tuple[str, ...]:
        """The paper's inputs (Section IV-A).

        Joint angles and velocities, the end-point and the reference: the
        ten signals on the 1+2 planar arm.
        """
        return tuple(name for name in self.names if not name.startswith("a["))

    def values(
        self, q: np.ndarray, v: np.ndarray, x: np.ndarray, x_r: np.ndarray
    ) -> dict[str, float]:
        """Every input's value for one state, by name (zero accelerations)."""
        a = np.zeros_like(v)  # the value an acceleration input starts from
        at_rest = _AT_REST if self.imu else ()  # an IMU's reading is not known
        values = np.concatenate((q, v, a, x, x_r, at_rest)).tolist()
        return dict(zip(self.names, values, strict=True))

    def ranges(
        self,
        ranges: Mapping[str, Sequence[float]],
        spans: Mapping[str, float] | None = None,
        initial: Mapping[str, float] | None = None,
    ) -> dict[str, tuple[float, float]]:
        """Declared range per single input, from ``ranges`` and ``spans``.

        A group's range applies to each member, and an entry for a single
        input overrides its group's. A span gives ``(initial - span,
        initial + span)`` around the input's value at the start of the run;
        explicit ranges win over spans.

        Raises:
            InvalidParameter: a range that is not ``[low, high]``, a span
                that is not > 0, or a span without the initial value.
        """
        out: dict[str, tuple[float, float]] = {}
        for name, half in (spans or {}).items():
            for single in self.expand([name]):
                if initial is None or single not in initial:
                    raise InvalidParameter(
                        f"span of {single}", half, "needs the input's initial value"
                    )
                if not half > 0:
                    raise InvalidParameter(f"span of {single}", half, "must be > 0")
                mid = float(initial[single])
                out[single] = (mid - float(half), mid + float(half))
        groups: dict[str, tuple[float, float]] = {}
        singles: dict[str, tuple[float, float]] = {}
        for name, bounds in ranges.items():
            if len(bounds) != 2:
                raise InvalidParameter(
                    f"range of {name}", list(bounds), "needs [low, high]"
                )
            members = self.expand([name])
            target = singles if members == [name] else groups
            for member in members:
                target[member] = (float(bounds[0]), float(bounds[1]))
        out.update(groups)
        out.update(singles)
        return out

    def select(
        self,
        names: Sequence[str],
        ranges: Mapping[str, Sequence[float]],
        dt: float | None = None,
    ) -> NetworkInputs:
        """The selected inputs (groups allowed) with their normalisation."""
        return NetworkInputs(self.expand(names), self.names, ranges, dt)


class NetworkInputs(Stacked):
    """Picks the selected signals from a measurement and normalises them.

    Built by :meth:`InputSpace.select`.

    Args:
        names: selected single input names (see :class:`InputSpace`).
        available: every name, in raw-vector order.
        ranges: declared range ``(low, high)`` per selected name.
        dt: control period [s]; needed for acceleration inputs ``a[...]``.

    Attributes:
        mid: middle of each declared range, (N, d).
        inv_half: inverse half-width of each range (normalisation scale),
            (N, d).
    """

    shared = ("names", "_index", "_with_accel", "_with_imu", "_inv_dt")
    env_fields = ("lower", "upper", "mid", "inv_half", "_v_prev")

    def __init__(
        self,
        names: Sequence[str],
        available: Sequence[str],
        ranges: Mapping[str, Sequence[float]],
        dt: float | None = None,
    ):
        available = list(available)
        if not names:
            raise InvalidParameter("network inputs", list(names), "select at least one")
        for name in names:
            if name not in available:
                raise InvalidParameter(
                    "network input", name, f"not one of {', '.join(available)}"
                )
        self.names = tuple(names)
        self.size = len(self.names)
        n = sum(1 for name in available if name.startswith("q["))
        index = [available.index(name) for name in self.names]
        # raw order is q, v, a, x, x_r, imu; a needs the previous velocity reading
        self._with_accel = any(2 * n <= i < 3 * n for i in index)
        self._with_imu = any(name in IMU_CHANNELS for name in self.names)
        if self._with_accel and dt is None:
            raise InvalidParameter("dt", dt, "acceleration inputs need the period")
        self._inv_dt = 1.0 / positive(dt, "dt") if self._with_accel else 0.0
        self._index = np.array(index, dtype=np.int64)
        lower, upper = [], []
        for name in self.names:
            if name not in ranges:
                raise InvalidParameter(
                    "network input ranges",
                    name,
                    "no range declared for this input (declare one in "
                    "[decoupler] ranges, or a half-width around the start in "
                    "[decoupler] spans; in Python, build_decoupler(..., ranges=..."
                    " or spans=...))",
                )
            bounds = ranges[name]
            try:
                low, high = (float(b) for b in bounds)
            except (TypeError, ValueError) as err:
                raise InvalidParameter(
                    f"range of {name}", bounds, "needs two numbers [low, high]"
                ) from err
            if not (np.isfinite(low) and np.isfinite(high) and high > low):
                raise InvalidParameter(
                    f"range of {name}", (low, high), "needs finite low < high"
                )
            lower.append(low)
            upper.append(high)
        self.lower = np.array([lower])
        self.upper = np.array([upper])
        self.mid = 0.5 * (self.upper + self.lower)
        self.inv_half = 2.0 / (self.upper - self.lower)
        self.n_env = 1
        self._allocate()
        self.reset()

    def _allocate(self) -> None:
        self._raw = np.empty((self.n_env, self.size))
        self._normalised = np.empty((self.n_env, self.size))
        self._no_imu = np.zeros((self.n_env, 6))

    def reset(self) -> None:
        """Forget the previous velocity reading (acceleration inputs)."""
        self._v_prev = None

    def raw(self, measurement: Measurement, x_r: np.ndarray) -> np.ndarray:
        """Selected signals in their own units, (N, d) (a buffer of this object's).

        With acceleration inputs this must be called once per control tick.
        """
        m = measurement
        prev = self._v_prev
        if self._with_imu:
            if m.imu is None:
                raise InvalidParameter(
                    "network inputs", self.names, "read an IMU the measurement lacks"
                )
            imu = m.imu
        else:
            imu = self._no_imu
        batch_gather_inputs(
            m.q,
            m.v,
            m.v if prev is None else prev,  # zero acceleration at the first tick
            m.x,
            x_r,
            imu,
            self._index,
            self._inv_dt,
            self._raw,
        )
        if self._with_accel:
            if prev is None:
                self._v_prev = np.array(m.v)
            else:
                prev[:] = m.v
        return self._raw

    def normalize(self, raw: np.ndarray) -> np.ndarray:
        """Map raw values (N, d) to the normalised box (declared range -> [-1, 1])."""
        out = self._normalised
        np.subtract(raw, self.mid, out=out)
        np.multiply(out, self.inv_half, out=out)
        return out

    def __call__(self, measurement: Measurement, x_r: np.ndarray) -> np.ndarray:
        """Normalised inputs for one tick, (N, d)."""
        return self.normalize(self.raw(measurement, x_r))
