"""One coupled run: a controller shell (FMU or service) on a checked plant, the loop of `brace
simulate` (zero-order hold over each control period, the plant at the plant rate), recorded.

A shell that can hold a command (the free-running Zenoh coupling: `holds_commands`) marks each
step whose answer missed its period (`ShellOutput.age` > 0); the run's information counts them
(`held_commands`), a warning on stderr says how many, `timeseries.csv` gets a `command_age`
column and `held.csv` lists every such step."""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from .check import CheckReport
from .plants.base import Plant
from .plots import all_plots
from .results import Recorder, read_timeseries, write_held, write_json, write_timeseries
from .scenario import Scenario
from .shells.base import Shell
from .spatial import Mat


@dataclass
class RunResult:
    summary: dict[str, Any]
    info: dict[str, Any]
    recorder: Recorder


def run_coupled(scenario: Scenario, plant: Plant, shell: Shell, method: str, duration: float | None = None, label: str = "",
                check: CheckReport | None = None, extend: bool = False) -> RunResult:
    """Runs `duration` seconds (default: the scenario's; longer only with `extend`, the trajectory
    then holding its last pose) and returns the summary (brace's keys), the run information and the
    recorded rows."""
    timing = scenario.timing
    total = timing.duration if duration is None else (duration if extend else min(duration, timing.duration))
    steps = int(round(total * timing.control_rate))
    record_every = max(1, int(round(timing.control_rate / timing.record_rate)))
    holds = bool(getattr(shell, "holds_commands", False))
    recorder = Recorder(plant.robot, method, timing.control_rate, record_every, steps, shell.outputs, command_age=holds)
    q0, qv0 = shell.start()
    bar = tqdm(total=steps, desc=label or f"{shell.kind} x {plant.kind} {method}", unit="step", disable=not sys.stderr.isatty(), leave=False, mininterval=0.5)

    def controller(k: int, t: float, q: Mat, qd: Mat) -> Mat:
        out = shell.step(k, t, q, qd)
        recorder.add(k, t, q, qd, out)
        if k % 100 == 0:
            bar.update(100 if k else 1)
        return out.tau

    started = time.perf_counter()
    plant.plant_seconds = 0.0
    shell.shell_seconds = 0.0
    try:
        plant.run(q0, np.zeros_like(q0), steps, controller)
        shell.finish(steps)
    finally:
        bar.close()
    wall = time.perf_counter() - started
    summary = recorder.summary(plant.joint_excess, wall, plant.saturation(), plant.stops())
    simulated = steps / timing.control_rate
    info: dict[str, Any] = {
        "scenario": scenario.name,
        "coupling": shell.kind,
        "plant": plant.kind,
        "method": method,
        "simulated_s": simulated,
        "control_rate_hz": timing.control_rate,
        "plant_rate_hz": timing.plant_rate,
        "plant_actuators": {
            "friction": plant.friction_on,
            "clamp_effort": plant.clamp_effort,
            "joints": {
                n: {"armature": a.armature, "damping": a.damping, "friction": a.friction, "effort": a.effort if math.isfinite(a.effort) else None}
                for n, a in zip(plant.joint_names, plant.actuators, strict=True)
            },
        },
        "start_q": dict(zip(plant.joint_names, map(float, q0), strict=True)),
        "start_q_virtual": dict(zip(plant.robot.virtual_joints, map(float, qv0), strict=True)),
        "wall_time_s": wall,
        "plant_time_s": plant.plant_seconds,
        "shell_time_s": shell.shell_seconds,
        "glue_time_s": max(0.0, wall - plant.plant_seconds - shell.shell_seconds),
        "wall_per_simulated_s": wall / simulated if simulated > 0 else None,
    }
    if check is not None:
        info["plant_check"] = {"states": check.states, "tolerance": check.tolerance, "worst_relative_error": check.worst}
    extra = getattr(shell, "report", None)
    if callable(extra):
        info.update(extra())
    if holds:
        held = info["held_commands"] = recorder.held()
        if held["steps"]:
            print(f"warning: {label or f'{shell.kind} x {plant.kind} {method}'}: {held['steps']} of {recorder.taken} control periods missed their answer "
                  f"and held an older command (up to {held['max_age']} periods old; first at steps {', '.join(map(str, held['first'][:5]))}); "
                  "marked in the command_age column and held.csv", file=sys.stderr)
        none = info["without_command"] = recorder.without_command()
        if none["steps"]:
            print(f"warning: {label or f'{shell.kind} x {plant.kind} {method}'}: {none['steps']} of {recorder.taken} control periods applied no command "
                  f"(the service's liveliness token was gone; first at steps {', '.join(map(str, none['first'][:5]))}); command_age -1", file=sys.stderr)
    return RunResult(summary, info, recorder)


def write_run(out: Path, scenario: Scenario, result: RunResult, plots: bool = True) -> None:
    out.mkdir(parents=True, exist_ok=True)
    write_timeseries(out / "timeseries.csv", result.recorder)
    write_json(out / "summary.json", result.summary)
    write_json(out / "run.json", result.info)
    if result.recorder.command_age:
        write_held(out / "held.csv", result.recorder)
    if plots:
        label = f"{result.info['method']} ({result.info['coupling']} x {result.info['plant']})"
        all_plots(out, scenario.name, result.recorder.robot, [(label, read_timeseries(out / "timeseries.csv"))])
