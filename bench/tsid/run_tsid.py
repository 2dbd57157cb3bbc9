"""TSID (task-space inverse dynamics, one QP per control step) on a Brace scenario, closed loop on
a MuJoCo plant of the same arm with its actuators. Writes summary.json and timeseries.csv.

    python bench/tsid/run_tsid.py SCENARIO --start-csv BRACE_TIMESERIES --out DIR [options]

The start configuration is the first row of a Brace `timeseries.csv` of the same scenario (the q
Brace's IK solved), so TSID and Brace start identically; qd = 0. The task reference is Brace's
trajectory (common.Trajectory), sampled at every control step.

The controller, per control step k (t = k dt, state (q, qd) from the plant):
- TSID `InverseDynamicsFormulationAccForce` on a fixed-base `RobotWrapper` of the URDF (Pinocchio
  model with `model.armature` = the scenario's armature, so M carries it);
- motion tasks (cost, priority 1): `TaskSE3Equality` on the task frame, world-aligned errors
  (`useLocalFrame(False)`), Kp, Kd = the scenario's [controller] kp, kd, weight 1, reference the
  trajectory's pose, twist and acceleration; `TaskJointPosture` to the start q, weight 1e-3,
  Kp 10, Kd 2 sqrt(10) (--posture-weight, --posture-kp);
- constraints (priority 0): `TaskActuationBounds` and `TaskJointPosVelAccBounds` (URDF position
  and velocity limits, viability, acceleration bound effort / (M_ii(q0)), M with armature);
- the load: `Measured6dWrench` at the wrench frame with the force on the robot, -nu, so TSID's
  dynamics read M a + h + J^T nu = tau, as Brace's tau_R = J^T nu (eq. 11);
- the actuation bounds are the force ranges less the damping and friction the joint will lose at
  the current velocity (D qd + F_c tanh(qd / v_s)): that is the share TSID's torque may have
  (--plain-bounds: the force ranges themselves);
- the command: TSID's torque + D v + F_c tanh(v / v_s), v = qd + a dt/2 (the feed-forward of
  Brace's controller, control/src/controllers/core.rs `finish`, with TSID's a), clamped at the
  force ranges.
If the QP fails (the bounds conflict once a joint is past a limit), the step is solved again by
the same formulation without the joint bounds; the count is reported.

Timing: the QP step is `computeProblemData` + `solve` + `getActuatorForces` + `getAccelerations`
(through TSID's Python bindings), the controller step all of the above plus the reference,
the bounds and the feed-forward. The closed loop is run --repeats times (deterministic: the runs
are checked to be bit-identical) and each step counts with its fastest repetition, as
`brace bench --scenario` does (cli/src/bench.rs).
"""

from __future__ import annotations

import argparse
import csv
import gc
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import mujoco  # noqa: E402
import pinocchio as pin  # noqa: E402
import tsid  # noqa: E402
from common import BenchError, ScenarioSpec, Trajectory, Vec, figures, log_so3, percentiles_us, read_scenario  # noqa: E402
from mujoco_plant import WARNINGS, JointFacts, MujocoActuatedPlant  # noqa: E402

#: Solver status of a solved QP (tsid::solvers::HQP_STATUS_OPTIMAL).
OPTIMAL = 0


def joint_facts(spec: ScenarioSpec, model: pin.Model) -> list[JointFacts]:
    """The physical joints in chain order: URDF limits and dynamics, `[actuators.*]` overrides."""
    facts = []
    for jid in range(1, model.njoints):
        name = model.names[jid]
        iv = model.joints[jid].idx_v
        if model.joints[jid].nv != 1:
            raise BenchError(f"joint {name}: {model.joints[jid].nv} dofs; the bench takes 1-dof joints")
        a = spec.actuators.get(name)
        facts.append(
            JointFacts(
                name=name,
                lower=float(model.lowerPositionLimit[iv]),
                upper=float(model.upperPositionLimit[iv]),
                velocity=float(model.velocityLimit[iv]),
                armature=_pick(a, "armature", 0.0),
                damping=_pick(a, "damping", model.damping[iv]),
                friction=_pick(a, "friction", model.friction[iv]),
                effort=_pick(a, "effort", model.effortLimit[iv]),
            )
        )
    unknown = set(spec.actuators) - {f.name for f in facts}
    if unknown:
        raise BenchError(f"[actuators]: {sorted(unknown)} are not joints of {spec.robot}")
    return facts


def _pick(a: Any, key: str, urdf: float) -> float:
    """`[actuators.<joint>] key` when given, else the URDF's value."""
    given = getattr(a, key) if a is not None else None
    return float(given) if given is not None else float(urdf)


def pinocchio_model(spec: ScenarioSpec) -> tuple[pin.Model, list[JointFacts]]:
    model = pin.buildModelFromUrdf(str(spec.robot))
    facts = joint_facts(spec, model)
    # A URDF link reached by a fixed joint of the same name (sawyer.urdf: joint and link
    # `right_hand`) gives Pinocchio two frames of that name, FIXED_JOINT and BODY, at the same
    # placement on the same joint; TSID's tasks look frames up by name alone and refuse the
    # ambiguity. The joint's frame is renamed `<name>__joint`; the body frame keeps the name.
    for name in {spec.task_frame, spec.wrench_frame, spec.base}:
        same = [i for i, f in enumerate(model.frames) if f.name == name]
        if len(same) > 1:
            body = [i for i in same if model.frames[i].type == pin.FrameType.BODY]
            if len(body) != 1:
                raise BenchError(f"{spec.robot}: {len(same)} frames named {name!r} and no single link among them")
            b = model.frames[body[0]]
            for i in same:
                f = model.frames[i]
                if i == body[0]:
                    continue
                if f.parentJoint != b.parentJoint or not np.allclose(f.placement.homogeneous, b.placement.homogeneous, atol=0.0):
                    raise BenchError(f"{spec.robot}: frames named {name!r} at different places")
                f.name = f"{name}__joint"
                model.frames[i] = f
    if not model.existFrame(spec.base) or not model.existFrame(spec.task_frame):
        raise BenchError(f"{spec.robot}: frames {spec.base!r} / {spec.task_frame!r} not found")
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    base = data.oMf[model.getFrameId(spec.base)]
    if not np.allclose(base.homogeneous, np.eye(4), atol=1e-12):
        raise BenchError(f"{spec.robot}: the base {spec.base!r} is not the URDF's root (Pinocchio's world)")
    model.armature = np.array([f.armature for f in facts])
    return model, facts


def check_models(plant: MujocoActuatedPlant, model: pin.Model, spec: ScenarioSpec, q0: Vec, states: int = 8) -> dict[str, Any]:
    """MuJoCo against Pinocchio (both with the armature) at q0 and random states within the limits:
    M, the bias forces C qd + g, the task frame's pose and Jacobian (base axes, rows [linear;
    angular]), and the wrench's generalized force -J^T nu. Raises on a difference > 1e-9 x scale."""
    rng = np.random.default_rng(1)
    data = model.createData()
    fid = model.getFrameId(spec.task_frame)
    nu = np.concatenate([spec.force, spec.moment])
    worst: dict[str, float] = {}
    for s in range(states):
        if s == 0:
            q, qd = q0, np.zeros(model.nv)
        else:
            q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
            qd = rng.uniform(-1.0, 1.0, model.nv)
        mj = plant.terms(q, qd)
        mass = pin.crba(model, data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        bias = pin.rnea(model, data, q, qd, np.zeros(model.nv))
        pin.framesForwardKinematics(model, data, q)
        pose = data.oMf[fid]
        jac = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        if spec.wrench_axes == "base":
            wrench_torque = -jac.T @ nu
        else:
            r = pose.rotation
            wrench_torque = -jac.T @ np.concatenate([r @ spec.force, r @ spec.moment])
        for key, ours in (
            ("mass", mass),
            ("bias", bias),
            ("position", pose.translation),
            ("rotation", pose.rotation),
            ("jacobian", jac),
            ("wrench_torque", wrench_torque),
        ):
            diff = float(np.max(np.abs(ours - mj[key])))
            scale = max(1.0, float(np.max(np.abs(ours))))
            worst[key] = max(worst.get(key, 0.0), diff)
            if diff > 1e-9 * scale:
                raise BenchError(f"model check, state {s}: {key} differs between MuJoCo and Pinocchio by {diff:.3e}")
    armature_in_m = float(np.min(np.diag(pin.crba(model, data, q0)) - np.diag(_without_armature(model, q0))))
    return {"states": states, "max_abs_difference": worst, "tolerance": "1e-9 x max(1, |value|)", "armature_on_diagonal_min": armature_in_m}


def _without_armature(model: pin.Model, q: Vec) -> Vec:
    bare = pin.Model(model)
    bare.armature = np.zeros(model.nv)
    return pin.crba(bare, bare.createData(), q)


def start_from_csv(path: Path, names: list[str]) -> Vec:
    with path.open() as f:
        row = next(csv.DictReader(f))
    if float(row["t"]) != 0.0:
        raise BenchError(f"{path}: the first row is at t = {row['t']}, expected 0")
    return np.array([float(row[f"q.{n}"]) for n in names])


@dataclass
class Tsid:
    """One TSID formulation with its tasks and solver."""

    formulation: Any
    solver: Any
    ee: Any
    actuation: Any
    posture: Any
    posture_ref: Any
    load: Any
    bounds: Any | None


class TsidController:
    def __init__(
        self,
        spec: ScenarioSpec,
        model: pin.Model,
        facts: list[JointFacts],
        q0: Vec,
        posture_weight: float,
        posture_kp: float,
        plain_bounds: bool,
        joint_bounds: bool = True,
    ) -> None:
        self.spec = spec
        self.model = model
        self.facts = facts
        self.q0 = q0
        self.n = model.nv
        self.dt = spec.dt
        self.effort = np.array([f.effort for f in facts])
        self.damping = np.array([f.damping for f in facts]) if spec.compensate_damping else np.zeros(self.n)
        self.friction = np.array([f.friction for f in facts]) if spec.compensate_friction else np.zeros(self.n)
        self.vs = spec.friction_velocity
        self.plain_bounds = plain_bounds
        self.posture_weight = posture_weight
        self.posture_kp = posture_kp
        self.robot = tsid.RobotWrapper(model, tsid.FIXED_BASE_SYSTEM, False)
        if self.robot.na != self.n or not self.robot.is_fixed_base:
            raise BenchError(f"tsid: RobotWrapper has {self.robot.na} actuated joints (fixed base: {self.robot.is_fixed_base}), expected {self.n}")
        self.frame_id = model.getFrameId(spec.task_frame)
        # Acceleration bound of the joint-bounds task (TSID needs one for its viability test):
        # what the force range gives the joint alone at the start posture, effort / M_ii.
        m0 = pin.crba(model, model.createData(), q0)
        self.acc_max = self.effort / np.diag(m0)
        self.main = self._build(with_joint_bounds=joint_bounds)
        self.fallback: Tsid | None = None
        self.sample = tsid.TrajectorySample(12, 6)
        self.ref = np.zeros(12)
        self.fallbacks = 0
        self.failures = 0

    def _build(self, with_joint_bounds: bool) -> Tsid:
        spec, robot, n = self.spec, self.robot, self.n
        form = tsid.InverseDynamicsFormulationAccForce("tsid", robot, False)
        form.computeProblemData(0.0, self.q0, np.zeros(n))
        ee = tsid.TaskSE3Equality("task-frame", robot, spec.task_frame)
        ee.setKp(spec.kp)
        ee.setKd(spec.kd)
        ee.useLocalFrame(False)
        form.addMotionTask(ee, 1.0, 1, 0.0)
        posture = tsid.TaskJointPosture("posture", robot)
        posture.setKp(self.posture_kp * np.ones(n))
        posture.setKd(2.0 * math.sqrt(self.posture_kp) * np.ones(n))
        ref = tsid.TrajectorySample(n, n)
        ref.value(self.q0)
        ref.derivative(np.zeros(n))
        ref.second_derivative(np.zeros(n))
        posture.setReference(ref)
        form.addMotionTask(posture, self.posture_weight, 1, 0.0)
        actuation = tsid.TaskActuationBounds("actuation", robot)
        actuation.setBounds(-self.effort, self.effort)
        form.addActuationTask(actuation, 1.0, 0, 0.0)
        if with_joint_bounds:
            bounds = tsid.TaskJointPosVelAccBounds("joint-bounds", robot, self.dt, False)
            bounds.setPositionBounds(np.array([f.lower for f in self.facts]), np.array([f.upper for f in self.facts]))
            bounds.setVelocityBounds(np.array([f.velocity for f in self.facts]))
            bounds.setAccelerationBounds(self.acc_max)
            bounds.setImposeBounds(True, True, True, True)
            form.addMotionTask(bounds, 1.0, 0, 0.0)
        load = tsid.Measured6dWrench("load", robot, spec.wrench_frame)
        load.useLocalFrame(spec.wrench_axes != "base")
        # The force on the robot: the environment's push -nu.
        load.setMeasuredContactForce(-np.concatenate([spec.force, spec.moment]))
        form.addMeasuredForce(load)
        solver = tsid.SolverHQuadProgFast("qp")
        solver.resize(form.nVar, form.nEq, form.nIn)
        # The tasks are kept here: the formulation holds them by reference.
        return Tsid(form, solver, ee, actuation, posture, ref, load, bounds if with_joint_bounds else None)

    def losses(self, v: Vec) -> Vec:
        """Damping and smooth Coulomb friction at velocity v (what the scenario's controller adds)."""
        return self.damping * v + self.friction * np.tanh(v / self.vs)

    def step(self, t: float, q: Vec, qd: Vec, reference: tuple[Vec, Vec, Vec, Vec]) -> tuple[Vec, Vec, Vec, Vec, int, bool, int]:
        """(command, command before the clamp, TSID torque, TSID qdd, QP status, fallback used, QP ns)."""
        p, r, twist, acc = reference
        self.ref[:3] = p
        self.ref[3:] = r.reshape(9, order="F")
        self.sample.value(self.ref)
        self.sample.derivative(twist)
        self.sample.second_derivative(acc)
        lost = np.zeros(self.n) if self.plain_bounds else self.losses(qd)
        tsid_ = self.main
        tsid_.ee.setReference(self.sample)
        tsid_.actuation.setBounds(-self.effort - lost, self.effort - lost)
        started = time.perf_counter_ns()
        hqp = tsid_.formulation.computeProblemData(t, q, qd)
        sol = tsid_.solver.solve(hqp)
        tau = tsid_.formulation.getActuatorForces(sol)
        a = tsid_.formulation.getAccelerations(sol)
        qp_ns = time.perf_counter_ns() - started
        status = int(sol.status)
        used_fallback = False
        if status != OPTIMAL and tsid_.bounds is None:
            self.failures += 1
            tau = self.robot.nonLinearEffect(tsid_.formulation.data()) - tsid_.load.computeJointTorques(tsid_.formulation.data())
            a = np.zeros(self.n)
        elif status != OPTIMAL:
            self.fallbacks += 1
            used_fallback = True
            if self.fallback is None:
                self.fallback = self._build(with_joint_bounds=False)
            fb = self.fallback
            fb.ee.setReference(self.sample)
            fb.actuation.setBounds(-self.effort - lost, self.effort - lost)
            hqp = fb.formulation.computeProblemData(t, q, qd)
            sol = fb.solver.solve(hqp)
            tau = fb.formulation.getActuatorForces(sol)
            a = fb.formulation.getAccelerations(sol)
            status = int(sol.status)
            if status != OPTIMAL:
                self.failures += 1
                # Nothing solved: hold gravity and the load, TSID's h - J^T f_ext = h + J^T nu at a = 0.
                data = fb.formulation.data()
                tau = self.robot.nonLinearEffect(data) - fb.load.computeJointTorques(data)
                a = np.zeros(self.n)
        v = qd + 0.5 * self.dt * a
        wanted = tau + self.losses(v)
        return np.clip(wanted, -self.effort, self.effort), wanted, np.asarray(tau), np.asarray(a), status, used_fallback, qp_ns

    def pose(self) -> tuple[Vec, Vec]:
        m = self.robot.framePosition(self.main.formulation.data(), self.frame_id)
        return np.array(m.translation), np.array(m.rotation)


def closed_loop(spec: ScenarioSpec, model: pin.Model, facts: list[JointFacts], plant: Any, q0: Vec, args: argparse.Namespace) -> dict[str, Any]:
    """One closed-loop run of TSID on `plant` (ours, MujocoActuatedPlant, or the harness's)."""
    ctrl = TsidController(spec, model, facts, q0, args.posture_weight, args.posture_kp, args.plain_bounds, not args.no_joint_bounds)
    fk_data = model.createData()
    pin.framesForwardKinematics(model, fk_data, q0)
    start = fk_data.oMf[ctrl.frame_id]
    traj = Trajectory.from_scenario(spec, np.array(start.translation), np.array(start.rotation))
    n, steps, dt, sub = model.nv, spec.steps, spec.dt, spec.substeps
    rec: dict[str, Any] = {
        "q": np.zeros((steps, n)),
        "qd": np.zeros((steps, n)),
        "tau": np.zeros((steps, n)),
        "tau_tsid": np.zeros((steps, n)),
        "tau_wanted": np.zeros((steps, n)),
        "qdd": np.zeros((steps, n)),
        "position_error": np.zeros(steps + 1),
        "orientation_error": np.zeros(steps + 1),
        "status": np.zeros(steps, dtype=int),
        "fallback": np.zeros(steps, dtype=int),
        "qp_ns": np.zeros(steps),
        "step_ns": np.zeros(steps),
    }

    def control(k: int, t: float, q: Vec, qd: Vec) -> Vec:
        started = time.perf_counter_ns()
        reference = traj.sample(t)
        command, wanted, tau, a, status, fb, qp_ns = ctrl.step(t, q, qd, reference)
        step_ns = time.perf_counter_ns() - started
        # Not timed: the errors, from the frame pose TSID computed at q (the main formulation's
        # data are at q whether or not the fallback ran).
        p, r = ctrl.pose()
        rec["position_error"][k] = float(np.linalg.norm(reference[0] - p))
        rec["orientation_error"][k] = float(np.linalg.norm(log_so3(reference[1] @ r.T)))
        rec["q"][k], rec["qd"][k], rec["tau"][k], rec["tau_tsid"][k], rec["qdd"][k] = q, qd, command, tau, a
        rec["tau_wanted"][k] = wanted
        rec["status"][k], rec["fallback"][k], rec["qp_ns"][k], rec["step_ns"][k] = status, int(fb), qp_ns, step_ns
        return command

    wall = time.perf_counter()
    plant.plant_seconds = 0.0
    if isinstance(plant, MujocoActuatedPlant):
        WARNINGS.clear()
        rec["on_stop_substeps"] = np.zeros(steps, dtype=int)
        rec["tau_applied"] = np.zeros((steps, n))
        plant.reset(q0, np.zeros(n))
        for k in range(steps):
            t = k * dt
            q, qd = plant.state()
            if not (np.isfinite(q).all() and np.isfinite(qd).all()):
                raise BenchError(f"plant diverged at t = {t:.4f} s; MuJoCo: {WARNINGS[0] if WARNINGS else 'no warning'}")
            command = control(k, t, q, qd)
            rec["on_stop_substeps"][k] = plant.step(command, sub)
            rec["tau_applied"][k] = plant.applied_torque()
        q_end, _ = plant.state()
        rec["mujoco_warnings"] = list(WARNINGS)
    else:
        q_end, _ = plant.run(q0, np.zeros(n), steps, control)
        rec["plant_stop_time"] = plant.stop_time.copy()
        rec["plant_saturated_time"] = np.array(plant.saturated_time, dtype=float).copy() if hasattr(plant, "saturated_time") else None
    p, r = _fk(model, fk_data, ctrl.frame_id, q_end)
    ref_end = traj.sample(steps * dt)
    rec["position_error"][steps] = float(np.linalg.norm(ref_end[0] - p))
    rec["orientation_error"][steps] = float(np.linalg.norm(log_so3(ref_end[1] @ r.T)))
    rec["q_end"] = q_end
    rec["wall_s"] = time.perf_counter() - wall
    rec["plant_s"] = plant.plant_seconds
    rec["fallbacks"] = ctrl.fallbacks
    rec["failures"] = ctrl.failures
    rec["acc_max"] = ctrl.acc_max
    return rec


def _fk(model: pin.Model, data: pin.Data, fid: int, q: Vec) -> tuple[Vec, Vec]:
    pin.framesForwardKinematics(model, data, q)
    m = data.oMf[fid]
    return np.array(m.translation), np.array(m.rotation)


def write_timeseries(path: Path, names: list[str], dt: float, rec: dict[str, Any]) -> None:
    steps = len(rec["tau"])
    cols: list[tuple[str, Vec]] = [("t", np.arange(steps) * dt)]
    for key in ("q", "qd", "tau", "tau_applied", "tau_wanted", "tau_tsid", "qdd"):
        if key in rec:
            cols += [(f"{key}.{n}", rec[key][:, i]) for i, n in enumerate(names)]
    cols += [("sum_abs_tau", np.sum(np.abs(rec["tau"]), axis=1)), ("position_error", rec["position_error"][:steps]),
             ("orientation_error", rec["orientation_error"][:steps])]
    cols += [(k, rec[k]) for k in ("status", "fallback", "on_stop_substeps", "qp_ns", "step_ns") if k in rec]
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow([c[0] for c in cols])
        for row in zip(*(c[1] for c in cols), strict=True):
            w.writerow([repr(float(v)) if isinstance(v, (float, np.floating)) else int(v) for v in row])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", type=Path)
    ap.add_argument("--start-csv", type=Path, required=True, help="a Brace timeseries.csv of the scenario (first row: the start q)")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--repeats", type=int, default=9, help="closed-loop runs; each step's time is its fastest (default 9, as brace bench)")
    ap.add_argument("--posture-weight", type=float, default=1e-3)
    ap.add_argument("--posture-kp", type=float, default=10.0)
    ap.add_argument("--plain-bounds", action="store_true", help="actuation bounds = force ranges (not less the damping and friction)")
    ap.add_argument("--no-joint-bounds", action="store_true", help="no TaskJointPosVelAccBounds (only the actuation bounds)")
    ap.add_argument("--label", default="tsid", help="the run's name in the table (default tsid)")
    ap.add_argument("--plant", choices=("mujoco-real", "own"), default="mujoco-real",
                    help="the harness's mujoco-real plant (py-harness importable, needs --brace for its check) or this folder's mujoco_plant.py")
    ap.add_argument("--brace", type=Path, help="the brace binary (the harness checks its plant against `brace inspect`)")
    args = ap.parse_args()
    try:
        spec = read_scenario(args.scenario)
        model, facts = pinocchio_model(spec)
        names = [f.name for f in facts]
        q0 = start_from_csv(args.start_csv, names)
        own = MujocoActuatedPlant(spec, facts)
        # Our plant is built and checked in any case: it shows that Pinocchio's model (TSID's) is
        # the URDF with the armature, as MuJoCo reads it.
        check = check_models(own, model, spec, q0)
        plant: Any = own
        plant_info: dict[str, Any] = {"kind": "own (bench/tsid/mujoco_plant.py)", **own.settings()}
        if args.plant == "mujoco-real":
            plant, plant_info = harness_plant(args, spec, model, q0)
        args.out.mkdir(parents=True, exist_ok=True)
        gc.disable()  # no collector pauses inside the timed steps (as in Rust, nothing to collect)
        runs = [closed_loop(spec, model, facts, plant, q0, args) for _ in range(max(1, args.repeats))]
        gc.enable()
    except BenchError as e:
        print(f"run_tsid: {e}", file=sys.stderr)
        return 1
    rec = runs[0]
    identical = all(np.array_equal(r["tau"], rec["tau"]) and np.array_equal(r["q"], rec["q"]) for r in runs[1:])
    qp_best = np.min(np.stack([r["qp_ns"] for r in runs]), axis=0)
    step_best = np.min(np.stack([r["step_ns"] for r in runs]), axis=0)
    effort = np.array([f.effort for f in facts])
    lower = np.array([f.lower for f in facts])
    upper = np.array([f.upper for f in facts])
    fig = figures(names, spec.dt, rec["tau"], rec["position_error"], rec["orientation_error"], rec["q"], effort, lower, upper)
    write_timeseries(args.out / "timeseries.csv", names, spec.dt, rec)
    summary = {
        "controller": args.label,
        "scenario": str(args.scenario),
        "scenario_name": spec.name,
        "wrench_force": spec.force.tolist(),
        "start_q": q0.tolist(),
        "steps": spec.steps,
        "control_rate": spec.control_rate,
        "joints": {"names": names, "effort": effort.tolist(), "lower": lower.tolist(), "upper": upper.tolist(),
                   "velocity": [f.velocity for f in facts], "armature": [f.armature for f in facts],
                   "damping": [f.damping for f in facts], "friction": [f.friction for f in facts]},
        "figures": fig.as_dict(),
        "qp_step": percentiles_us(qp_best),
        "controller_step": percentiles_us(step_best),
        "qp_step_first_run": percentiles_us(rec["qp_ns"]),
        "repeats": len(runs),
        "repeats_bit_identical": bool(identical),
        "qp_fallbacks_without_joint_bounds": int(rec["fallbacks"]),
        "qp_failures": int(rec["failures"]),
        "time_on_stop_plant_steps_s": float(np.sum(rec["on_stop_substeps"]) / spec.plant_rate) if "on_stop_substeps" in rec else None,
        "plant_stop_time_s": dict(zip(names, rec["plant_stop_time"].tolist(), strict=True)) if "plant_stop_time" in rec else None,
        "clamped_by_controller_s": float(spec.dt * np.count_nonzero((np.abs(rec["tau_wanted"]) > effort).any(axis=1))),
        "max_over_range_before_clamp": float(np.max(np.abs(rec["tau_wanted"]) - effort)),
        "max_abs_applied_minus_command": float(np.max(np.abs(rec["tau_applied"] - rec["tau"]))) if "tau_applied" in rec else None,
        "final_q": rec["q_end"].tolist(),
        "wall_s_per_run": [round(r["wall_s"], 3) for r in runs],
        "plant_s_per_run": [round(r["plant_s"], 3) for r in runs],
        "mujoco_warnings": rec.get("mujoco_warnings"),
        "model_check": check,
        "plant": plant_info,
        "tsid": {
            "versions": {"tsid": _version("tsid"), "pin": pin.__version__, "mujoco": mujoco.__version__, "numpy": np.__version__},
            "formulation": "InverseDynamicsFormulationAccForce, SolverHQuadProgFast (eiquadprog)",
            "se3_task": {"frame": spec.task_frame, "kp": spec.kp.tolist(), "kd": spec.kd.tolist(), "weight": 1.0, "local_frame": False},
            "posture_task": {"weight": args.posture_weight, "kp": args.posture_kp, "kd": 2.0 * math.sqrt(args.posture_kp), "reference": "start q"},
            "actuation_bounds": "force ranges" if args.plain_bounds else "force ranges - (D qd + F_c tanh(qd / v_s))",
            "joint_bounds": None if args.no_joint_bounds else {"position": "URDF", "velocity": "URDF", "acceleration": rec["acc_max"].tolist(), "viability": True},
            "load": "Measured6dWrench, force on the robot -nu",
            "feed_forward": {"damping": spec.compensate_damping, "friction": spec.compensate_friction, "v_s": spec.friction_velocity},
        },
    }
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    f = summary["figures"]
    print(
        f"tsid {spec.name}: mean sum|tau| {f['mean_sum_abs_tau']:.2f} N m, pos max {f['max_position_error_mm']:.3f} mm, "
        f"ori max {f['max_orientation_error_deg']:.3f} deg, at range {f['time_at_force_range_s']:.3f} s, on stop {f['time_on_stop_s']:.3f} s, "
        f"qp median {summary['qp_step']['median_us']:.1f} us; fallbacks {rec['fallbacks']}, failures {rec['failures']}; "
        f"{len(runs)} runs, identical {identical}; wrote {args.out}"
    )
    return 0


def harness_plant(args: argparse.Namespace, spec: ScenarioSpec, model: pin.Model, q0: Vec) -> tuple[Any, dict[str, Any]]:
    """py-harness's checked `mujoco-real` plant of the scenario (`make_plant`), and how it differs
    from TSID's model at q0 (the plant's extra bodies, e.g. the Sawyer's head on right_l0)."""
    try:
        from brace_harness.plants.factory import make_plant
        from brace_harness.scenario import Scenario
    except ImportError as e:
        raise BenchError(f"--plant mujoco-real needs py-harness importable (PYTHONPATH=py-harness/src): {e}") from None
    if args.brace is None:
        raise BenchError("--plant mujoco-real needs --brace (the harness checks its plant against `brace inspect`)")
    work = args.out / "harness-check"
    work.mkdir(parents=True, exist_ok=True)
    try:
        plant, report = make_plant("mujoco-real", Scenario.load(args.scenario), args.brace, work)
    except Exception as e:  # the harness's PlantError, ScenarioError, PlantCheckFailed
        raise BenchError(f"harness mujoco-real: {type(e).__name__}: {e}") from None
    dyn = plant.dynamics(q0, np.zeros(model.nv))
    data = model.createData()
    mass = pin.crba(model, data, q0)
    mass = np.triu(mass) + np.triu(mass, 1).T
    gravity = pin.computeGeneralizedGravity(model, data, q0)
    d_mass = dyn.mass_matrix - mass
    info = {
        "kind": "py-harness mujoco-real (make_plant)",
        "class": f"{type(plant).__module__}.{type(plant).__name__}",
        "check": str(report),
        "plant_minus_tsid_model_at_q0": {
            "mass_max_abs": float(np.max(np.abs(d_mass))),
            "mass_max_abs_where": [int(i) for i in np.unravel_index(int(np.argmax(np.abs(d_mass))), d_mass.shape)],
            "gravity_max_abs": float(np.max(np.abs(dyn.gravity - gravity))),
        },
        "integrator": str(getattr(plant, "integrator", "")),
        "head": bool(getattr(plant, "head", False)),
        "mujoco_model": _mujoco_settings(plant),
    }
    return plant, info


def _mujoco_settings(plant: Any) -> dict[str, Any]:
    m = getattr(plant, "model", None)
    if m is None:
        return {}
    return {
        "timestep_s": float(m.opt.timestep),
        "integrator": int(m.opt.integrator),
        "armature": m.dof_armature.tolist(),
        "damping": m.dof_damping.tolist(),
        "frictionloss": m.dof_frictionloss.tolist(),
        "jnt_limited": m.jnt_limited.tolist(),
        "jnt_range": m.jnt_range.tolist(),
        "disableflags": int(m.opt.disableflags),
        "nbody": int(m.nbody),
    }


def _version(dist: str) -> str:
    from importlib.metadata import version

    return version(dist)


if __name__ == "__main__":
    sys.exit(main())
