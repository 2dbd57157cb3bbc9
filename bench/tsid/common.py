"""What the TSID bench shares between its parts: the scenario as it reads it, the task
trajectory of the scenario (Brace's quintic rest-to-rest profile), and the figures of a run.

Written for bench/tsid from Brace's own definitions (nothing copied from elsewhere):
- the scenario fields are those of control/src/scenario/spec.rs (the file is the truth; this
  reader takes the fields the bench needs and refuses what it cannot model, e.g. `[payload]`);
- the trajectory is control/src/trajectory.rs: between waypoints a and b,
  sigma(s) = 10 s^3 - 15 s^4 + 6 s^5, p = p_a + sigma (p_b - p_a), R = R_a exp(sigma [u theta]),
  omega = R_a u theta sigma', alpha = R_a u theta sigma'', the pose held before the first and
  after the last waypoint; waypoint offsets are from the start pose of the task frame (its
  forward kinematics at the start configuration), orientation the start's unless given
  (control/src/scenario/task.rs);
- the figures are those of `brace simulate`'s summary (control/src/simulation.rs): per control
  step k = 0..N-1 from the state at t_k and the reference at t_k, plus the final state at N dt
  for the errors.

Uses only numpy and the standard library, so report.py can run in any venv with numpy.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

Vec = npt.NDArray[np.float64]

#: v_s of the smooth Coulomb friction when the scenario does not give one (rad/s):
#: control/src/controllers/mod.rs, DEFAULT_FRICTION_VELOCITY.
DEFAULT_FRICTION_VELOCITY = 0.01


class BenchError(RuntimeError):
    """A scenario or input the bench cannot use; the message says why."""


# --- rotations ------------------------------------------------------------------------------------


def skew(v: Vec) -> Vec:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def exp_so3(w: Vec) -> Vec:
    """Rotation matrix of the rotation vector `w` (Rodrigues)."""
    theta = float(np.linalg.norm(w))
    k = skew(w)
    if theta < 1e-12:
        return np.eye(3) + k
    return np.eye(3) + math.sin(theta) / theta * k + (1.0 - math.cos(theta)) / (theta * theta) * (k @ k)


def log_so3(r: Vec) -> Vec:
    """Rotation vector (axis times angle, rad) of a rotation matrix; the same branches as
    control/src/trajectory.rs `rotation_log` (atan2 form, symmetric part near pi)."""
    v = 0.5 * np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    cos = min(1.0, max(-1.0, 0.5 * (float(np.trace(r)) - 1.0)))
    sin = float(np.linalg.norm(v))
    theta = math.atan2(sin, cos)
    if theta < math.pi - 0.05:
        return v * (theta / sin if sin > 1e-12 else 1.0)
    b = 0.5 * (r + r.T) - np.eye(3) * cos
    k = int(np.argmax(np.diag(b)))
    axis = b[:, k].copy()
    n = float(np.linalg.norm(axis))
    if n > 0.0:
        axis /= n
    if float(axis @ v) < 0.0:
        axis = -axis
    return axis * theta


def rpy_matrix(roll: float, pitch: float, yaw: float) -> Vec:
    """R = Rz(yaw) Ry(pitch) Rx(roll): nalgebra's `Rotation3::from_euler_angles(roll, pitch, yaw)`."""
    cr, sr, cp, sp, cy, sy = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw), math.sin(yaw)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


# --- scenario -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class WaypointSpec:
    time: float
    offset: Vec | None
    position: Vec | None
    rpy: Vec | None


@dataclass(frozen=True)
class ActuatorSpec:
    """`[actuators.<joint>]` overrides; None = the URDF's value (armature: 0)."""

    armature: float | None = None
    damping: float | None = None
    friction: float | None = None
    effort: float | None = None


@dataclass(frozen=True)
class ScenarioSpec:
    file: Path
    name: str
    robot: Path
    base: str
    task_frame: str
    duration: float
    control_rate: float
    plant_rate: float
    wrench_frame: str
    wrench_axes: str
    force: Vec
    moment: Vec
    waypoints: list[WaypointSpec]
    kp: Vec
    kd: Vec
    compensate_damping: bool
    compensate_friction: bool
    friction_velocity: float
    actuators: dict[str, ActuatorSpec]
    plant_clamp_effort: bool
    plant_friction: bool
    raw: dict[str, Any] = field(repr=False)

    @property
    def steps(self) -> int:
        return int(round(self.duration * self.control_rate))

    @property
    def dt(self) -> float:
        return 1.0 / self.control_rate

    @property
    def substeps(self) -> int:
        return int(round(self.plant_rate / self.control_rate))


def _vec(file: Path, value: Any, key: str, n: int) -> Vec:
    if not isinstance(value, list) or len(value) != n or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        raise BenchError(f"{file}: `{key}`: expected {n} numbers, got {value!r}")
    return np.array([float(v) for v in value])


def read_scenario(path: Path) -> ScenarioSpec:
    file = Path(path)
    try:
        doc = tomllib.loads(file.read_text())
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise BenchError(f"{file}: cannot read the scenario: {e}") from None
    if "payload" in doc:
        raise BenchError(f"{file}: `[payload]`: the TSID bench models the load as the scenario's [wrench] only")
    for key in ("robot", "base", "task_frame", "timing", "wrench", "waypoints", "controller"):
        if key not in doc:
            raise BenchError(f"{file}: `{key}` is missing")
    t, w, c = doc["timing"], doc["wrench"], doc["controller"]
    waypoints = []
    for i, wp in enumerate(doc["waypoints"]):
        offset = _vec(file, wp["offset"], f"waypoints[{i}].offset", 3) if "offset" in wp else None
        position = _vec(file, wp["position"], f"waypoints[{i}].position", 3) if "position" in wp else None
        if (offset is None) == (position is None):
            raise BenchError(f"{file}: `waypoints[{i}]`: expected exactly one of offset or position")
        rpy = _vec(file, wp["rpy"], f"waypoints[{i}].rpy", 3) if "rpy" in wp else None
        waypoints.append(WaypointSpec(float(wp["time"]), offset, position, rpy))
    actuators = {}
    for name, a in doc.get("actuators", {}).items():
        actuators[name] = ActuatorSpec(**{k: float(a[k]) for k in ("armature", "damping", "friction", "effort") if k in a})
    plant = doc.get("plant", {})
    if w.get("axes", "base") not in ("base", w["frame"]):
        raise BenchError(f"{file}: `wrench.axes` = {w['axes']!r}: the bench takes base axes or the wrench frame's own")
    if w["frame"] != doc["task_frame"]:
        raise BenchError(f"{file}: `wrench.frame` = {w['frame']!r}: the bench takes a wrench at the task frame only")
    kp = _vec(file, c["kp"], "controller.kp", 6)
    kd = _vec(file, c["kd"], "controller.kd", 6)
    return ScenarioSpec(
        file=file,
        name=str(doc["name"]),
        robot=(file.parent / doc["robot"]).resolve(),
        base=str(doc["base"]),
        task_frame=str(doc["task_frame"]),
        duration=float(t["duration"]),
        control_rate=float(t["control_rate"]),
        plant_rate=float(t["plant_rate"]),
        wrench_frame=str(w["frame"]),
        wrench_axes=str(w.get("axes", "base")),
        force=_vec(file, w["force"], "wrench.force", 3),
        moment=_vec(file, w.get("moment", [0.0, 0.0, 0.0]), "wrench.moment", 3),
        waypoints=waypoints,
        kp=kp,
        kd=kd,
        compensate_damping=bool(c.get("compensate_damping", True)),
        compensate_friction=bool(c.get("compensate_friction", False)),
        friction_velocity=float(c.get("friction_velocity", DEFAULT_FRICTION_VELOCITY)),
        actuators=actuators,
        plant_clamp_effort=bool(plant.get("clamp_effort", False)),
        plant_friction=bool(plant.get("friction", False)),
        raw=doc,
    )


def write_variant(source: Path, out: Path, force: Vec | None, record_rate: float | None, name_suffix: str = "") -> Path:
    """A copy of `source` with `[wrench] force` and/or `[timing] record_rate` replaced and the
    robot path made absolute (the copy lives elsewhere). Everything else is the file's text, line
    for line, so a variant runs the same as the original except for what it changes."""
    lines = source.read_text().splitlines()
    section = ""
    robot = (source.parent / tomllib.loads(source.read_text())["robot"]).resolve()
    done = {"force": force is None, "record_rate": record_rate is None, "robot": False}
    res = []
    for line in lines:
        s = line.strip()
        if s.startswith("["):
            section = s.strip("[]")
        key = s.split("=")[0].strip() if "=" in s and not s.startswith("#") else ""
        if section == "" and key == "robot":
            line = f'robot = "{robot}"'
            done["robot"] = True
        elif section == "" and key == "name" and name_suffix:
            line = f'name = "{tomllib.loads(s)["name"]}{name_suffix}"'
        elif section == "wrench" and key == "force" and force is not None:
            line = f"force = [{', '.join(repr(float(v)) for v in force)}]"
            done["force"] = True
        elif section == "timing" and key == "record_rate" and record_rate is not None:
            line = f"record_rate = {float(record_rate)!r}"
            done["record_rate"] = True
        res.append(line)
    missing = [k for k, v in done.items() if not v]
    if missing:
        raise BenchError(f"{source}: cannot make the variant: no line for {', '.join(missing)}")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(res) + "\n")
    return out


# --- trajectory -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Waypoint:
    time: float
    position: Vec
    rotation: Vec


class Trajectory:
    """Quintic rest-to-rest segments through timed waypoints (control/src/trajectory.rs)."""

    def __init__(self, waypoints: list[Waypoint]) -> None:
        if not waypoints:
            raise BenchError("a trajectory needs at least one waypoint")
        for a, b in zip(waypoints, waypoints[1:], strict=False):
            if not b.time > a.time:
                raise BenchError(f"waypoint times must increase: {a.time} then {b.time}")
        self.waypoints = waypoints
        self.times = np.array([w.time for w in waypoints])
        self.steps = [log_so3(a.rotation.T @ b.rotation) for a, b in zip(waypoints, waypoints[1:], strict=False)]

    @staticmethod
    def from_scenario(spec: ScenarioSpec, start_position: Vec, start_rotation: Vec) -> Trajectory:
        wps = []
        for w in spec.waypoints:
            p = start_position + w.offset if w.offset is not None else np.asarray(w.position)
            r = rpy_matrix(*w.rpy) if w.rpy is not None else start_rotation
            wps.append(Waypoint(w.time, p, r))
        return Trajectory(wps)

    def sample(self, t: float) -> tuple[Vec, Vec, Vec, Vec]:
        """Position, rotation, twist [v; omega] and acceleration [a; alpha] at `t` (base axes)."""
        first, last = self.waypoints[0], self.waypoints[-1]
        zero = np.zeros(6)
        if math.isnan(t) or t <= first.time or len(self.waypoints) == 1:
            return first.position.copy(), first.rotation.copy(), zero, zero.copy()
        if t >= last.time:
            return last.position.copy(), last.rotation.copy(), zero, zero.copy()
        k = int(np.searchsorted(self.times, t, side="right")) - 1
        a, b = self.waypoints[k], self.waypoints[k + 1]
        duration = b.time - a.time
        s = (t - a.time) / duration
        s2 = s * s
        sigma = s2 * s * (10.0 - 15.0 * s + 6.0 * s2)
        sigma_dot = 30.0 * s2 * (1.0 - 2.0 * s + s2) / duration
        sigma_ddot = 60.0 * s * (1.0 - 3.0 * s + 2.0 * s2) / (duration * duration)
        dp = b.position - a.position
        step = self.steps[k]
        axis_base = a.rotation @ step
        rotation = a.rotation @ exp_so3(step * sigma)
        twist = np.concatenate([dp * sigma_dot, axis_base * sigma_dot])
        acc = np.concatenate([dp * sigma_ddot, axis_base * sigma_ddot])
        return a.position + dp * sigma, rotation, twist, acc


# --- figures of a run -----------------------------------------------------------------------------


@dataclass
class RunFigures:
    """The table's figures for one controller on one scenario."""

    mean_sum_abs_tau: float
    max_position_error_mm: float
    rms_position_error_mm: float
    max_orientation_error_deg: float
    time_at_force_range_s: float
    time_on_stop_s: float
    per_joint_at_force_range_s: dict[str, float]
    per_joint_on_stop_s: dict[str, float]
    joints_on_stop_at_end: list[str]
    max_torque_rate: float

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def figures(
    joint_names: list[str],
    dt: float,
    tau: Vec,
    position_error: Vec,
    orientation_error: Vec,
    q: Vec,
    effort: Vec,
    lower: Vec,
    upper: Vec,
    max_position_error: float | None = None,
    max_orientation_error: float | None = None,
) -> RunFigures:
    """Figures from per-control-step arrays: `tau` (N x n) the torque commanded over each step,
    `q` (N x n) the state at each step, the errors (m, rad) at each step (an error array may hold
    one more entry, the final state). A joint is at its force range when |tau| >= effort (1e-9
    relative slack for the exact clamp) and on a stop when q is at or past a position limit."""
    at_range = np.abs(tau) >= effort * (1.0 - 1e-9)
    on_stop = (q <= lower) | (q >= upper)
    max_p = float(np.max(position_error)) if max_position_error is None else max_position_error
    max_o = float(np.max(orientation_error)) if max_orientation_error is None else max_orientation_error
    rate = np.abs(np.diff(tau, axis=0)) / dt if len(tau) > 1 else np.zeros((1, tau.shape[1]))
    return RunFigures(
        mean_sum_abs_tau=float(np.mean(np.sum(np.abs(tau), axis=1))),
        max_position_error_mm=1e3 * max_p,
        rms_position_error_mm=1e3 * float(np.sqrt(np.mean(position_error[: len(tau)] ** 2))),
        max_orientation_error_deg=math.degrees(max_o),
        time_at_force_range_s=dt * int(np.count_nonzero(at_range.any(axis=1))),
        time_on_stop_s=dt * int(np.count_nonzero(on_stop.any(axis=1))),
        per_joint_at_force_range_s={n: dt * int(c) for n, c in zip(joint_names, at_range.sum(axis=0), strict=True) if c},
        per_joint_on_stop_s={n: dt * int(c) for n, c in zip(joint_names, on_stop.sum(axis=0), strict=True) if c},
        joints_on_stop_at_end=[n for n, s in zip(joint_names, on_stop[-1], strict=True) if s],
        max_torque_rate=float(np.max(rate)),
    )


def percentiles_us(times_ns: Vec) -> dict[str, float]:
    """Median, 99.9th percentile and maximum (us), as `brace bench` ranks its steps
    (cli/src/bench.rs: sorted, index round(p (n - 1)))."""
    s = np.sort(np.asarray(times_ns, dtype=float))
    at = lambda p: float(s[min(len(s) - 1, int(round(p * (len(s) - 1))))])  # noqa: E731
    return {"median_us": at(0.5) / 1e3, "p999_us": at(0.999) / 1e3, "max_us": float(s[-1]) / 1e3}
