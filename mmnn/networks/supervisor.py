r"""Whether the default decoupler's correction helps, watched from the readings.

The coupling the mini feels does not depend on what the mini commands (to
first order: the macro barely notices the mini's torque), so one
measurement tells what every candidate correction would have left. With
:math:`\varepsilon_s` the coupling the applied correction missed, read back
from the measured error through a fast filter :math:`F_s`
(:class:`~.reconstruction.Reconstruction`), the coupling itself is

.. math:: c = \varepsilon_s + F_s[NN_{applied}](t - L),

and a candidate :math:`NN_x` would have left :math:`c - F_s[NN_x](t - L)`.
The candidates are the learned correction, the mini model's prediction
alone (the least squares' starting point) and none (:math:`NN = 0`, which
leaves :math:`c`). What counts is what each would do to the end-point, so
what each leaves goes through the mini's error dynamics
:math:`k_p/(s^2 + k_d s + k_p)` per axis (unit gain at rest): for none that
is the error the mini's own model predicts without correction, from the
measured one. The supervisor keeps running mean squares of those, over a
short window (safety) and a longer one (selection), and
applies one of them:

- **none first**: nothing is applied until ``safety_warm_up``, when the
  tests below can first judge (a loop through a light macro joint can
  diverge sooner);
- **back off at once** when the applied candidate leaves more than
  ``fast_factor`` times what none would (over the short window, from
  ``warm_up`` on: before, both are the sensors' noise at the start of the
  shaking): it makes the end-point worse than doing nothing; or when it is
  more than ``effort_factor`` times the coupling itself (a correction running away:
  both corrections then wait ``recover_max``); or when the coupling's mean
  square grows past ``growth_factor`` times its mean with no correction
  applied (the correction drives the macro, which the counterfactual above
  cannot see: it then waits ``recover_max``);
- **a safer setting first**: the first time a correction drives the macro
  (oversized, or the coupling growing), a decoupler that has a safer
  setting (``safe_setting``: the default's smoother acceleration estimate)
  switches to it and restarts its learning, and both corrections are
  retried after ``recover`` instead of ``recover_max``; a correction that
  drives the macro again waits as above;
- **step back** (to the model's prediction, or to none) when the applied
  candidate has left ``back_ratio`` times the other's (over the longer
  window) for ``hold`` seconds;
- **step forward** (the learned correction is the one meant to run) when
  the other has left at most ``forward_ratio`` times the applied one's for
  ``recover`` seconds: the estimates carry the sensor's noise, so a
  correction that is no worse is taken back. Each back-off doubles the
  wait before that candidate is trusted again (up to ``recover_max``).

The learning goes on whatever is applied: its regression does not depend
on the applied correction. Every switch is recorded with its time and its
reason (:meth:`Supervisor.report`).
"""

from __future__ import annotations

import math

import numpy as np
import scipy  # scipy.signal loads on first use (tests/test_public_api.py)

from .._jit import kernel
from .._validation import below_nyquist, positive, positive_vector
from ..estimators._signals import History
from ..filters import StreamingFilter, batch_biquad_into, batch_biquad_step
from ..stacking import Stacked
from .reconstruction import low_pass

#: The candidates, by index: what each applies.
CANDIDATES = ("learned", "model", "none")


class Supervisor(Stacked):
    """Chooses which correction to apply, from what each would have left.

    Args:
        kp: the mini's task stiffness per axis [1/s^2].
        kd: its damping per axis [1/s].
        dt: control period [s].
        cutoff: the fast reconstruction's cut-off [Hz].
        fast_window: the safety window [s].
        window: the selection window [s].
        fast_factor: the back-off threshold (a ratio of mean squares).
        back_ratio: a step back is taken when the applied candidate leaves
            this many times the mean square of the other.
        forward_ratio: a step forward is taken when the other leaves at most
            this many times the applied one's.
        hold: how long it must have left less for a step back [s].
        recover: the same for a step forward [s].
        recover_max: the longest wait after repeated back-offs [s].
        warm_up: no selection, and no back-off for leaving more than none,
            before [s] (the estimates settle).
        safety_warm_up: no back-off for driving the macro before, and none
            applied until then [s].
        effort_factor: a correction larger than this many times the
            coupling's RMS (over the safety window) is backed off at once.
        growth_factor: a correction under which the coupling's mean square
            over the safety window grows past this many times its mean with
            no correction (over ``growth_window``, since the last back-off;
            since the start before any) is backed off at once to none:
            the correction drives the macro (a loop through a light macro
            joint), the case the other tests cannot see.
        growth_window: the reference's window [s].
        growth_settle: how long after a back-off to none the reference
            waits before it starts (the macro settles) [s].
        safe_setting: what the decoupler switches to the first time a
            correction drives the macro (a description, for the record), or
            None when it has no safer setting.

    Attributes:
        switched: the environments that switched to the safe setting this
            tick (indices; the decoupler applies the switch).
    """

    shared = ("task_dim", "dt")
    env_fields = (
        "_mode",
        "_powers",
        "_raw",
        "_better",
        "_wait",
        "_time",
        "_safe",
        "actions",
    )
    parts = ("_filter", "_delayed", "_error")

    def __init__(
        self,
        kp,
        kd,
        dt: float,
        cutoff: float = 30.0,
        fast_window: float = 0.05,
        window: float = 0.5,
        fast_factor: float = 4.0,
        back_ratio: float = 2.0,
        forward_ratio: float = 1.05,
        hold: float = 0.2,
        recover: float = 1.0,
        recover_max: float = 30.0,
        warm_up: float = 0.5,
        safety_warm_up: float = 0.05,
        effort_factor: float = 10.0,
        growth_factor: float = 16.0,
        growth_window: float = 1.0,
        growth_settle: float = 0.2,
        safe_setting: str | None = None,
    ):
        m = np.size(kp)
        kp_, kd_ = positive_vector(kp, m, "kp"), positive_vector(kd, m, "kd")
        self.task_dim, self.dt = m, positive(dt, "dt")
        #: the fast reconstruction's cut-off [Hz] (the decoupler's
        #: :class:`~.reconstruction.Reconstruction` carries it)
        self.cutoff = below_nyquist(positive(cutoff, "cutoff"), dt, "cutoff")
        self._filter = StreamingFilter(*low_pass(cutoff, dt), 3 * m)
        self._delayed = History(3 * m)
        # what a residual coupling does to the end-point: the mini's error
        # dynamics kp / (s^2 + kd s + kp) per axis (unit gain at rest)
        sections = [
            scipy.signal.bilinear([kp_[k]], [1.0, kd_[k], kp_[k]], fs=1.0 / dt)
            for k in range(m)
        ]
        self._error = StreamingFilter(
            [b for b, _ in sections] * 3, [a for _, a in sections] * 3, 3 * m
        )
        self._settings = np.array(
            [
                math.exp(-dt / positive(fast_window, "fast_window")),
                math.exp(-dt / positive(window, "window")),
                positive(fast_factor, "fast_factor"),
                positive(back_ratio, "back_ratio"),
                positive(hold, "hold"),
                positive(recover, "recover"),
                positive(recover_max, "recover_max"),
                positive(warm_up, "warm_up"),
                positive(forward_ratio, "forward_ratio"),
                positive(safety_warm_up, "safety_warm_up"),
                positive(effort_factor, "effort_factor"),
                positive(growth_factor, "growth_factor"),
                math.exp(-dt / positive(growth_window, "growth_window")),
                round(positive(growth_settle, "growth_settle") / dt),
            ]
        )
        self.n_env = 1
        self._mode = np.zeros(1, dtype=np.int64)
        self._powers = np.zeros((1, 2, 3))
        self._raw = np.zeros((1, 6))
        self._better = np.zeros((1, 3))
        self._wait = np.zeros((1, 3))
        self._time = np.zeros((1, 3))
        self.safe_setting = safe_setting
        # 0: the safe setting is still to come, 2: switch now, 3: switched, the
        # macro settling, 1: in use (or none to switch to)
        self._safe = np.zeros(1, dtype=np.int64)
        self.actions: list[list[dict]] = [[]]
        self._allocate()
        self.reset()

    def _allocate(self) -> None:
        n, m = self.n_env, self.task_dim
        self._candidates = np.zeros((n, 3, m))
        self._left = np.empty((n, 3, m))
        self._coupling = np.zeros((n, m))
        self._events = np.zeros(n, dtype=np.int64)
        self.applied = np.zeros((n, m))
        self.switched = np.zeros(0, dtype=np.int64)
        # what supervise() reads and writes besides this tick's inputs
        self._arrays = (
            *self._error.step_arrays,
            self._error.out,
            self._left,
            self._coupling,
            self._raw,
            self._powers,
            self._mode,
            self._better,
            self._wait,
            self._time,
            self._settings,
            self._candidates,
            self.applied,
            self._events,
            self._safe,
            *self._filter.step_arrays,
            self._filter.out,
        )

    def reset(self) -> None:
        """Start applying the learned correction; forget the estimates and actions."""
        self._filter.reset()
        self._delayed.reset()
        self._error.reset()
        self._mode[:] = 0
        self._powers[:] = 0.0
        self._raw[:] = 0.0
        self._better[:] = 0.0
        self._wait[:] = self._settings[5]
        self._time[:] = 0.0
        self._safe[:] = 0 if self.safe_setting is not None else 1
        self.actions = [[] for _ in range(self.n_env)]

    @property
    def mode(self) -> np.ndarray:
        """What each environment applies now: an index of :data:`CANDIDATES`, (N,)."""
        return self._mode

    def choose(
        self,
        t: float,
        latency: int,
        learned: np.ndarray,
        model: np.ndarray,
        missed: np.ndarray,
    ) -> np.ndarray:
        """The correction to apply this tick, (N, m) [m/s^2]; records any switch.

        Args:
            t: the controller's clock [s].
            latency: the end-point sensor's latency [control steps].
            learned: the learned correction, (N, m).
            model: the mini model's prediction alone, (N, m).
            missed: what the applied correction missed, read back through
                the fast filter at :attr:`cutoff`, (N, m) [m/s^2]
                (:class:`~.reconstruction.Reconstruction`).
        """
        delayed = self._delayed
        delayed.ensure(latency + 1)
        past = delayed.slot(min(delayed.count, latency + 1))
        ready = delayed.count > latency
        # the three (the applied one third) filtered and delayed together
        slot = delayed.advance()
        switches = supervise(
            missed,
            delayed.ring,
            past,
            learned,
            model,
            *self._arrays,
            t,
            self.dt,
            ready,
            slot,
        )
        if self.switched.size:
            self.switched = self.switched[:0]
        if switches:
            self._record(t)
        return self.applied

    def _record(self, t: float) -> None:
        for e in np.flatnonzero(self._events):
            event = int(self._events[e])
            new, old = int(self._mode[e]), (event - 1) % 3
            if event > 9:  # backed off: a correction far larger than the coupling
                effort = np.sqrt(np.sum(self._candidates[e, old] ** 2))
                rms = np.sqrt(max(self._raw[e, 0], self._raw[e, 1]))
                reason = (
                    f"{CANDIDATES[old]} was {effort:.3g} m/s^2, more than "
                    f"{self._settings[10]:g} times the coupling's RMS {rms:.3g} "
                    "m/s^2 (the correction drives the macro)"
                )
            elif event > 6:  # backed off: the coupling grew under the correction
                fast, slow = self._growth(e)
                reason = (
                    f"the coupling grew under {CANDIDATES[old]}: its mean square "
                    f"over the safety window {fast:.3g} (m/s^2)^2, "
                    f"{fast / max(slow, 1e-300):.3g} times its mean with no "
                    "correction (the correction drives the macro)"
                )
            else:
                rms = np.sqrt(self._powers[e])  # (windows, candidates) [m/s^2]
                window = 0 if event > 3 else 1
                reason = (
                    f"residual coupling {rms[window, old]:.3g} m/s^2 with "
                    f"{CANDIDATES[old]}, {rms[window, new]:.3g} with "
                    f"{CANDIDATES[new]}, {rms[window, 2]:.3g} with none "
                    f"({'safety' if window == 0 else 'selection'} window)"
                )
            self.actions[e].append(
                {
                    "t": round(float(t), 6),
                    "action": f"{CANDIDATES[old]} -> {CANDIDATES[new]}",
                    "reason": reason,
                }
            )
            if new == 2:  # the reference starts again once the macro settles
                self._raw[e, [2, 4]] = 0.0
            if self._safe[e] == 2:
                self._safe[e] = 3
                self.switched = np.append(self.switched, e)
                self.actions[e].append(
                    {
                        "t": round(float(t), 6),
                        "action": f"safe setting: {self.safe_setting}",
                        "reason": (
                            "the correction drove the macro for the first time; "
                            "the learning restarts, both corrections are "
                            "retried after the usual wait"
                        ),
                    }
                )

    def _growth(self, e: int) -> tuple[float, float]:
        """The growth test's mean squares of the coupling [(m/s^2)^2].

        Over the safety window, and its reference: over the growth window
        with no correction since the last switch to none (once settled), or
        since the start before that.
        """
        fast, reference = growth_means(self._raw[e], self._settings)
        return float(fast), float(reference)

    def report(self, e: int = 0) -> dict:
        """Environment ``e``'s record: its actions and the time without correction.

        ``{"actions": [{"t", "action", "reason"}], "backed_off_s": s,
        "model_only_s": s}``: the time spent applying none, and the mini
        model's prediction alone, after ``safety_warm_up`` (none is applied
        before it by rule, not counted).
        """
        return {
            "actions": list(self.actions[e]),
            "backed_off_s": float(self._time[e, 2]),
            "model_only_s": float(self._time[e, 1]),
        }


@kernel
def growth_means(raw, settings):  # pragma: no cover - compiled
    """The growth test's two mean squares of the coupling, from one row of ``raw``.

    Its mean square over the safety window, and its reference: over the
    growth window with no correction (once settled after the last switch to
    none), else since the start. Each exponential mean is divided by the
    weight of the ticks it has seen (no start-up bias).

    Args:
        raw: (6,) one environment's row of :func:`supervise`'s ``raw``.
        settings: the :class:`Supervisor`'s settings.
    """
    fast_decay, growth_decay, settle = settings[0], settings[12], settings[13]
    fast = raw[0] / max(1.0 - fast_decay ** raw[3], 1e-300)
    reference = raw[5]
    if raw[4] > settle:
        reference = raw[2] / (1.0 - growth_decay ** (raw[4] - settle))
    return fast, reference


@kernel
def supervise(
    missed,
    ring,
    past_slot,
    learned,
    model,
    error_coefficients,
    error_s1,
    error_s2,
    error_out,
    left,
    coupling,
    raw,
    powers,
    mode,
    better,
    wait,
    time,
    settings,
    candidates,
    applied,
    events,
    safe,
    delay_coefficients,
    delay_s1,
    delay_s2,
    delay_out,
    t,
    dt,
    ready,
    slot,
):  # pragma: no cover - compiled
    r"""One tick of the supervisor of the module docstring, per environment.

    Last, this tick's candidates are filtered into the delay line
    (``ring[:, slot]``), once every read of the past is done.

    Args:
        missed: (N, m) what the applied correction missed, through the fast
            reconstruction.
        ring: (N, depth, 3 m) the delay line of the filtered candidates
            (learned, model, applied).
        past_slot: where in it the candidates of ``latency`` ticks ago are.
        learned: (N, m) this tick's learned correction.
        model: (N, m) this tick's prediction of the mini's model alone.
        error_coefficients: the mini's error dynamics as a filter of 3 m
            channels (:class:`~mmnn.filters.StreamingFilter`'s coefficients).
        error_s1: its first state, updated.
        error_s2: its second state, updated.
        error_out: its output buffer.
        left: (N, 3, m) what each candidate would leave, through the mini's
            error dynamics: c minus the candidate's past, written.
        coupling: (N, m) the coupling c itself, for the effort bound,
            written.
        raw: (N, 6) its mean squares over the two windows and over the
            growth window with no correction (after the settling), the ticks
            seen, the ticks with no correction since the last switch to none,
            and its mean square since the start (updated).
        powers: (N, 2, 3) mean squares of what each candidate leaves, over
            the safety and the selection windows (updated).
        mode: (N,) the applied candidate (updated).
        better: (N, 3) how long each has left less than the applied [s].
        wait: (N, 3) how long a step forward must wait [s].
        time: (N, 3) time spent applying each [s].
        settings: the decays, thresholds and times of :class:`Supervisor`.
        candidates: (N, 3, m) this tick's learned, model and the applied
            one, written.
        applied: (N, m) the correction to apply, written.
        events: (N,) 0, or 1 + the old candidate (+3 for a back-off, +6 for
            one because the coupling grew, +9 for an oversized correction),
            written.
        safe: (N,) 0 while the safe setting is still to come; set to 2 when
            a correction drives the macro for the first time, 3 once switched
            (:meth:`Supervisor.choose`), then 1 when the macro has settled
            with no correction: the corrections' mean squares restart from
            none's (what they left before was of the old setting) (updated).
        t: this tick's time [s].
        dt: the tick [s].
        ready: whether the delayed candidates are filled.
        delay_coefficients: F_s as a filter of 3 m channels (the delay
            line's filter).
        delay_s1: its first state, updated.
        delay_s2: its second state, updated.
        delay_out: its output buffer.
        slot: where this tick's filtered candidates go in ``ring``.

    Returns:
        How many environments switched this tick (a nonzero ``events``).
    """
    fast_decay, decay = settings[0], settings[1]
    fast_factor, back_ratio, hold = settings[2], settings[3], settings[4]
    recover_max, warm_up, forward_ratio = settings[6], settings[7], settings[8]
    safety_warm_up, effort_factor = settings[9], settings[10]
    growth_factor, growth_decay = settings[11], settings[12]
    growth_settle = settings[13]
    n, m = left.shape[0], left.shape[2]
    past = ring[:, past_slot]
    for e in range(n):
        for k in range(m):
            candidates[e, 0, k] = learned[e, k]
            candidates[e, 1, k] = model[e, k]
    if ready:  # the coupling, then what each would leave
        for e in range(n):
            for k in range(m):
                c = missed[e, k] + past[e, 2 * m + k]
                coupling[e, k] = c
                left[e, 0, k] = c - past[e, k]
                left[e, 1, k] = c - past[e, m + k]
                left[e, 2, k] = c
        flat = left.reshape((n, 3 * m))
        batch_biquad_step(error_coefficients, error_s1, error_s2, flat, error_out)
        flat[:] = error_out
    for e in range(n):
        events[e] = 0
        current = mode[e]
        if ready:
            square = 0.0
            for k in range(m):
                square += coupling[e, k] * coupling[e, k]
            raw[e, 0] = fast_decay * raw[e, 0] + (1.0 - fast_decay) * square
            raw[e, 1] = decay * raw[e, 1] + (1.0 - decay) * square
            raw[e, 3] += 1.0
            raw[e, 5] += (square - raw[e, 5]) / raw[e, 3]
            if current == 2:  # the coupling left alone: the growth's reference
                raw[e, 4] += 1.0
                if raw[e, 4] > growth_settle:
                    raw[e, 2] *= growth_decay
                    raw[e, 2] += (1.0 - growth_decay) * square
                    if safe[e] == 3:  # settled: the new corrections' past is none's
                        safe[e] = 1
                        for w in range(2):
                            powers[e, w, 0] = powers[e, w, 1] = powers[e, w, 2]
            for x in range(3):
                square = 0.0
                for k in range(m):
                    square += left[e, x, k] * left[e, x, k]
                powers[e, 0, x] *= fast_decay
                powers[e, 0, x] += (1.0 - fast_decay) * square
                powers[e, 1, x] = decay * powers[e, 1, x] + (1.0 - decay) * square
        # differences below a hundredth of the coupling's mean square (over
        # the longer window) are not differences
        floor = 0.01 * powers[e, 1, 2] + 1e-12
        effort = 0.0
        limit = effort_factor * effort_factor * max(raw[e, 0], raw[e, 1])
        if current < 2:
            for k in range(m):
                effort += candidates[e, current, k] * candidates[e, current, k]
        fast_mean, reference = growth_means(raw[e], settings)
        growing = fast_mean > growth_factor * reference + floor
        # a correction far larger than the coupling (the model's prediction
        # too, early on), or under which the coupling grows, drives the macro
        oversized = effort > limit + floor
        driving = oversized or growing
        # worse than none over the safety window: judged from warm_up on (the
        # first tenths of a second compare sensor noise with sensor noise)
        worse = powers[e, 0, current] > fast_factor * (powers[e, 0, 2] + floor)
        harmful = current < 2 and ((worse and t >= warm_up) or driving)
        if not (ready and t >= safety_warm_up):
            pass
        elif harmful:
            best = 2
            if current == 0 and not growing and powers[e, 0, 1] < powers[e, 0, 2]:
                model_effort = 0.0
                for k in range(m):
                    model_effort += candidates[e, 1, k] * candidates[e, 1, k]
                if model_effort <= limit + floor:
                    best = 1
            # the first time a correction drives the macro: the safe setting,
            # then both are retried. After that, one that drives the macro
            # will again: it waits longest; an oversized one, whichever it
            # was, says the model's prediction (the learning's start) is
            # oversized too: both wait longest
            if driving and safe[e] == 0:  # the safe setting, then both again
                safe[e] = 2
                wait[e, 0] = wait[e, 1] = settings[5]
            elif oversized:
                wait[e, 0] = wait[e, 1] = recover_max
            elif growing:
                wait[e, current] = recover_max
            else:
                wait[e, current] = min(2.0 * wait[e, current], recover_max)
            events[e] = 1 + current + (6 if growing else 9 if oversized else 3)
            mode[e] = best
            for x in range(3):
                better[e, x] = 0.0
        elif t >= warm_up:
            chosen = current
            for x in range(3):
                if x > current:  # a step back: the applied one is clearly worse
                    ok = powers[e, 1, current] > back_ratio * (powers[e, 1, x] + floor)
                elif x < current:  # a step forward: the other is no worse
                    ok = (
                        powers[e, 1, x] <= forward_ratio * powers[e, 1, current] + floor
                    )
                else:
                    ok = False
                better[e, x] = better[e, x] + dt if ok else 0.0
            for x in range(3):  # the most preferred ready step forward first
                if x < current and better[e, x] >= wait[e, x]:
                    chosen = x
                    break
            if chosen == current:
                for x in range(current + 1, 3):
                    if better[e, x] >= hold:
                        chosen = x
                        break
            if chosen != current:
                if chosen > current:
                    wait[e, current] = min(2.0 * wait[e, current], recover_max)
                events[e] = 1 + current
                mode[e] = chosen
                for x in range(3):
                    better[e, x] = 0.0
        chosen = mode[e]
        if t < safety_warm_up:  # none until the safety tests can judge
            chosen = 2
        else:
            time[e, chosen] += dt
        for k in range(m):
            applied[e, k] = candidates[e, chosen, k] if chosen < 2 else 0.0
        for k in range(m):
            candidates[e, 2, k] = applied[e, k]
    batch_biquad_into(
        delay_coefficients,
        delay_s1,
        delay_s2,
        candidates.reshape((n, 3 * m)),
        delay_out,
        ring,
        slot,
    )
    switches = 0
    for e in range(n):
        if events[e] != 0:
            switches += 1
    return switches


def describe(record: dict, limit: int = 5) -> list[str]:
    """A supervisor's record (:meth:`Supervisor.report`) as summary lines.

    One line of totals, then the first ``limit`` actions with their time
    and reason; none when it never acted.
    """
    actions = record.get("actions", [])
    if not actions:
        return []
    lines = [
        f"supervisor: acted {len(actions)} time(s); no correction for "
        f"{record.get('backed_off_s', 0.0):.3g} s, the model's prediction alone "
        f"for {record.get('model_only_s', 0.0):.3g} s"
    ]
    for action in actions[:limit]:
        lines.append(
            f"  t = {action['t']:.4g} s: {action['action']} ({action['reason']})"
        )
    if len(actions) > limit:
        lines.append(f"  ... and {len(actions) - limit} more (metrics.json)")
    return lines
