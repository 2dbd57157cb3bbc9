"""The Zenoh service (`brace-service`, started here by PID on a free loopback port) through the
eclipse-zenoh client: lock-step x MuJoCo against the built-in simulation, the same torques as the
FMU for the same state sequence, the free-running coupling, and no process left behind."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from brace_harness.coupling import run_coupled
from brace_harness.plants.factory import make_plant
from brace_harness.robot import PhysicalRobot
from brace_harness.scenario import Scenario
from brace_harness.shells.zenoh_service import LOWLATENCY_CONFIG, ZenohShell
from test_couplings import METHODS, RUN_SECONDS, assert_matches_builtin, builtin, shortened


def service_gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    # A zombie is gone for our purpose only once reaped; Popen.wait in close() reaps it.
    return False


def stop_every_thread(pid: int, within: float = 10.0) -> None:
    """SIGSTOP `pid` and return once every one of its threads is stopped (state T in
    /proc/<pid>/task/*/stat). kill() only queues the signal: the threads stop when they are next
    scheduled, which on a loaded machine can be tens of milliseconds later, and until then the
    process still answers."""
    import signal
    import time

    os.kill(pid, signal.SIGSTOP)
    deadline = time.monotonic() + within
    while True:
        running = []
        for task in os.listdir(f"/proc/{pid}/task"):
            try:
                stat = Path(f"/proc/{pid}/task/{task}/stat").read_text()
            except FileNotFoundError:
                continue  # a thread that ended meanwhile
            state = stat[stat.rindex(")") + 2]
            if state != "T":
                running.append(f"{task}:{state}")
        if not running:
            return
        assert time.monotonic() < deadline, f"brace-service {pid}: threads {running} not stopped {within:.0f} s after SIGSTOP"
        time.sleep(0.001)


@pytest.fixture(scope="module")
def scenarios(repo: Path, release_bin: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    if not (release_bin / "brace-service").exists():
        pytest.fail(f"{release_bin / 'brace-service'} is missing: build with `cargo build --release --workspace` first")
    tmp = tmp_path_factory.mktemp("zenoh")
    out: dict[str, Any] = {}
    for name, seconds in RUN_SECONDS.items():
        path = shortened(repo, tmp, name, seconds)
        out[name] = {"path": path, "refs": {m: builtin(release_bin, path, m, tmp / f"{name}-{m}") for m in METHODS}}
    return out


@pytest.mark.parametrize("name", list(RUN_SECONDS))
def test_lockstep_on_mujoco_matches_builtin(scenarios: dict[str, Any], release_bin: Path, tmp_path: Path, name: str) -> None:
    scenario = Scenario.load(scenarios[name]["path"])
    plant, _ = make_plant("mujoco", scenario, release_bin / "brace", tmp_path, states=5)
    for method in METHODS:
        shell = ZenohShell.open(scenario, plant.robot, method, None, True, release_bin, "lockstep", 20.0, tmp_path)
        pid = shell.process.pid if shell.process else -1
        with shell:
            q0, _ = shell.start()
            result = run_coupled(scenario, plant, shell, method)
        assert service_gone(pid), "brace-service is stopped by the PID the harness started"
        ref, series = scenarios[name]["refs"][method]
        start = np.array([series[f"q.{j}"][0] for j in plant.joint_names])
        assert np.allclose(q0, start, atol=1e-12), "the service's config start values are the built-in run's start"
        assert_matches_builtin(result, ref, series, f"{name} {method} zenoh lock-step x mujoco")
        # Started by the harness: both sessions use the low-latency preset.
        assert Path(result.info["zenoh_config"]) == LOWLATENCY_CONFIG
        assert abs(result.summary["mean_sum_abs_tau"] - ref["mean_sum_abs_tau"]) < 1e-9 * ref["mean_sum_abs_tau"]


def test_fmu_and_service_give_equal_torques(repo: Path, release_bin: Path, tmp_path: Path) -> None:
    """The same state sequence (a closed-loop run) into the FMU and into the service: the same
    output names, every output equal to 1e-12."""
    from brace_harness.shells.fmu import FmuShell

    path = shortened(repo, tmp_path, "blasting-b", 2.0)  # 1 s hold, then the first side
    scenario = Scenario.load(path)
    robot = PhysicalRobot.from_urdf(scenario.robot, scenario.base, scenario.task_frame)
    fmu = tmp_path / "b.fmu"
    subprocess.run([str(release_bin / "brace"), "fmu", str(path), "--output", str(fmu)], check=True, capture_output=True, timeout=300)
    plant, _ = make_plant("mujoco", scenario, release_bin / "brace", tmp_path, states=3)
    for method in METHODS:
        states: list[tuple[np.ndarray, np.ndarray]] = []
        with FmuShell(fmu, robot, method, scenario.timing.control_rate, scenario.timing.duration) as f, \
                ZenohShell.open(scenario, robot, method, None, True, release_bin, "lockstep", 20.0, tmp_path) as z:
            assert np.array_equal(f.start()[0], z.start()[0])
            assert f.outputs.names == z.outputs.names, "the service's command carries the FMU's outputs, in its order"
            names = f.outputs.names

            def both(k: int, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
                a, b = f.step(k, t, q, qd), z.step(k, t, q, qd)
                # Every output: Booleans and status exactly, numbers to 1e-12 (relative above 1).
                differ = np.abs(a.values - b.values) > 1e-12 * np.maximum(1.0, np.abs(a.values))
                assert not differ.any(), (method, k, [(n, x, y) for n, x, y, d in zip(names, a.values, b.values, differ, strict=True) if d])
                states.append((q, qd))
                return a.tau

            plant.run(f.start()[0], np.zeros(robot.nv), 2000, both)
        assert len(states) == 2000
        assert np.max(np.abs(states[-1][0] - states[0][0])) > 1e-2  # the arm moved along the run


def test_lowlatency_preset_and_zenoh_defaults_give_the_same_commands(repo: Path, release_bin: Path, tmp_path: Path) -> None:
    """The session settings change the transport only: two services, one with the harness's
    low-latency preset on both sides and one with Zenoh's defaults, fed the same states, answer
    bit for bit the same."""
    path = shortened(repo, tmp_path, "blasting-b", 2.0)
    scenario = Scenario.load(path)
    plant, _ = make_plant("mujoco", scenario, release_bin / "brace", tmp_path, states=3)
    with ZenohShell.open(scenario, plant.robot, "proposed", None, True, release_bin, "lockstep", 20.0, tmp_path) as fast, \
            ZenohShell.open(scenario, plant.robot, "proposed", None, True, release_bin, "lockstep", 20.0, tmp_path, zenoh_config="default") as plain:
        assert fast.report()["zenoh_config"] == str(LOWLATENCY_CONFIG) and plain.report()["zenoh_config"] == "zenoh defaults"
        seen: list[float] = []

        def both(k: int, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
            a, b = fast.step(k, t, q, qd), plain.step(k, t, q, qd)
            assert np.array_equal(a.values, b.values), (k, a.values, b.values)
            seen.append(a.sum_abs_tau)
            return a.tau

        plant.run(fast.start()[0], np.zeros(plant.robot.nv), 500, both)
    assert len(seen) == 500 and min(seen) > 0.0


def test_lockstep_over_pubsub_equals_lockstep_queries(repo: Path, release_bin: Path, tmp_path: Path) -> None:
    """`lockstep-pubsub` (state published, its command awaited) answers bit for bit as the `step`
    queries do, and leaves no service or thread behind."""
    import threading

    path = shortened(repo, tmp_path, "blasting-b", 2.0)
    scenario = Scenario.load(path)
    plant, _ = make_plant("mujoco", scenario, release_bin / "brace", tmp_path, states=3)
    for method in METHODS:
        with ZenohShell.open(scenario, plant.robot, method, None, True, release_bin, "lockstep", 20.0, tmp_path) as queries, \
                ZenohShell.open(scenario, plant.robot, method, None, True, release_bin, "lockstep-pubsub", 20.0, tmp_path) as pubsub:
            pids = [queries.process.pid, pubsub.process.pid]
            assert np.array_equal(queries.start()[0], pubsub.start()[0])

            def both(k: int, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
                a, b = queries.step(k, t, q, qd), pubsub.step(k, t, q, qd)
                assert np.array_equal(a.values, b.values), (method, k, a.values, b.values)
                return a.tau

            plant.run(queries.start()[0], np.zeros(plant.robot.nv), 1000, both)
            assert pubsub.report()["zenoh_mode"] == "lockstep-pubsub"
        assert all(service_gone(pid) for pid in pids)
        assert not any(t.name == "brace-harness-timeout" for t in threading.enumerate())


def test_lockstep_over_pubsub_takes_only_the_answer_to_its_state(repo: Path, release_bin: Path, tmp_path: Path) -> None:
    """Commands on `command` that do not answer the state just published (a repeated one of the
    previous state, one with the awaited seq but another state's stamp) are passed over: the step
    returns the service's answer to its own state, as the `step` query does."""
    import zenoh

    path = shortened(repo, tmp_path, "blasting-b", 2.0)
    scenario = Scenario.load(path)
    robot = PhysicalRobot.from_urdf(scenario.robot, scenario.base, scenario.task_frame)
    with ZenohShell.open(scenario, robot, "proposed", None, True, release_bin, "lockstep", 20.0, tmp_path) as queries, \
            ZenohShell.open(scenario, robot, "proposed", None, True, release_bin, "lockstep-pubsub", 20.0, tmp_path) as pubsub:
        seen = pubsub.session.declare_subscriber(pubsub.command_key, zenoh.handlers.FifoChannel(16))
        q0, qd = queries.start()[0], np.zeros(robot.nv)
        assert np.array_equal(queries.step(0, 0.0, q0, qd).values, pubsub.step(0, 0.0, q0, qd).values)
        first = seen.recv().payload.to_bytes()
        assert int.from_bytes(first[8:16], "little") == 0
        wrong_stamp = first[:8] + (1).to_bytes(8, "little") + first[16:]
        for raw in (first, wrong_stamp):
            pubsub.session.put(pubsub.command_key, raw, encoding=zenoh.Encoding.ZENOH_SERIALIZED, allowed_destination=zenoh.Locality.SESSION_LOCAL)
        q1 = q0 + 1e-3
        a, b = queries.step(1, 0.001, q1, qd), pubsub.step(1, 0.001, q1, qd)
        assert not np.array_equal(a.values, pubsub._command(None, 0, 0.0, first).values), "state 1's answer differs from state 0's"
        assert np.array_equal(a.values, b.values)
        seen.undeclare()


def test_lockstep_over_pubsub_times_out_on_a_silent_service(repo: Path, release_bin: Path, tmp_path: Path) -> None:
    """A service that stops answering (every thread stopped with SIGSTOP before the state is
    published) ends the pub/sub wait with a clear error after the timeout, not a hang."""
    import signal
    import time

    from brace_harness.shells.base import ShellError

    path = shortened(repo, tmp_path, "blasting-b", 2.0)
    scenario = Scenario.load(path)
    robot = PhysicalRobot.from_urdf(scenario.robot, scenario.base, scenario.task_frame)
    with ZenohShell.open(scenario, robot, "proposed", None, True, release_bin, "lockstep-pubsub", 1.0, tmp_path) as shell:
        q0, _ = shell.start()
        out = shell.step(0, 0.0, q0, np.zeros(robot.nv))
        assert np.all(np.isfinite(out.tau))
        try:
            stop_every_thread(shell.process.pid)
            started = time.monotonic()
            with pytest.raises(ShellError, match=r"state 1\): no command on brace/.*/command within 1 s"):
                shell.step(1, 0.001, q0, np.zeros(robot.nv))
            assert time.monotonic() - started < 5.0
        finally:
            shell.process.send_signal(signal.SIGCONT)


def test_free_running_reports_latency_and_missed_periods(repo: Path, release_bin: Path, tmp_path: Path) -> None:
    path = shortened(repo, tmp_path, "heavy-lift", 2.0)
    scenario = Scenario.load(path)
    plant, _ = make_plant("mujoco", scenario, release_bin / "brace", tmp_path, states=3)
    with ZenohShell.open(scenario, plant.robot, "proposed", None, True, release_bin, "free", 20.0, tmp_path) as shell:
        result = run_coupled(scenario, plant, shell, "proposed")
    info = result.info
    assert info["zenoh_mode"] == "free" and info["periods"] == 2000
    assert 0 <= info["missed_periods"] <= info["periods"]
    lat = info["latency_ms"]
    assert lat["answered"] + info["missed_periods"] >= info["periods"] - 1
    assert 0.0 < lat["p50"] <= lat["p99"] <= lat["max"]
    # Wall-clock pacing: 2 s simulated take at least 2 s.
    assert info["wall_time_s"] >= 1.99
    assert result.summary["max_position_error_m"] < 0.01
