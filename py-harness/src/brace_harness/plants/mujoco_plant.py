"""MuJoCo plants: the scenario's URDF compiled by MuJoCo's own URDF reader, adjusted through `MjSpec`.

`mujoco` is the built-in plant's twin; `mujoco-real` (`MujocoRealPlant`) is a high-fidelity Sawyer.

What MuJoCo's URDF import changes, and what we do about it:
- it fuses links on fixed joints into their parent: `compiler.fusestatic = False` keeps every
  link as a body, so the wrench and payload frames are bodies whose pose MuJoCo computes;
- it turns URDF `friction` into `dof_frictionloss` and `<dynamics damping>` into `dof_damping`,
  and leaves armature at 0: all three are overwritten with the plant's actuator facts
  (`actuators.py`: the URDF's merged with `[actuators]`, times the `[plant]` scales; frictionloss
  0 without `plant.friction`) and checked after compiling;
- it turns joint limits and contacts on: in `mujoco` both are disabled (`mjDSBL_LIMIT`,
  `mjDSBL_CONTACT`; `limited` off per joint): it records limit violations, it never stops a joint.

Virtual joints' bodies (and everything below them, massless) are deleted; moving joints off the
chain are deleted, which welds their body (locked at zero, as brace does). Torques enter through
`qfrc_applied`. In `mujoco` the integrator is MuJoCo's `Euler` (semi-implicit, joint damping
implicit), the timestep the scenario's plant rate: the scheme of the built-in plant.

The built-in plant's actuators (control/src/plant.rs) and how these plants map them:
- armature: `dof_armature`, which MuJoCo adds to the diagonal of `M` (as the built-in plant does);
- viscous damping: `dof_damping`, implicit in `Euler` and `implicitfast` (built-in: implicit too);
- the effort clamp (`plant.clamp_effort`): the held torque is clamped in Python before it is
  written to `qfrc_applied`, once per control period (`Plant.applied_torque`), which is exactly
  the built-in plant's clamp and where its clamped time is counted. Motor actuators with
  `ctrlrange`/`forcerange = +-effort` would clamp the same held value at every plant step to the
  same force (no fidelity gained), and the clamped time would still need the comparison in
  Python; one clamp shared by every plant (exudyn has no force ranges) keeps them alike;
- Coulomb friction with stiction (`plant.friction`): MuJoCo's `frictionloss`, a dry-friction
  *constraint* per joint solved with the other constraints in MuJoCo's convex solver, its force
  bounded by `F_c`. It is not identical to the built-in plant's stiction. The built-in plant
  solves velocity-level impulses bounded by `h F_c` by projected Gauss-Seidel to (near)
  exactness: a joint whose load is within its friction stays at rest. MuJoCo's constraint is
  *soft* (`solref_friction`, `solimp_friction`; defaults 0.02 s and d = 0.9-0.95): it yields a
  little, so a joint under a load below `F_c` creeps at a small velocity, about
  `(1 - d) / (d b) * a0` with `a0` its unconstrained acceleration and `b = 2 / (d_max * 0.02 s)`
  (on the Sawyer with Menagerie's armature, under 1e-4 rad/s at half the friction:
  tests/test_actuated_plants.py), and the
  friction force builds up over the constraint's time constant instead of within one step. Above
  `F_c` both slide with `F_c` against the motion. The defaults are kept (those of every MuJoCo
  model, Menagerie's Sawyer's among them).

`mujoco-real`, the Sawyer as MuJoCo Menagerie models it (rethink_robotics_sawyer/sawyer.xml):
- integrator `implicitfast` (as Menagerie's `implicit`, without the Coriolis derivatives), not
  the built-in plant's scheme, whatever `timing.integrator` says;
- the scenario's actuators (heavy-lift-real.toml carries Menagerie's numbers);
- joint limits on: each joint has a mechanical stop at its URDF limits (MuJoCo's soft limit
  constraint, default `solref_limit`), and the time each joint sat on a stop (past its limit
  after a plant step: the constraint is active exactly there) is counted (`stop_time`,
  `plant_stop_time` in summary.json); the joint-limit verdict then reports how far a joint
  pressed into its (soft) stop;
- the head, 1.5795 kg welded to right_l0, is added as a body through `MjSpec` when the URDF has
  no head with mass (robots/sawyer.urdf has none). The controller's model (the URDF) lacks it:
  it is a deliberate model error the controller must reject. It only adds a constant to `M_00`
  (right_j0's axis is vertical: no gravity torque, no Coriolis term). The plant check
  (`for_check`) is made without it;
- contacts stay off (`mjDSBL_CONTACT`): Menagerie's model has primitive collision geoms (head,
  links) with contacts on; our URDF has no collision geometry, so self-collision is not modelled.

The wrench: `xfrc_applied` would act at the body's centre of mass (`xipos`, so a force `F` at point
`p` would need the moment `(p - xipos) x F` and a Python update at every plant step); instead the
environment's push `-nu` is a site actuator (`mjTRN_SITE`) at the wrench frame's origin with
`gear = -[f; m]` and `ctrl = 1`: MuJoCo applies `-J_site^T [R f; R m]` with `R` the axes of the
site (the wrench frame) or of its `refsite` (the axes frame, or a world site for "base"),
re-evaluated at every plant step in C. The check against `J^T nu` from `brace inspect` is in
tests/test_plants.py.
"""

from __future__ import annotations

import math
import time

import mujoco
import numpy as np

from ..robot import PhysicalRobot
from ..scenario import Payload, Scenario
from ..spatial import Mat
from .base import Controller, Dynamics, FramePose, Plant, PlantDiverged, PlantError

#: Plant steps whose positions are buffered before their extremes are folded into the limit check.
LIMIT_CHUNK = 4096

#: MuJoCo's warnings (instead of its MUJOCO_LOG.TXT in the working folder), the latest few.
WARNINGS: list[str] = []


def _on_warning(text: str) -> None:
    WARNINGS.append(text.strip())
    del WARNINGS[:-10]


mujoco.set_mju_user_warning(_on_warning)


#: The Sawyer's head as MuJoCo Menagerie's Sawyer model (rethink_robotics_sawyer/sawyer.xml) has
#: it, its numbers rounded to 4 decimals: a body welded to right_l0 at HEAD_POS (m, right_l0
#: axes), mass HEAD_MASS (kg), centre of mass HEAD_COM (m, head axes = right_l0's) and principal
#: moments of inertia HEAD_INERTIA (kg m^2) about axes taken as the head frame's (the model's
#: principal axes are within 0.008 rad of them).
HEAD_PARENT = "right_l0"
HEAD_POS = (0.0, 0.0, 0.2965)
HEAD_MASS = 1.5795
HEAD_COM = (0.0053, 0.0, 0.1021)
HEAD_INERTIA = (0.0118, 0.0083, 0.0050)


class MujocoPlant(Plant):
    kind = "mujoco"
    #: MuJoCo's integrator.
    integrator = mujoco.mjtIntegrator.mjINT_EULER
    #: Joint limits as stops.
    limits = False

    def __init__(self, scenario: Scenario, robot: PhysicalRobot, payload: Payload | None) -> None:
        super().__init__(scenario, robot, payload)
        self.spec = self._spec()
        try:
            self.model = self.spec.compile()
        except Exception as e:  # MuJoCo raises ValueError with its compiler message
            raise PlantError(f"mujoco: cannot compile {robot.file}: {e}") from None
        m = self.model
        self.data = mujoco.MjData(m)
        self.qpos = np.array([m.joint(n).qposadr[0] for n in robot.joint_names])
        self.dofs = np.array([m.joint(n).dofadr[0] for n in robot.joint_names])
        if m.nv != robot.nv or m.nq != robot.nv:
            raise PlantError(f"mujoco: compiled {m.nv} dofs from {robot.file}, expected the {robot.nv} physical joints {robot.joint_names}")
        for j, a, d in zip(robot.joints, self.actuators, self.dofs, strict=True):
            friction = a.friction if self.friction_on else 0.0
            for what, got, want in (("armature", m.dof_armature[d], a.armature), ("damping", m.dof_damping[d], a.damping),
                                    ("frictionloss", m.dof_frictionloss[d], friction)):
                if abs(got - want) > 1e-12 * max(1.0, want):
                    raise PlantError(f"mujoco: joint {j.name}: compiled {what} {got} differs from the plant's {want}")
        self.wrench_body = m.body(self.wrench.frame).id
        self.axes_body = None if self.wrench.axes == "base" else m.body(self.wrench.axes).id
        self.wrench_actuator = m.actuator("brace_wrench").id if self.apply_wrench else None
        # Our joints are usually MuJoCo's first n, in order: then slices (views) replace fancy indexing.
        n = robot.nv
        contiguous = list(self.qpos) == list(range(n)) and list(self.dofs) == list(range(n))
        self.qpos_index: slice | np.ndarray = slice(0, n) if contiguous else self.qpos
        self.dof_index: slice | np.ndarray = slice(0, n) if contiguous else self.dofs
        self._mass = np.zeros((m.nv, m.nv))

    def _spec(self) -> mujoco.MjSpec:
        robot = self.robot
        try:
            spec = mujoco.MjSpec.from_file(str(robot.file))
        except Exception as e:
            raise PlantError(f"mujoco: cannot read {robot.file}: {e}") from None
        spec.compiler.fusestatic = False
        spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
        for name in robot.virtual_joints:
            joint = spec.joint(name)  # None once an upper virtual joint's subtree is deleted
            if joint is not None:
                spec.delete(joint.parent)
        for name in robot.locked_joints:
            joint = spec.joint(name)
            if joint is not None:
                spec.delete(joint)
        facts = dict(zip(robot.joint_names, self.actuators, strict=True))
        limits = {j.name: (j.lower, j.upper) for j in robot.joints}
        for joint in spec.joints:
            a = facts.get(joint.name)
            if a is None:  # every remaining joint is one of ours
                raise PlantError(f"mujoco: joint '{joint.name}' of {robot.file} is not a physical joint of the chain")
            joint.armature = a.armature
            joint.damping = np.array([a.damping, 0.0, 0.0])  # linear; no polynomial (dampingpoly) terms
            joint.frictionloss = a.friction if self.friction_on else 0.0
            lower, upper = limits[joint.name]
            if self.limits and math.isfinite(lower) and math.isfinite(upper):
                joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
                joint.range = np.array([lower, upper])
            else:
                joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
            joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE
            joint.stiffness = np.zeros_like(np.asarray(joint.stiffness))
        opt = spec.option
        opt.timestep = self.step
        opt.integrator = self.integrator
        opt.gravity = np.array([0.0, 0.0, -9.81])
        # No contacts; limits and friction loss only where this plant has them; no silent reset of
        # a diverging state (a NaN must reach the divergence check, not be replaced by the start pose).
        off = ["mjDSBL_CONTACT", "mjDSBL_AUTORESET"]
        if not self.limits:
            off.append("mjDSBL_LIMIT")
        if not self.friction_on:
            off.append("mjDSBL_FRICTIONLOSS")
        for bit in off:
            opt.disableflags |= int(getattr(mujoco.mjtDisableBit, bit))
        if self.apply_wrench:
            # The environment's push -nu as a site actuator (C-level, no Python per plant step):
            # a site at the wrench frame's origin, gear = -[f; m] in the axes of the wrench frame
            # (the site's own) or of a reference site (the axes frame, or the world for "base").
            w = self.wrench
            frame = spec.body(w.frame)
            if frame is None:
                raise PlantError(f"mujoco: wrench frame '{w.frame}' is not a body of {robot.file}")
            frame.add_site(name="brace_wrench_at", pos=np.zeros(3))
            refsite = ""
            if w.axes == "base":
                spec.worldbody.add_site(name="brace_wrench_axes", pos=np.zeros(3))
                refsite = "brace_wrench_axes"
            elif w.axes != w.frame:
                spec.body(w.axes).add_site(name="brace_wrench_axes", pos=np.zeros(3))
                refsite = "brace_wrench_axes"
            spec.add_actuator(
                name="brace_wrench",
                target="brace_wrench_at",
                trntype=mujoco.mjtTrn.mjTRN_SITE,
                refsite=refsite,
                gear=-np.concatenate([w.force, w.moment]),
                ctrllimited=mujoco.mjtLimited.mjLIMITED_FALSE,
                forcelimited=mujoco.mjtLimited.mjLIMITED_FALSE,
            )
        if self.payload is not None:
            p = self.payload
            parent = spec.body(p.frame)
            if parent is None:
                raise PlantError(f"mujoco: payload frame '{p.frame}' is not a body of {robot.file}")
            i = p.inertia
            parent.add_body(
                name="brace_payload",
                pos=np.zeros(3),
                explicitinertial=True,
                mass=p.mass,
                ipos=p.com,
                fullinertia=np.array([i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]),
            )
        self._extra_bodies(spec)
        return spec

    def _extra_bodies(self, spec: mujoco.MjSpec) -> None:
        """Bodies the plant has beyond the URDF's (none here)."""

    def _set(self, q: Mat, qd: Mat) -> None:
        self.data.qpos[self.qpos] = q
        self.data.qvel[self.dofs] = qd

    def dynamics(self, q: Mat, qd: Mat) -> Dynamics:
        m, d = self.model, self.data
        self._set(q, np.zeros_like(qd))
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, self._mass)
        idx = np.ix_(self.dofs, self.dofs)
        mass = self._mass[idx].copy()
        gravity = d.qfrc_bias[self.dofs].copy()
        self._set(q, qd)
        mujoco.mj_forward(m, d)
        coriolis = d.qfrc_bias[self.dofs] - gravity
        return Dynamics(mass, coriolis, gravity)

    def frame_pose(self, frame: str, q: Mat) -> FramePose:
        m, d = self.model, self.data
        self._set(q, np.zeros(self.robot.nv))
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        body = m.body(frame).id
        pose = np.eye(4)
        pose[:3, :3] = d.xmat[body].reshape(3, 3)
        pose[:3, 3] = d.xpos[body]
        jacp = np.zeros((3, m.nv))
        jacr = np.zeros((3, m.nv))
        mujoco.mj_jac(m, d, jacp, jacr, d.xpos[body], body)
        return FramePose(pose, np.vstack([jacp[:, self.dofs], jacr[:, self.dofs]]))

    def run(self, q0: Mat, qd0: Mat, steps: int, controller: Controller) -> tuple[Mat, Mat]:
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        self._set(np.asarray(q0, float), np.asarray(qd0, float))
        if self.wrench_actuator is not None:
            d.ctrl[self.wrench_actuator] = 1.0
        d.time = 0.0
        self.start_records()
        WARNINGS.clear()
        qi, di = self.qpos_index, self.dof_index
        substeps = self.substeps
        # Views of MuJoCo's state (valid while `d` lives; each attribute access builds a new one).
        qpos, qvel, qfrc = d.qpos, d.qvel, d.qfrc_applied
        contiguous = isinstance(qi, slice)
        # The joint limits are checked after every plant step, as the built-in plant does: each
        # step's qpos (all of MuJoCo's coordinates are our physical joints) goes into a buffer whose
        # per-joint minimum and maximum are folded into the excursions when it fills and at the end
        # (one row copy per plant step instead of four vector operations).
        seen = np.empty((LIMIT_CHUNK, m.nq))
        seen[0] = qpos
        filled = 1
        self._start_row = 1
        try:
            for k in range(steps):
                q = qpos.copy() if contiguous else qpos[qi]
                qd = qvel.copy() if contiguous else qvel[di]
                try:
                    self.check_state(k, q, qd)
                except PlantDiverged as e:
                    raise PlantDiverged(f"{e}; MuJoCo: {WARNINGS[0] if WARNINGS else 'no warning'}") from None
                tau = self.check_torque(k, controller(k, k * self.control_period, q, qd))
                started = time.perf_counter()
                qfrc[di] = self.applied_torque(tau)
                for _ in range(substeps):
                    mujoco.mj_step(m, d)
                    if filled == LIMIT_CHUNK:
                        self._fold_limits(seen, filled)
                        filled = 0
                    seen[filled] = qpos
                    filled += 1
                self.plant_seconds += time.perf_counter() - started
        finally:
            self._fold_limits(seen, filled)
        q = qpos[qi].copy()
        qd = qvel[di].copy()
        self.check_state(steps, q, qd)
        return q, qd

    def _fold_limits(self, seen: Mat, filled: int) -> None:
        if filled:
            rows = seen[:filled]
            self.limits_from_extremes(rows.min(axis=0)[self.qpos], rows.max(axis=0)[self.qpos])
            if self.has_stops:
                # On a stop: past the limit after a plant step (MuJoCo's limit constraint is
                # active exactly there); the first row of a run is its start state, not a step.
                ours = rows[self._start_row :, self.qpos]
                self._start_row = 0
                on = np.count_nonzero((ours < self._lower) | (ours > self._upper), axis=0)
                self.stop_time += on * self.step

    def wrench_generalized_force(self, q: Mat) -> Mat:
        """The generalized force of the environment's push at `q` (what the site actuator applies),
        for tests: `-J^T [R f; R m]` with the wrench frame's Jacobian."""
        m, d = self.model, self.data
        self._set(q, np.zeros(self.robot.nv))
        if self.wrench_actuator is not None:
            d.ctrl[self.wrench_actuator] = 1.0
        mujoco.mj_forward(m, d)
        return d.qfrc_actuator[self.dofs].copy()


class MujocoRealPlant(MujocoPlant):
    """The Sawyer as MuJoCo Menagerie models it (see the module doc): `implicitfast`, the
    scenario's actuators, mechanical stops at the joint limits, the head on right_l0."""

    kind = "mujoco-real"
    integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    limits = True
    has_stops = True
    adds_bodies = True

    @classmethod
    def for_check(cls, scenario: Scenario, robot: PhysicalRobot) -> Plant:
        return cls(scenario, robot, None, head=False)

    def __init__(self, scenario: Scenario, robot: PhysicalRobot, payload: Payload | None, head: bool = True) -> None:
        if robot.urdf is None or HEAD_PARENT not in robot.frames:
            raise PlantError(f"mujoco-real is the Sawyer (its head hangs on {HEAD_PARENT}); {robot.file} has no physical link {HEAD_PARENT}: use --plant mujoco")
        #: Whether the plant carries the head this class adds (False when the URDF has a head with
        #: mass: then MuJoCo compiles the URDF's).
        self.head = head and not self.urdf_has_head(robot)
        super().__init__(scenario, robot, payload)

    @staticmethod
    def urdf_has_head(robot: PhysicalRobot) -> bool:
        assert robot.urdf is not None
        inertial = robot.urdf.links.get("head")
        return inertial is not None and inertial.mass > 0.0

    def _extra_bodies(self, spec: mujoco.MjSpec) -> None:
        if not self.head:
            return
        parent = spec.body(HEAD_PARENT)
        if parent is None:
            raise PlantError(f"mujoco-real: {HEAD_PARENT} is not a body of {self.robot.file}")
        parent.add_body(
            name="brace_head",
            pos=np.array(HEAD_POS),
            explicitinertial=True,
            mass=HEAD_MASS,
            ipos=np.array(HEAD_COM),
            inertia=np.array(HEAD_INERTIA),
        )
