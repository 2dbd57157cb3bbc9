"""MuJoCo plant: the scenario's URDF compiled by MuJoCo's own URDF reader, adjusted through `MjSpec`.

What MuJoCo's URDF import changes, and what we do about it:
- it fuses links on fixed joints into their parent: `compiler.fusestatic = False` keeps every
  link as a body, so the wrench and payload frames are bodies whose pose MuJoCo computes;
- it turns URDF `friction` into `dof_frictionloss`: set to 0 (the built-in plant has no friction);
- it reads `<dynamics damping>` into `dof_damping` (kept; checked against our reading) and leaves
  armature at 0 (forced to 0);
- joint limits and contacts are on: both disabled (`mjDSBL_LIMIT`, `mjDSBL_CONTACT`; `limited`
  off per joint); a plant records limit violations, it never stops a joint.

Virtual joints' bodies (and everything below them, massless) are deleted; moving joints off the
chain are deleted, which welds their body (locked at zero, as brace does). Torques enter through
`qfrc_applied`; the integrator is MuJoCo's `Euler` (semi-implicit, joint damping implicit), the
timestep the scenario's plant rate: the scheme of the built-in plant.

The wrench: `xfrc_applied` would act at the body's centre of mass (`xipos`, so a force `F` at point
`p` would need the moment `(p - xipos) x F` and a Python update at every plant step); instead the
environment's push `-nu` is a site actuator (`mjTRN_SITE`) at the wrench frame's origin with
`gear = -[f; m]` and `ctrl = 1`: MuJoCo applies `-J_site^T [R f; R m]` with `R` the axes of the
site (the wrench frame) or of its `refsite` (the axes frame, or a world site for "base"),
re-evaluated at every plant step in C. The check against `J^T nu` from `brace inspect` is in
tests/test_plants.py.
"""

from __future__ import annotations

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


class MujocoPlant(Plant):
    kind = "mujoco"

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
        for j, d in zip(robot.joints, self.dofs, strict=True):
            if abs(m.dof_damping[d] - j.damping) > 1e-12 * max(1.0, j.damping):
                raise PlantError(f"mujoco: joint {j.name}: damping {m.dof_damping[d]} differs from the URDF's {j.damping}")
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
        for joint in spec.joints:
            joint.frictionloss = 0.0
            joint.armature = 0.0
            joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
            joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE
            joint.stiffness = np.zeros_like(np.asarray(joint.stiffness))
        opt = spec.option
        opt.timestep = self.step
        opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
        opt.gravity = np.array([0.0, 0.0, -9.81])
        # No contacts, no limits, no friction loss; no silent reset of a diverging state (a NaN
        # must reach the divergence check, not be replaced by the start pose).
        for bit in ("mjDSBL_CONTACT", "mjDSBL_LIMIT", "mjDSBL_FRICTIONLOSS", "mjDSBL_AUTORESET"):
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
        return spec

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
        self.joint_excess[:] = -np.inf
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
                qfrc[di] = tau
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

    def wrench_generalized_force(self, q: Mat) -> Mat:
        """The generalized force of the environment's push at `q` (what the site actuator applies),
        for tests: `-J^T [R f; R m]` with the wrench frame's Jacobian."""
        m, d = self.model, self.data
        self._set(q, np.zeros(self.robot.nv))
        if self.wrench_actuator is not None:
            d.ctrl[self.wrench_actuator] = 1.0
        mujoco.mj_forward(m, d)
        return d.qfrc_actuator[self.dofs].copy()
