"""The macro joint paths of ``mmnn cell --interface``, each figure with its source."""

from __future__ import annotations

from dataclasses import dataclass, field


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
