r"""A complete scenario for a mini on any serial macro: what ``mmnn cell`` writes.

:func:`design_cell` takes a macro (an ``example-robot-data`` name or a URDF),
the link that carries the mini, the mini and the macro's real-time interface,
and works out every number of a realistic cell by the rules below; the
result (:class:`CellDesign`) is a scenario TOML that
:func:`mmnn.experiments.load_scenario` loads and ``mmnn run`` runs.
``mmnn.cell`` / ``mmnn cell`` write it (:mod:`mmnn.workflows._cell`).

The rules (``docs/bring-your-own-macro.md`` says the same):

- **A serial macro** (:func:`check_serial_macro`). The macro joints are the
  movable joints on the chain from the URDF's root link to the attach frame;
  movable joints below the attach frame are a tool and are locked (as
  :func:`mmnn.assemble` does). Refused, with :class:`UnsupportedMacro`:
  a ``floating`` or ``planar`` joint (a mobile or floating base); any
  movable joint off that chain and not below the attach frame (another
  limb, finger, head or wheel: a humanoid, a hand, a legged, mobile or
  multi-arm robot); a mimic joint on the chain (a hand's or gripper's
  coupled finger); no movable joint on the chain; and a robot that
  example-robot-data loads with a floating base (``free_flyer``) whose body
  fixed to the root link weighs at least :data:`VEHICLE_MASS_RATIO` times
  the links the chain moves (a drone or an underwater vehicle carrying an
  arm). example-robot-data also marks two fixed-base arms floating (so100,
  so101); their bases weigh less than 2x their arms, and they are accepted.
  ``continuous`` joints are accepted: the composition writes them as
  revolute joints (:func:`mmnn.model.compose.revolute_for_continuous`).
- **The posture** q0 (:func:`choose_posture`), unless given. Candidates
  are drawn (:data:`POSTURE_CANDIDATES`, seed :data:`POSTURE_SEED`)
  uniformly in the middle 80 % of each joint's range, within +-pi. The
  mini's angles first: the shipped scenarios' posture for the shipped mini
  (:data:`MINI_POSTURES`), else the candidate with the largest smallest
  singular value of the mini's task Jacobian among those whose tip is at
  least 70 % of the farthest candidate's distance from the mini's base (not
  folded). That singular value does not depend on the macro's posture (a
  rotation of the mini's base leaves the singular values unchanged). Then
  the macro's: among the candidates with the tip at least a quarter of the
  macro's reach L (the lengths of the joint origins along the chain) from
  the vertical through the root link's origin and the flange and the tip
  at least 0.05 L above it, the one with the largest manipulability at the
  flange: the geometric mean of the singular values of the flange's
  Jacobian (6 x n) with its linear rows divided by L (dimensionless; zero
  at any singularity of the macro, wrist singularities included). The
  search seed is fixed: ``--seed`` changes the noise, not the cell.
- **The macro's PD gains** (:func:`macro_gains`), per joint j from the
  composed cell's mass matrix at q0: :math:`k_p = M_{jj}(2\pi f)^2`,
  :math:`k_d = 2\zeta M_{jj}(2\pi f)`, f = 8 Hz and :math:`\zeta` = 0.7 by
  default (a stiff industrial joint loop, as the shipped UR5 and Panda
  scenarios); ``[macro_controller] type = "pd_gravity"`` (gravity from the
  macro's own links, the mini's weight unknown to it). One guard: a joint
  whose effective inertia :math:`m = 1/(M^{-1})_{jj}` is far below
  :math:`M_{jj}` (a light last wrist link coaxial with the mini's yaw) has
  its damping capped at :math:`k_d \le 0.5\,m/\Delta t` (its velocity
  feedback, sampled every 1 ms, is unstable past 2); its stiffness is kept.
- **The interface** (:data:`INTERFACES`): the macro's joint path as the
  vendor's real-time interface delivers it, each figure with its source;
  the mini's encoders and the end-point sensor as in ``ur5_rtde`` (2^20
  counts/rev at 1 kHz, velocity differenced; 10 um, 2 ms, 1 kHz, velocity
  from the low-pass differentiator). ``ideal``: every path exact.
- **The disturbance**: a sine (1 Hz by default, joint k of the list phase
  shifted by k x 90 deg) or filtered noise (2nd-order Butterworth, cut-off
  5 Hz by default, independent per joint), on the two macro joints that
  move the flange most per unit torque unless ``--joints`` names others
  (:func:`flange_mobility`: the flange's displacement per N m of the
  linearised closed loop :math:`(K_p + i\omega K_d - \omega^2 M)^{-1}` at the
  disturbance's frequency, RMS over the noise band); the same amplitude on
  each (a sine's amplitude, the noise's RMS).
- **The amplitude**, unless given (:func:`size_amplitude`): the one that moves
  the flange :data:`TARGET_FLANGE_M` (10 mm) peak to peak over the metrics
  window with no decoupler. A first guess from the linearised closed loop,
  then a run of the cell with ``decoupler = none`` (a sine: 1 s to settle
  plus two periods; noise: the scenario itself, same seed), scaled by
  target / measured (the response is linear in the amplitude but for the
  small geometric and gravity terms); again while the measured motion is
  more than 10 % off (at most :data:`SIZING_RUNS` runs; a run that diverges
  halves the step). The file records the motion measured, which must lie
  in 5-20 mm (:data:`FLANGE_BAND_M`).
- **The decoupler**: mmnn's default (``prediction_error``) with no per-arm
  table. The mini's law: kp 400, kd 40, lambda 20 as every shipped
  scenario. 10 s at dt = 1 ms, metrics over the second half, RK4.
"""

from __future__ import annotations

import json
import math
import os
import re
import shlex
import textwrap
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .._version import __version__
from ..errors import (
    FrameNotFound,
    InvalidParameter,
    MmnnError,
    ModelLoadError,
    SimulationDiverged,
)
from ..resources import resolve_urdf, urdf_dir

#: The shipped mini a cell carries by default.
DEFAULT_MINI = "mini_spatial_3dof.urdf"
#: The macro's closed-loop bandwidth [Hz] and damping ratio by default.
DEFAULT_BANDWIDTH_HZ = 8.0
DEFAULT_DAMPING = 0.7
#: The kinds of shaking, and their default frequency [Hz] (a sine's
#: frequency; the filtered noise's cut-off).
DISTURBANCES = {"sine": 1.0, "random": 5.0}
#: The filtered noise's Butterworth order and sample rate [Hz].
NOISE_ORDER = 2
NOISE_RATE_HZ = 1000.0
#: Peak-to-peak flange motion the amplitude rule aims at [m], and the band a
#: sized cell is held to [m].
TARGET_FLANGE_M = 0.010
FLANGE_BAND_M = (0.005, 0.020)
#: Most runs of the amplitude rule.
SIZING_RUNS = 6
#: Run length [s], step [s] (the metrics window is the second half).
DURATION_S = 10.0
DT_S = 0.001
#: The mini's task-space law, as every shipped scenario: kp [1/s^2], kd
#: [1/s], lambda [1/s].
MINI_LAW = (400.0, 40.0, 20.0)
#: The shipped minis' postures [rad] (the shipped scenarios').
MINI_POSTURES = {"mini_spatial_3dof.urdf": (0.0, 0.6, -1.2)}
#: Candidates of the posture search, and its (fixed) seed.
POSTURE_CANDIDATES = 512
POSTURE_SEED = 0
#: A floating robot whose root body outweighs its arm this many times is a
#: vehicle (see :func:`check_serial_macro`).
VEHICLE_MASS_RATIO = 2.0
#: The cap of a macro joint's damping on its effective inertia m:
#: kd <= 0.5 m/dt (see :func:`macro_gains`; 2 is the sampled loop's limit).
SAMPLED_DAMPING = 0.5
#: The highest macro bandwidth accepted [Hz]: with 1 ms steps a sampled PD
#: loop much above it is no longer the continuous design.
MAX_BANDWIDTH_HZ = 50.0

_MOVABLE = ("revolute", "continuous", "prismatic")


@dataclass(frozen=True)
class InterfacePreset:
    """``[sensor.macro_joints]`` of a macro's real-time interface.

    Attributes:
        name: the ``--interface`` name.
        label: what it is.
        rate_hz: the rate the joint state arrives at [Hz].
        latency_s: its age on arrival [s].
        counts_per_rev: encoder counts per revolution (0: exact).
        velocity: ``"reported"`` (the controller's differenced, low-passed
            velocity, sent with the positions) or ``"exact"``.
        velocity_cutoff_hz: that low-pass's cut-off [Hz].
        sources: where each figure comes from, by key.
    """

    name: str
    label: str
    rate_hz: float
    latency_s: float
    counts_per_rev: int
    velocity: str
    velocity_cutoff_hz: float
    sources: dict = field(default_factory=dict)

    @property
    def exact(self) -> bool:
        """True for the ideal interface (every sensor exact)."""
        return self.counts_per_rev == 0 and self.velocity == "exact"


_ENCODER = (
    "assumption: 2^20 counts/rev (20-bit absolute joint encoders); the vendor "
    "publishes no joint-angle resolution for this interface"
)
_FILTER = (
    "assumption: the vendor does not publish the filter of the velocity it "
    "sends; 200 Hz 2nd-order low-pass, mmnn's default (as ur5_rtde)"
)

#: The macro joint paths of ``mmnn cell --interface``.
INTERFACES: dict[str, InterfacePreset] = {
    "fci": InterfacePreset(
        "fci",
        "Franka Control Interface (FCI, libfranka)",
        1000.0,
        0.001,
        2**20,
        "reported",
        200.0,
        {
            "rate_hz": "Franka FCI documentation: the real-time loop and the "
            "robot state (RobotState) run at 1 kHz",
            "latency_s": "one cycle: FCI requires each command within 1 ms of "
            "the state it answers (libfranka's real-time requirement)",
            "counts_per_rev": _ENCODER,
            "velocity": "RobotState.dq, the measured joint velocity, is sent with q",
            "velocity_cutoff_hz": _FILTER,
        },
    ),
    "rtde-e": InterfacePreset(
        "rtde-e",
        "Universal Robots e-Series RTDE",
        500.0,
        0.002,
        2**20,
        "reported",
        200.0,
        {
            "rate_hz": "Universal Robots RTDE guide: up to 500 Hz on e-Series "
            "controllers",
            "latency_s": "one RTDE period (2 ms), as in mmnn's ur5_rtde",
            "counts_per_rev": _ENCODER,
            "velocity": "RTDE output actual_qd (actual joint velocities) is "
            "sent with actual_q",
            "velocity_cutoff_hz": _FILTER,
        },
    ),
    "rtde-cb3": InterfacePreset(
        "rtde-cb3",
        "Universal Robots CB3 RTDE",
        125.0,
        0.008,
        2**20,
        "reported",
        200.0,
        {
            "rate_hz": "Universal Robots RTDE guide: 125 Hz on CB-Series "
            "controllers (their control loop's rate)",
            "latency_s": "one RTDE period (8 ms); assumption, UR publishes no figure",
            "counts_per_rev": _ENCODER,
            "velocity": "RTDE output actual_qd is sent with actual_q",
            "velocity_cutoff_hz": _FILTER,
        },
    ),
    "ideal": InterfacePreset(
        "ideal",
        "ideal sensors (exact, every step; as the paper's experiments)",
        1000.0,
        0.0,
        0,
        "exact",
        200.0,
        {"all": "no interface: every sensor exact, as ur5_spatial_sinusoid"},
    ),
}


class UnsupportedMacro(InvalidParameter):
    """A macro ``mmnn cell`` cannot carry a mini on: not a serial arm.

    The message says which rule of :func:`check_serial_macro` refused it.
    """

    def __init__(self, macro: str, reason: str):
        super().__init__("--macro", macro, f"not a serial arm: {reason}")


class CellError(MmnnError):
    """A cell that cannot be designed (its sizing run diverged, no posture)."""


@dataclass(frozen=True)
class MacroStructure:
    """The macro's kinematic tree, as :func:`check_serial_macro` read it.

    Attributes:
        name: the macro as given.
        urdf: its URDF file.
        root: the root link.
        chain: the movable joints from the root to the attach frame.
        continuous: those of them that are ``continuous`` in the URDF.
        tool: the movable joints below the attach frame (locked).
        reach: the macro's reach L: the lengths of the joint origins along
            the chain from the first macro joint to the attach frame [m].
    """

    name: str
    urdf: Path
    root: str
    chain: tuple[str, ...]
    continuous: tuple[str, ...]
    tool: tuple[str, ...]
    reach: float


@dataclass(frozen=True)
class CellRequest:
    """What ``mmnn cell`` is asked for (see :func:`mmnn.cell`).

    Attributes:
        macro: an example-robot-data name or a URDF path.
        attach: the macro link carrying the mini.
        interface: a key of :data:`INTERFACES`.
        mini: the mini's URDF (a path or a shipped name).
        disturbance: ``"sine"`` or ``"random"``.
        frequency: the sine's frequency, or the noise's cut-off [Hz]; None:
            :data:`DISTURBANCES`' default.
        amplitude: the sine's amplitude or the noise's RMS on each joint
            [N m]; None: sized by the rule.
        joints: the macro joints shaken; None: the two of most mobility.
        q0: the macro's angles, or every joint's (macro then mini) [rad];
            None: searched.
        seed: the scenario's seed (noise).
        bandwidth: the macro's closed-loop bandwidth [Hz].
        damping: its damping ratio.
        duration: the run's length [s] (metrics over the second half).
    """

    macro: str
    attach: str
    interface: str
    mini: str = DEFAULT_MINI
    disturbance: str = "sine"
    frequency: float | None = None
    amplitude: float | None = None
    joints: tuple[str, ...] | None = None
    q0: tuple[float, ...] | None = None
    seed: int = 1
    bandwidth: float = DEFAULT_BANDWIDTH_HZ
    damping: float = DEFAULT_DAMPING
    duration: float = DURATION_S

    def __post_init__(self):
        if self.interface not in INTERFACES:
            raise InvalidParameter(
                "--interface", self.interface, f"one of {', '.join(INTERFACES)}"
            )
        if self.disturbance not in DISTURBANCES:
            raise InvalidParameter(
                "--disturbance", self.disturbance, f"one of {', '.join(DISTURBANCES)}"
            )
        if self.frequency is not None:
            _positive(self.frequency, "--frequency")
            if self.disturbance == "random" and self.frequency >= 0.5 * NOISE_RATE_HZ:
                raise InvalidParameter(
                    "--frequency",
                    self.frequency,
                    f"the noise's cut-off must be below {0.5 * NOISE_RATE_HZ:g} Hz "
                    f"(Nyquist of its {NOISE_RATE_HZ:g} Hz samples)",
                )
        if self.amplitude is not None:
            _positive(self.amplitude, "--amplitude")
        _positive(self.bandwidth, "--bandwidth")
        if self.bandwidth > MAX_BANDWIDTH_HZ:
            raise InvalidParameter(
                "--bandwidth",
                self.bandwidth,
                f"at most {MAX_BANDWIDTH_HZ:g} Hz (a joint loop sampled every "
                f"{DT_S * 1e3:g} ms)",
            )
        _positive(self.damping, "--damping")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise InvalidParameter("--seed", self.seed, "an integer >= 0")
        if self.seed < 0:
            raise InvalidParameter("--seed", self.seed, "an integer >= 0")
        _positive(self.duration, "duration")
        steps = self.duration / DT_S
        if abs(steps - round(steps)) > 1e-9 * steps or round(steps) < 2:
            raise InvalidParameter(
                "duration", self.duration, f"a whole number (>= 2) of {DT_S} s steps"
            )
        if self.joints is not None:
            if not self.joints:
                raise InvalidParameter("--joints", [], "name at least one joint")
            if len(set(self.joints)) != len(self.joints):
                raise InvalidParameter(
                    "--joints", list(self.joints), "a joint is named twice"
                )
        if self.q0 is not None:
            try:
                values = np.asarray(self.q0, dtype=float)
            except (TypeError, ValueError):
                values = np.array([np.nan])
            if values.ndim != 1 or not values.size or not np.all(np.isfinite(values)):
                raise InvalidParameter("--q0", list(self.q0), "finite angles [rad]")

    @property
    def frequency_hz(self) -> float:
        """The frequency or cut-off used [Hz]."""
        if self.frequency is not None:
            return float(self.frequency)
        return DISTURBANCES[self.disturbance]

    def command_line(self, out: str | Path) -> str:
        """The ``mmnn cell`` command that asks for this cell (options given only)."""
        words = ["mmnn", "cell", "--macro", self.macro, "--attach", self.attach]
        if self.mini != DEFAULT_MINI:
            words += ["--mini", self.mini]
        words += ["--interface", self.interface, "--disturbance", self.disturbance]
        if self.frequency is not None:
            words += ["--frequency", f"{self.frequency:g}"]
        if self.amplitude is not None:
            words += ["--amplitude", f"{self.amplitude:g}"]
        if self.joints is not None:
            words += ["--joints", *self.joints]
        if self.q0 is not None:
            words += ["--q0", *(f"{x:g}" for x in self.q0)]
        words += ["--seed", str(self.seed)]
        if self.bandwidth != DEFAULT_BANDWIDTH_HZ:
            words += ["--bandwidth", f"{self.bandwidth:g}"]
        if self.damping != DEFAULT_DAMPING:
            words += ["--damping", f"{self.damping:g}"]
        words += ["--out", str(out)]
        return shlex.join(words)


@dataclass(frozen=True)
class Posture:
    """A cell's initial posture and how well placed it is.

    Attributes:
        q: every joint's angle, macro then mini [rad].
        manipulability: the macro's at the flange (dimensionless; see
            :func:`posture_scores`).
        mini_sigma_min: the smallest singular value of the mini's task
            Jacobian [m/rad].
        tip_distance: the tip's distance from the vertical through the first
            macro joint, as a fraction of the macro's reach.
        tip_height: the tip's height above the root link, as a fraction of
            the macro's reach.
        searched: True when the rule chose it, False when it was given.
    """

    q: np.ndarray
    manipulability: float
    mini_sigma_min: float
    tip_distance: float
    tip_height: float
    searched: bool


@dataclass
class CellDesign:
    """Every number of a cell, and the scenario file that holds them.

    Attributes:
        request: what was asked for.
        name: the scenario's name.
        structure: the macro's tree.
        interface: the joint path's preset.
        posture: q0 and its scores.
        inertia: the composed cell's diagonal macro inertia at q0 [kg m^2].
        effective: each macro joint's effective inertia 1/(M^-1)_jj at q0,
            the mini's joints free [kg m^2] (:func:`macro_gains`' guard).
        kp: the macro's stiffness [N m/rad].
        kd: its damping [N m s/rad].
        joints: the macro joints shaken.
        mobility: flange displacement per N m on each shaken joint [m/(N m)].
        amplitude: the torque amplitude (a sine's) or RMS (noise) [N m].
        amplitude_rule: ``"given"`` or ``"sized"``.
        flange_peak_to_peak_m: the flange's motion with no decoupler over the
            sizing run's window [m] (None when the amplitude was given).
        sizing_runs: runs the amplitude rule made.
        text: the scenario TOML.
    """

    request: CellRequest
    name: str
    structure: MacroStructure
    interface: InterfacePreset
    posture: Posture
    inertia: np.ndarray
    effective: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    joints: tuple[str, ...]
    mobility: np.ndarray
    amplitude: float
    amplitude_rule: str
    flange_peak_to_peak_m: float | None
    sizing_runs: int
    text: str = ""


# -- the macro's structure ----------------------------------------------------


def check_serial_macro(macro: str | Path, attach: str) -> MacroStructure:
    """Read the macro's URDF tree and refuse what is not a serial arm.

    See the module's rules. The attach frame is checked first.

    Raises:
        RobotNotFound: an unknown example-robot-data name (the message lists
            the names it knows).
        ModelLoadError: a URDF that cannot be read.
        FrameNotFound: ``attach`` is not a link of the macro; the message
            lists the links.
        UnsupportedMacro: a humanoid, a hand, a legged, mobile, floating or
            multi-arm robot, named with the rule that refused it.
    """
    from ..model.robots import resolve_robot

    description = resolve_robot(macro)
    name = str(macro)
    try:
        root = ET.parse(description.urdf).getroot()
    except ET.ParseError as err:
        raise ModelLoadError(description.urdf, f"malformed XML ({err})") from err
    links = [link.get("name") for link in root.findall("link")]
    joints = []
    for element in root.findall("joint"):
        parent, child = element.find("parent"), element.find("child")
        if parent is None or child is None:
            raise ModelLoadError(
                description.urdf,
                f"joint {element.get('name')!r} has no parent or child link",
            )
        joints.append(
            (
                element.get("name"),
                element.get("type"),
                parent.get("link"),
                child.get("link"),
                element.find("mimic") is not None,
            )
        )
    if attach not in links:
        raise FrameNotFound(attach, links, f"the links of macro {name!r} (--attach)")
    floating = [(j[0], j[1]) for j in joints if j[1] in ("floating", "planar")]
    if floating:
        shown = ", ".join(f"{n!r} ({t})" for n, t in floating)
        raise UnsupportedMacro(
            name, f"joint {shown}: a mobile or floating base, not a fixed-base arm"
        )
    by_child = {j[3]: j for j in joints}
    chain, link = [], attach
    while link in by_child:
        chain.append(by_child[link])
        link = by_child[link][2]
    root_link = link
    chain.reverse()
    movable = [j for j in chain if j[1] in _MOVABLE]
    if not movable:
        raise UnsupportedMacro(
            name, f"no movable joint between the root link {root_link!r} and {attach!r}"
        )
    coupled = [j[0] for j in movable if j[4]]
    if coupled:
        raise UnsupportedMacro(
            name,
            f"mimic joint(s) {coupled} on the chain to {attach!r}: coupled joints "
            "(a hand's or a gripper's finger), not independent arm joints",
        )
    below = _subtree(joints, attach)
    on_chain = {j[0] for j in chain}
    off = [
        j
        for j in joints
        if j[1] in _MOVABLE and j[0] not in on_chain and j[2] not in below
    ]
    if off:
        branches = sorted(
            {_branch_point(by_child, j, on_chain | {root_link}) for j in off}
        )
        wheels = [j[0] for j in off if j[1] == "continuous"]
        kind = (
            f"continuous joints {wheels[:4]} (wheels?) make it a mobile base; "
            if wheels
            else ""
        )
        names = [j[0] for j in off]
        listed = ", ".join(names[:6]) + (", ..." if len(names) > 6 else "")
        raise UnsupportedMacro(
            name,
            f"{kind}{len(off)} movable joint(s) off the chain from {root_link!r} to "
            f"{attach!r} ({listed}), branching at {branches}: another limb, "
            "finger, head or wheel (a humanoid, a hand, a legged, mobile or "
            "multi-arm robot). A macro is one serial chain from its root to "
            "--attach (a tool below --attach is locked); give the URDF of the "
            "arm alone",
        )
    _check_vehicle(name, root, joints, root_link)
    return MacroStructure(
        name=name,
        urdf=description.urdf,
        root=root_link,
        chain=tuple(j[0] for j in movable),
        continuous=tuple(j[0] for j in movable if j[1] == "continuous"),
        tool=tuple(j[0] for j in joints if j[1] in _MOVABLE and j[2] in below),
        reach=_reach(root, [j[0] for j in chain], movable[0][0]),
    )


def _reach(root, chain: list[str], first: str) -> float:
    """Sum of the joint origins' lengths along the chain after ``first`` [m]."""
    origins = {}
    for element in root.findall("joint"):
        origin = element.find("origin")
        xyz = origin.get("xyz", "0 0 0") if origin is not None else "0 0 0"
        origins[element.get("name")] = np.array([float(x) for x in xyz.split()])
    after = chain[chain.index(first) + 1 :]
    return float(sum(np.linalg.norm(origins[name]) for name in after))


def _subtree(joints, link: str) -> set[str]:
    """The links at and below ``link``."""
    children: dict[str, list[str]] = {}
    for j in joints:
        children.setdefault(j[2], []).append(j[3])
    out, stack = {link}, [link]
    while stack:
        for child in children.get(stack.pop(), []):
            if child not in out:
                out.add(child)
                stack.append(child)
    return out


def _branch_point(by_child, joint, stops: set[str]) -> str:
    """The chain link the branch holding ``joint`` leaves from."""
    link = joint[2]
    while link not in stops and link in by_child:
        link = by_child[link][2]
    return link


def _check_vehicle(name, root, joints, root_link) -> None:
    """Refuse a vehicle carrying an arm (see :data:`VEHICLE_MASS_RATIO`)."""
    if Path(name).suffix == ".urdf" or Path(name).is_file():
        return  # a URDF alone does not say that its base moves
    import example_robot_data

    loader = example_robot_data.ROBOTS.get(name)
    if loader is None or not getattr(loader, "free_flyer", False):
        return
    mass = {}
    for link in root.findall("link"):
        element = link.find("inertial/mass")
        mass[link.get("name")] = (
            float(element.get("value", 0.0)) if element is not None else 0.0
        )
    body, stack = {root_link}, [root_link]
    while stack:
        link = stack.pop()
        for j in joints:
            if j[2] == link and j[1] == "fixed" and j[3] not in body:
                body.add(j[3])
                stack.append(j[3])
    fixed = sum(mass.get(link, 0.0) for link in body)
    moving = sum(mass.values()) - fixed
    if fixed >= VEHICLE_MASS_RATIO * moving:
        ratio = fixed / max(moving, 1e-12)
        raise UnsupportedMacro(
            name,
            "example-robot-data loads it with a floating base and its body "
            f"({fixed:.3g} kg fixed to {root_link!r}) weighs {ratio:.3g}x the arm "
            f"it carries ({moving:.3g} kg): a vehicle, not a fixed-base arm",
        )


# -- the posture --------------------------------------------------------------


def _ranges(model, indices) -> tuple[np.ndarray, np.ndarray]:
    """The middle 80 % of each joint's range, within +-pi."""
    lower = np.maximum(model.lower_limits[indices], -np.pi)
    upper = np.minimum(model.upper_limits[indices], np.pi)
    span = upper - lower
    return lower + 0.1 * span, upper - 0.1 * span


def flange_jacobian(model, q: np.ndarray, step: float = 1e-6) -> np.ndarray:
    """The flange's world Jacobian w.r.t. the macro joints, (6, n) (linear first).

    By central differences of the flange frame's placement (the frame at
    the mini's first joint, carried by the macro).
    """
    n = model.n_macro
    out = np.empty((6, n))
    for j in range(n):
        plus, minus = q.copy(), q.copy()
        plus[j] += step
        minus[j] -= step
        r_plus, p_plus = model.frame_placement(plus, model.mini_base_frame)
        r_minus, p_minus = model.frame_placement(minus, model.mini_base_frame)
        out[:3, j] = (p_plus - p_minus) / (2 * step)
        skew = r_plus @ r_minus.T
        out[3:, j] = (
            0.5
            * np.array(
                [
                    skew[2, 1] - skew[1, 2],
                    skew[0, 2] - skew[2, 0],
                    skew[1, 0] - skew[0, 1],
                ]
            )
            / (2 * step)
        )
    return out


def _up(model) -> np.ndarray:
    """The world's up direction (against gravity; +z without gravity)."""
    gravity = model.gravity
    norm = np.linalg.norm(gravity)
    return -gravity / norm if norm > 0 else np.array([0.0, 0.0, 1.0])


def posture_scores(model, q: np.ndarray, reach: float) -> dict:
    """The posture rule's figures at ``q`` (see the module's rules).

    Args:
        model: the composed cell.
        q: every joint's angle [rad].
        reach: the macro's reach L [m] (:attr:`MacroStructure.reach`).

    Returns:
        ``manipulability`` (the geometric mean of the singular values of the
        flange Jacobian, linear rows over L), ``mini_sigma_min`` [m/rad],
        ``tip_distance`` (from the vertical through the root link's origin),
        ``tip_height`` and ``flange_height`` (above that origin), in L.
    """
    jac = flange_jacobian(model, q)
    jac[:3] /= reach
    sigma = np.linalg.svd(jac, compute_uv=False)[: min(6, model.n_macro)]
    manipulability = float(np.exp(np.mean(np.log(np.maximum(sigma, 1e-300)))))
    mini = np.linalg.svd(
        model.task_jacobian(q)[:, model.n_macro :], compute_uv=False
    ).min()
    up = _up(model)
    tip = model.task_position(q)
    flange = model.flange_position(q)
    horizontal = tip - np.dot(tip, up) * up
    return {
        "manipulability": manipulability,
        "mini_sigma_min": float(mini),
        "tip_distance": float(np.linalg.norm(horizontal) / reach),
        "tip_height": float(np.dot(tip, up) / reach),
        "flange_height": float(np.dot(flange, up) / reach),
    }


def choose_mini_posture(model, mini: str) -> np.ndarray:
    """The mini's initial angles [rad] (see the module's rules).

    The shipped mini's posture from :data:`MINI_POSTURES`; another mini's by
    the search: the largest smallest singular value of its task Jacobian
    among the candidates whose tip is at least 70 % of the farthest
    candidate's distance from the mini's base (not folded).

    Raises:
        CellError: no candidate (then give every angle with --q0).
    """
    key = Path(str(mini)).name
    if key in MINI_POSTURES and _shipped(mini):
        values = np.array(MINI_POSTURES[key], dtype=float)
        if values.size == model.n_mini:
            return values
    n = model.n_macro
    lower, upper = _ranges(model, np.arange(n, model.nv))
    rng = np.random.default_rng(POSTURE_SEED)
    q = np.zeros(model.nq)
    candidates = rng.uniform(lower, upper, (POSTURE_CANDIDATES, model.n_mini))
    distance, score = np.empty(len(candidates)), np.empty(len(candidates))
    for k, angles in enumerate(candidates):
        q[n:] = angles
        base = model.frame_placement(q, model.mini_base_frame)[1]
        distance[k] = np.linalg.norm(model.task_position(q) - base)
        score[k] = np.linalg.svd(model.task_jacobian(q)[:, n:], compute_uv=False).min()
    score[distance < 0.7 * distance.max()] = -np.inf
    if not np.isfinite(score.max()) or score.max() <= 0.0:
        raise CellError(
            f"no posture of the mini {mini} is away from its singularities; give "
            "every joint's angle with --q0 (macro then mini)"
        )
    return np.round(candidates[int(np.argmax(score))], 4)


def choose_posture(model, mini: str, reach: float) -> Posture:
    """The cell's q0 by the posture rule (see the module's rules).

    Raises:
        CellError: no candidate meets the rule's bounds (then give --q0).
    """
    n = model.n_macro
    q_mini = choose_mini_posture(model, mini)
    lower, upper = _ranges(model, np.arange(n))
    rng = np.random.default_rng(POSTURE_SEED)
    best, best_score = None, -np.inf
    q = np.zeros(model.nq)
    q[n:] = q_mini
    for _ in range(POSTURE_CANDIDATES):
        q[:n] = rng.uniform(lower, upper)
        scores = posture_scores(model, q, reach)
        if (
            scores["tip_distance"] < 0.25
            or scores["tip_height"] < 0.05
            or scores["flange_height"] < 0.05
        ):
            continue
        if scores["manipulability"] > best_score:
            best, best_score = q.copy(), scores["manipulability"]
    if best is None:
        raise CellError(
            f"no posture of {POSTURE_CANDIDATES} candidates keeps the tip a quarter "
            "of the macro's reach from its base axis and above its root link; "
            "give one with --q0"
        )
    return _posture(model, np.round(best, 4), reach, searched=True)


def _posture(model, q: np.ndarray, reach: float, searched: bool) -> Posture:
    """A posture and its scores (:func:`posture_scores`) at ``q``."""
    scores = posture_scores(model, q, reach)
    return Posture(
        q,
        scores["manipulability"],
        scores["mini_sigma_min"],
        scores["tip_distance"],
        scores["tip_height"],
        searched,
    )


def given_posture(model, mini: str, q0: Sequence[float], reach: float) -> Posture:
    """``--q0`` as a posture: the macro's angles (the mini's by the rule) or all.

    Raises:
        InvalidParameter: a wrong count, or an angle outside its joint's
            limits (named).
    """
    values = np.asarray(q0, dtype=float)
    n = model.n_macro
    if values.size == n:
        values = np.concatenate([values, choose_mini_posture(model, mini)])
    elif values.size != model.nq:
        raise InvalidParameter(
            "--q0",
            list(q0),
            f"give the {n} macro angles, or all {model.nq} (macro then mini) [rad]",
        )
    for name, value, low, high in zip(
        model.joint_names, values, model.lower_limits, model.upper_limits, strict=True
    ):
        if not low - 1e-12 <= value <= high + 1e-12:
            raise InvalidParameter(
                "--q0", list(q0), f"{name} = {value:g} is outside [{low:g}, {high:g}]"
            )
    return _posture(model, np.array(values), reach, searched=False)


# -- gains, mobility, amplitude -----------------------------------------------


def macro_gains(
    model, q0: np.ndarray, bandwidth: float, damping: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    r"""The macro's PD gains for a bandwidth and a damping ratio.

    Per macro joint j: :math:`k_p = M_{jj}\omega^2`, :math:`k_d = 2\zeta
    M_{jj}\omega`, :math:`\omega = 2\pi f`, with :math:`M_{jj}` the composed
    cell's (the macro with the mini) mass matrix diagonal at ``q0``; each
    gain rounded to 6 significant digits (as written).

    One guard, for the loop sampled every :data:`DT_S`: a joint whose
    effective inertia :math:`m_j = 1/(M^{-1})_{jj}` (the full cell's, the
    mini's joints free) is much smaller than :math:`M_{jj}` (a light last
    wrist link coaxial with the mini's yaw) would have its velocity feedback
    overshoot within one step, unstable once :math:`k_d\Delta t/m_j`
    passes 2. Its damping is capped at :math:`k_d \le
    0.5\,m_j/\Delta t` (:data:`SAMPLED_DAMPING`); its stiffness is kept
    (a softer joint lets the mini's reaction torques spin the light link:
    the xArm7's and the SO-101's last joints diverge then).

    Returns:
        ``(kp [N m/rad], kd [N m s/rad], M_jj [kg m^2], m_j [kg m^2])``.
    """
    n = model.n_macro
    mass = model.mass_matrix(q0)
    inertia = np.diag(mass)[:n].copy()
    effective = 1.0 / np.diag(np.linalg.inv(mass))[:n]
    omega = 2.0 * math.pi * bandwidth
    kp = inertia * omega**2
    kd = np.minimum(2.0 * damping * inertia * omega, SAMPLED_DAMPING * effective / DT_S)
    return (
        np.array([_sig(k) for k in kp]),
        np.array([_sig(k) for k in kd]),
        inertia,
        effective,
    )


def _closed_loop(model, q0, kp, kd, frequency: float) -> np.ndarray:
    """Flange displacement per N m on each macro joint at ``frequency``, (3, n)."""
    n = model.n_macro
    mass = model.mass_matrix(q0)[:n, :n]
    omega = 2.0 * math.pi * frequency
    dynamic = np.diag(kp) + 1j * omega * np.diag(kd) - omega**2 * mass
    return flange_jacobian(model, q0)[:3] @ np.linalg.inv(dynamic)


def _band(cutoff: float) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies [Hz] and weights of the filtered noise's power spectrum."""
    freqs = np.linspace(cutoff / 200.0, 4.0 * cutoff, 200)
    weights = 1.0 / (1.0 + (freqs / cutoff) ** (2 * NOISE_ORDER))
    return freqs, weights / weights.sum()


def flange_response(model, q0, kp, kd, disturbance: str, frequency: float):
    r"""The flange's displacement per N m on each macro joint, (3, n) or (F, 3, n).

    The linearised closed loop :math:`(K_p + i\omega K_d - \omega^2 M)^{-1}`
    (the mini held rigid, its weight's gravity stiffness neglected) mapped
    by the flange's Jacobian; for the noise at each frequency of its band,
    with the band's weights.
    """
    if disturbance == "sine":
        return _closed_loop(model, q0, kp, kd, frequency), None
    freqs, weights = _band(frequency)
    return np.array([_closed_loop(model, q0, kp, kd, f) for f in freqs]), weights


def flange_mobility(model, q0, kp, kd, disturbance: str, frequency: float):
    """Flange displacement amplitude per N m on each macro joint [m/(N m)].

    A sine's amplitude at its frequency; for the noise, the RMS over its
    band (unit RMS torque). See :func:`flange_response`.
    """
    response, weights = flange_response(model, q0, kp, kd, disturbance, frequency)
    if weights is None:
        return np.linalg.norm(response, axis=0)
    power = np.sum(np.abs(response) ** 2, axis=1)  # (F, n)
    return np.sqrt(weights @ power)


def default_joints(model, mobility: np.ndarray) -> tuple[str, ...]:
    """The two macro joints of most flange mobility, in chain order."""
    order = sorted(range(model.n_macro), key=lambda j: (-mobility[j], j))
    return tuple(model.macro_joints[j] for j in sorted(order[:2]))


def _phases(count: int) -> list[float]:
    return [k * math.pi / 2.0 for k in range(count)]


def linear_peak_to_peak(
    model, q0, kp, kd, joints, disturbance: str, frequency: float
) -> float:
    """The flange's peak-to-peak motion per N m, from the linearised loop [m/(N m)].

    A sine: twice the largest axis amplitude of the phased sum. Noise: five
    times the largest axis RMS (a first guess; the rule measures).
    """
    index = [model.macro_joints.index(j) for j in joints]
    response, weights = flange_response(model, q0, kp, kd, disturbance, frequency)
    if weights is None:
        phasor = np.exp(1j * np.array(_phases(len(index))))
        return float(2.0 * np.abs(response[:, index] @ phasor).max())
    power = np.sum(np.abs(response[:, :, index]) ** 2, axis=2)  # (F, 3)
    return float(5.0 * np.sqrt(weights @ power).max())


# -- the design ---------------------------------------------------------------


def design_cell(request: CellRequest, out: str | Path = "cell.toml") -> CellDesign:
    """Every number of the cell and its scenario TOML (see the module's rules).

    Args:
        request: what is asked for.
        out: where the file will be written (its name is the scenario's;
            relative URDF paths are written relative to its directory).

    Raises:
        MmnnError: a refusal naming the option (see :class:`CellRequest`,
            :func:`check_serial_macro`, :func:`given_posture`), or a cell
            whose sizing run diverged (:class:`CellError`).
    """
    from ..model.compose import assemble

    out = Path(out)
    interface = INTERFACES[request.interface]
    structure = check_serial_macro(request.macro, request.attach)
    try:
        mini_path = resolve_urdf(request.mini)
    except ModelLoadError as err:
        raise InvalidParameter("--mini", request.mini, err.reason) from err
    model = assemble(request.macro, request.mini, request.attach, task="xyz")
    reach = structure.reach
    if not reach > 0.0:  # one joint at the root: the flange's distance instead
        reach = float(np.linalg.norm(model.flange_position(np.zeros(model.nq))))
        reach = reach if reach > 0.0 else 1.0
    if request.q0 is None:
        posture = choose_posture(model, request.mini, reach)
    else:
        posture = given_posture(model, request.mini, request.q0, reach)
    q0 = posture.q
    kp, kd, inertia, effective = macro_gains(
        model, q0, request.bandwidth, request.damping
    )
    frequency = request.frequency_hz
    mobility_all = flange_mobility(model, q0, kp, kd, request.disturbance, frequency)
    if request.joints is None:
        joints = default_joints(model, mobility_all)
    else:
        unknown = [j for j in request.joints if j not in model.macro_joints]
        if unknown:
            raise InvalidParameter(
                "--joints",
                list(request.joints),
                f"{unknown} not macro joints; the macro joints are "
                f"{', '.join(model.macro_joints)}",
            )
        joints = tuple(request.joints)
    mobility = np.array([mobility_all[model.macro_joints.index(j)] for j in joints])
    design = CellDesign(
        request=request,
        name=_name(out),
        structure=structure,
        interface=interface,
        posture=posture,
        inertia=inertia,
        effective=effective,
        kp=kp,
        kd=kd,
        joints=joints,
        mobility=mobility,
        amplitude=0.0,
        amplitude_rule="given" if request.amplitude is not None else "sized",
        flange_peak_to_peak_m=None,
        sizing_runs=0,
    )
    paths = {"macro": _written_path(request.macro, out), "mini": request.mini}
    if not _shipped(mini_path):
        paths["mini"] = _written_path(request.mini, out)
    if request.amplitude is not None:
        design.amplitude = float(request.amplitude)
    else:
        per_nm = linear_peak_to_peak(
            model, q0, kp, kd, joints, request.disturbance, frequency
        )
        guess = _sig(TARGET_FLANGE_M / per_nm, 4)
        design.amplitude, design.flange_peak_to_peak_m, design.sizing_runs = (
            size_amplitude(design, model, paths, guess)
        )
    design.text = cell_toml(design, model, paths, out)
    return design


def size_amplitude(design: CellDesign, model, paths: dict, guess: float):
    """The amplitude rule: runs with no decoupler, scaled to the target.

    From ``guess``, each run's amplitude is scaled by target / measured
    until the flange's motion is within 10 % of :data:`TARGET_FLANGE_M`. A
    run that diverges halves the step towards it (the cell is not linear
    there); the result is the last amplitude that ran, and its motion must
    lie in :data:`FLANGE_BAND_M`.

    Returns:
        ``(amplitude [N m], flange peak to peak at it [m], runs)``.

    Raises:
        CellError: no amplitude in the band ran without diverging, or the
            flange does not move.
    """
    from .runner import compute_run

    request = design.request
    amplitude, good, bad, runs, last = guess, None, None, 0, None
    while runs < SIZING_RUNS:
        runs += 1
        design.amplitude = amplitude
        scenario = _scenario_of(cell_toml(design, model, paths, Path("sizing.toml")))
        scenario = replace(scenario, decoupler=scenario.decoupler.with_type("none"))
        try:
            result = compute_run(
                _sizing_window(scenario, request), baseline=False, model=model
            )
        except SimulationDiverged as err:
            bad, last = amplitude, err
            amplitude = _sig(0.5 * (amplitude + good[0]) if good else amplitude / 2, 4)
            continue
        measured = float(result.metrics.flange_peak_to_peak_m)
        if not (math.isfinite(measured) and measured > 0.0):
            raise CellError(
                f"the flange does not move under {amplitude:.4g} N m on "
                f"{', '.join(design.joints)}; choose other --joints"
            )
        good = (amplitude, measured)
        if abs(measured / TARGET_FLANGE_M - 1.0) <= 0.1:
            break
        amplitude = _sig(amplitude * TARGET_FLANGE_M / measured, 4)
        if bad is not None and amplitude >= bad:
            amplitude = _sig(0.5 * (good[0] + bad), 4)
    low, high = FLANGE_BAND_M
    if good is None or not low <= good[1] <= high:
        where = ""
        if bad is not None:
            where = f" (diverged at {bad:.4g} N m, t = {last.t:.3g} s)"
        moved = f"; it ran at {good[0]:.4g} N m: {good[1] * 1e3:.3g} mm" if good else ""
        raise CellError(
            f"the amplitude rule found no torque on {', '.join(design.joints)} that "
            f"moves the flange {low * 1e3:g}-{high * 1e3:g} mm peak to peak with no "
            f"decoupler in {runs} runs{where}{moved}: the macro's "
            f"[macro_controller] PD (--bandwidth {request.bandwidth:g}, --damping "
            f"{request.damping:g}) does not hold this cell so shaken; give "
            "--amplitude, other --joints or another --q0"
        )
    return good[0], good[1], runs


def _sizing_window(scenario, request: CellRequest):
    """A sine's sizing run: 1 s to settle, then two periods measured."""
    if request.disturbance != "sine":
        return scenario
    period = 1.0 / request.frequency_hz
    stop = round((1.0 + 2.0 * period) / DT_S) * DT_S
    start = round(1.0 / DT_S) * DT_S
    return scenario.replace(duration=stop, metrics_window=(start, stop))


def _scenario_of(text: str):
    """The scenario a TOML text holds, checked as ``load_scenario`` does."""
    from ..config import tomllib
    from .scenario import scenario_from_table

    return scenario_from_table(tomllib.loads(text), "mmnn cell")


# -- the file -----------------------------------------------------------------


def _shipped(urdf: str | Path) -> bool:
    """Whether a URDF is one shipped in mmnn's ``urdf/``."""
    return resolve_urdf(urdf).resolve().parent == urdf_dir().resolve()


def _name(out: Path) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", out.stem) or "cell"


def _written_path(given: str, out: Path) -> str:
    """A URDF path as the file refers to it: relative to it when it can be."""
    text = str(given)
    if not (text.endswith(".urdf") or Path(text).is_file()):
        return text  # a library name
    path = Path(text).expanduser()
    if not path.is_file():
        return text  # a shipped name
    path = path.resolve()
    try:
        return os.path.relpath(path, out.resolve().parent)
    except ValueError:  # another drive
        return str(path)


def _sig(value: float, digits: int = 6) -> float:
    return float(f"{value:.{digits}g}")


def _value(value) -> str:
    """One TOML value."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    raise TypeError(f"no TOML form for {value!r}")


def _multiline(text: str) -> str:
    """A TOML multi-line basic string, wrapped (line-ending backslashes)."""
    escaped = text.replace("\\", "\\\\").replace('"', '\\"')
    lines = textwrap.wrap(escaped, 78, break_long_words=False, break_on_hyphens=False)
    return '"""' + " \\\n".join(lines) + '"""'


def _comment(text: str) -> list[str]:
    return ["# " + line for line in textwrap.wrap(text, 86)]


def cell_toml(design: CellDesign, model, paths: dict, out: Path) -> str:
    """The scenario TOML of a design (comments say where each number comes from)."""
    r = design.request
    preset = design.interface
    command = r.command_line(out)
    f = r.frequency_hz
    joints = ", ".join(design.joints)
    if r.disturbance == "sine":
        shaking = (
            f"a {f:g} Hz sine of {design.amplitude:.4g} N m on {joints} (phases "
            f"k x 90 deg)"
        )
    else:
        shaking = (
            f"independent filtered noise ({NOISE_ORDER}nd-order Butterworth, "
            f"{f:g} Hz) of {design.amplitude:.4g} N m RMS on {joints}"
        )
    if design.flange_peak_to_peak_m is not None:
        moves = (
            f", sized so that the flange moves "
            f"{design.flange_peak_to_peak_m * 1e3:.3g} mm peak to peak with no "
            f"decoupler (target {TARGET_FLANGE_M * 1e3:g} mm)"
        )
    else:
        moves = " (amplitude given)"
    sensing = (
        "every sensor ideal (exact, every step)"
        if preset.exact
        else (
            f"the macro's joints through {preset.label} ({preset.rate_hz:g} Hz, "
            f"{preset.latency_s * 1e3:g} ms, velocity reported), the mini's "
            "encoders 2^20 counts/rev at 1 kHz, the end-point 10 um, 2 ms, 1 kHz"
        )
    )
    description = (
        f"Generated by `{command}` (mmnn {__version__}). {r.macro} with the mini "
        f"{Path(r.mini).name} at {r.attach}, gravity on; the macro's PD with "
        f"gravity from its own links for {r.bandwidth:g} Hz and damping "
        f"{r.damping:g} on the cell's inertia at q0; {sensing}. Disturbance: "
        f"{shaking}{moves}. The mini holds its tip at its initial position. "
        "Decoupler: mmnn's default, untuned."
    )
    duration = float(r.duration)
    start = round(duration / 2.0 / DT_S) * DT_S
    q0 = design.posture.q
    lines = [
        f"# Generated by mmnn {__version__}:",
        f"#   {command}",
        *_comment(
            "Every number below follows a rule of mmnn.experiments.cell "
            "(docs/bring-your-own-macro.md); the comments give each one's source."
        ),
        f"name = {_value(design.name)}",
        f"description = {_multiline(description)}",
        f"duration = {_value(duration)}          # [s]",
        f"dt = {_value(DT_S)}               # [s]",
        'integrator = "rk4"',
        f"seed = {_value(r.seed)}",
        f"metrics_window = {_value([start, duration])}",
        "",
        "[model]",
        f"macro = {_value(paths['macro'])}",
        f"mini = {_value(paths['mini'])}",
        f"attach_frame = {_value(r.attach)}",
        'task = "xyz"                       # world-frame tip position',
    ]
    if design.structure.continuous:
        lines += _comment(
            f"continuous joints {list(design.structure.continuous)} are composed as "
            "revolute (one angle each, same dynamics)"
        )
    if design.structure.tool:
        lines += _comment(
            f"locked below the attach frame: {list(design.structure.tool)}"
        )
    p = design.posture
    rule = (
        "searched (seed 0): the largest flange manipulability with the tip "
        "away from the base"
        if p.searched
        else "given (--q0)"
    )
    lines += [
        "",
        "[initial]",
        *_comment(f"{', '.join(model.joint_names)}"),
        *_comment(
            f"posture {rule}; manipulability {p.manipulability:.3g}, mini "
            f"sigma_min {p.mini_sigma_min:.3g} m/rad, tip {p.tip_distance:.2f} "
            f"reach from the base axis, {p.tip_height:.2f} reach above the root"
        ),
        f"q = {_value(q0)}",
        "",
        "[macro_controller]",
        *_comment(
            f"kp = M_jj (2 pi f)^2, kd = 2 zeta M_jj (2 pi f): f = {r.bandwidth:g} Hz, "
            f"zeta = {r.damping:g} on the composed cell's diagonal inertia at q0, "
            f"M_jj [kg m^2] = {_value([_sig(m, 4) for m in design.inertia])}"
        ),
        *_capped_comment(design, model),
        'type = "pd_gravity"',
        f"kp = {_value(design.kp)}   # [N m/rad]",
        f"kd = {_value(design.kd)}   # [N m s/rad]",
        "",
    ]
    lines += _sensor_lines(preset)
    mini_kp, mini_kd, mini_lam = MINI_LAW
    lines += [
        "",
        "[mini_controller]      # as every shipped scenario",
        f"kp = {_value(mini_kp)}             # [1/s^2], x, y, z",
        f"kd = {_value(mini_kd)}              # [1/s]",
        f"lam = {_value(mini_lam)}             # [1/s]",
        "",
        "[decoupler]",
        'type = "prediction_error"   # mmnn\'s default, no per-arm table',
        "",
        "[[disturbance]]",
    ]
    which = (
        "the two macro joints that move the flange most per N m"
        if r.joints is None
        else "given (--joints)"
    )
    mobility = ", ".join(f"{m * 1e3:.3g}" for m in design.mobility)
    lines += _comment(
        f"joints: {which} (flange {mobility} mm per N m, linearised closed loop)"
    )
    amplitude = [design.amplitude] * len(design.joints)
    if r.disturbance == "sine":
        lines += [
            'type = "sinusoid"',
            f"joints = {_value(list(design.joints))}",
            f"amplitude = {_value(amplitude)}   # [N m]",
            f"frequency = {_value(float(f))}            # [Hz]",
            f"phase = {_value(_phases(len(design.joints)))}",
        ]
    else:
        lines += [
            'type = "filtered_noise"',
            f"joints = {_value(list(design.joints))}",
            f"rms = {_value(amplitude)}   # [N m]",
            f"cutoff = {_value(float(f))}               # [Hz]",
            f"order = {NOISE_ORDER}",
            f"sample_rate = {_value(NOISE_RATE_HZ)}       # [Hz]",
        ]
    notes = {
        "generated_by": command,
        "mmnn_version": __version__,
        "macro_gains": f"kp = M_jj (2 pi {r.bandwidth:g} Hz)^2, kd = 2 "
        f"{r.damping:g} M_jj (2 pi {r.bandwidth:g} Hz), M_jj of the composed "
        "cell at q0",
        "interface": f"{preset.name}: {preset.label}",
        "posture": rule,
        "amplitude_rule": (
            f"sized: {TARGET_FLANGE_M * 1e3:g} mm flange peak to peak with no "
            f"decoupler, {design.sizing_runs} run(s)"
            if design.amplitude_rule == "sized"
            else "given (--amplitude)"
        ),
    }
    if design.flange_peak_to_peak_m is not None:
        notes["flange_peak_to_peak_m"] = _sig(design.flange_peak_to_peak_m, 4)
    lines += ["", "[notes]"]
    lines += [f"{key} = {_value(value)}" for key, value in notes.items()]
    return "\n".join(lines) + "\n"


def _capped_comment(design: CellDesign, model) -> list[str]:
    """The joints whose damping the sampled-loop guard capped, if any."""
    omega = 2.0 * math.pi * design.request.bandwidth
    rule = 2.0 * design.request.damping * design.inertia * omega
    capped = [
        name
        for name, kd, d in zip(model.macro_joints, design.kd, rule, strict=True)
        if kd < _sig(d)
    ]
    if not capped:
        return []
    return _comment(
        f"kd capped at {SAMPLED_DAMPING:g} m/dt (the loop sampled every "
        f"{DT_S * 1e3:g} ms on the effective inertia m = 1/(M^-1)_jj): "
        f"{', '.join(capped)}; m [kg m^2] = "
        f"{_value([_sig(m, 4) for m in design.effective])}"
    )


def _sensor_lines(preset: InterfacePreset) -> list[str]:
    """``[sensor.*]``: the preset's joint path, the mini's encoders, the end-point."""
    if preset.exact:
        return [
            "[sensor.end_point]       # ideal sensors (--interface ideal)",
            "noise_m = 0.0",
            "latency_s = 0.0",
            'velocity = "exact"',
            "",
            "[sensor.macro_joints]",
            "rate_hz = 1000.0",
            "latency_s = 0.0",
            "counts_per_rev = 0",
            'velocity = "exact"',
            "",
            "[sensor.mini_joints]",
            "rate_hz = 1000.0",
            "counts_per_rev = 0",
            'velocity = "exact"',
        ]
    source = preset.sources
    return [
        "[sensor.end_point]       # a realistic end-point sensor, as ur5_rtde",
        "noise_m = 1.0e-5         # [m], white, per axis",
        "latency_s = 0.002",
        "rate_hz = 1000.0",
        'velocity = "low_pass_differentiator"',
        "",
        f"[sensor.macro_joints]   # --interface {preset.name}: {preset.label}",
        *_comment(f"rate_hz: {source['rate_hz']}"),
        f"rate_hz = {_value(preset.rate_hz)}",
        *_comment(f"latency_s: {source['latency_s']}"),
        f"latency_s = {_value(preset.latency_s)}",
        *_comment(f"counts_per_rev: {source['counts_per_rev']}"),
        f"counts_per_rev = {preset.counts_per_rev}",
        *_comment(f"velocity: {source['velocity']}"),
        f"velocity = {_value(preset.velocity)}",
        *_comment(f"velocity_cutoff_hz: {source['velocity_cutoff_hz']}"),
        f"velocity_cutoff_hz = {_value(preset.velocity_cutoff_hz)}",
        "",
        "[sensor.mini_joints]    # the mini's own encoders, as ur5_rtde",
        "rate_hz = 1000.0",
        "counts_per_rev = 1048576",
        'velocity = "differenced"',
        "velocity_cutoff_hz = 200.0",
    ]


def _positive(value, option: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InvalidParameter(option, value, "a finite number > 0") from None
    if isinstance(value, bool) or not (math.isfinite(number) and number > 0.0):
        raise InvalidParameter(option, value, "a finite number > 0")
    return number
