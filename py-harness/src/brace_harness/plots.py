"""The plots `brace simulate` draws, with matplotlib: `sum_abs_tau.png` (sum |tau| over time, the
paper's Figs. 3 and 7), `joint_torques.png` (each joint's torque and its limit, Figs. 4a and 8a) and
`joint_angles.png` (each joint's angle and its limits, Figs. 4b and 8b). Several runs overlay."""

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
        ax.plot(s["t"], s["sum_abs_tau"], label=label, linewidth=1.5)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("sum |tau| (N m)")
    ax.set_title(f"{title}: sum of absolute joint torques")
    ax.set_ylim(bottom=0.0)
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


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
    for i, name in enumerate(chain):
        ax = axes[i // cols][i % cols]
        j = urdf_joints[name]
        virtual = name in robot.virtual_joints
        column = series_column(quantity, name, virtual)
        for label, s in runs:
            ax.plot(s["t"], s[column] if column else np.zeros_like(s["t"]), label=label, linewidth=1.2)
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
        if i == 0:
            ax.legend(fontsize=8)
    for i in range(len(chain), rows * cols):
        axes[i // cols][i % cols].axis("off")
    what = "joint torques and torque limits" if quantity == "tau" else "joint angles and joint limits"
    fig.suptitle(f"{title}: {what}")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
