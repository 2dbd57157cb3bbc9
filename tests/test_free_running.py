"""The free-running Zenoh coupling says when a period missed its answer: the service (started by the
shell, stopped by its PID) is paused with SIGSTOP for a bounded time mid-run, so periods miss
whatever the machine's load; the run must count them, mark every one as a held command (its age in
periods, never age 0), show them in `run.json`, `timeseries.csv`, `held.csv` and a warning, and
never report a held command as the answer to the new state. No assertion on latency values: the
test must pass with both CPUs busy."""

from __future__ import annotations

import csv
import json
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from brace_harness.coupling import run_coupled, write_run
from brace_harness.plants.factory import make_plant
from brace_harness.scenario import Scenario
from brace_harness.shells.zenoh_service import ZenohShell
from test_couplings import shortened
from test_zenoh_coupling import stop_every_thread

#: How long the service is paused: hundreds of periods at 1 kHz, so some state is sent (and its
#: answer awaited past its deadline) while the service cannot answer, even on a loaded machine.
PAUSE_S = 0.3


def wait_for_periods(shell: ZenohShell, periods: int, done: threading.Event) -> bool:
    """Waits (at most 60 s) until the run has done `periods` periods; False if it ended first."""
    deadline = time.monotonic() + 60
    while shell.periods < periods and not done.is_set():
        assert time.monotonic() < deadline, "the run did not start"
        time.sleep(0.01)
    return not done.is_set()


def pause_service(shell: ZenohShell, after_periods: int, done: threading.Event, errors: list[BaseException]) -> None:
    """Once the run has done `after_periods` periods: SIGSTOP the service, wait PAUSE_S, SIGCONT."""
    try:
        if not wait_for_periods(shell, after_periods, done):
            return
        assert shell.process is not None
        stop_every_thread(shell.process.pid)
        try:
            time.sleep(PAUSE_S)
        finally:
            shell.process.send_signal(signal.SIGCONT)
    except BaseException as e:  # reported by the test
        errors.append(e)


def test_missed_periods_are_reported_and_held_commands_marked(repo: Path, release_bin: Path, tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    path = shortened(repo, tmp_path, "heavy-lift", 1.5)
    scenario = Scenario.load(path)
    plant, _ = make_plant("mujoco", scenario, release_bin / "brace", tmp_path, states=3)
    done = threading.Event()
    errors: list[BaseException] = []
    with ZenohShell.open(scenario, plant.robot, "proposed", None, True, release_bin, "free", 20.0, tmp_path) as shell:
        pauser = threading.Thread(target=pause_service, args=(shell, 300, done, errors), daemon=True)
        pauser.start()
        try:
            result = run_coupled(scenario, plant, shell, "proposed")
        finally:
            done.set()
            pauser.join(timeout=30)
    assert not errors, errors
    info, rec = result.info, result.recorder
    steps = rec.taken
    assert info["zenoh_mode"] == "free" and info["periods"] == steps == 1500

    # Counted: the pause made periods miss, and every missed period held a command.
    missed = info["missed_periods"]
    assert missed >= 1
    assert info["held_periods"] == missed
    held = info["held_commands"]
    assert held["steps"] == missed
    ages = rec.age[:steps]
    assert np.count_nonzero(ages) == missed and held["max_age"] == int(ages.max()) >= 1
    assert held["first"] == np.flatnonzero(ages)[:20].tolist()
    assert ages[0] == 0  # the first state is answered before the clock starts

    # A held command is never the answer to the new state: its age is at least 1, and where the
    # state it answers was itself answered in time, the values are exactly that step's.
    for k in np.flatnonzero(ages):
        a = int(ages[k])
        assert 1 <= a <= k
        if ages[k - a] == 0:
            assert np.array_equal(rec.out[k], rec.out[k - a]), f"step {k} holds the answer to {k - a}"

    # Every answer counts, the late ones too; every late answer belongs to a missed period.
    assert info["late_commands"] <= missed
    assert info["latency_ms"]["answered"] + missed >= steps - 1

    # The hop split is there (values not checked: timing depends on the machine).
    assert set(info["hops_us"]) == {"pacing_error", "put_call", "state_to_command", "service_state_to_command",
                                    "service_controller_step", "command_to_loop_wake", "plant_and_glue"}
    assert info["hops_us"]["put_call"]["median"] > 0

    # Said on stderr, recorded in the files.
    err = capfd.readouterr().err
    assert f"warning: zenoh x mujoco proposed: {missed} of {steps} control periods missed their answer and held an older command" in err
    out = tmp_path / "out"
    write_run(out, scenario, result, plots=False)
    run = json.loads((out / "run.json").read_text())
    assert run["missed_periods"] == missed and run["held_commands"]["steps"] == missed
    with (out / "held.csv").open() as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["step", "t", "command_age"]
    assert [int(r[0]) for r in rows[1:]] == np.flatnonzero(ages).tolist()
    assert [int(r[2]) for r in rows[1:]] == ages[ages > 0].tolist()
    with (out / "timeseries.csv").open() as f:
        table = list(csv.reader(f))
    assert table[0][-1] == "command_age"
    recorded = {round(float(r[0]) * scenario.timing.control_rate): int(float(r[-1])) for r in table[1:]}
    assert all(recorded[k] == ages[k] for k in recorded)


def test_no_command_age_column_without_a_free_running_shell(repo: Path, release_bin: Path, tmp_path: Path) -> None:
    """Lock-step never holds a command: brace simulate's columns, no held.csv."""
    path = shortened(repo, tmp_path, "heavy-lift", 1.5)
    scenario = Scenario.load(path)
    plant, _ = make_plant("mujoco", scenario, release_bin / "brace", tmp_path, states=3)
    with ZenohShell.open(scenario, plant.robot, "proposed", None, True, release_bin, "lockstep-pubsub", 20.0, tmp_path) as shell:
        result = run_coupled(scenario, plant, shell, "proposed", duration=0.05)
    assert "command_age" not in result.recorder.header() and "held_commands" not in result.info
    out = tmp_path / "out"
    write_run(out, scenario, result, plots=False)
    assert not (out / "held.csv").exists()


def test_a_killed_and_restarted_service_is_reported_and_no_stale_command_applied(repo: Path, release_bin: Path, tmp_path: Path,
                                                                                 capfd: pytest.CaptureFixture[str]) -> None:
    """SIGKILL the service mid-run, start it again on its port: the plant sees its liveliness token
    go, applies no command meanwhile (zero torque, command_age -1: never the dead service's last
    command), reports the outage, and is served again by the restarted service."""
    import subprocess

    path = shortened(repo, tmp_path, "heavy-lift", 6.0)
    scenario = Scenario.load(path)
    plant, _ = make_plant("mujoco", scenario, release_bin / "brace", tmp_path, states=3)
    done = threading.Event()
    errors: list[BaseException] = []

    def kill_and_restart(shell: ZenohShell) -> None:
        try:
            assert wait_for_periods(shell, 300, done), "the run ended before 300 periods"
            assert shell.process is not None
            first = shell.process
            first.send_signal(signal.SIGKILL)
            first.wait(timeout=10)
            log = (tmp_path / "restarted.log").open("wb")
            shell.process = subprocess.Popen(first.args, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        except BaseException as e:
            errors.append(e)

    with ZenohShell.open(scenario, plant.robot, "proposed", None, True, release_bin, "free", 20.0, tmp_path) as shell:
        killer = threading.Thread(target=kill_and_restart, args=(shell,), daemon=True)
        killer.start()
        try:
            result = run_coupled(scenario, plant, shell, "proposed")
        finally:
            done.set()
            killer.join(timeout=30)
        restarted = shell.process
    assert not errors, errors
    assert restarted is not None and restarted.poll() is not None, "the restarted service is stopped by its PID too"
    info, rec = result.info, result.recorder
    outages = info["service_outages"]
    assert len(outages) == 1, outages
    lost, back = outages[0]["lost_at_step"], outages[0]["back_at_step"]
    assert back is not None and lost < back < rec.taken, f"served again after the restart: {outages}"
    ages = rec.age[: rec.taken]
    assert info["periods_without_service"] == int(np.count_nonzero(ages < 0)) >= outages[0]["periods"] >= 1
    # No command applied while the service was gone: zero torque, marked -1; nothing held from it.
    for k in np.flatnonzero(ages < 0):
        assert not rec.out[k].any()
        assert lost <= k, "no-command periods only after the token went"
    # Answered again after it came back (the restarted service's commands, from its new session).
    assert np.count_nonzero(ages[back:] == 0) > 100
    err = capfd.readouterr().err
    assert "control periods applied no command (the service's liveliness token was gone" in err
