"""Scenario files: everything one experiment needs, in TOML.

A scenario names the arm, the controllers and their gains, the decoupler,
the disturbance, the sensors and the run length. Shipped scenarios live in
``mmnn/scenarios/``; ``mmnn run NAME`` finds them by name. See
``docs/scenarios.md`` for every key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

from ..config import from_table, read_toml
from ..decouplers import DecouplerSettings
from ..errors import ScenarioError
from ..resources import resolve_scenario
from .plant_settings import PlantSettings
from .sensor_settings import SensorSettings


@dataclass(frozen=True)
class PlacementSettings:
    """``[model.placement]``: pose of the mini's root in the attach frame.

    Attributes:
        xyz: translation [m].
        rpy: roll, pitch, yaw [rad].
    """

    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class ModelSettings:
    """``[model]``: the arm, from one URDF or composed from a macro and a mini.

    With ``macro`` set, the arm is composed by :func:`mmnn.assemble` and the
    joint roles come from the composition (``urdf``, ``macro_joints`` and
    ``mini_joints`` are then not used).

    Attributes:
        urdf: URDF path or shipped name of the whole arm.
        macro_joints: macro joint names.
        mini_joints: mini joint names.
        end_effector: task frame (with ``macro``: by default the mini's leaf).
        task: ``"xy"`` or ``"xyz"``.
        locked_joints: other movable joints held at positions [rad].
        macro: macro URDF path or ``example-robot-data`` name.
        mini: mini URDF path or shipped name.
        attach_frame: macro link carrying the mini.
        placement: pose of the mini's root in the attach frame.
    """

    urdf: str = "planar_macro_mini.urdf"
    macro_joints: tuple[str, ...] = ("macro_joint",)
    mini_joints: tuple[str, ...] = ("mini_joint_1", "mini_joint_2")
    end_effector: str | None = None
    task: str = "xy"
    locked_joints: dict[str, float] = field(default_factory=dict)
    macro: str | None = None
    mini: str | None = None
    attach_frame: str | None = None
    placement: PlacementSettings = field(default_factory=PlacementSettings)


@dataclass(frozen=True)
class InitialSettings:
    """``[initial]``: initial state.

    Attributes:
        q: joint positions [rad].
        v: joint velocities [rad/s]; zeros by default.
    """

    q: tuple[float, ...]
    v: tuple[float, ...] | None = None


@dataclass(frozen=True)
class JointReferenceSettings:
    """``[macro_controller.reference]``: what the macro is told to do.

    Attributes:
        type: ``"constant"`` (hold ``q``) or ``"cosine_blend"`` (move from
            ``q`` to ``goal`` in ``duration`` seconds from ``t_start``).
        q: set-point or start [rad]; the initial macro angles by default.
        goal: end of the move [rad].
        duration: move time [s].
        t_start: move start [s].
    """

    type: str = "constant"
    q: tuple[float, ...] | None = None
    goal: tuple[float, ...] | None = None
    duration: float = 1.0
    t_start: float = 0.0


@dataclass(frozen=True)
class MacroControllerSettings:
    """``[macro_controller]``: the macro's closed controller.

    Attributes:
        type: ``"computed_torque"`` (eq. 6 on the macro's own model) or
            ``"pd_gravity"`` (PD plus own-model gravity).
        kp: stiffness, per joint or one for all ([1/s^2] for eq. 6,
            [N m/rad] for pd_gravity).
        kd: damping ([1/s] for eq. 6, [N m s/rad] for pd_gravity).
        inertia: fixed inertia for eq. 6 [kg m^2]; by default the macro's
            own mass matrix (:math:`m_1 l_1^2/3` for the paper's macro).
        reference: the macro's joint reference.
    """

    type: str = "computed_torque"
    kp: float | tuple[float, ...] = 100.0
    kd: float | tuple[float, ...] = 20.0
    inertia: float | None = None
    reference: JointReferenceSettings = field(default_factory=JointReferenceSettings)

    def __post_init__(self):
        if self.inertia is not None and not (
            math.isfinite(self.inertia) and self.inertia > 0.0
        ):
            raise ScenarioError(
                f"[macro_controller] inertia: {self.inertia} kg m^2 is not a "
                "positive, finite inertia"
            )


@dataclass(frozen=True)
class MiniControllerSettings:
    """``[mini_controller]``: the mini's task-space law (eqs. 7, 17).

    Attributes:
        kp: task stiffness [1/s^2].
        kd: task damping [1/s].
        lam: filtered-error bandwidth lambda [1/s].
        condition_limit: largest admissible Jacobian condition number.
        damping: damped-least-squares factor [m/rad] (0: none).
        damping_threshold: smallest singular value where damping starts.
        posture: null-space posture of a redundant mini [rad].
        posture_kp: null-space stiffness [1/s^2].
        posture_kd: null-space damping [1/s].
        actuation_delay_steps: control steps between a tick and the step
            its torque is applied over: 0 (the same step, the paper's loop)
            or more (1: a served robot's one-step actuation delay,
            ``docs/real-loop.md``).
    """

    kp: float | tuple[float, ...] = 400.0
    kd: float | tuple[float, ...] = 40.0
    lam: float | tuple[float, ...] = 20.0
    condition_limit: float = 1.0e6
    damping: float = 0.0
    damping_threshold: float = 1.0e-2
    posture: tuple[float, ...] | None = None
    posture_kp: float = 25.0
    posture_kd: float = 10.0
    actuation_delay_steps: int = 0

    def __post_init__(self):
        delay = self.actuation_delay_steps
        if isinstance(delay, bool) or not isinstance(delay, int) or delay < 0:
            raise ScenarioError(
                f"[mini_controller] actuation_delay_steps: {delay!r} must be an "
                "integer >= 0"
            )


@dataclass(frozen=True)
class DisturbanceSettings:
    """One ``[[disturbance]]`` entry; several entries add up.

    Attributes:
        type: ``"sinusoid"``, ``"filtered_noise"`` or ``"step"``.
        joints: joints it acts on; all macro joints by default.
        amplitude: sinusoid or step amplitude [N m].
        frequency: sinusoid frequency [Hz].
        phase: sinusoid phase [rad].
        rms: filtered noise RMS [N m].
        cutoff: filtered noise low-pass cut-off [Hz].
        order: filtered noise Butterworth order.
        sample_rate: filtered noise sample rate [Hz].
        warmup: filtered noise settling time discarded [s].
        t_start: step time [s].
        seed_offset: the noise seed is the scenario seed plus this.
    """

    type: str
    joints: tuple[str, ...] = ()
    amplitude: float | tuple[float, ...] = 0.0
    frequency: float = 1.0
    phase: float | tuple[float, ...] = 0.0
    rms: float | tuple[float, ...] = 0.0
    cutoff: float = 5.0
    order: int = 2
    sample_rate: float = 1000.0
    warmup: float = 2.0
    t_start: float = 0.0
    seed_offset: int = 0


#: Largest ``error_bound`` [m]: beyond any arm's reach (and its square, the
#: simulator's test, stays finite).
MAX_ERROR_BOUND = 1.0e3


@dataclass(frozen=True)
class Scenario:
    """A complete experiment.

    Attributes:
        name: short identifier.
        description: one paragraph for humans.
        duration: simulated time [s].
        dt: control and integration step [s].
        integrator: ``"rk4"`` or ``"semi_implicit_euler"``.
        seed: seed of every random source (recorded with the results).
        metrics_window: ``[start, stop]`` of the metrics window [s].
        error_bound: true task error that stops a run as diverged [m].
        model: the arm.
        initial: initial state.
        macro_controller: the macro's closed controller.
        mini_controller: the mini's controller.
        decoupler: the NN term.
        disturbance: the disturbance terms (TOML ``[[disturbance]]``).
        sensor: the sensor model (hardware-faithful unless stated).
        plant: effects of the true arm the nominal model leaves out.
        notes: free-form facts about the scenario, copied to the results.
        source: file the scenario was read from.
    """

    name: str
    initial: InitialSettings
    description: str = ""
    duration: float = 20.0
    dt: float = 0.001
    integrator: str = "rk4"
    seed: int = 0
    metrics_window: tuple[float, float] = (10.0, 20.0)
    error_bound: float = 0.5
    model: ModelSettings = field(default_factory=ModelSettings)
    macro_controller: MacroControllerSettings = field(
        default_factory=MacroControllerSettings
    )
    mini_controller: MiniControllerSettings = field(
        default_factory=MiniControllerSettings
    )
    decoupler: DecouplerSettings = field(default_factory=DecouplerSettings)
    disturbance: tuple[DisturbanceSettings, ...] = ()
    sensor: SensorSettings = field(default_factory=SensorSettings)
    plant: PlantSettings = field(default_factory=PlantSettings)
    notes: dict = field(default_factory=dict)
    source: str | None = None

    def __post_init__(self):
        for key in ("duration", "dt", "error_bound"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0.0):
                raise ScenarioError(f"{key}: {value} is not a positive, finite number")
        if self.error_bound > MAX_ERROR_BOUND:
            raise ScenarioError(
                f"error_bound: {self.error_bound:g} m is past {MAX_ERROR_BOUND:g} m: "
                "the task error beyond which a run is declared diverged [m], a "
                "distance no arm spans"
            )
        steps = self.duration / self.dt
        if abs(steps - round(steps)) > 1e-9 * max(steps, 1.0):
            raise ScenarioError(
                f"duration: {self.duration} s is not a whole number of steps of "
                f"dt = {self.dt} s ({steps:.6g} steps); the run would be rounded"
            )
        start, stop = self.metrics_window
        if not 0.0 <= start < stop:
            raise ScenarioError(
                f"metrics_window: {list(self.metrics_window)} needs 0 <= start < stop"
            )
        if stop > self.duration + 1e-9:
            raise ScenarioError(
                f"metrics_window: stop {stop} s is past the duration {self.duration} s"
            )
        if stop - start < self.dt:
            raise ScenarioError(
                f"metrics_window: {list(self.metrics_window)} is shorter than one "
                f"step (dt = {self.dt} s); it would hold no sample"
            )
        _check_seeds(self)

    def with_duration(self, duration: float) -> Scenario:
        """The same scenario over ``duration`` seconds.

        The metrics window scales with the run (a 20 s run measured over
        10-20 s becomes a 4 s run measured over 2-4 s), on the step grid.

        Raises:
            ScenarioError: not a positive whole number of steps.
        """
        if not (isinstance(duration, (int, float)) and math.isfinite(duration)):
            raise ScenarioError(f"duration: {duration!r} is not a finite number")
        if duration <= 0.0:
            raise ScenarioError(f"duration: {duration} s must be > 0")
        scale = duration / self.duration
        start, stop = self.metrics_window
        window = tuple(round(t * scale / self.dt) * self.dt for t in (start, stop))
        if stop >= self.duration - 1e-9:
            window = (window[0], float(duration))
        return replace(self, duration=float(duration), metrics_window=window)

    def replace(self, **changes) -> Scenario:
        """A copy with some top-level settings changed (and checked again).

        A change of ``duration`` alone scales the metrics window with it, as
        :meth:`with_duration`.

        Raises:
            ScenarioError: a name that is not a scenario setting, or a value
                the checks refuse.
        """
        unknown = set(changes) - {f.name for f in fields(self)}
        if unknown:
            raise ScenarioError(
                f"Scenario.replace: unknown setting(s) {', '.join(sorted(unknown))}"
            )
        if "duration" in changes and "metrics_window" not in changes:
            scaled = self.with_duration(changes.pop("duration"))
            return replace(scaled, **changes) if changes else scaled
        return replace(self, **changes)


def _check_seeds(scenario: Scenario) -> None:
    """Every seed a scenario derives (its own plus an offset) is >= 0."""
    seed = scenario.seed
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(f"seed: {seed!r} must be an integer >= 0")
    derived = [
        (f"[[disturbance]] #{i + 1} seed_offset", d.seed_offset)
        for i, d in enumerate(scenario.disturbance)
    ]
    derived.append(
        ("[sensor.end_point] seed_offset", scenario.sensor.end_point.seed_offset)
    )
    if scenario.sensor.imu is not None:
        derived.append(("[sensor.imu] seed_offset", scenario.sensor.imu.seed_offset))
    for where, offset in derived:
        if seed + offset < 0:
            raise ScenarioError(
                f"{where}: {offset} gives the noise seed {seed} + ({offset}) = "
                f"{seed + offset} < 0; seeds must be >= 0"
            )


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Read a scenario file (a path, or the name of a shipped scenario).

    A file may start from another with ``extends = "NAME_OR_PATH"``: the
    base's tables are merged key by key with this file's (this file wins;
    arrays and ``[[disturbance]]`` lists are replaced as a whole).

    Raises:
        ScenarioError: missing file, bad TOML, unknown key, wrong type, or
            a cycle of ``extends``.
    """
    path = resolve_scenario(name_or_path)
    table = _read_with_bases(path, ())
    table["source"] = str(path)
    return scenario_from_table(table, str(path))


def shipped_scenarios() -> list[Scenario]:
    """Every scenario shipped with mmnn, loaded, in the order of their names."""
    from ..resources import scenario_dir

    return [load_scenario(path) for path in sorted(scenario_dir().glob("*.toml"))]


def _read_with_bases(path: Path, seen: tuple[Path, ...]) -> dict:
    path = path.resolve()  # "../s/self.toml" is the file itself
    if path in seen:
        cycle = " -> ".join(map(str, (*seen, path)))
        raise ScenarioError(f"extends: cycle through {cycle}")
    table = read_toml(path)
    base_name = table.pop("extends", None)
    if base_name is None:
        return table
    if not isinstance(base_name, str) or not base_name:
        raise ScenarioError(
            f"{path}: extends = {base_name!r}: expected the name or path of a "
            'scenario, e.g. extends = "paper_a"'
        )
    candidate = path.parent / base_name
    base_path = candidate if candidate.is_file() else resolve_scenario(base_name)
    return _merge(_read_with_bases(base_path, (*seen, path)), table)


def _merge(base: dict, override: dict) -> dict:
    out = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def scenario_from_table(table: dict, where: str = "scenario") -> Scenario:
    """Build a :class:`Scenario` from a parsed TOML table."""
    return from_table(Scenario, table, f"{where}:")
