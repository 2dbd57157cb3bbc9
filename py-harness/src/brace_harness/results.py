"""Recording a coupled run and writing what `brace simulate` writes: `timeseries.csv` (same
columns), `summary.json` (same keys) and the three plots; plus `run.json` with what only a coupled
run has (coupling, plant, the plant check, time split, latency).

Joints are the scenario's chain (physical and virtual, chain order), as in `brace simulate`:
physical positions and velocities come from the plant, virtual positions and velocities from the
shell's `q_virtual` and `qd_virtual` outputs (the controller runtime's own virtual-joint state at
the step's time, the values `brace simulate` writes). Virtual joints carry no torque (0 in
`tau_*`, `tau_R_*`).

Verdicts: a torque-limit violation is `max_k |tau_i(t_k)| - effort_i > 0` on a physical joint with
an effort limit; a joint-limit violation on a physical joint is the plant's largest excursion
after any plant step, on a virtual joint the largest `virtual_limit_excursion` output.
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from .robot import PhysicalRobot
from .spatial import Mat

#: libfranka's bound on the commanded torque rate of each joint (N m/s).
TORQUE_RATE_LIMIT = 1000.0


class ShellOutput:
    """One control step's answer of a controller shell (FMU or service), physical joints, as one
    flat vector (the order of the FMU's output table, what the recorder stores per step):

        values = [tau (n), tau_R (n), h, sum_abs_tau, position_error, orientation_error,
                  null_space_velocity, min_singular_value, q_virtual (nv), qd_virtual (nv),
                  virtual_limit_excursion (nv)]

    The fields are views into it (arrays) or floats read from it."""

    __slots__ = ("values", "n", "nv")

    #: Number of scalar outputs between `tau_R` and `q_virtual`.
    SCALARS = 6

    def __init__(self, values: Mat, n: int, nv: int) -> None:
        self.values = values
        self.n = n
        self.nv = nv

    @classmethod
    def from_parts(cls, tau: Mat, tau_R: Mat, h: float, sum_abs_tau: float, position_error: float, orientation_error: float,
                   null_space_velocity: float, min_singular_value: float, q_virtual: Mat, qd_virtual: Mat,
                   virtual_limit_excursion: Mat) -> ShellOutput:
        tau = np.asarray(tau, dtype=float)
        qv = np.asarray(q_virtual, dtype=float)
        scalars = np.array([h, sum_abs_tau, position_error, orientation_error, null_space_velocity, min_singular_value], dtype=float)
        values = np.concatenate([tau, np.asarray(tau_R, dtype=float), scalars, qv, np.asarray(qd_virtual, dtype=float),
                                 np.asarray(virtual_limit_excursion, dtype=float)])
        return cls(values, len(tau), len(qv))

    @property
    def tau(self) -> Mat:
        return self.values[: self.n]

    @property
    def tau_R(self) -> Mat:
        return self.values[self.n : 2 * self.n]

    def _scalar(self, i: int) -> float:
        return float(self.values[2 * self.n + i])

    @property
    def h(self) -> float:
        return self._scalar(0)

    @property
    def sum_abs_tau(self) -> float:
        return self._scalar(1)

    @property
    def position_error(self) -> float:
        return self._scalar(2)

    @property
    def orientation_error(self) -> float:
        return self._scalar(3)

    @property
    def null_space_velocity(self) -> float:
        return self._scalar(4)

    @property
    def min_singular_value(self) -> float:
        return self._scalar(5)

    @property
    def q_virtual(self) -> Mat:
        b = 2 * self.n + self.SCALARS
        return self.values[b : b + self.nv]

    @property
    def qd_virtual(self) -> Mat:
        b = 2 * self.n + self.SCALARS + self.nv
        return self.values[b : b + self.nv]

    @property
    def virtual_limit_excursion(self) -> Mat:
        b = 2 * self.n + self.SCALARS + 2 * self.nv
        return self.values[b : b + self.nv]


class Recorder:
    """Keeps every control step's state and shell outputs in preallocated arrays (cheap in the
    loop) and computes the figures of `summary.json` and the rows of `timeseries.csv` (at the
    scenario's record rate) from them."""

    def __init__(self, robot: PhysicalRobot, method: str, control_rate: float, record_every: int, steps: int) -> None:
        self.robot = robot
        self.method = method
        self.control_rate = control_rate
        self.record_every = record_every
        self.steps = steps
        self.chain = robot.chain()
        self.phys = [self.chain.index(j) for j in robot.joint_names]
        self.virt = [self.chain.index(j) for j in robot.virtual_joints]
        n, nv = robot.nv, len(robot.virtual_joints)
        self.q = np.zeros((steps, n))
        self.qd = np.zeros((steps, n))
        #: Each step's shell output vector (ShellOutput.values); the fields below are views of it.
        self.out = np.zeros((steps, 2 * n + ShellOutput.SCALARS + 3 * nv))
        b = 2 * n + ShellOutput.SCALARS
        self.tau = self.out[:, :n]
        self.tau_r = self.out[:, n : 2 * n]
        self.scalars = self.out[:, 2 * n : b]  # h, sum|tau|, position error, orientation error, |N qd|, sigma_min
        self.qv = self.out[:, b : b + nv]
        self.qdv = self.out[:, b + nv : b + 2 * nv]
        self.vex = self.out[:, b + 2 * nv : b + 3 * nv]
        self.taken = 0

    def add(self, k: int, t: float, q: Mat, qd: Mat, out: ShellOutput) -> None:
        self.q[k] = q
        self.qd[k] = qd
        self.out[k] = out.values
        self.taken = k + 1

    def header(self) -> list[str]:
        h = ["t"]
        for prefix in ("q", "qd", "tau", "tau_R"):
            h += [f"{prefix}_{n}" for n in self.chain]
        return h + ["h", "sum_abs_tau", "position_error_m", "orientation_error_rad", "null_space_velocity", "sigma_min_lower_bound"]

    @property
    def rows(self) -> np.ndarray:
        """The timeseries rows: every record_every-th step and the last one."""
        k = self.taken
        if k == 0:
            return np.zeros((0, len(self.header())))
        dt = 1.0 / self.control_rate
        idx = np.unique(np.concatenate([np.arange(0, k, self.record_every), [k - 1]]))
        n = len(self.chain)
        out = np.zeros((len(idx), 1 + 4 * n + 6))
        out[:, 0] = idx * dt
        for block, (phys, virt) in enumerate(((self.q, self.qv), (self.qd, self.qdv), (self.tau, None), (self.tau_r, None))):
            base = 1 + block * n
            out[:, [base + c for c in self.phys]] = phys[idx]
            if virt is not None and self.virt:
                out[:, [base + c for c in self.virt]] = virt[idx]
        out[:, 1 + 4 * n :] = self.scalars[idx]
        return out

    def summary(self, joint_excess: Mat, wall_time: float) -> dict[str, Any]:
        """The keys of brace's summary.json, in its order."""
        k = self.taken
        dt = 1.0 / self.control_rate
        tau = self.tau[:k]
        sums = self.scalars[:k, 1]
        effort = np.array([j.effort if (math.isfinite(j.effort) and j.effort > 0) else np.inf for j in self.robot.joints])
        torque_excess = (np.abs(tau) - effort).max(axis=0) if k else np.full(self.robot.nv, -np.inf)
        torque = [{"joint": self.robot.joint_names[i], "amount": float(a)} for i, a in enumerate(torque_excess) if a > 0.0]
        excess = np.zeros(len(self.chain))
        excess[self.phys] = joint_excess
        if self.virt and k:
            excess[self.virt] = self.vex[:k].max(axis=0)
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
        return {
            "method": self.method,
            "mean_sum_abs_tau": float(sums.mean()) if k else 0.0,
            "integral_sum_abs_tau": float(sums.sum() * dt),
            "initial_sum_abs_tau": float(sums[0]) if k else 0.0,
            "final_sum_abs_tau": float(sums[-1]) if k else 0.0,
            "peak_abs_tau": peak.tolist(),
            "torque_limit_violations": torque,
            "joint_limit_violations": joints,
            "max_position_error_m": float(self.scalars[:k, 2].max()) if k else 0.0,
            "max_orientation_error_rad": float(self.scalars[:k, 3].max()) if k else 0.0,
            "max_null_space_velocity": float(self.scalars[:k, 4].max()) if k else 0.0,
            "max_torque_rate": max_rate,
            "max_torque_rate_joint": rate_joint,
            "max_torque_rate_time": rate_time,
            "peak_torque_rate": peak_rate.tolist(),
            "torque_rate_steps_over_limit": over,
            "steps": k,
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
