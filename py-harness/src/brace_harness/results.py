"""Recording a coupled run and writing what `brace simulate` writes: `timeseries.csv` (same
columns), `summary.json` (same keys) and the three plots; plus `run.json` with what only a coupled
run has (coupling, plant, the plant check, time split, latency).

Joints are the scenario's chain (physical and virtual, chain order), as in `brace simulate`:
physical positions and velocities come from the plant, virtual positions from the shell's
`q_virtual` outputs; the shells do not output virtual velocities, so `qd_<virtual>` is the
backward difference of `q_virtual` over a control period (0 at the first step). Virtual joints
carry no torque (0 in `tau_*`, `tau_R_*`).

Verdicts: a torque-limit violation is `max_k |tau_i(t_k)| - effort_i > 0` on a physical joint with
an effort limit; a joint-limit violation on a physical joint is the plant's largest excursion
after any plant step, on a virtual joint the largest `virtual_limit_excursion` output.
"""

from __future__ import annotations

import csv
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .robot import PhysicalRobot
from .spatial import Mat

#: libfranka's bound on the commanded torque rate of each joint (N m/s).
TORQUE_RATE_LIMIT = 1000.0


@dataclass
class ShellOutput:
    """One control step's answer of a controller shell (FMU or service), physical joints."""

    tau: Mat
    tau_R: Mat
    h: float
    sum_abs_tau: float
    position_error: float
    orientation_error: float
    null_space_velocity: float
    min_singular_value: float
    q_virtual: Mat
    virtual_limit_excursion: Mat


@dataclass
class Recorder:
    """Accumulates the figures of `summary.json` at every control step and keeps rows at the
    scenario's record rate."""

    robot: PhysicalRobot
    method: str
    control_rate: float
    record_every: int
    steps: int
    chain: list[str] = field(default_factory=list)
    rows: list[list[float]] = field(default_factory=list)
    sum_abs: float = 0.0
    initial: float = 0.0
    final: float = 0.0
    max_pos: float = 0.0
    max_ori: float = 0.0
    max_null: float = 0.0
    taken: int = 0

    def __post_init__(self) -> None:
        self.chain = self.robot.chain()
        n = len(self.chain)
        self.phys = [self.chain.index(j) for j in self.robot.joint_names]
        self.virt = [self.chain.index(j) for j in self.robot.virtual_joints]
        self.peak = np.zeros(n)
        self.effort = np.array([j.effort if (math.isfinite(j.effort) and j.effort > 0) else np.inf for j in self.robot.joints])
        self.torque_excess = np.full(self.robot.nv, -np.inf)
        self.virtual_excess = np.zeros(len(self.virt))
        self.previous_qv: Mat | None = None
        # Torque rate |tau_k - tau_k-1| / dt (libfranka's check), from the second step on.
        self.previous_tau: Mat | None = None
        self.peak_rate = np.zeros(n)
        self.max_rate = 0.0
        self.max_rate_joint: str | None = None
        self.max_rate_time: float | None = None
        self.rate_steps_over = 0

    def add(self, k: int, t: float, q: Mat, qd: Mat, out: ShellOutput) -> None:
        dt = 1.0 / self.control_rate
        qv = np.asarray(out.q_virtual, float)
        qdv = np.zeros_like(qv) if self.previous_qv is None else (qv - self.previous_qv) / dt
        self.previous_qv = qv
        s = float(out.sum_abs_tau)
        if k == 0:
            self.initial = s
        self.final = s
        self.sum_abs += s
        self.taken += 1
        tau = np.asarray(out.tau, float)
        if self.previous_tau is not None:
            rate = np.abs(tau - self.previous_tau) / dt
            self.peak_rate[self.phys] = np.maximum(self.peak_rate[self.phys], rate)
            i = int(np.argmax(rate))
            if self.max_rate_joint is None or rate[i] > self.max_rate:
                self.max_rate, self.max_rate_joint, self.max_rate_time = float(rate[i]), self.robot.joint_names[i], t
            if rate[i] > TORQUE_RATE_LIMIT:
                self.rate_steps_over += 1
        self.previous_tau = tau
        self.peak[self.phys] = np.maximum(self.peak[self.phys], np.abs(tau))
        np.maximum(self.torque_excess, np.abs(tau) - self.effort, out=self.torque_excess)
        if len(self.virt):
            np.maximum(self.virtual_excess, np.asarray(out.virtual_limit_excursion, float), out=self.virtual_excess)
        self.max_pos = max(self.max_pos, out.position_error)
        self.max_ori = max(self.max_ori, out.orientation_error)
        self.max_null = max(self.max_null, out.null_space_velocity)
        if k % self.record_every == 0 or k + 1 == self.steps:
            n = len(self.chain)
            full_q, full_qd, full_tau, full_tr = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
            full_q[self.phys], full_qd[self.phys] = q, qd
            full_q[self.virt], full_qd[self.virt] = qv, qdv
            full_tau[self.phys] = tau
            full_tr[self.phys] = out.tau_R
            self.rows.append([t, *full_q, *full_qd, *full_tau, *full_tr, out.h, s, out.position_error, out.orientation_error, out.null_space_velocity, out.min_singular_value])

    def header(self) -> list[str]:
        h = ["t"]
        for prefix in ("q", "qd", "tau", "tau_R"):
            h += [f"{prefix}_{n}" for n in self.chain]
        return h + ["h", "sum_abs_tau", "position_error_m", "orientation_error_rad", "null_space_velocity", "sigma_min_lower_bound"]

    def summary(self, joint_excess: Mat, wall_time: float) -> dict[str, Any]:
        """The keys of brace's summary.json, in its order."""
        dt = 1.0 / self.control_rate
        torque = [{"joint": self.robot.joint_names[i], "amount": float(a)} for i, a in enumerate(self.torque_excess) if a > 0.0]
        excess = np.zeros(len(self.chain))
        excess[self.phys] = joint_excess
        excess[self.virt] = self.virtual_excess
        joints = [{"joint": self.chain[i], "amount": float(a)} for i, a in enumerate(excess) if a > 0.0]
        return {
            "method": self.method,
            "mean_sum_abs_tau": self.sum_abs / max(self.taken, 1),
            "integral_sum_abs_tau": self.sum_abs * dt,
            "initial_sum_abs_tau": self.initial,
            "final_sum_abs_tau": self.final,
            "peak_abs_tau": self.peak.tolist(),
            "torque_limit_violations": torque,
            "joint_limit_violations": joints,
            "max_position_error_m": self.max_pos,
            "max_orientation_error_rad": self.max_ori,
            "max_null_space_velocity": self.max_null,
            "max_torque_rate": self.max_rate,
            "max_torque_rate_joint": self.max_rate_joint,
            "max_torque_rate_time": self.max_rate_time,
            "peak_torque_rate": self.peak_rate.tolist(),
            "torque_rate_steps_over_limit": self.rate_steps_over,
            "steps": self.taken,
            "wall_time_s": wall_time,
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
    lines.append(f"{'run':<28} {'mean|tau|':>10} {'ratio':>8} {'start|tau|':>10} {'final|tau|':>10} {'pos mm':>9} {'ori deg':>9} {'|N qd|':>9} {'joint-limit violations':<30} {'torque-limit violations':<24}")

    def violations(v: list[dict[str, Any]]) -> str:
        return ", ".join(f"{x['joint']} {x['amount']:.3f}" for x in v) if v else "none"

    for label, s in rows:
        ratio = f"{s['mean_sum_abs_tau'] / baseline:.3f}" if baseline else "-"
        lines.append(
            f"{label:<28} {s['mean_sum_abs_tau']:>10.3f} {ratio:>8} {s['initial_sum_abs_tau']:>10.3f} {s['final_sum_abs_tau']:>10.3f} "
            f"{s['max_position_error_m'] * 1e3:>9.4f} {math.degrees(s['max_orientation_error_rad']):>9.4f} {s['max_null_space_velocity']:>9.3f} "
            f"{violations(s['joint_limit_violations']):<30} {violations(s['torque_limit_violations']):<24}"
        )
    return "\n".join(lines)
