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

from pathlib import Path

import numpy as np

from ...errors import CellError, InvalidParameter, ModelLoadError, UnsupportedMacro
from ...resources import resolve_urdf
from .gains import default_joints, flange_mobility, linear_peak_to_peak, macro_gains
from .interfaces import INTERFACES, InterfacePreset
from .posture import Posture, choose_posture, given_posture
from .request import (
    TARGET_FLANGE_M,
    CellDesign,
    CellRequest,
    is_shipped,
    significant,
)
from .scenario_text import cell_toml, scenario_name, written_path
from .sizing import size_amplitude
from .structure import MacroStructure, check_serial_macro

__all__ = [
    "INTERFACES",
    "CellDesign",
    "CellError",
    "CellRequest",
    "InterfacePreset",
    "MacroStructure",
    "Posture",
    "UnsupportedMacro",
    "check_serial_macro",
    "design_cell",
    "macro_gains",
]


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
    from ...model.compose import assemble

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
        name=scenario_name(out),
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
    paths = {"macro": written_path(request.macro, out), "mini": request.mini}
    if not is_shipped(mini_path):
        paths["mini"] = written_path(request.mini, out)
    if request.amplitude is not None:
        design.amplitude = float(request.amplitude)
    else:
        per_nm = linear_peak_to_peak(
            model, q0, kp, kd, joints, request.disturbance, frequency
        )
        guess = significant(TARGET_FLANGE_M / per_nm, 4)
        design.amplitude, design.flange_peak_to_peak_m, design.sizing_runs = (
            size_amplitude(design, model, paths, guess)
        )
    design.text = cell_toml(design, model, paths, out)
    return design
