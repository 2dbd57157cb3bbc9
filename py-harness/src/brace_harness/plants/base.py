"""What every plant offers the couplings and the checks.

A plant is the physical arm of a scenario (virtual joints excluded), simulated at the scenario's
plant rate under joint torques held over each control period, with the scenario's wrench applied
as the environment's push `-nu` at the wrench frame; or, when the scenario has a `[payload]`, with
the payload body attached instead of the wrench (its weight is then the load, as in `brace
simulate`; the controller keeps the wrench as its F_R).

The loop is the zero-delay loop of `brace simulate`: at control step `k` (time `t_k = k dt`) the
plant's state `(q, qd)` goes to the controller, whose torque the plant then holds over
`[t_k, t_k + dt]`. `run` drives it; the controller is a callable.

The actuators are those of the scenario (`actuators.py`): each joint's armature, damping and
Coulomb friction as `[actuators]` and the URDF give them, times the `[plant]` scales; the wrench
the plant applies is `[wrench]` times `plant.wrench_scale`. With `plant.clamp_effort` the torque
the plant applies over a control period is the commanded one clamped at each joint's effort limit,
and each joint's time clamped is counted (`saturated_time`), exactly as the built-in plant does it
(control/src/plant.rs `Plant::advance`: one clamp of the held torque per control period, whose
whole length counts when the demand exceeded the limit). How each plant models the armature,
damping and friction is in its own module doc.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..actuators import Actuator, column, model_actuators, plant_actuators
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
    #: True when the plant's joints hit mechanical stops at their position limits (then
    #: `stop_time` counts the time each joint sat on one).
    has_stops: bool = False
    #: True when the plant that runs has bodies the checked one has not (a deliberate model error).
    adds_bodies: bool = False

    @classmethod
    def for_check(cls, scenario: Scenario, robot: PhysicalRobot) -> Plant:
        """The plant as `check.check_plant` compares it with `brace inspect`: the robot alone (no
        payload, no deliberate extra body), with the actuators of the plant that runs."""
        return cls(scenario, robot, None)

    def __init__(self, scenario: Scenario, robot: PhysicalRobot, payload: Payload | None) -> None:
        self.scenario = scenario
        self.robot = robot
        self.payload = payload
        #: The wrench the plant applies (the scenario's times plant.wrench_scale).
        self.wrench: Wrench = scenario.plant_wrench
        #: The model's actuator facts (what the controller is told) and the plant's (scaled).
        self.model_actuators: list[Actuator] = model_actuators(robot, scenario.actuators)
        self.actuators: list[Actuator] = plant_actuators(self.model_actuators, scenario.plant)
        #: Coulomb friction on (plant.friction) and the effort clamp on (plant.clamp_effort).
        self.friction_on = scenario.plant.friction
        self.clamp_effort = scenario.plant.clamp_effort
        self.effort_limit = column(self.actuators, "limit")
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
        #: Seconds each joint's applied torque was clamped at its effort limit over the last run.
        self.saturated_time = np.zeros(robot.nv)
        #: Seconds each joint sat on a mechanical stop over the last run (plants with stops).
        self.stop_time = np.zeros(robot.nv)
        self._tau_shape = (robot.nv,)

    def start_records(self) -> None:
        """Clears what a run records (limit excursions, clamp and stop times)."""
        self.joint_excess[:] = -np.inf
        self.saturated_time[:] = 0.0
        self.stop_time[:] = 0.0

    def applied_torque(self, tau: Mat) -> Mat:
        """The torque the plant applies over a control period for the commanded `tau`: clamped at
        the effort limits with plant.clamp_effort (counting the period as clamped time on each
        joint whose demand exceeded its limit), else `tau` itself."""
        if not self.clamp_effort:
            return tau
        over = np.abs(tau) > self.effort_limit
        if not over.any():
            return tau
        self.saturated_time[over] += self.control_period
        return np.clip(tau, -self.effort_limit, self.effort_limit)

    def saturation(self) -> list[dict[str, float | str]]:
        """`plant_saturation` of summary.json: the joints the plant clamped, with the seconds."""
        return [{"joint": n, "seconds": float(t)} for n, t in zip(self.joint_names, self.saturated_time, strict=True) if t > 0.0]

    def stops(self) -> list[dict[str, float | str]]:
        """`plant_stop_time` of summary.json: the joints that sat on a stop, with the seconds."""
        return [{"joint": n, "seconds": float(t)} for n, t in zip(self.joint_names, self.stop_time, strict=True) if t > 0.0]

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
