"""Actuator facts of the physical joints, merged as `brace` merges them (control/src/actuators.rs,
control/src/scenario/robot.rs), and what the `[plant]` section makes of them.

The *model's* facts (what the controller is told, and what `brace inspect --scenario` computes
with) are, per physical joint in chain order:

- armature `I_a` (kg m^2): 0 (URDF has no such field) unless `[actuators.<joint>] armature`;
- damping `D` (N m s/rad): the URDF's `<dynamics damping>` unless `[actuators.<joint>] damping`;
- Coulomb friction `F_c` (N m): the URDF's `<dynamics friction>` unless
  `[actuators.<joint>] friction`;
- effort limit (N m): the URDF's `<limit effort>` unless `[actuators.<joint>] effort`; 0 or
  +inf means no limit (nothing is clamped or reported on that joint).

The *plant's* facts are the model's with armature, damping and friction times
`plant.armature_scale`, `plant.damping_scale` and `plant.friction_scale`. The plant applies the
friction only with `plant.friction = true` (then the URDF's friction counts when `[actuators]`
does not replace it, as in the built-in plant) and clamps the applied torque at the effort limit
only with `plant.clamp_effort = true`. Without a `[plant]` section a plant has the model's
armature and damping, no Coulomb friction and no clamp.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .robot import PhysicalRobot
from .spatial import Mat


@dataclass(frozen=True)
class Actuator:
    """One physical joint's facts (rotational units; linear ones on a prismatic joint)."""

    armature: float
    damping: float
    friction: float
    #: 0 or +inf: no limit.
    effort: float

    @property
    def limit(self) -> float:
        """The effort limit as a bound: +inf where none is given."""
        return self.effort if (math.isfinite(self.effort) and self.effort > 0.0) else math.inf


@dataclass(frozen=True)
class ActuatorSpec:
    """`[actuators.<joint>]` as written: each key optional (absent: the URDF's value)."""

    armature: float | None = None
    damping: float | None = None
    friction: float | None = None
    effort: float | None = None


@dataclass(frozen=True)
class PlantSpec:
    """`[plant]` as written (the built-in plant's defaults when absent)."""

    friction: bool = False
    clamp_effort: bool = False
    armature_scale: float = 1.0
    damping_scale: float = 1.0
    friction_scale: float = 1.0
    wrench_scale: float = 1.0


def model_actuators(robot: PhysicalRobot, overrides: dict[str, ActuatorSpec]) -> list[Actuator]:
    """The model's facts of `robot`'s physical joints (chain order): the URDF's, replaced by
    `overrides` key by key (the names are checked when the scenario is read)."""
    out = []
    for j in robot.joints:
        o = overrides.get(j.name, ActuatorSpec())
        out.append(
            Actuator(
                armature=0.0 if o.armature is None else o.armature,
                damping=j.damping if o.damping is None else o.damping,
                friction=j.friction if o.friction is None else o.friction,
                effort=j.effort if o.effort is None else o.effort,
            )
        )
    return out


def plant_actuators(model: list[Actuator], plant: PlantSpec) -> list[Actuator]:
    """The plant's facts: the model's armature, damping and friction times the `[plant]` scales
    (the effort limit unscaled)."""
    return [
        Actuator(a.armature * plant.armature_scale, a.damping * plant.damping_scale, a.friction * plant.friction_scale, a.effort)
        for a in model
    ]


def column(actuators: list[Actuator], fact: str) -> Mat:
    """One fact of every joint as a vector (`"limit"` for the bounds, +inf where none)."""
    return np.array([float(getattr(a, fact)) for a in actuators])
