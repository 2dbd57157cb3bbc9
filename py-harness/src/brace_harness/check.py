"""The check every plant passes before it is used: its dynamics against `brace inspect`.

On the robot alone (physical joints, no payload, no wrench, no deliberate extra body such as
mujoco-real's head), at random states within the joint limits, the plant's mass matrix `M(q)`,
Coriolis/centrifugal vector `c(q, qd)` and gravity vector `g(q)` must agree with `brace inspect
--scenario FILE --json` (the scenario's controller model: the URDF with the `[actuators]` applied,
so its `M` has each joint's armature on the diagonal; the physical rows and columns, virtual joints
at zero) to `tolerance` in norm relative to the norm: `|A - B| / |B|` (Frobenius / Euclidean).

The plant checked is the plant that runs (its own, scaled, armature): with `plant.armature_scale
= s` the reference is `brace inspect`'s `M + diag((s - 1) I_a)`, `I_a` the model's armature as
this harness merged it. With `s = 1` (every scenario we ship) that term is zero, so the check
compares the plant's armature, taken from our merge of `[actuators]` and the URDF, with the one
`brace` merged itself. Damping and Coulomb friction are not terms of `M`, `c` or `g` (the plants'
`dynamics` leave them out); the tests compare those facts with the FMU's parameters.

The frames the loads act at (wrench frame, wrench axes, payload frame) are checked the same way:
pose and origin Jacobian against `brace inspect --robot URDF --tip FRAME` (kinematics, which the
actuators do not change).

A plant that fails is refused with `PlantCheckFailed`, naming the quantity, the state and the error.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .binaries import inspect_scenario_states, inspect_states
from .plants.base import Plant, PlantError
from .spatial import Mat

TOLERANCE = 1e-9


class PlantCheckFailed(PlantError):
    """The plant disagrees with brace inspect."""


@dataclass
class CheckReport:
    plant: str
    states: int
    tolerance: float
    #: Largest relative error seen per quantity.
    worst: dict[str, float] = field(default_factory=dict)

    def __str__(self) -> str:
        parts = ", ".join(f"{k} {v:.1e}" for k, v in self.worst.items())
        return f"{self.plant} plant agrees with brace inspect at {self.states} random states (relative errors: {parts}; tolerance {self.tolerance:g})"


def relative_error(a: Mat, b: Mat) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    diff = float(np.linalg.norm(a - b))
    norm = float(np.linalg.norm(b))
    if not np.all(np.isfinite(a)):
        return float("inf")
    return diff / norm if norm > 1e-12 else diff


def check_plant(plant: Plant, brace: Path, work: Path, states: int = 20, seed: int = 1, tolerance: float = TOLERANCE, extra_frames: tuple[str, ...] = ()) -> CheckReport:
    """Runs the check (see the module doc); returns the report or raises PlantCheckFailed."""
    if plant.payload is not None:
        raise PlantCheckFailed("the check is made on the robot alone: build the plant without its payload")
    robot = plant.robot
    rng = np.random.default_rng(seed)
    samples = [robot.random_state(rng) for _ in range(states)]
    chain = robot.chain()
    index = {name: i for i, name in enumerate(chain)}
    phys = [index[n] for n in robot.joint_names]

    def full(values: Mat, names: list[str]) -> list[float]:
        by_name = dict(zip(robot.joint_names, values, strict=True))
        return [float(by_name.get(n, 0.0)) for n in names]

    report = CheckReport(plant.kind, states, tolerance)

    def record(quantity: str, error: float, k: int, q: Mat, qd: Mat) -> None:
        report.worst[quantity] = max(report.worst.get(quantity, 0.0), error)
        if not error <= tolerance:
            raise PlantCheckFailed(
                f"{plant.kind} plant refused: {quantity} differs from `brace inspect` by {error:.3e} (relative; tolerance {tolerance:g}) "
                f"at random state {k}: q = {np.round(q, 6).tolist()}, qd = {np.round(qd, 6).tolist()} ({robot.file}, joints {', '.join(robot.joint_names)})"
            )

    ref = inspect_scenario_states(brace, plant.scenario.file, [{"q": full(q, chain), "qd": full(qd, chain)} for q, qd in samples], work)
    # The plant's armature beyond the model's (zero unless plant.armature_scale != 1).
    extra_armature = np.diag([p.armature - m.armature for p, m in zip(plant.actuators, plant.model_actuators, strict=True)])
    for k, ((q, qd), r) in enumerate(zip(samples, ref, strict=True)):
        got = plant.dynamics(q, qd)
        mass = np.array(r["mass_matrix"])[np.ix_(phys, phys)] + extra_armature
        record("mass matrix", relative_error(got.mass_matrix, mass), k, q, qd)
        record("coriolis", relative_error(got.coriolis, np.array(r["coriolis"])[phys]), k, q, qd)
        record("gravity", relative_error(got.gravity, np.array(r["gravity"])[phys]), k, q, qd)

    frames = [plant.wrench.frame]
    if plant.wrench.axes != "base":
        frames.append(plant.wrench.axes)
    frames.extend(extra_frames)
    for name in dict.fromkeys(frames):
        names = robot.chain(name)
        ref = inspect_states(brace, robot.file, robot.base, name, [{"q": full(q, names), "qd": [0.0] * len(names)} for q, _ in samples], work)
        cols = {n: i for i, n in enumerate(names)}
        for k, ((q, qd), r) in enumerate(zip(samples, ref, strict=True)):
            got = plant.frame_pose(name, q)
            jac = np.zeros((6, robot.nv))
            ref_jac = np.array(r["jacobian"])
            for i, n in enumerate(robot.joint_names):
                if n in cols:
                    jac[:, i] = ref_jac[:, cols[n]]
            record(f"frame {name} pose", relative_error(got.pose, np.array(r["fk"])), k, q, qd)
            record(f"frame {name} jacobian", relative_error(got.jacobian, jac), k, q, qd)
    return report
