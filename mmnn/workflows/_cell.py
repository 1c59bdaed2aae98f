"""``mmnn cell``: a complete scenario for a mini on your macro, in one call."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InvalidParameter
from ..outputs import check_output_file, write_text_atomic


@dataclass
class CellOutcome:
    """What :func:`cell` wrote.

    Attributes:
        path: the scenario file.
        name: the scenario's name.
        q0: the initial posture, macro then mini [rad].
        kp: the macro's PD stiffness [N m/rad].
        kd: its damping [N m s/rad].
        joints: the macro joints shaken.
        amplitude: the torque amplitude (a sine's) or RMS (noise) [N m].
        flange_peak_to_peak_m: the flange's motion with no decoupler, as the
            amplitude rule measured it [m] (None when ``amplitude`` was
            given).
        design: every number and the rules' figures
            (:class:`~mmnn.experiments.cell.CellDesign`).
    """

    path: Path
    name: str
    q0: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    joints: tuple[str, ...]
    amplitude: float
    flange_peak_to_peak_m: float | None
    design: object

    def summary_lines(self) -> list[str]:
        """What the command prints: the cell's numbers and how to run it."""
        d = self.design
        r, preset, posture = d.request, d.interface, d.posture
        kind = "sine" if r.disturbance == "sine" else "filtered noise (cut-off)"
        moved = (
            f" -> flange {self.flange_peak_to_peak_m * 1e3:.3g} mm peak to peak with "
            f"no decoupler ({d.sizing_runs} sizing run(s))"
            if self.flange_peak_to_peak_m is not None
            else " (given)"
        )
        rule = "searched" if posture.searched else "given"
        lines = [
            f"wrote {self.path}: {r.macro} at {r.attach} + {Path(r.mini).name}, "
            f"interface {preset.name} ({preset.label})",
            f"  q0 ({rule}) = {_numbers(self.q0, 4)} rad; flange manipulability "
            f"{posture.manipulability:.3g}, mini sigma_min "
            f"{posture.mini_sigma_min:.3g} m/rad",
            f"  macro PD ({r.bandwidth:g} Hz, damping {r.damping:g}): kp = "
            f"{_numbers(self.kp, 4)} N m/rad, kd = {_numbers(self.kd, 4)} N m s/rad",
            f"  disturbance: {kind} {r.frequency_hz:g} Hz, {self.amplitude:.4g} N m "
            f"on {', '.join(self.joints)}{moved}",
        ]
        if d.structure.continuous:
            lines.append(
                f"  continuous joints composed as revolute: "
                f"{', '.join(d.structure.continuous)}"
            )
        lines.append(f"  run it: mmnn run {self.path} --out results/{self.name}")
        return lines


def _numbers(values, digits: int) -> str:
    return "[" + ", ".join(f"{v:.{digits}g}" for v in values) + "]"


def cell(
    macro: str | Path,
    attach: str,
    out: str | Path,
    *,
    interface: str,
    mini: str | Path | None = None,
    disturbance: str | None = None,
    frequency: float | None = None,
    amplitude: float | None = None,
    joints: Sequence[str] | None = None,
    q0: Sequence[float] | None = None,
    seed: int | None = None,
    bandwidth: float | None = None,
    damping: float | None = None,
    duration: float | None = None,
) -> CellOutcome:
    """Write a complete scenario for a mini carried by ``macro`` at ``attach``.

    Every number comes from a rule of :mod:`mmnn.experiments.cell` (see
    ``docs/bring-your-own-macro.md``): the macro's PD gains from the composed
    cell's inertia at q0, the interface's joint path, the realistic
    end-point sensor, a posture away from singularities, a disturbance sized
    to move the flange 10 mm peak to peak (by short runs with no decoupler),
    and mmnn's default decoupler with no per-arm table. The file is written
    atomically (complete or not at all).

    Args:
        macro: an example-robot-data name (``"ur5"``, ``"panda"``,
            ``"kinova"``, ...) or a URDF path.
        attach: the macro link that carries the mini.
        out: the scenario file to write (``.toml``); its stem is the
            scenario's name.
        interface: the macro's real-time interface: ``"fci"`` (Franka,
            1 kHz / 1 ms), ``"rtde-e"`` (UR e-Series, 500 Hz / 2 ms),
            ``"rtde-cb3"`` (UR CB3, 125 Hz / 8 ms) or ``"ideal"``.
        mini: the mini's URDF (a path or a shipped name); by default the
            shipped ``mini_spatial_3dof.urdf``.
        disturbance: ``"sine"`` (default) or ``"random"`` (filtered noise).
        frequency: the sine's frequency or the noise's cut-off [Hz] (1 Hz,
            5 Hz by default).
        amplitude: the torque on each shaken joint (a sine's amplitude, the
            noise's RMS) [N m]; by default sized by the rule.
        joints: the macro joints shaken; by default the two that move the
            flange most per N m.
        q0: the macro's angles, or every joint's (macro then mini) [rad]; by
            default searched.
        seed: the scenario's seed (noise; 1 by default).
        bandwidth: the macro's closed-loop bandwidth [Hz] (8 by default).
        damping: its damping ratio (0.7 by default).
        duration: the run's length [s] (10 by default; metrics over its
            second half).

    Every default is :class:`~mmnn.experiments.cell.CellRequest`'s.

    Returns:
        The file written and the cell's numbers (:class:`CellOutcome`).

    Raises:
        MmnnError: a refusal that names the option (``--macro`` not a serial
            arm, ``--attach`` not a link of it (the links listed), a bad
            number, a bad ``--out``), before anything is written.
    """
    from ..experiments.cell import CellRequest, design_cell

    out = check_output_file(out, "--out")
    if out.suffix != ".toml":
        raise InvalidParameter("--out", str(out), "a scenario file ending in .toml")
    given = {
        "mini": None if mini is None else str(mini),
        "disturbance": disturbance,
        "frequency": frequency,
        "amplitude": amplitude,
        "joints": None if joints is None else tuple(str(j) for j in joints),
        "q0": None if q0 is None else tuple(q0),
        "seed": seed,
        "bandwidth": bandwidth,
        "damping": damping,
        "duration": duration,
    }
    request = CellRequest(
        macro=str(macro),
        attach=str(attach),
        interface=interface,
        **{key: value for key, value in given.items() if value is not None},
    )
    design = design_cell(request, out)
    write_text_atomic(out, design.text)
    return CellOutcome(
        path=out,
        name=design.name,
        q0=design.posture.q,
        kp=design.kp,
        kd=design.kd,
        joints=design.joints,
        amplitude=design.amplitude,
        flange_peak_to_peak_m=design.flange_peak_to_peak_m,
        design=design,
    )
