"""What the plants need from a scenario file (TOML, the format `brace` reads): the robot, its base
and task frame, the wrench, the timing and the payload.

The start configuration is deliberately *not* read here: it comes from the controller shell (the
FMU's start values, the service's config reply), which solved it with the same IK as `brace
simulate`. The shell also validates the whole file; this reader checks the fields it uses and
names the field in every error.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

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


def read_scenario(file: Path) -> Scenario:
    try:
        doc = tomllib.loads(file.read_text())
    except OSError as e:
        raise ScenarioError(f"{file}: cannot read scenario: {e}") from None
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{file}: {e}") from None
    # The harness's plants apply the URDF's dynamics only: a scenario whose actuators (armature,
    # friction, effort clamp) differ from them would run on a different robot without a word.
    for section in ("actuators", "plant"):
        if section in doc:
            raise ScenarioError(f"{file}: section `[{section}]`: the MuJoCo and exudyn plants do not model actuators; "
                                "run this scenario with `brace simulate` or `brace compare` (the built-in plant)")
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
    return Scenario(
        file=file,
        name=_str(file, doc, "name"),
        description=_str(file, doc, "description") if "description" in doc else "",
        robot=robot,
        base=_str(file, doc, "base"),
        task_frame=_str(file, doc, "task_frame"),
        timing=timing,
        wrench=wrench,
        payload=payload,
    )
