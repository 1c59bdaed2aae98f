"""The real loop: protocols, watchdog, actuation delay, a served robot and ur_rtde.

RTDE and UDP encodings, the drives' watchdog, the actuation delay, and a
served robot read by ur_rtde with the deployed controller against it.

The socket tests run a served robot in a subprocess (ur_rtde's constructor
holds the GIL: a server in the same process could not answer it) on a
loopback address of its own. They assert the handshake, the data flow and
the metrics' keys, never timing: the machine may be loaded.
"""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from mmnn.errors import (
    InvalidParameter,
    ProtocolError,
    RealtimeError,
    RtdeError,
    ScenarioError,
)
from mmnn.experiments import build_experiment, load_scenario
from mmnn.experiments.scenario import MiniControllerSettings
from mmnn.experiments.sweep import patched
from mmnn.realtime import rtde, udp
from mmnn.realtime.remote import DriveWatchdog
from mmnn.realtime.serve import check_host, served_scenario
from mmnn.signals import Measurement, Readings
from mmnn.simulation import Simulator

# -- RTDE ---------------------------------------------------------------------


def test_rtde_setup_reply_gives_one_type_per_name():
    """Every requested name gets its type, an unknown one NOT_FOUND (recipe 0)."""
    names = ["timestamp", "actual_q", "robot_mode", "joint_mode", "no_such_field"]
    types = [rtde.OUTPUTS.get(n, rtde.NOT_FOUND) for n in names]
    packet = rtde.encode_setup_reply(rtde.SETUP_OUTPUTS, 0, types)
    kind, payload, rest = rtde.decode_packet(packet)
    assert kind == rtde.SETUP_OUTPUTS and rest == b""
    recipe_id, got = rtde.decode_setup_reply(payload)
    assert recipe_id == 0
    assert got == ["DOUBLE", "VECTOR6D", "INT32", "VECTOR6INT32", "NOT_FOUND"]


def test_rtde_recipe_round_trip_pads_vector6d():
    """A data package carries the values in recipe order; a 3-joint q is padded."""
    names = ("timestamp", "actual_q", "robot_mode", "payload_cog")
    recipe = rtde.Recipe(3, names, tuple(rtde.OUTPUTS[n] for n in names), 500.0)
    state = rtde.zero_state()
    state["timestamp"] = (1.25,)
    state["actual_q"] = (0.1, 0.2, 0.3, 0.0, 0.0, 0.0)
    kind, payload, _ = rtde.decode_packet(recipe.pack(state))
    assert kind == rtde.DATA_PACKAGE
    values = recipe.unpack(payload)
    assert values["timestamp"] == (1.25,)
    assert values["actual_q"] == (0.1, 0.2, 0.3, 0.0, 0.0, 0.0)
    assert values["robot_mode"] == (7,)  # ROBOT_MODE_RUNNING
    assert values["payload_cog"] == (0.0, 0.0, 0.0)


def test_rtde_reports_an_e_series_controller():
    """Major version above 3, so that ur_rtde uses 500 Hz."""
    _, payload, _ = rtde.decode_packet(rtde.encode_controller_version())
    assert rtde.decode_controller_version(payload)[0] > 3


def test_rtde_refuses_a_macro_of_seven_joints():
    """VECTOR6D carries six joints: seven are refused, with what to do instead."""
    rtde.check_joints(6)
    with pytest.raises(RtdeError, match=r"7 joints.*UDP"):
        rtde.check_joints(7)


# -- UDP ----------------------------------------------------------------------


def test_udp_state_and_command_round_trip():
    """Only fresh samples travel; each header carries the sender's sequence number."""
    protocol = udp.Protocol(n_macro=1, n_mini=2, task_dim=2)
    readings = Readings(1, 2, 2)
    readings.mini_joints.receive(0.004, q=[0.6, -1.2], v=[0.0, 0.0])
    readings.macro_joints.receive(0.003, q=[0.1], v=[0.2])  # RTDE's, not sent
    first = protocol.state(5, 123, 0.003, readings)
    kind, seq, state = protocol.decode(first)
    assert (kind, seq, state.step, state.clock_ns) == (udp.STATE, 0, 5, 123)
    assert state.macro_t == 0.003
    assert set(state.samples) == {"mini_joints"}
    assert state.samples["mini_joints"] == (0.004, (0.6, -1.2, 0.0, 0.0))
    kind, seq, command = protocol.decode(
        protocol.command(5, [1.0, 2.0], [0.1, 0.2], [0.3, 0.4], 7.0)
    )
    assert (kind, seq) == (udp.COMMAND, 1)
    assert command.step == 5 and command.torque == (1.0, 2.0)
    assert command.condition == 7.0


def test_udp_rejects_foreign_datagrams():
    """Another protocol, another version or a truncated payload is a ProtocolError."""
    protocol = udp.Protocol(1, 2, 2)
    with pytest.raises(ProtocolError, match="not an mmnn datagram"):
        protocol.decode(b"XX\x01S\x00\x00\x00\x00")
    with pytest.raises(ProtocolError, match="version"):
        protocol.decode(b"MM\x09S\x00\x00\x00\x00")
    with pytest.raises(ProtocolError):
        protocol.decode(protocol.command(1, [0, 0], [0, 0], [0, 0], 1.0)[:-3])


def test_scenario_digest_ignores_the_duration():
    """The robot picks how long it plays; the settings must agree."""
    scenario = load_scenario("paper_a_realistic")
    digest = udp.scenario_digest(scenario)
    assert udp.scenario_digest(scenario.with_duration(3.0)) == digest
    other = patched(scenario, {"mini_controller.kp": 100.0})
    assert udp.scenario_digest(other) != digest


# -- the watchdog and the served delay ----------------------------------------


def test_watchdog_holds_then_zeros():
    """Without commands: the last torque for hold_steps steps, then zero; counted."""
    watchdog = DriveWatchdog(2, hold_steps=3)
    watchdog.take([1.0, -2.0])
    for _ in range(3):
        watchdog.missed()
        np.testing.assert_array_equal(watchdog.torque, [1.0, -2.0])
    watchdog.missed()
    watchdog.missed()
    np.testing.assert_array_equal(watchdog.torque, [0.0, 0.0])
    assert (watchdog.holds, watchdog.zeros) == (3, 2)
    watchdog.take([0.5, 0.5])  # a command resets the count
    watchdog.missed()
    assert (watchdog.holds, watchdog.zeros) == (4, 2)


def test_served_delay_is_one_step_from_the_network():
    """The network makes one step; the simulator inside keeps the rest."""
    scenario = load_scenario("paper_a_realistic")
    for asked, inside, total in ((0, 0, 1), (1, 0, 1), (3, 2, 3)):
        s = patched(scenario, {"mini_controller.actuation_delay_steps": asked})
        served, delay = served_scenario(s)
        assert served.mini_controller.actuation_delay_steps == inside
        assert delay == total


def test_check_host_takes_loopback_addresses_only_as_numbers():
    assert check_host("127.0.0.3") == "127.0.0.3"
    with pytest.raises(InvalidParameter, match="IPv4"):
        check_host("localhost")


def test_missing_ur_rtde_is_a_clear_error(monkeypatch):
    """Without the rtde extra, mmnn control says how to install it."""
    from mmnn.realtime.control import rtde_receive_interface

    monkeypatch.setitem(sys.modules, "rtde_receive", None)
    with pytest.raises(RealtimeError, match=r"mmnn\[rtde\]"):
        rtde_receive_interface()


# -- actuation_delay_steps in the simulator -----------------------------------


class _OpenLoop:
    """A mini side whose torque is a fixed function of the tick count."""

    def __init__(self, n_macro, n_mini, task_dim, reference, shift=0):
        self.n_env, self.n_singular, self.weights = 1, 0, None
        self.reference = reference
        self.measurement = Measurement(n_macro, n_mini, task_dim)
        self.correction = np.zeros((1, task_dim))
        self.filtered_error = np.zeros((1, task_dim))
        self.condition = np.ones(1)
        self.n_mini, self.shift = n_mini, shift
        self._torque = np.zeros((1, n_mini))
        self._k = 0

    def command(self, k):
        if k < 0:
            return np.zeros(self.n_mini)
        return 0.05 * np.sin(0.3 * k + np.arange(self.n_mini))  # [N m]

    def reset(self):
        self._k = 0

    def tick(self, t, readings, strict=False):
        self._torque[0] = self.command(self._k - self.shift)
        self._k += 1
        readings.consumed()
        return self._torque

    def singular(self):
        return np.zeros(1, dtype=bool)

    def weight_groups(self):
        return [(0, 1, None)]

    def keep(self, rows):
        pass


def _open_loop_log(delay: int, shift: int):
    experiment = build_experiment(load_scenario("paper_a").with_duration(0.05))
    built = experiment.simulator
    plant = built.plant
    side = _OpenLoop(
        plant.n_macro,
        plant.nv - plant.n_macro,
        plant.task_dim,
        built.controller.reference,
        shift,
    )
    sim = Simulator(
        plant,
        built.macro_controller,
        side,
        built.dt,
        disturbance=built.disturbances,
        sensor=built.sensor,
        error_bound=built.error_bound,
        actuation_delay=delay,
    )
    return sim.run(experiment.q0, experiment.v0, 0.05)


def _policy_of_a_new_thread() -> int:
    """The scheduling policy a thread started now runs under."""
    import threading

    seen = []
    thread = threading.Thread(target=lambda: seen.append(os.sched_getscheduler(0)))
    thread.start()
    thread.join()
    return seen[0]


@pytest.mark.skipif(not hasattr(os, "sched_setscheduler"), reason="Linux only")
def test_realtime_scheduling_is_inherited_by_new_threads_and_restored():
    """Granted: this thread and the threads it starts run SCHED_FIFO, then not."""
    from mmnn.realtime.timing import realtime_scheduling

    before = os.sched_getscheduler(0)
    with realtime_scheduling(7) as record:
        inside, started = os.sched_getscheduler(0), _policy_of_a_new_thread()
        priority = os.sched_getparam(0).sched_priority
    assert os.sched_getscheduler(0) == before
    if record["policy"] == "normal":  # an unprivileged machine: said, not raised
        assert "CAP_SYS_NICE" in record["refused"]
        assert inside == started == before
    else:
        assert record == {"policy": "fifo", "priority": 7}
        assert inside == started == os.SCHED_FIFO
        assert priority == 7


def test_realtime_scheduling_refused_runs_on_and_says_why(monkeypatch):
    """No permission: the normal scheduler, and the record names the refusal."""
    from mmnn.realtime import timing

    def refuse(*args):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse, raising=False)
    with timing.realtime_scheduling(50) as record:
        pass
    assert record["policy"] == "normal" and record["asked"] == 50
    assert record["refused"].startswith("Operation not permitted")
    with timing.realtime_scheduling(0) as record:
        pass
    assert record == {"policy": "normal", "asked": 0}


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="Linux only")
def test_realtime_scheduling_pins_the_loop_and_its_threads_then_unpins():
    import threading

    from mmnn.realtime.timing import realtime_scheduling

    before = os.sched_getaffinity(0)
    cpu = max(before)
    seen = []
    with realtime_scheduling(0, cpu) as record:
        inside = os.sched_getaffinity(0)
        thread = threading.Thread(target=lambda: seen.append(os.sched_getaffinity(0)))
        thread.start()
        thread.join()
    assert record == {"policy": "normal", "asked": 0, "cpu": cpu}
    assert inside == seen[0] == {cpu}
    assert os.sched_getaffinity(0) == before


@pytest.mark.parametrize("bad", [-1, 4096, 1.0, True])
def test_realtime_scheduling_refuses_a_processor_it_may_not_use(bad):
    from mmnn import workflows
    from mmnn.errors import InvalidParameter

    with pytest.raises(InvalidParameter, match=r"cpu = .* processors this process"):
        workflows.serve("ur5_rtde", "/nonexistent/never", cpu=bad)


@pytest.mark.parametrize("bad", [-1, 100, 2.5, True, "50"])
def test_realtime_priority_bad_values_raise(bad):
    from mmnn import workflows
    from mmnn.errors import InvalidParameter

    with pytest.raises(InvalidParameter, match="priority"):
        workflows.control("ur5_rtde", "127.0.0.1", priority=bad)


def test_actuation_delay_of_one_applies_the_torque_a_step_later():
    """Delay 1 is bit for bit delay 0 with every command shifted by one step."""
    delayed = _open_loop_log(delay=1, shift=0)
    shifted = _open_loop_log(delay=0, shift=1)
    now = _open_loop_log(delay=0, shift=0)
    nm = delayed.n_macro
    np.testing.assert_array_equal(delayed.tau[0, nm:], 0.0)  # nothing arrived yet
    np.testing.assert_array_equal(delayed.tau[1:, nm:], now.tau[:-1, nm:])
    np.testing.assert_array_equal(delayed.tau, shifted.tau)
    np.testing.assert_array_equal(delayed.q, shifted.q)
    np.testing.assert_array_equal(delayed.x, shifted.x)
    assert not np.array_equal(delayed.q, now.q)


@pytest.mark.parametrize("bad", [-1, 1.5, True, "1", None])
def test_actuation_delay_steps_bad_values_raise(bad):
    with pytest.raises(ScenarioError, match="actuation_delay_steps"):
        MiniControllerSettings(actuation_delay_steps=bad)


def test_actuation_delay_steps_from_a_scenario_file(tmp_path):
    path = tmp_path / "late.toml"
    path.write_text(
        'extends = "paper_a"\nname = "late"\n\n'
        "[mini_controller]\nactuation_delay_steps = -2\n"
    )
    with pytest.raises(ScenarioError, match="actuation_delay_steps"):
        load_scenario(path)


def test_simulator_refuses_a_negative_actuation_delay():
    experiment = build_experiment(load_scenario("paper_a").with_duration(0.01))
    built = experiment.simulator
    with pytest.raises(InvalidParameter, match="actuation_delay"):
        Simulator(
            built.plant,
            built.macro_controller,
            built.controller,
            built.dt,
            sensor=built.sensor,
            actuation_delay=-1,
        )


# -- a served robot, ur_rtde, and the controller against it ---------------------


def _host() -> str:
    """A loopback address of this test run's own (several may run at once)."""
    return f"127.0.{os.getpid() % 250 + 2}.{int(time.time() * 1e3) % 250 + 2}"


def _serve(host, out, scenario="ur5_rtde", duration=3.0, *options):
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mmnn",
            "serve",
            scenario,
            "--host",
            host,
            "--duration",
            str(duration),
            "--out",
            str(out),
            "--connect-timeout",
            "120",
            *options,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def _connect_rtde(host, timeout=120.0):
    rtde_receive = pytest.importorskip("rtde_receive")
    deadline = time.monotonic() + timeout
    while True:
        try:
            return rtde_receive.RTDEReceiveInterface(host, 500.0)
        except RuntimeError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.5)


def test_served_robot_read_by_ur_rtde_and_controlled(tmp_path):
    """ur_rtde connects and reads q0; the controller ticks; both write metrics."""
    pytest.importorskip("rtde_receive")
    from mmnn import workflows

    host = _host()
    robot = _serve(host, tmp_path / "serve")
    try:
        reader = _connect_rtde(host)
        scenario = load_scenario("ur5_rtde")
        assert reader.isConnected()
        time.sleep(0.05)
        np.testing.assert_allclose(reader.getActualQ(), scenario.initial.q[:6])
        assert reader.getRobotMode() == 7  # ROBOT_MODE_RUNNING
        assert reader.getSafetyMode() == 1  # NORMAL
        before = reader.getTimestamp()
        outcome = workflows.control("ur5_rtde", host, tmp_path / "control")
        assert reader.getTimestamp() > before  # the stream moved on during the run
        reader.disconnect()
        output, _ = robot.communicate(timeout=120)
    finally:
        if robot.poll() is None:
            robot.kill()
    assert robot.returncode == 0, output
    control = json.loads((tmp_path / "control" / "metrics.json").read_text())
    for key in ("tick_us", "loop_us"):
        assert set(control[key]) == {"p50", "p99", "p99_9", "max"}
    for key in ("deadline_misses", "longest_miss_run"):
        assert isinstance(control[key], int)
    paths = {"macro_joints", "mini_joints", "end_point"}
    assert set(control["reading_age_us"]) == paths
    for ages in control["reading_age_us"].values():
        assert set(ages) == {"p50", "p99", "max"}
    assert control["ticks"] > 0
    assert control["ended"].startswith("robot: ")
    assert outcome.metrics == control
    served = json.loads((tmp_path / "serve" / "metrics.json").read_text())
    for key in ("rms_error_m", "max_error_m", "rms_error_axis_m", "window_s"):
        assert key in served
    for key in ("watchdog_holds", "watchdog_zeros"):
        assert isinstance(served[key], int)
    assert set(served["plant_lag_us"]) == {"p50", "p99", "max"}
    realtime = served["realtime"]
    assert realtime["commands_received"] > 0
    assert realtime["actuation_delay_steps"] == 1
    handshakes = [c["requests"] for c in realtime["rtde_clients"]]
    assert handshakes and all(h.startswith("Vv") and "O" in h for h in handshakes)
    assert all(c["outputs"] >= 50 for c in realtime["rtde_clients"])
    assert (tmp_path / "serve" / "timeseries.npz").is_file()
    assert (tmp_path / "control" / "timing.npz").is_file()
    for scheduling in (control["scheduling"], realtime["scheduling"]):
        # the default asks for SCHED_FIFO 50: granted, or refused with a reason
        assert scheduling in ({"policy": "fifo", "priority": 50},) or (
            scheduling["policy"] == "normal" and scheduling["refused"]
        )


def test_served_robot_times_out_without_a_controller(tmp_path):
    """No controller within --connect-timeout: a clear error, nothing written."""
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "mmnn",
            "serve",
            "paper_a",
            "--host",
            _host(),
            "--out",
            str(tmp_path / "serve"),
            "--connect-timeout",
            "0.5",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 1
    assert "no controller's hello within 0.5 s" in result.stderr
    assert not (tmp_path / "serve" / "metrics.json").exists()


@pytest.mark.parametrize("side", ["control", "serve"])
def test_ctrl_c_on_either_side_stops_both_with_complete_files(tmp_path, side):
    """SIGINT to one side: it tells the other; both stop and write their metrics."""
    pytest.importorskip("rtde_receive")
    host = _host()
    robot = _serve(host, tmp_path / "serve", scenario="paper_a_realistic", duration=60)
    control = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mmnn",
            "control",
            "paper_a_realistic",
            "--robot",
            host,
            "--out",
            str(tmp_path / "control"),
            "--connect-timeout",
            "120",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        for line in control.stdout:  # its banner once connected
            if line.startswith("connected"):
                break
        time.sleep(1.0)  # into the run
        (control if side == "control" else robot).send_signal(signal.SIGINT)
        control_out, _ = control.communicate(timeout=60)
        robot_out, _ = robot.communicate(timeout=60)
    finally:
        for process in (robot, control):
            if process.poll() is None:
                process.kill()
    assert control.returncode == (130 if side == "control" else 0), control_out
    assert robot.returncode == (130 if side == "serve" else 0), robot_out
    controlled = json.loads((tmp_path / "control" / "metrics.json").read_text())
    served = json.loads((tmp_path / "serve" / "metrics.json").read_text())
    if side == "control":
        assert controlled["ended"] == "interrupted"
        assert served["realtime"]["ended"] == "controller: interrupted"
    else:
        assert controlled["ended"] == "robot: interrupted"
        assert served["realtime"]["ended"] == "interrupted"
    assert served["realtime"]["steps_played"] < 60000
    assert "rms_error_m" in served


@pytest.mark.parametrize("name", ["paper_a_realistic", "panda_spatial_sinusoid"])
def test_lockstep_served_run_is_the_simulation_with_a_one_step_delay(tmp_path, name):
    """Served in lock-step, the run is bit for bit the simulated one (delay 1).

    The same plant, sensors and controller, the samples through UDP and
    ur_rtde (the Panda's seven joints through UDP), the commands back:
    nothing on the way changes a number.
    """
    pytest.importorskip("rtde_receive")
    from mmnn import workflows
    from mmnn.simulation import SimulationLog

    host = _host()
    robot = _serve(host, tmp_path / "serve", name, 1.0, "--lockstep")
    try:
        outcome = workflows.control(name, host, tmp_path / "control")
        output, _ = robot.communicate(timeout=120)
    finally:
        if robot.poll() is None:
            robot.kill()
    assert robot.returncode == 0, output
    served = SimulationLog.load(tmp_path / "serve" / "timeseries.npz")
    assert outcome.metrics["macro_interface"] == (
        "udp" if name.startswith("panda") else "rtde"
    )
    scenario = patched(
        load_scenario(name).with_duration(1.0),
        {"mini_controller.actuation_delay_steps": 1},
    )
    simulated = build_experiment(scenario).run()
    assert served.steps == simulated.steps == 1000
    np.testing.assert_array_equal(served.tau, simulated.tau)
    np.testing.assert_array_equal(served.q, simulated.q)
    np.testing.assert_array_equal(served.x, simulated.x)
    control = json.loads((tmp_path / "control" / "metrics.json").read_text())
    assert control["deadline_misses"] == 0
