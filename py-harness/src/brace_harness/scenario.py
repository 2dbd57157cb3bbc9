"""What the plants need from a scenario file (TOML, the format `brace` reads): the robot, its base
and task frame, the wrench, the timing, the payload, the actuators and the plant's actuation.

The start configuration is deliberately *not* read here: it comes from the controller shell (the
FMU's start values, the service's config reply), which solved it with the same IK as `brace
simulate`. The shell also validates the whole file; this reader checks the fields it uses and
names the field in every error, with the rules (and the messages, where they name a range) of
`brace` (control/src/scenario/robot.rs):

- `[actuators.<joint>]`: `armature` (kg m^2, >= 0, at most 1e4), `damping` (N m s/rad, >= 0, at
  most 1e6), `friction` (N m, Coulomb, >= 0, at most 1e6), `effort` (N m, > 0, at most 1e7), each
  optional; the joint must be a physical joint of the chain (a virtual joint has no actuator).
  They replace the URDF's values (see `actuators.model_actuators` for the merge).
- `[plant]`: `friction` and `clamp_effort` (booleans), `armature_scale`, `damping_scale`,
  `friction_scale`, `wrench_scale` (finite, >= 0, default 1); `friction` needs
  `timing.integrator = "semi-implicit-euler"` and `wrench_scale` != 1 is refused with a
  `[payload]` (the plant carries the body instead of the wrench), as `brace` refuses them.
- `[safety]` and `[observer]` concern the controller only: the FMU and the service packed from
  the scenario apply them (and validate them); here they must merely be tables.
Unknown keys of `[actuators.<joint>]` and `[plant]` are errors.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .actuators import ActuatorSpec, PlantSpec
from .robot import PhysicalRobot
from .spatial import Mat


class ScenarioError(ValueError):
    """A scenario field the harness cannot use; the message names the file and field."""


@dataclass(frozen=True)
class Wrench:
    """`[wrench]`: the wrench `nu = [force; moment]` the robot must exert on its environment at
    `frame`, in the axes of `axes` ("base" or a frame). The environment pushes back with `-nu`."""

    frame: str
    axes: str
    force: Mat
    moment: Mat


@dataclass(frozen=True)
class Payload:
    """`[payload]`: a rigid body fixed to `frame`: mass (kg), centre of mass (m, frame axes; the
    frame origin when absent) and inertia about the centre of mass (kg m^2, frame axes, given as
    `[ixx, iyy, izz, ixy, ixz, iyz]`), the shape `brace` reads. With a payload the plant carries the
    body, weight and all, and does not apply `[wrench]` (the controller keeps the wrench as F_R)."""

    frame: str
    mass: float
    com: Mat
    inertia: Mat


@dataclass(frozen=True)
class Timing:
    duration: float
    control_rate: float
    plant_rate: float
    integrator: str
    record_rate: float

    @property
    def substeps(self) -> int:
        """Plant steps per control period."""
        return int(round(self.plant_rate / self.control_rate))


@dataclass(frozen=True)
class Scenario:
    file: Path
    name: str
    description: str
    robot: Path
    base: str
    task_frame: str
    timing: Timing
    wrench: Wrench
    payload: Payload | None
    #: `[actuators.<joint>]` by joint name (only the joints the file names).
    actuators: dict[str, ActuatorSpec] = field(default_factory=dict)
    #: `[plant]` (its defaults when absent).
    plant: PlantSpec = field(default_factory=PlantSpec)

    @property
    def plant_wrench(self) -> Wrench:
        """The wrench the plant applies: `[wrench]` times `plant.wrench_scale` (the controller
        keeps the scenario's)."""
        k = self.plant.wrench_scale
        if k == 1.0:
            return self.wrench
        return Wrench(frame=self.wrench.frame, axes=self.wrench.axes, force=self.wrench.force * k, moment=self.wrench.moment * k)

    @staticmethod
    def load(path: str | Path) -> Scenario:
        return read_scenario(Path(path))


def _field(file: Path, table: dict, key: str, prefix: str = "") -> object:
    if key not in table:
        raise ScenarioError(f"{file}: field `{prefix}{key}` is missing")
    return table[key]


def _str(file: Path, table: dict, key: str, prefix: str = "") -> str:
    v = _field(file, table, key, prefix)
    if not isinstance(v, str):
        raise ScenarioError(f"{file}: field `{prefix}{key}`: expected a string, got {v!r}")
    return v


def _number(file: Path, table: dict, key: str, prefix: str = "", positive: bool = False) -> float:
    v = _field(file, table, key, prefix)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise ScenarioError(f"{file}: field `{prefix}{key}`: expected a finite number, got {v!r}")
    if positive and float(v) <= 0.0:
        raise ScenarioError(f"{file}: field `{prefix}{key}`: expected a positive number, got {v}")
    return float(v)


def _vector(file: Path, value: object, key: str, count: int, form: str) -> Mat:
    if not isinstance(value, list) or len(value) != count:
        raise ScenarioError(f"{file}: field `{key}`: expected {count} numbers {form}, got {value!r}")
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
            raise ScenarioError(f"{file}: field `{key}`: expected finite numbers {form}, got {v!r}")
        out.append(float(v))
    return np.array(out)


def _table(file: Path, doc: dict, key: str) -> dict:
    v = _field(file, doc, key)
    if not isinstance(v, dict):
        raise ScenarioError(f"{file}: field `{key}`: expected a table [{key}]")
    return v


def read_payload(file: Path, table: dict) -> Payload:
    p = "payload."
    frame = _str(file, table, "frame", p)
    mass = _number(file, table, "mass", p)
    if mass <= 0.0:
        raise ScenarioError(f"{file}: field `payload.mass`: expected a positive mass (kg), got {mass}")
    com = _vector(file, table.get("com", [0.0, 0.0, 0.0]), "payload.com", 3, "[x, y, z] (m, frame axes)")
    raw = _field(file, table, "inertia", p)
    ixx, iyy, izz, ixy, ixz, iyz = _vector(file, raw, "payload.inertia", 6, "[ixx, iyy, izz, ixy, ixz, iyz] (kg m^2)")
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    eig = np.linalg.eigvalsh(inertia)
    if eig[0] < -1e-12 * max(1.0, eig[-1]) or eig[0] + eig[1] < eig[2] - 1e-12 * max(1.0, eig[-1]):
        raise ScenarioError(f"{file}: field `payload.inertia`: not a physical inertia (principal moments {eig.tolist()} must be >= 0 and satisfy the triangle inequality)")
    return Payload(frame=frame, mass=mass, com=com, inertia=inertia)


#: `[actuators.<joint>]` keys, with brace's upper bounds (control/src/actuators.rs) as numbers and
#: as its messages print them.
ACTUATOR_KEYS: dict[str, tuple[float, str]] = {"armature": (1e4, "1e4"), "damping": (1e6, "1e6"), "friction": (1e6, "1e6"), "effort": (1e7, "1e7")}
PLANT_FLAGS = ("friction", "clamp_effort")
PLANT_SCALES = ("armature_scale", "damping_scale", "friction_scale", "wrench_scale")


def _unknown_keys(file: Path, table: dict, prefix: str, known: tuple[str, ...]) -> None:
    for key in table:
        if key not in known:
            raise ScenarioError(f"{file}: field `{prefix}{key}`: unknown key; expected one of {', '.join(known)}")


def _at_least_zero(file: Path, table: dict, key: str, prefix: str, strict: bool = False) -> float:
    v = _number(file, table, key, prefix)
    if not (v > 0.0 if strict else v >= 0.0):
        raise ScenarioError(f"{file}: field `{prefix}{key}`: expected a finite number {'>' if strict else '>='} 0, got {v}")
    return v


def read_actuators(file: Path, table: dict, robot_file: Path, base: str, task_frame: str) -> dict[str, ActuatorSpec]:
    """`[actuators.<joint>]` (see the module doc); the joint names are checked against the URDF's
    chain from `base` to `task_frame`."""
    if not table:
        return {}
    robot = PhysicalRobot.from_urdf(robot_file, base, task_frame)
    physical = robot.joint_names
    out: dict[str, ActuatorSpec] = {}
    for name, entry in table.items():
        prefix = f"actuators.{name}"
        if name not in physical:
            if name in robot.virtual_joints:
                problem = "is a virtual joint: it has no actuator (Sec. 6.2)"
            else:
                problem = f"no physical joint of that name; expected one of {', '.join(physical)}"
            raise ScenarioError(f"{file}: field `{prefix}`: {problem}")
        if not isinstance(entry, dict):
            raise ScenarioError(f"{file}: field `{prefix}`: expected a table [{prefix}] with armature, damping, friction and/or effort")
        _unknown_keys(file, entry, prefix + ".", tuple(ACTUATOR_KEYS))
        values: dict[str, float] = {}
        for key, (most, text) in ACTUATOR_KEYS.items():
            if key in entry:
                v = _at_least_zero(file, entry, key, prefix + ".", strict=key == "effort")
                if v > most:
                    raise ScenarioError(f"{file}: field `{prefix}.{key}`: expected at most {text}, got {v}")
                values[key] = v
        out[name] = ActuatorSpec(**values)
    return out


def read_plant(file: Path, table: dict, timing: Timing, payload: Payload | None) -> PlantSpec:
    """`[plant]` (see the module doc)."""
    p = "plant."
    _unknown_keys(file, table, p, PLANT_FLAGS + PLANT_SCALES)
    flags: dict[str, bool] = {}
    for key in PLANT_FLAGS:
        v = table.get(key, False)
        if not isinstance(v, bool):
            raise ScenarioError(f"{file}: field `{p}{key}`: expected true or false, got {v!r}")
        flags[key] = v
    scales = {key: _at_least_zero(file, table, key, p) if key in table else 1.0 for key in PLANT_SCALES}
    if flags["friction"] and timing.integrator != "semi-implicit-euler":
        raise ScenarioError(f'{file}: field `plant.friction`: needs timing.integrator = "semi-implicit-euler" (stiction is a velocity-level constraint)')
    if scales["wrench_scale"] != 1.0 and payload is not None:
        raise ScenarioError(
            f"{file}: field `plant.wrench_scale`: scales the [wrench] the plant applies, but with a [payload] body the plant carries the body instead; change payload.mass"
        )
    return PlantSpec(**flags, **scales)


def read_scenario(file: Path) -> Scenario:
    try:
        doc = tomllib.loads(file.read_text())
    except OSError as e:
        raise ScenarioError(f"{file}: cannot read scenario: {e}") from None
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{file}: {e}") from None
    robot = file.parent / _str(file, doc, "robot")
    t = _table(file, doc, "timing")
    timing = Timing(
        duration=_number(file, t, "duration", "timing.", positive=True),
        control_rate=_number(file, t, "control_rate", "timing.", positive=True),
        plant_rate=_number(file, t, "plant_rate", "timing.", positive=True),
        integrator=_str(file, t, "integrator", "timing."),
        record_rate=_number(file, t, "record_rate", "timing.", positive=True),
    )
    ratio = timing.plant_rate / timing.control_rate
    if ratio < 1.0 or abs(ratio - round(ratio)) > 1e-9:
        raise ScenarioError(f"{file}: field `timing.plant_rate`: expected a whole multiple of control_rate ({timing.control_rate}), got {timing.plant_rate}")
    if timing.duration * timing.control_rate > 1e8:
        raise ScenarioError(f"{file}: field `timing.duration`: at most 1e8 control steps")
    w = _table(file, doc, "wrench")
    wrench = Wrench(
        frame=_str(file, w, "frame", "wrench."),
        axes=_str(file, w, "axes", "wrench."),
        force=_vector(file, _field(file, w, "force", "wrench."), "wrench.force", 3, "[fx, fy, fz] (N)"),
        moment=_vector(file, w.get("moment", [0.0, 0.0, 0.0]), "wrench.moment", 3, "[mx, my, mz] (N m)"),
    )
    payload = read_payload(file, _table(file, doc, "payload")) if "payload" in doc else None
    base = _str(file, doc, "base")
    task_frame = _str(file, doc, "task_frame")
    actuators = read_actuators(file, _table(file, doc, "actuators"), robot, base, task_frame) if "actuators" in doc else {}
    plant = read_plant(file, _table(file, doc, "plant"), timing, payload) if "plant" in doc else PlantSpec()
    for section in ("safety", "observer"):
        if section in doc:
            _table(file, doc, section)  # the controller's: the shells apply and validate them
    return Scenario(
        file=file,
        name=_str(file, doc, "name"),
        description=_str(file, doc, "description") if "description" in doc else "",
        robot=robot,
        base=base,
        task_frame=task_frame,
        timing=timing,
        wrench=wrench,
        payload=payload,
        actuators=actuators,
        plant=plant,
    )
