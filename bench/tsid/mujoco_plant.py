"""A minimal MuJoCo plant of a scenario's arm with its actuators, for the TSID bench.

Built here because py-harness has no plant with actuators yet (its `make_plant` knows "mujoco"
and "exudyn", both without armature, friction or a force clamp, and its scenario reader refuses
`[actuators]`); when the harness's "mujoco-real" exists, the bench should use that instead.

Every setting (MuJoCo's own API, `MjSpec`):
- the scenario's URDF, read by MuJoCo's URDF reader; `compiler.fusestatic = False` keeps the
  fixed-joint link `right_hand` a body (the wrench acts at its origin), `inertiafromgeom = FALSE`
  takes the URDF's inertials (the file has no geometry worth an inertia);
- per joint: `armature`, `damping` (viscous, implicit in the integrator) and `frictionloss`
  (MuJoCo's dry friction: a soft constraint with stiction) from `[actuators.<joint>]` (or the
  URDF when a field is absent; armature 0 then); `limited = TRUE` with the URDF's position range:
  MuJoCo's joint-limit constraint (default solref 0.02 s, solimp 0.9 0.95 0.001) stops a joint
  at its mechanical stop; a stop is active when the joint is at or past its limit (margin 0);
  no joint stiffness;
- per joint a motor (`mjTRN_JOINT`, gear 1, gain 1, no bias) with `forcerange = +-effort`
  (`forcelimited`): the motor gives at most its force range, like the built-in plant's
  `clamp_effort`; its control is the commanded torque, unbounded itself;
- the environment's push `-nu` at the wrench frame's origin: one more actuator with a site
  transmission (`mjTRN_SITE`) at a site on the wrench frame's body, `gear = -[f; m]`, control 1;
  with base axes its `refsite` is a site at the world origin (the base link is welded to the world
  at the origin), so MuJoCo applies the constant base-axes wrench -nu inside every step;
- `option`: timestep 1 / plant_rate, integrator `implicitfast`, gravity (0, 0, -9.81), contacts
  disabled (`mjDSBL_CONTACT`; the built-in plant has none either), no auto-reset (a diverging
  state must show as NaN, not as a silent reset); limits and friction loss stay enabled.

`check_against` compares this model with the Pinocchio model TSID uses (same armature) before any
run: mass matrix, bias forces, hand pose, hand Jacobian and the wrench's generalized force.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import mujoco
import numpy as np
from common import BenchError, ScenarioSpec, Vec

#: MuJoCo's warnings, kept instead of its MUJOCO_LOG.TXT in the working folder.
WARNINGS: list[str] = []


def _on_warning(text: str) -> None:
    WARNINGS.append(text.strip())
    del WARNINGS[:-10]


mujoco.set_mju_user_warning(_on_warning)


@dataclass(frozen=True)
class JointFacts:
    """One physical joint as both models see it."""

    name: str
    lower: float
    upper: float
    velocity: float
    armature: float
    damping: float
    friction: float
    effort: float


class MujocoActuatedPlant:
    def __init__(self, spec: ScenarioSpec, joints: list[JointFacts]) -> None:
        self.spec = spec
        self.joints = joints
        self.names = [j.name for j in joints]
        ms = mujoco.MjSpec.from_file(str(spec.robot))
        ms.compiler.fusestatic = False
        ms.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
        by_name = {j.name: j for j in ms.joints}
        if sorted(by_name) != sorted(self.names):
            raise BenchError(f"mujoco: joints {sorted(by_name)} of {spec.robot}, expected {self.names}")
        for f in joints:
            j = by_name[f.name]
            read = np.asarray(j.range, float)
            if abs(read[0] - f.lower) > 1e-12 or abs(read[1] - f.upper) > 1e-12:
                raise BenchError(f"mujoco: joint {f.name}: range {read} read from the URDF, Pinocchio has [{f.lower}, {f.upper}]")
            j.armature = f.armature
            damping = np.zeros_like(np.asarray(j.damping, float))
            damping[0] = f.damping
            j.damping = damping
            j.frictionloss = f.friction if spec.plant_friction else 0.0
            j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
            j.range = np.array([f.lower, f.upper])
            j.stiffness = np.zeros_like(np.asarray(j.stiffness, float))
            j.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE
            ms.add_actuator(
                name=f"motor_{f.name}",
                target=f.name,
                trntype=mujoco.mjtTrn.mjTRN_JOINT,
                gear=np.array([1.0, 0, 0, 0, 0, 0]),
                ctrllimited=mujoco.mjtLimited.mjLIMITED_FALSE,
                forcelimited=mujoco.mjtLimited.mjLIMITED_TRUE if spec.plant_clamp_effort else mujoco.mjtLimited.mjLIMITED_FALSE,
                forcerange=np.array([-f.effort, f.effort]),
            )
        body = ms.body(spec.wrench_frame)
        if body is None:
            raise BenchError(f"mujoco: wrench frame {spec.wrench_frame!r} is not a body of {spec.robot}")
        body.add_site(name="bench_wrench_at", pos=np.zeros(3))
        refsite = ""
        if spec.wrench_axes == "base":
            ms.worldbody.add_site(name="bench_world_axes", pos=np.zeros(3))
            refsite = "bench_world_axes"
        ms.add_actuator(
            name="bench_wrench",
            target="bench_wrench_at",
            trntype=mujoco.mjtTrn.mjTRN_SITE,
            refsite=refsite,
            gear=-np.concatenate([spec.force, spec.moment]),
            ctrllimited=mujoco.mjtLimited.mjLIMITED_FALSE,
            forcelimited=mujoco.mjtLimited.mjLIMITED_FALSE,
        )
        opt = ms.option
        opt.timestep = 1.0 / spec.plant_rate
        opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        opt.gravity = np.array([0.0, 0.0, -9.81])
        for bit in ("mjDSBL_CONTACT", "mjDSBL_AUTORESET"):
            opt.disableflags |= int(getattr(mujoco.mjtDisableBit, bit))
        try:
            self.model = ms.compile()
        except Exception as e:  # MuJoCo raises ValueError with its compiler message
            raise BenchError(f"mujoco: cannot compile {spec.robot}: {e}") from None
        m = self.model
        self.data = mujoco.MjData(m)
        self.qadr = np.array([m.joint(n).qposadr[0] for n in self.names])
        self.dadr = np.array([m.joint(n).dofadr[0] for n in self.names])
        if m.nq != len(joints) or m.nv != len(joints) or list(self.qadr) != list(range(m.nq)) or list(self.dadr) != list(range(m.nv)):
            raise BenchError(f"mujoco: {m.nq} coordinates in another order than {self.names}")
        self.motors = np.array([m.actuator(f"motor_{n}").id for n in self.names])
        self.wrench = m.actuator("bench_wrench").id
        self.hand = m.body(spec.task_frame).id
        self.lower = np.array([j.lower for j in joints])
        self.upper = np.array([j.upper for j in joints])
        self.plant_seconds = 0.0

    def settings(self) -> dict[str, object]:
        m = self.model
        return {
            "simulator": f"mujoco {mujoco.__version__}",
            "timestep_s": float(m.opt.timestep),
            "integrator": "implicitfast",
            "gravity": m.opt.gravity.tolist(),
            "contacts": "disabled",
            "joint_limits": "on (limited, URDF range, default solref/solimp)",
            "armature": m.dof_armature.tolist(),
            "damping": m.dof_damping.tolist(),
            "frictionloss": m.dof_frictionloss.tolist(),
            "motor_forcerange": m.actuator_forcerange[self.motors].tolist(),
            "motor_forcelimited": bool(all(m.actuator_forcelimited[self.motors])),
            "wrench_gear": m.actuator_gear[self.wrench].tolist(),
        }

    def reset(self, q: Vec, qd: Vec) -> None:
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[:] = q
        d.qvel[:] = qd
        d.ctrl[:] = 0.0
        d.ctrl[self.wrench] = 1.0
        mujoco.mj_forward(m, d)

    def step(self, tau: Vec, substeps: int) -> int:
        """Holds `tau` over `substeps` plant steps; returns the number of them after which some
        joint was at or past a stop."""
        m, d = self.model, self.data
        d.ctrl[self.motors] = tau
        on_stop = 0
        started = time.perf_counter()
        for _ in range(substeps):
            mujoco.mj_step(m, d)
            q = d.qpos
            if (q <= self.lower).any() or (q >= self.upper).any():
                on_stop += 1
        self.plant_seconds += time.perf_counter() - started
        return on_stop

    def state(self) -> tuple[Vec, Vec]:
        return self.data.qpos.copy(), self.data.qvel.copy()

    def applied_torque(self) -> Vec:
        """The motors' torques of the last step (after MuJoCo's force-range clamp)."""
        return self.data.actuator_force[self.motors].copy()

    # --- check against Pinocchio ------------------------------------------------------------------

    def terms(self, q: Vec, qd: Vec) -> dict[str, Vec]:
        m = self.model
        d = mujoco.MjData(m)
        d.qpos[:] = q
        d.qvel[:] = qd
        d.ctrl[self.wrench] = 1.0
        mujoco.mj_forward(m, d)
        mass = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, mass)
        jacp = np.zeros((3, m.nv))
        jacr = np.zeros((3, m.nv))
        mujoco.mj_jac(m, d, jacp, jacr, d.xpos[self.hand], self.hand)
        return {
            "mass": mass,
            "bias": d.qfrc_bias.copy(),
            "position": d.xpos[self.hand].copy(),
            "rotation": d.xmat[self.hand].reshape(3, 3).copy(),
            "jacobian": np.vstack([jacp, jacr]),
            "wrench_torque": d.qfrc_actuator.copy(),  # motors at ctrl 0: the wrench actuator only
        }
