"""What every plant offers the couplings and the checks.

A plant is the physical arm of a scenario (virtual joints excluded), simulated at the scenario's
plant rate under joint torques held over each control period, with the scenario's wrench applied
as the environment's push `-nu` at the wrench frame; or, when the scenario has a `[payload]`, with
the payload body attached instead of the wrench (its weight is then the load, as in `brace
simulate`; the controller keeps the wrench as its F_R).

The loop is the zero-delay loop of `brace simulate`: at control step `k` (time `t_k = k dt`) the
plant's state `(q, qd)` goes to the controller, whose torque the plant then holds over
`[t_k, t_k + dt]`. `run` drives it; the controller is a callable.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..robot import PhysicalRobot
from ..scenario import Payload, Scenario, Wrench
from ..spatial import Mat

#: `controller(k, time, q, qd) -> tau` (physical joints, N m), called once per control step.
Controller = Callable[[int, float, Mat, Mat], Mat]


class PlantError(RuntimeError):
    """A plant that cannot be built, refused its check, or diverged."""


class PlantDiverged(PlantError):
    """The state became non-finite."""


@dataclass(frozen=True)
class Dynamics:
    """The robot's own terms at one state, as the plant computes them: `M qdd + c + g = tau`."""

    mass_matrix: Mat
    coriolis: Mat
    gravity: Mat


@dataclass(frozen=True)
class FramePose:
    """A frame's pose (4x4, base frame) and the geometric Jacobian of its origin (6 x n, rows
    [linear; angular], base axes)."""

    pose: Mat
    jacobian: Mat


class Plant(ABC):
    """Common state of the plants; see the module doc."""

    kind: str = ""

    def __init__(self, scenario: Scenario, robot: PhysicalRobot, payload: Payload | None) -> None:
        self.scenario = scenario
        self.robot = robot
        self.payload = payload
        self.wrench: Wrench = scenario.wrench
        #: A carried payload replaces the wrench: the body's weight is the load (as in brace).
        self.apply_wrench = payload is None
        self.step = 1.0 / scenario.timing.plant_rate
        self.control_period = 1.0 / scenario.timing.control_rate
        self.substeps = scenario.timing.substeps
        robot.frame(self.wrench.frame, "wrench.frame")
        if self.wrench.axes != "base":
            robot.frame(self.wrench.axes, "wrench.axes")
        if payload is not None:
            robot.frame(payload.frame, "payload.frame")
        #: Seconds spent inside the simulator (for the benchmark).
        self.plant_seconds = 0.0
        lower = np.array([j.lower for j in robot.joints])
        upper = np.array([j.upper for j in robot.joints])
        self._lower, self._upper = lower, upper
        #: Largest excursion past a position limit per joint over the last run (rad or m; <= 0 within),
        #: seen after every plant step, as the built-in plant records it.
        self.joint_excess = np.full(robot.nv, -np.inf)
        self._tau_shape = (robot.nv,)

    def limits_from_extremes(self, q_min: Mat, q_max: Mat) -> None:
        """`record_limits` over a set of states given by their per-joint minimum and maximum
        (identical: `lower - q` is monotone in `q` under rounding, so the largest excursion below
        the limit is `lower - min q`, above it `max q - upper`)."""
        np.maximum(self.joint_excess, np.maximum(np.subtract(self._lower, q_min), np.subtract(q_max, self._upper)), out=self.joint_excess)

    def record_limits(self, q: Mat) -> None:
        np.maximum(self.joint_excess, np.maximum(np.subtract(self._lower, q), np.subtract(q, self._upper)), out=self.joint_excess)

    @property
    def joint_names(self) -> list[str]:
        return self.robot.joint_names

    @abstractmethod
    def dynamics(self, q: Mat, qd: Mat) -> Dynamics:
        """`M(q)`, `c(q, qd)` (no gravity) and `g(q)` of the simulated robot (no wrench)."""

    @abstractmethod
    def frame_pose(self, frame: str, q: Mat) -> FramePose:
        """Pose and Jacobian of a named frame as the plant places it."""

    @abstractmethod
    def run(self, q0: Mat, qd0: Mat, steps: int, controller: Controller) -> tuple[Mat, Mat]:
        """Runs `steps` control periods from `(q0, qd0)`; returns the final `(q, qd)`."""

    def check_state(self, k: int, q: Mat, qd: Mat) -> None:
        # One sum is finite iff every entry is (a NaN or an infinity propagates); summed as Python
        # floats, the cheapest for a few entries.
        if not math.isfinite(sum(q.tolist()) + sum(qd.tolist())):
            bad = [n for n, a, b in zip(self.joint_names, q, qd, strict=True) if not (math.isfinite(a) and math.isfinite(b))]
            raise PlantDiverged(
                f"{self.kind} plant diverged at t = {k * self.control_period:.4f} s (control step {k}): "
                f"non-finite state on joint(s) {', '.join(bad)}"
            )

    def check_torque(self, k: int, tau: Mat) -> Mat:
        if not isinstance(tau, np.ndarray) or tau.dtype != np.float64:
            tau = np.asarray(tau, dtype=float)
        if tau.shape != self._tau_shape:
            raise PlantError(f"controller returned {tau.shape} torques at step {k}, expected {self.robot.nv} ({', '.join(self.joint_names)})")
        if not math.isfinite(sum(tau.tolist())):
            raise PlantError(f"controller returned a non-finite torque at t = {k * self.control_period:.4f} s: {tau.tolist()}")
        return tau
