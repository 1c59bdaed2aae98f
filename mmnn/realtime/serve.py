"""A served robot: a scenario's cell played in wall-clock time (``mmnn serve``).

Inside runs what a real cell keeps from its user: the plant, the macro's
own controller and the disturbance, stepped by the one
:class:`~mmnn.simulation.Simulator` of the scenario, its sensor hardware
included (noise, quantisation, rates, latency). The mini's side is a
:class:`~.remote.RemoteMini`: its torques come from a controller in another
process (``mmnn control``), over

- UR's RTDE on ``HOST:30004`` (:mod:`.rtde_server`): the macro's joints, as
  a UR cell serves them (a macro of more than six joints goes in the UDP
  states instead, FCI-like);
- mmnn's UDP protocol on ``HOST:30044`` (:mod:`.udp`): the other samples,
  the commands and their acknowledgements.

Step ``k`` starts at ``start + k dt`` on the wall clock: the robot waits
for it, takes the newest command (the torque applied over step ``k``: a
one-step actuation delay), publishes the step's samples and integrates the
step ahead of the next boundary. How late each step started is its lag
(``plant_lag_us``); a step that begins more than one period late moves the
clock on by its lateness (a clock slip, counted) rather than letting the
steps after it run back to back. ``docs/real-loop.md`` has the protocol and the timing.
"""

from __future__ import annotations

import dataclasses
import logging
import socket
from dataclasses import dataclass, field

import numpy as np

from ..errors import (
    ConnectionTimeout,
    InvalidParameter,
    ProtocolError,
    RealtimeError,
    RtdeError,
    SimulationDiverged,
)
from ..simulation import Simulator
from . import rtde, udp
from .remote import WATCHDOG_STEPS, RemoteMini, RobotLink
from .rtde_server import RtdeServer
from .timing import now_ns, percentiles, tighten_timer_slack, wait_until

log = logging.getLogger(__name__)

#: Wall-clock time between the welcome and the first step [s]: the
#: controller's margin to be waiting for the first state.
LEAD_S = 0.2

#: How long a served robot waits for its controller by default [s].
CONNECT_TIMEOUT_S = 30.0


def check_host(host: str) -> str:
    """An IPv4 address to serve on (any loopback address: 127.x.y.z).

    Raises:
        InvalidParameter: not an IPv4 address.
    """
    try:
        socket.inet_aton(host)
    except (OSError, TypeError) as err:
        raise InvalidParameter(
            "--host", host, "must be an IPv4 address, e.g. 127.0.0.1 or 127.0.0.2"
        ) from err
    if host.count(".") != 3:
        raise InvalidParameter("--host", host, "must be a dotted IPv4 address")
    return host


def served_scenario(scenario):
    """The scenario as the robot's simulator runs it, and the delay it serves.

    The network makes one step of actuation delay (a command answers a
    step's state and is applied over the next step); a scenario asking for
    more keeps the rest inside the simulator.

    Returns:
        ``(scenario, delay)``: the scenario with the simulator's share of
        ``[mini_controller] actuation_delay_steps``, and the total [steps].
    """
    delay = max(scenario.mini_controller.actuation_delay_steps, 1)
    mini = dataclasses.replace(
        scenario.mini_controller, actuation_delay_steps=delay - 1
    )
    return dataclasses.replace(scenario, mini_controller=mini), delay


@dataclass
class ServeResult:
    """What a served run did.

    Attributes:
        experiment: the cell as built (plant, pieces, the nominal model).
        log: the run's log (the steps played), or None if none was.
        diverged: the divergence that stopped it, or None.
        ended: why it stopped: ``"duration"``, ``"interrupted"`` (Ctrl-C
            here), ``"controller: <reason>"``, ``"diverged"``.
        steps: steps played.
        realtime: the loop's figures (``metrics.json``).
        series: per step played, ``plant_lag_us`` and ``plant_step_us``.
    """

    experiment: object
    log: object | None
    diverged: SimulationDiverged | None
    ended: str
    steps: int
    realtime: dict = field(default_factory=dict)
    series: dict = field(default_factory=dict)


class ServedRobot:
    """One served robot (see the module docstring).

    Args:
        scenario: the loaded scenario (its duration is the run's).
        host: the address to serve on.
        port: mmnn's UDP port.
        rtde_port: RTDE's TCP port (30004; another only for tests).
        connect_timeout: how long to wait for the controller [s].
        watchdog_steps: the drives' hold limit [steps].
    """

    def __init__(
        self,
        scenario,
        host: str = "127.0.0.1",
        port: int = udp.PORT,
        rtde_port: int = rtde.PORT,
        connect_timeout: float = CONNECT_TIMEOUT_S,
        watchdog_steps: int = WATCHDOG_STEPS,
    ):
        from ..experiments.build import build_experiment  # the cell: full model

        self.scenario = scenario
        self.host, self.port, self.rtde_port = check_host(host), port, rtde_port
        self.connect_timeout = float(connect_timeout)
        inner, self.delay = served_scenario(scenario)
        self.experiment = build_experiment(inner)
        built = self.experiment.simulator
        plant = built.plant
        self.n_macro, self.task_dim = plant.n_macro, plant.task_dim
        self.n_mini = plant.nv - plant.n_macro
        self.imu = built.sensor.imu is not None
        self.macro_over_udp = self.n_macro > 6
        self.mini = RemoteMini(
            None,
            self.n_macro,
            self.n_mini,
            self.task_dim,
            built.controller.reference,
            self.imu,
            watchdog_steps,
        )
        self.simulator = Simulator(
            plant,
            built.macro_controller,
            self.mini,
            built.dt,
            disturbance=built.disturbances,
            sensor=built.sensor,
            error_bound=built.error_bound,
            actuation_delay=built.actuation_delay,
        )
        self.protocol = udp.Protocol(
            self.n_macro, self.n_mini, self.task_dim, self.imu, self.macro_over_udp
        )
        self.digest = udp.scenario_digest(scenario)
        self.rtde: RtdeServer | None = None
        self.sock: socket.socket | None = None

    @property
    def steps(self) -> int:
        """Steps of the run."""
        return self.simulator.steps_for(self.scenario.duration)

    def warm_up(self, duration: float = 0.05) -> None:
        """Step the cell's pieces once offline (their compiled kernels), untimed.

        The scenario's own simulation runs for ``duration`` [s] on the same
        plant, sensors, macro controller and disturbance; the served run's
        :meth:`~mmnn.simulation.Simulator.start` resets them all.
        """
        experiment = self.experiment
        experiment.simulator.run(experiment.q0, experiment.v0, duration)

    # -- connection ------------------------------------------------------------

    def open(self) -> None:
        """Warm up, then listen: RTDE (unless more than six macro joints), UDP."""
        self.warm_up()
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind((self.host, self.port))
        except OSError as err:
            sock.close()
            raise RealtimeError(
                f"cannot listen on {self.host}:{self.port}/udp "
                f"({err.strerror or err}); is another robot served there?"
            ) from err
        self.sock = sock
        if self.macro_over_udp:
            try:
                rtde.check_joints(self.n_macro)
            except RtdeError as err:
                log.warning("%s", err)
            return
        self.rtde = RtdeServer(self.host, self.rtde_port).start()
        q0 = self.experiment.q0[: self.n_macro]
        self.rtde.update(timestamp=-1.0, actual_q=q0, target_q=q0)

    def close(self) -> None:
        """Close the sockets and the RTDE server."""
        if self.rtde is not None:
            self.rtde.close()
            self.rtde = None
        if self.sock is not None:
            self.sock.close()
            self.sock = None

    def __enter__(self) -> ServedRobot:
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def wait_for_controller(self, pending: list | None = None):
        """The controller's address, once it said hello and reads RTDE.

        A hello of another cell or scenario is refused (``R``) and the
        robot waits on. None when a signal came meanwhile (``pending``).

        Raises:
            ConnectionTimeout: no matching controller within the timeout.
        """
        deadline = now_ns() + int(self.connect_timeout * 1e9)
        sock = self.sock
        peer = None
        while peer is None:
            left = (deadline - now_ns()) * 1e-9
            if pending:
                return None
            if left <= 0:
                raise self._timeout("controller's hello")
            sock.settimeout(min(left, 0.2))
            try:
                data, address = sock.recvfrom(65536)
            except TimeoutError:
                continue
            try:
                kind, _, hello = self.protocol.decode(data)
            except ProtocolError as err:
                log.warning("from %s: %s", address, err)
                continue
            if kind != udp.HELLO:
                continue
            reason = self._refusal(hello)
            if reason:
                log.warning("refused the controller at %s: %s", address, reason)
                sock.sendto(self.protocol.refused(reason), address)
                continue
            peer = address
        if self.rtde is not None:
            left = max((deadline - now_ns()) * 1e-9, 0.0)
            if self.rtde.wait_started(left) is None:
                raise self._timeout("RTDE client streaming")
        return peer

    def _rtde_clients(self) -> list[dict]:
        """Each RTDE client's handshake: its first requests, its output setup."""
        if self.rtde is None:
            return []
        return [
            {
                "requests": "".join(client.requests[:6]),
                "outputs": 0 if client.recipe is None else len(client.recipe.names),
                "frequency_hz": None
                if client.recipe is None
                else client.recipe.frequency,
            }
            for client in self.rtde.clients
        ]

    def _timeout(self, what: str) -> ConnectionTimeout:
        return ConnectionTimeout(
            what,
            self.connect_timeout,
            f"start `mmnn control {self.scenario.name} --robot {self.host}`",
        )

    def _refusal(self, hello) -> str:
        mine = (self.n_macro, self.n_mini, self.task_dim, self.imu)
        theirs = (hello.n_macro, hello.n_mini, hello.task_dim, hello.imu)
        if mine != theirs:
            return (
                f"this cell is (n_macro, n_mini, task_dim, imu) = {mine}, not {theirs}"
            )
        if hello.digest != self.digest:
            return (
                f"the controller runs {hello.scenario!r} with other settings than "
                f"the robot's {self.scenario.name!r}"
            )
        return ""

    # -- the run ---------------------------------------------------------------

    def run(
        self, peer, pending: list | None = None, lockstep: bool = False
    ) -> ServeResult:
        """Play the run against the controller at ``peer``, in wall-clock time.

        Args:
            peer: the controller's address (:meth:`wait_for_controller`).
            pending: signals received (:func:`mmnn.interrupts.deferred`):
                the run stops cleanly at the next step when one is.
            lockstep: no wall clock: each step waits for the command that
                answers the state before it (a check of the link: the run
                is then the simulation with a one-step actuation delay).
        """
        tighten_timer_slack()
        experiment, sim, steps = self.experiment, self.simulator, self.steps
        dt_ns = round(sim.dt * 1e9)
        start_ns = now_ns() + int(LEAD_S * 1e9)
        plant = sim.plant
        link = RobotLink(
            self.sock,
            peer,
            self.protocol,
            sim.dt,
            self.rtde,
            sim.macro_controller.reference,
            lambda: plant.tau_applied[0, : self.n_macro],
            start_ns,
        )
        self.mini.link = link
        meta = {
            "scenario": self.scenario.name,
            "decoupler": self.scenario.decoupler.kind,
            "seed": self.scenario.seed,
            "served": True,
        }
        sim.start(experiment.q0, experiment.v0, self.scenario.duration, meta)
        self.sock.sendto(
            self.protocol.welcome(
                sim.dt,
                steps,
                self.mini.watchdog.hold_steps,
                self.delay,
                now_ns() - start_ns,  # negative: the run starts that much later
                lockstep,
            ),
            peer,
        )
        if self.rtde is not None:
            self.rtde.streaming(False)  # from now on, at the macro path's rate
        lag = np.full(steps, np.nan)
        step_us = np.full(steps, np.nan)
        ended, diverged, k = "duration", None, 0
        slips, slipped_ns = 0, 0
        while k < steps:
            deadline = start_ns + k * dt_ns
            if lockstep:
                if k:
                    link.await_command(k - 1, self.connect_timeout)
            else:
                wait_until(deadline)
            began = now_ns()
            late = began - deadline
            if not lockstep:  # without a clock there is no lag
                lag[k] = late * 1e-3
            if late > dt_ns and not lockstep:  # the clock slips rather than burst
                start_ns += late
                link.start_ns = start_ns
                slips, slipped_ns = slips + 1, slipped_ns + late
            try:
                sim.step()
            except SimulationDiverged as err:
                diverged, ended = err, "diverged"
                k += 1
                break
            step_us[k] = (now_ns() - began) * 1e-3
            k += 1
            if link.ended is not None:
                ended = f"controller: {link.ended}"
                break
            if pending:
                pending.clear()
                ended = "interrupted"
                break
        link.end(ended if ended in udp.END_REASONS else "interrupted", k - 1, ended)
        watchdog = self.mini.watchdog
        realtime = {
            "ended": ended,
            "steps_played": k,
            "steps_planned": steps,
            "actuation_delay_steps": self.delay,
            "watchdog_holds": watchdog.holds,
            "watchdog_zeros": watchdog.zeros,
            "watchdog_hold_limit_steps": watchdog.hold_steps,
            "commands_received": link.received,
            "commands_late": link.late,
            "commands_superseded": link.superseded,
            "datagrams_rejected": link.rejected,
            "plant_lag_us": percentiles(lag[:k]),
            "clock_slips": slips,
            "clock_slipped_ms": slipped_ns * 1e-6,
            "plant_step_us": percentiles(step_us[:k], ("p50", "p99", "max")),
            "macro_interface": "udp" if self.macro_over_udp else "rtde",
            "host": self.host,
            "lockstep": lockstep,
            "rtde_clients": self._rtde_clients(),
        }
        run_log = diverged.log if diverged is not None else sim.log()
        series = {"plant_lag_us": lag[:k], "plant_step_us": step_us[:k]}
        return ServeResult(experiment, run_log, diverged, ended, k, realtime, series)
