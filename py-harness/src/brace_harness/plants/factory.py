"""Building a checked plant: the robot alone (`Plant.for_check`: no payload, no deliberate extra
body, the plant's own actuators) is built and checked against `brace inspect`, then the plant that
runs is built the same way with the payload attached (if the scenario has one) and, for
`mujoco-real`, the Sawyer's head."""

from __future__ import annotations

from pathlib import Path

from ..check import CheckReport, check_plant
from ..robot import PhysicalRobot
from ..scenario import Scenario
from .base import Plant, PlantError

KINDS = ("mujoco", "mujoco-real", "exudyn")


def plant_class(kind: str) -> type[Plant]:
    if kind == "mujoco":
        from .mujoco_plant import MujocoPlant

        return MujocoPlant
    if kind == "mujoco-real":
        from .mujoco_plant import MujocoRealPlant

        return MujocoRealPlant
    if kind == "exudyn":
        from .exudyn_plant import ExudynPlant

        return ExudynPlant
    raise PlantError(f"unknown plant '{kind}'; expected one of {', '.join(KINDS)}")


def make_plant(kind: str, scenario: Scenario, brace: Path, work: Path, states: int = 20, seed: int = 1) -> tuple[Plant, CheckReport]:
    """The checked plant of `scenario` (raises PlantCheckFailed when the check fails)."""
    cls = plant_class(kind)
    robot = PhysicalRobot.from_urdf(scenario.robot, scenario.base, scenario.task_frame)
    alone = cls.for_check(scenario, robot)
    extra = (scenario.payload.frame,) if scenario.payload is not None else ()
    report = check_plant(alone, brace, work, states=states, seed=seed, extra_frames=extra)
    if scenario.payload is None and not cls.adds_bodies:
        return alone, report
    return cls(scenario, robot, scenario.payload), report
