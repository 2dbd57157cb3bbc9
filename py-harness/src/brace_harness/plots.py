"""The plots `brace simulate` draws, with matplotlib: `sum_abs_tau.png` (sum |tau| over time, the
paper's Figs. 3 and 7), `joint_torques.png` (each joint's torque and its limit, Figs. 4a and 8a) and
`joint_angles.png` (each joint's angle and its limits, Figs. 4b and 8b). Several runs overlay.

A run of a torques-only shell (ROS 2: columns `t`, `q.*`, `qd.*`, `tau.*`) has no `sum_abs_tau`
column, drawn from its `tau.*` columns instead, and no `q_virtual.*`: its line is left out of a
virtual joint's panel (the panel says so when no run has the column)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from .robot import PhysicalRobot

Series = dict[str, np.ndarray]


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def all_plots(out: Path, title: str, robot: PhysicalRobot, runs: list[tuple[str, Series]]) -> None:
    sum_abs_tau(out / "sum_abs_tau.png", title, runs)
    per_joint(out / "joint_torques.png", title, robot, runs, "tau")
    per_joint(out / "joint_angles.png", title, robot, runs, "q")


def sum_abs_tau(path: Path, title: str, runs: list[tuple[str, Series]]) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(10, 6))
    for label, s in runs:
        ax.plot(s["t"], sum_abs_tau_series(s), label=label, linewidth=1.5)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("sum |tau| (N m)")
    ax.set_title(f"{title}: sum of absolute joint torques")
    ax.set_ylim(bottom=0.0)
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def sum_abs_tau_series(s: Series) -> np.ndarray:
    """The run's `sum_abs_tau` column; for a shell without that output (torques only), the sum of
    |tau| over its `tau.<joint>` columns (the physical joints: virtual joints carry no torque)."""
    if "sum_abs_tau" in s:
        return s["sum_abs_tau"]
    taus = [v for name, v in s.items() if name.startswith("tau.")]
    return np.sum(np.abs(taus), axis=0) if taus else np.zeros_like(s["t"])


def series_column(quantity: str, joint: str, virtual: bool) -> str | None:
    """The timeseries column of a joint's angle or torque: `q.<joint>` (physical) or
    `q_virtual.<joint>` (virtual); `tau.<joint>`, none for a virtual joint (it carries no torque)."""
    if quantity == "q":
        return f"q_virtual.{joint}" if virtual else f"q.{joint}"
    return None if virtual else f"{quantity}.{joint}"


def per_joint(path: Path, title: str, robot: PhysicalRobot, runs: list[tuple[str, Series]], quantity: str) -> None:
    plt = _pyplot()
    chain = robot.chain()
    assert robot.urdf is not None
    urdf_joints = {j.name: j for j in robot.urdf.joints}
    cols = 3
    rows = math.ceil(len(chain) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(12, 3 * rows), squeeze=False)
    legend = False
    for i, name in enumerate(chain):
        ax = axes[i // cols][i % cols]
        j = urdf_joints[name]
        virtual = name in robot.virtual_joints
        column = series_column(quantity, name, virtual)
        drawn = 0
        for label, s in runs:
            if column and column not in s:
                continue  # a torques-only shell: no q_virtual column
            ax.plot(s["t"], s[column] if column else np.zeros_like(s["t"]), label=label, linewidth=1.2)
            drawn += 1
        if not drawn:
            ax.text(0.5, 0.5, f"no {column} column", transform=ax.transAxes, ha="center", va="center", fontsize=8)
        if quantity == "tau" and not virtual and math.isfinite(j.effort) and j.effort > 0:
            limits = [-j.effort, j.effort]
        elif quantity == "q" and math.isfinite(j.lower):
            limits = [j.lower, j.upper]
        else:
            limits = []
        for lim in limits:
            ax.axhline(lim, color="black", linewidth=0.8)
        ax.set_title(f"{name} (virtual)" if virtual else name, fontsize=10)
        ax.set_xlabel("time (s)", fontsize=8)
        ax.set_ylabel("tau (N m)" if quantity == "tau" else "q (rad)", fontsize=8)
        ax.tick_params(labelsize=8)
        ax.grid(True, alpha=0.3)
        if not legend and drawn == len(runs):  # the first panel with every run's line
            ax.legend(fontsize=8)
            legend = True
    for i in range(len(chain), rows * cols):
        axes[i // cols][i % cols].axis("off")
    what = "joint torques and torque limits" if quantity == "tau" else "joint angles and joint limits"
    fig.suptitle(f"{title}: {what}")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
