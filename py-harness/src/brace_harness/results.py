"""Recording a coupled run and writing what `brace simulate` writes: `timeseries.csv` (same
columns), `summary.json` (same keys) and the three plots; plus `run.json` with what only a coupled
run has (coupling, plant, the plant check, time split, latency).

The columns are the FMU's variable names: `t`, the physical joints' `q.<joint>` and `qd.<joint>`
from the plant, then the shell's outputs as it names them (`tau.<joint>`, ..., the virtual joints'
`q_virtual.<joint>` and `qd_virtual.<joint>`, the controller runtime's own virtual-joint state at
the step's time, ..., `status`). Summary figures that run over the chain (peaks, limit verdicts)
give virtual joints no torque. A shell that can hold a command (free-running Zenoh) adds a last
column, `command_age`: 0 where the outputs answer that row's state, n > 0 where the plant held
the answer to the state of n steps before because this step's answer missed its period, -1 where
no command was applied at all (zero torque: the service's liveliness token was gone).

Verdicts: a torque-limit violation is `max_k |tau_i(t_k)| - effort_i > 0` on a physical joint with
an effort limit; a joint-limit violation on a physical joint is the plant's largest excursion
after any plant step, on a virtual joint the largest `virtual_limit_excursion` output.

A torques-only shell (ROS 2: `OutputLayout.torques_only`, `layout.complete` False) gives only
`tau.<joint>`: the timeseries has `t`, `q.*`, `qd.*`, `tau.*`; the sum|tau| figures come from the
torques; the figures that need another output (tracking errors, null-space velocity, the safety
layer's and observer's) are None (JSON null); the joint-limit verdicts cover the physical joints
only; and the summary's extra key `unavailable` names each such figure with the reason.
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from .outputs import STATUS_ITEMS, Index, OutputLayout, ShellOutput
from .robot import PhysicalRobot
from .spatial import Mat

#: libfranka's bound on the commanded torque rate of each joint (N m/s).
TORQUE_RATE_LIMIT = 1000.0
#: The summary's figures of the safety layer and the observer (`Recorder._safety_figures`).
SAFETY_KEYS = ("safety_active_s", "task_degraded_s", "max_position_shortfall", "max_orientation_shortfall", "observer_limited_s", "peak_disturbance")


class Recorder:
    """Keeps every control step's state and shell output vector in preallocated arrays (cheap in
    the loop) and computes the figures of `summary.json` and the rows of `timeseries.csv` (at the
    scenario's record rate) from them. The columns are `t`, `q.<joint>`, `qd.<joint>` (physical
    joints, chain order), then the shell's outputs by their own names: `brace simulate`'s header."""

    def __init__(self, robot: PhysicalRobot, method: str, control_rate: float, record_every: int, steps: int, layout: OutputLayout,
                 command_age: bool = False) -> None:
        self.robot = robot
        self.method = method
        self.control_rate = control_rate
        self.record_every = record_every
        self.steps = steps
        self.layout = layout
        self.chain = robot.chain()
        self.phys = [self.chain.index(j) for j in robot.joint_names]
        self.virt = [self.chain.index(j) for j in robot.virtual_joints]
        n = robot.nv
        self.q = np.zeros((steps, n))
        self.qd = np.zeros((steps, n))
        #: Each step's shell output vector (ShellOutput.values, `layout.names` order).
        self.out = np.zeros((steps, layout.size))
        #: Each step's `ShellOutput.age` (0: the answer to that step's state; n: held, n steps old);
        #: a `command_age` column when `command_age` is set.
        self.age = np.zeros(steps, dtype=np.int64)
        self.command_age = command_age
        self.taken = 0

    def add(self, k: int, t: float, q: Mat, qd: Mat, out: ShellOutput) -> None:
        self.q[k] = q
        self.qd[k] = qd
        self.out[k] = out.values
        self.age[k] = out.age
        self.taken = k + 1

    def header(self) -> list[str]:
        joints = self.robot.joint_names
        return ["t", *(f"q.{j}" for j in joints), *(f"qd.{j}" for j in joints), *self.layout.names, *(["command_age"] if self.command_age else [])]

    def held(self) -> dict[str, Any]:
        """The steps whose outputs were a held command: how many, the oldest, the first 20."""
        ages = self.age[: self.taken]
        steps = np.flatnonzero(ages > 0)
        return {"steps": int(len(steps)), "max_age": int(ages.max()) if len(ages) else 0, "first": steps[:20].tolist()}

    def without_command(self) -> dict[str, Any]:
        """The steps that applied no command at all (age -1: the service was gone): how many, the first 20."""
        steps = np.flatnonzero(self.age[: self.taken] < 0)
        return {"steps": int(len(steps)), "first": steps[:20].tolist()}

    @property
    def rows(self) -> np.ndarray:
        """The timeseries rows: every record_every-th step and the last one."""
        k = self.taken
        if k == 0:
            return np.zeros((0, len(self.header())))
        dt = 1.0 / self.control_rate
        idx = np.unique(np.concatenate([np.arange(0, k, self.record_every), [k - 1]]))
        cols = [(idx * dt)[:, None], self.q[idx], self.qd[idx], self.out[idx]]
        if self.command_age:
            cols.append(self.age[idx, None].astype(float))
        return np.hstack(cols)

    def column(self, index: Index) -> np.ndarray:
        """The taken steps' values of the outputs at `index` (a layout position or slice)."""
        return self.out[: self.taken, index]

    def summary(self, joint_excess: Mat, wall_time: float, plant_saturation: list[dict[str, Any]] | None = None,
                plant_stops: list[dict[str, Any]] | None = None) -> dict[str, Any]:
        """The keys of brace's summary.json, in its order, plus `plant_stop_time` (a plant with
        mechanical stops: the seconds each joint sat on one; empty otherwise). `plant_saturation`
        is the plant's clamped time per joint (`Plant.saturation`), `plant_stops` its stop time."""
        k = self.taken
        dt = 1.0 / self.control_rate
        lay = self.layout
        tau = self.column(lay.tau)
        # sum|tau| over the physical joints (virtual joints carry no torque): the controller's own
        # `sum_abs_tau` output where the shell has one, else computed here from the torques.
        sums = self.column(lay.sum_abs_tau) if lay.sum_abs_tau is not None else np.abs(tau).sum(axis=1)
        effort = np.array([j.effort if (math.isfinite(j.effort) and j.effort > 0) else np.inf for j in self.robot.joints])
        torque_excess = (np.abs(tau) - effort).max(axis=0) if k else np.full(self.robot.nv, -np.inf)
        torque = [{"joint": self.robot.joint_names[i], "amount": float(a)} for i, a in enumerate(torque_excess) if a > 0.0]
        excess = np.zeros(len(self.chain))
        excess[self.phys] = joint_excess
        if self.virt and k and lay.virtual_limit_excursion is not None:
            excess[self.virt] = self.column(lay.virtual_limit_excursion).max(axis=0)
        joints = [{"joint": self.chain[i], "amount": float(a)} for i, a in enumerate(excess) if a > 0.0]
        peak = np.zeros(len(self.chain))
        peak_rate = np.zeros(len(self.chain))
        max_rate, rate_joint, rate_time, over = 0.0, None, None, 0
        if k:
            peak[self.phys] = np.abs(tau).max(axis=0)
        if k > 1:
            # Torque rate |tau_k - tau_k-1| / dt (libfranka's check), from the second step on.
            rate = np.abs(np.diff(tau, axis=0)) / dt
            peak_rate[self.phys] = rate.max(axis=0)
            step_peak = rate.max(axis=1)
            s = int(np.argmax(step_peak))
            max_rate, rate_joint, rate_time = float(step_peak[s]), self.robot.joint_names[int(np.argmax(rate[s]))], (s + 1) * dt
            over = int(np.count_nonzero(step_peak > TORQUE_RATE_LIMIT))
        safety = self._safety_figures(k, dt)

        def largest(index: int | None) -> float | None:
            """The largest value of a scalar output; None when the shell has no such output."""
            if index is None:
                return None
            return float(self.column(index).max()) if k else 0.0

        summary = {
            "method": self.method,
            "mean_sum_abs_tau": float(sums.mean()) if k else 0.0,
            "integral_sum_abs_tau": float(sums.sum() * dt),
            "initial_sum_abs_tau": float(sums[0]) if k else 0.0,
            "final_sum_abs_tau": float(sums[-1]) if k else 0.0,
            "peak_abs_tau": peak.tolist(),
            "torque_limit_violations": torque,
            "joint_limit_violations": joints,
            # Joints whose applied torque the plant clamped (plant.clamp_effort), with the time.
            "plant_saturation": list(plant_saturation or []),
            "max_position_error_m": largest(lay.position_error),
            "max_orientation_error_rad": largest(lay.orientation_error),
            "max_null_space_velocity": largest(lay.null_space_velocity),
            "max_torque_rate": max_rate,
            "max_torque_rate_joint": rate_joint,
            "max_torque_rate_time": rate_time,
            "peak_torque_rate": peak_rate.tolist(),
            "torque_rate_steps_over_limit": over,
            **safety,
            "steps": k,
            "wall_time_s": wall_time,
            "plant_stop_time": list(plant_stops or []),
        }
        if not lay.complete:
            summary["unavailable"] = self.unavailable()
        return summary

    def unavailable(self) -> dict[str, str]:
        """The summary's figures a torques-only shell cannot give (None in the summary; partial
        for the joint-limit verdicts), each with the reason."""
        lay = self.layout
        missing = {
            "max_position_error_m": ("position_error", lay.position_error),
            "max_orientation_error_rad": ("orientation_error", lay.orientation_error),
            "max_null_space_velocity": ("null_space_velocity", lay.null_space_velocity),
        }
        why = {key: f"the shell has no {name} output" for key, (name, index) in missing.items() if index is None}
        if self.virt and lay.virtual_limit_excursion is None:
            why["joint_limit_violations"] = "physical joints only: the shell has no virtual_limit_excursion output"
        if not lay.complete:
            for key in SAFETY_KEYS:
                why[key] = "the shell reports neither the safety layer nor the observer (no saturated, rate_limited, status, shortfall or disturbance outputs)"
        return why


    def _safety_figures(self, k: int, dt: float) -> dict[str, Any]:
        """brace's figures of the safety layer and the observer from the shell's outputs: the
        time any joint was saturated or rate-limited (`safety_active_s`), the time the status said
        task_degraded or observer_limited, the largest shortfalls, the peak |disturbance| per joint
        (chain order, virtual joints 0). 0 where the shell has no such output; every figure None for
        a torques-only shell (it says nothing of the safety layer or the observer)."""
        lay = self.layout
        if not lay.complete:
            return dict.fromkeys(SAFETY_KEYS)
        acted = np.zeros(k, dtype=bool)
        for flags in (lay.saturated, lay.rate_limited):
            if flags is not None and k:
                acted |= (self.column(flags) != 0.0).any(axis=1)
        status = self.column(lay.status) if lay.status is not None else np.zeros(k)
        peak = np.zeros(len(self.chain))
        if lay.disturbance is not None and k:
            peak[self.phys] = np.abs(self.column(lay.disturbance)).max(axis=0)

        def largest(index: int | None) -> float:
            return float(self.column(index).max()) if index is not None and k else 0.0

        return {
            "safety_active_s": float(np.count_nonzero(acted) * dt),
            "task_degraded_s": float(np.count_nonzero(status == 1 + STATUS_ITEMS.index("task_degraded")) * dt),
            "max_position_shortfall": largest(lay.position_shortfall),
            "max_orientation_shortfall": largest(lay.orientation_shortfall),
            "observer_limited_s": float(np.count_nonzero(status == 1 + STATUS_ITEMS.index("observer_limited")) * dt),
            "peak_disturbance": peak.tolist(),
        }


def write_atomic(path: Path, text: str) -> None:
    """Writes through a temporary file and a rename: never a half-written file."""
    tmp = path.with_name(path.name + ".part")
    tmp.write_text(text)
    os.replace(tmp, path)


def write_timeseries(path: Path, recorder: Recorder) -> None:
    tmp = path.with_name(path.name + ".part")
    with tmp.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(recorder.header())
        for row in recorder.rows:
            w.writerow([repr(float(v)) for v in row])
    os.replace(tmp, path)


def write_held(path: Path, recorder: Recorder) -> None:
    """Every step whose outputs were a held command (free-running: its answer missed the period):
    `step`, `t`, `command_age` (the held command answers the state of step - command_age)."""
    tmp = path.with_name(path.name + ".part")
    dt = 1.0 / recorder.control_rate
    with tmp.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["step", "t", "command_age"])
        for k in np.flatnonzero(recorder.age[: recorder.taken] > 0):
            w.writerow([int(k), repr(float(k * dt)), int(recorder.age[k])])
    os.replace(tmp, path)


def read_timeseries(path: Path) -> dict[str, np.ndarray]:
    with path.open() as f:
        rows = list(csv.reader(f))
    header, data = rows[0], np.array([[float(v) for v in r] for r in rows[1:]])
    return {name: data[:, i] for i, name in enumerate(header)}


def write_json(path: Path, value: Any) -> None:
    write_atomic(path, json.dumps(value, indent=2) + "\n")


def format_table(title: str, rows: list[tuple[str, dict[str, Any]]], baseline: float | None) -> str:
    """The table `brace compare` prints, one row per labelled summary."""
    lines = [title]
    lines.append(
        f"{'run':<34} {'mean|tau|':>10} {'ratio':>8} {'start|tau|':>10} {'final|tau|':>10} {'pos mm':>9} {'ori deg':>9} {'|N qd|':>9} {'dtau/dt N m/s':>13} "
        f"{'joint-limit violations':<30} {'torque-limit violations':<24} {'plant clamped (s)':<30} {'on stops (s)':<20}"
    )

    def violations(v: list[dict[str, Any]]) -> str:
        return ", ".join(f"{x['joint']} {x['amount']:.3f}" for x in v) if v else "none"

    def joint_verdicts(s: dict[str, Any]) -> str:
        """The joint-limit verdicts; marked when they cover the physical joints only."""
        partial = "joint_limit_violations" in s.get("unavailable", {})
        return violations(s["joint_limit_violations"]) + (" (physical)" if partial else "")

    def seconds(v: list[dict[str, Any]] | None) -> str:
        return ", ".join(f"{x['joint']} {x['seconds']:.3f}" for x in v) if v else "none"

    def scaled(value: float | None, factor: float, width: int, digits: int) -> str:
        """A figure times `factor`, or '-' where the run has none (a torques-only shell)."""
        return f"{'-':>{width}}" if value is None else f"{value * factor:>{width}.{digits}f}"

    for label, s in rows:
        ratio = f"{s['mean_sum_abs_tau'] / baseline:.3f}" if baseline else "-"
        lines.append(
            f"{label:<34} {s['mean_sum_abs_tau']:>10.3f} {ratio:>8} {s['initial_sum_abs_tau']:>10.3f} {s['final_sum_abs_tau']:>10.3f} "
            f"{scaled(s['max_position_error_m'], 1e3, 9, 4)} {scaled(s['max_orientation_error_rad'], 180.0 / math.pi, 9, 4)} {scaled(s['max_null_space_velocity'], 1.0, 9, 3)} "
            f"{s.get('max_torque_rate', 0.0):>13.1f} {joint_verdicts(s):<30} {violations(s['torque_limit_violations']):<24} "
            f"{seconds(s.get('plant_saturation')):<30} {seconds(s.get('plant_stop_time')) if 'plant_stop_time' in s else '-':<20}"
        )
    return "\n".join(lines)
