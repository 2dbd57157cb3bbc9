"""exudyn plant: the physical arm as one `ObjectKinematicTree` built from our URDF reading
(`PhysicalRobot`: joint placements, axes, merged link inertias), integrated by exudyn's implicit
solver (generalized-alpha, fixed step = the scenario's plant rate).

- A joint whose URDF axis is not +z gets a joint frame rotated by `R_a` (`R_a e_z = axis`), so
  exudyn's `RevoluteZ` / `PrismaticZ` turns about it; the link's centre of mass, inertia and the
  placements of its children are expressed in that rotated frame (`x' = R_a^T x`).
- The actuators (`actuators.py`: the URDF's facts merged with `[actuators]`, times the `[plant]`
  scales), mapped from the built-in plant (control/src/plant.rs):
  - joint damping `D`: `jointDControlVector = D` with zero velocity offset gives `-D qd`, inside
    the implicit solve (as the built-in plant treats it);
  - armature `I_a`: the kinematic tree has no such term (adding it to a link's inertia would
    couple it to the joints above), so an `ObjectGenericODE2` on the tree's own coordinates with
    the constant mass matrix `diag(I_a)` adds it to the diagonal of the system's `M`, exactly
    where the built-in plant (and MuJoCo's `dof_armature`) has it;
  - Coulomb friction (`plant.friction`): exudyn has no dry-friction constraint for a kinematic
    tree; each joint with `F_c > 0` gets an `ObjectConnectorCoordinateSpringDamperExt` between
    the ground and its coordinate with `dynamicFrictionForce = F_c` and the *regularised* model
    (`frictionProportionalZone = FRICTION_ZONE`): `F_c v / v_reg` for `|v| <= v_reg`, `F_c
    sign(v)` beyond, a C++ force inside the implicit (Newton) solve. It has no true stiction: a
    joint loaded below `F_c` does not stop but creeps at `v = tau v_reg / F_c` (at most
    `v_reg`), where the built-in plant's velocity-level impulses hold it at rest. Above `F_c`
    it slides against `F_c`, as the built-in plant's. (The same connector's bristle variant,
    `frictionProportionalZone = 0` with a data node, would hold a sticking joint on a stiff
    spring at the cost of a post-Newton switching iteration in every step; it is not used.)
  - the effort clamp (`plant.clamp_effort`): the torque written to `jointForceVector` is the
    held torque clamped once per control period in Python (`Plant.applied_torque`), exactly the
    built-in plant's clamp and its clamped-time count.
- Joint torques: `jointForceVector`, set in the pre-step user function from the controller's
  answer at each control instant (clamped as above) and held over the control period.
- The wrench: the environment's push `-nu` as a `LoadForceVector` and a `LoadTorqueVector` on a
  `MarkerKinematicTreeRigid` at the wrench frame's origin; `bodyFixed` when the wrench is given in
  the axes of a frame on the same link (the load turns with the link), global for base axes.
- The payload: its mass, centre of mass and inertia merged into the link it is fixed to (and then
  no wrench: the body's weight is the load).

The controller is called from the pre-step user function (exudyn owns the time loop). exudyn
passes the end time of the step there; the coordinates are still those at the start of the
step, which is the state the controller must see.
"""

from __future__ import annotations

import time

import exudyn as exu
import exudyn.itemInterface as eii
import numpy as np

from ..actuators import column
from ..robot import PhysicalRobot
from ..scenario import Payload, Scenario
from ..spatial import Mat, align_z, combine_inertia
from .base import Controller, Dynamics, FramePose, Plant, PlantError

#: `v_reg` of the regularised Coulomb friction (rad/s or m/s): the creep velocity bound of a joint
#: loaded below its friction, and `F_c / v_reg` the friction's slope through rest.
FRICTION_ZONE = 1e-4


class ExudynPlant(Plant):
    kind = "exudyn"

    def __init__(self, scenario: Scenario, robot: PhysicalRobot, payload: Payload | None) -> None:
        super().__init__(scenario, robot, payload)
        if self.wrench.axes != "base":
            axes_body = robot.frame(self.wrench.axes, "wrench.axes").body
            if axes_body != robot.frame(self.wrench.frame, "wrench.frame").body:
                raise PlantError(
                    f"exudyn plant: wrench.axes '{self.wrench.axes}' must be 'base' or a frame on the same link as wrench.frame '{self.wrench.frame}'"
                )
        n = robot.nv
        # Rotations that put each joint axis on z, and the tree in those frames.
        self.align = [align_z(j.axis) for j in robot.joints]
        hts, types, parents, coms, inertias, masses = [], [], [], [], [], []
        for i, j in enumerate(robot.joints):
            ra = self.align[i]
            pre = np.eye(4)
            if j.parent >= 0:
                pre[:3, :3] = self.align[j.parent].T
            ht = pre @ j.placement
            ht[:3, :3] = ht[:3, :3] @ ra
            hts.append(ht)
            types.append(exu.JointType.PrismaticZ if j.kind == "prismatic" else exu.JointType.RevoluteZ)
            parents.append(j.parent)
            mass, com, inertia = robot.masses[i], robot.coms[i], robot.inertias[i]
            if payload is not None and robot.frame(payload.frame, "payload.frame").body == i:
                f = robot.frames[payload.frame].placement
                rot = f[:3, :3]
                mass, com, inertia = combine_inertia([(mass, com, inertia), (payload.mass, rot @ payload.com + f[:3, 3], rot @ payload.inertia @ rot.T)])
            coms.append(ra.T @ com)
            inertias.append(ra.T @ inertia @ ra)
            masses.append(mass)
        if payload is not None and robot.frame(payload.frame, "payload.frame").body < 0:
            raise PlantError(f"exudyn plant: payload frame '{payload.frame}' is fixed to the base; it adds no dynamics")
        self.system = exu.SystemContainer()
        mbs = self.system.AddSystem()
        self.mbs = mbs
        zeros = [0.0] * n
        self.node = mbs.AddNode(eii.NodeGenericODE2(referenceCoordinates=zeros, initialCoordinates=zeros, initialCoordinates_t=zeros, numberOfODE2Coordinates=n))
        self.tree = mbs.AddObject(
            eii.ObjectKinematicTree(
                nodeNumber=self.node,
                gravity=[0.0, 0.0, -9.81],
                jointTypes=types,
                linkParents=parents,
                jointHTs=[h.tolist() for h in hts],
                linkInertiasCOM=exu.Matrix3DList([np.array(i) for i in inertias]),
                linkCOMs=exu.Vector3DList([np.array(c) for c in coms]),
                linkMasses=masses,
                jointForceVector=zeros,
                jointPositionOffsetVector=zeros,
                jointVelocityOffsetVector=zeros,
                jointPControlVector=zeros,
                jointDControlVector=column(self.actuators, "damping").tolist(),
                visualization={"show": False, "showLinks": False, "showJoints": False, "color": [-1.0, -1.0, -1.0, -1.0], "graphicsDataList": []},
            )
        )
        armature = column(self.actuators, "armature")
        #: The object that puts the armature on the diagonal of the system mass matrix (see the
        #: module doc); None without armature.
        self.armature_object: int | None = None
        if np.any(armature > 0.0):
            mass = exu.MatrixContainer()
            mass.SetWithDenseMatrix(np.diag(armature))
            self.armature_object = mbs.AddObject(eii.ObjectGenericODE2(nodeNumbers=[self.node], massMatrix=mass))
        #: The friction connectors (regularised Coulomb friction, see the module doc).
        self.friction_connectors: list[int] = []
        friction = column(self.actuators, "friction")
        if self.friction_on and np.any(friction > 0.0):
            ground = mbs.AddNode(eii.NodePointGround(referenceCoordinates=[0.0, 0.0, 0.0]))
            ground_marker = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=ground, coordinate=0))
            for i, f in enumerate(friction):
                if f > 0.0:
                    joint_marker = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=self.node, coordinate=i))
                    self.friction_connectors.append(mbs.AddObject(eii.ObjectConnectorCoordinateSpringDamperExt(
                        markerNumbers=[ground_marker, joint_marker], dynamicFrictionForce=float(f), frictionProportionalZone=FRICTION_ZONE,
                    )))
        self.loads: list[int] = []
        # Markers at every link origin and every frame (Assemble resets the state, so they are
        # all made here, once).
        self.link_markers = [mbs.AddMarker(eii.MarkerKinematicTreeRigid(objectNumber=self.tree, linkNumber=i, localPosition=[0.0, 0.0, 0.0])) for i in range(n)]
        self.markers: dict[str, int] = {}
        for name, frame in robot.frames.items():
            if frame.body >= 0:
                self._marker(name)
        mbs.Assemble()
        self.settings = self._settings(1)

    # -- frames in the tree ------------------------------------------------------------------
    def _local(self, frame: str) -> tuple[int, Mat]:
        """(link, 4x4 placement in the exudyn link frame) of a named frame."""
        f = self.robot.frame(frame, "frame")
        if f.body < 0:
            return -1, f.placement
        pre = np.eye(4)
        pre[:3, :3] = self.align[f.body].T
        return f.body, pre @ f.placement

    def _marker(self, frame: str) -> int:
        if frame not in self.markers:
            link, local = self._local(frame)
            if link < 0:
                raise PlantError(f"exudyn plant: frame '{frame}' is fixed to the base")
            self.markers[frame] = self.mbs.AddMarker(eii.MarkerKinematicTreeRigid(objectNumber=self.tree, linkNumber=link, localPosition=local[:3, 3].tolist()))
        return self.markers[frame]

    def _add_wrench(self) -> None:
        """The environment's push -nu at the wrench frame (added once, before the first run)."""
        if self.loads or not self.apply_wrench:
            return
        w = self.wrench
        marker = self._marker(w.frame)
        if w.axes == "base":
            force, moment, fixed = -w.force, -w.moment, False
        else:
            _, axes_local = self._local(w.axes)
            rot = axes_local[:3, :3]
            force, moment, fixed = -(rot @ w.force), -(rot @ w.moment), True
        self.loads.append(self.mbs.AddLoad(eii.LoadForceVector(markerNumber=marker, loadVector=force.tolist(), bodyFixed=fixed)))
        self.loads.append(self.mbs.AddLoad(eii.LoadTorqueVector(markerNumber=marker, loadVector=moment.tolist(), bodyFixed=fixed)))
        self.mbs.Assemble()

    def _settings(self, plant_steps: int) -> exu.SimulationSettings:
        s = exu.SimulationSettings()
        ti = s.timeIntegration
        ti.numberOfSteps = plant_steps
        ti.endTime = plant_steps * self.step
        ti.adaptiveStep = False
        ti.verboseMode = 0
        ti.generalizedAlpha.spectralRadius = 1.0
        ti.newton.relativeTolerance = 1e-12
        ti.newton.absoluteTolerance = 1e-12
        s.solution.file.write = False
        s.solution.file.writeInitialValues = False
        s.show.statistics = False
        s.show.computationTime = False
        return s

    # -- the check ---------------------------------------------------------------------------
    def _set(self, q: Mat, qd: Mat) -> None:
        sd = self.mbs.systemData
        for cfg in (exu.ConfigurationType.Initial, exu.ConfigurationType.Current):
            sd.SetODE2Coordinates(list(map(float, q)), configuration=cfg)
            sd.SetODE2Coordinates_t(list(map(float, qd)), configuration=cfg)

    def _solver(self) -> exu.MainSolverImplicitSecondOrder:
        if not hasattr(self, "_check_solver"):
            solver = exu.MainSolverImplicitSecondOrder()
            solver.InitializeSolver(self.mbs, self.settings)
            self._check_solver = solver
        return self._check_solver

    def _rhs(self, q: Mat, qd: Mat) -> Mat:
        solver = self._solver()
        self._set(q, qd)
        solver.ComputeODE2RHS(self.mbs)
        return np.array(solver.GetSystemResidual())[: self.robot.nv]

    def dynamics(self, q: Mat, qd: Mat) -> Dynamics:
        """From the solver's own mass matrix (the armature included) and right-hand side `f = tau
        - c - g - D qd` (no load, zero torque and the friction connectors off here): `g = -f(q,
        0)`, `c = -f(q, qd) - g - D qd`."""
        if self.loads:
            raise PlantError("exudyn plant: dynamics() is for the robot alone; the wrench is already attached")
        solver = self._solver()
        for c in self.friction_connectors:
            self.mbs.SetObjectParameter(c, "activeConnector", False)
        try:
            self._set(q, np.zeros_like(q))
            solver.ComputeMassMatrix(self.mbs)
            mass = np.array(solver.GetSystemMassMatrix())
            gravity = -self._rhs(q, np.zeros_like(q))
            damping = column(self.actuators, "damping")
            coriolis = -self._rhs(q, qd) - gravity - damping * qd
        finally:
            for c in self.friction_connectors:
                self.mbs.SetObjectParameter(c, "activeConnector", True)
        return Dynamics(mass, coriolis, gravity)

    def frame_pose(self, frame: str, q: Mat) -> FramePose:
        marker = self._marker(frame)
        self._set(q, np.zeros_like(q))
        cfg = exu.ConfigurationType.Current
        pos = np.array(self.mbs.GetMarkerOutput(marker, exu.OutputVariableType.Position, configuration=cfg))
        rot = np.array(self.mbs.GetMarkerOutput(marker, exu.OutputVariableType.RotationMatrix, configuration=cfg)).reshape(3, 3)
        _, local = self._local(frame)
        # The marker carries the frame's origin; its axes are the link's, so turn them by the
        # frame's placement in the link.
        pose = np.eye(4)
        pose[:3, :3] = rot @ local[:3, :3]
        pose[:3, 3] = pos
        jac = self._jacobian(frame, q, pos)
        return FramePose(pose, jac)

    def _jacobian(self, frame: str, q: Mat, origin: Mat) -> Mat:
        """Geometric Jacobian of the frame origin from the joint axes exudyn places (each joint's
        link frame z axis and origin), the same construction as brace's: column i is
        `[z_i x (p - o_i); z_i]` (revolute) or `[z_i; 0]` (prismatic) for the joints above the frame."""
        link, _ = self._local(frame)
        jac = np.zeros((6, self.robot.nv))
        above = set()
        b = link
        while b >= 0:
            above.add(b)
            b = self.robot.joints[b].parent
        cfg = exu.ConfigurationType.Current
        for i in above:
            ht = self._link_ht(i, cfg)
            z, o = ht[:3, 2], ht[:3, 3]
            if self.robot.joints[i].kind == "prismatic":
                jac[:3, i] = z
            else:
                jac[:3, i] = np.cross(z, origin - o)
                jac[3:, i] = z
        return jac

    def _link_ht(self, link: int, cfg: exu.ConfigurationType) -> Mat:
        m = self.link_markers[link]
        ht = np.eye(4)
        ht[:3, :3] = np.array(self.mbs.GetMarkerOutput(m, exu.OutputVariableType.RotationMatrix, configuration=cfg)).reshape(3, 3)
        ht[:3, 3] = self.mbs.GetMarkerOutput(m, exu.OutputVariableType.Position, configuration=cfg)
        return ht

    # -- the run -----------------------------------------------------------------------------
    def run(self, q0: Mat, qd0: Mat, steps: int, controller: Controller) -> tuple[Mat, Mat]:
        self._add_wrench()
        mbs = self.mbs
        n = self.robot.nv
        q0 = np.asarray(q0, float)
        qd0 = np.asarray(qd0, float)
        mbs.SetNodeParameter(self.node, "initialCoordinates", q0.tolist())
        mbs.SetNodeParameter(self.node, "initialCoordinates_t", qd0.tolist())
        # The first torque is set before the solver starts: generalized-alpha computes the
        # initial accelerations from it, and a wrong start acceleration would persist.
        self.check_state(0, q0, qd0)
        self.start_records()
        tau0 = self.check_torque(0, controller(0, 0.0, q0.copy(), qd0.copy())) if steps > 0 else np.zeros(n)
        mbs.SetObjectParameter(self.tree, "jointForceVector", self.applied_torque(tau0).tolist())
        mbs.Assemble()
        settings = self._settings(steps * self.substeps)
        counter = {"plant": 0}
        failure: list[BaseException] = []
        plant_started = [time.perf_counter()]
        sd = mbs.systemData

        self.record_limits(q0)

        def pre_step(mbs_: exu.MainSystem, t: float) -> bool:
            n_plant = counter["plant"]
            counter["plant"] = n_plant + 1
            if n_plant == 0:
                return True
            if n_plant % self.substeps != 0:
                self.record_limits(np.array(sd.GetODE2Coordinates(configuration=exu.ConfigurationType.StartOfStep)))
                return True
            self.plant_seconds += time.perf_counter() - plant_started[0]
            k = n_plant // self.substeps
            try:
                q = np.array(sd.GetODE2Coordinates(configuration=exu.ConfigurationType.StartOfStep))
                self.record_limits(q)
                qd = np.array(sd.GetODE2Coordinates_t(configuration=exu.ConfigurationType.StartOfStep))
                self.check_state(k, q, qd)
                tau = self.check_torque(k, controller(k, k * self.control_period, q, qd))
                mbs_.SetObjectParameter(self.tree, "jointForceVector", self.applied_torque(tau).tolist())
            except BaseException as e:  # raised again after exudyn's loop stops
                failure.append(e)
                return False
            plant_started[0] = time.perf_counter()
            return True

        mbs.SetPreStepUserFunction(pre_step)
        try:
            exu.config.printToConsole = False
            ok = mbs.SolveDynamic(settings, solverType=exu.DynamicSolverType.GeneralizedAlpha, storeSolver=False, autoAssemble=False)
        except Exception as e:
            if failure:
                raise failure[0] from None
            raise PlantError(f"exudyn solver failed: {e}") from None
        finally:
            exu.config.printToConsole = True
            mbs.SetPreStepUserFunction(0)
        if failure:
            raise failure[0]
        self.plant_seconds += time.perf_counter() - plant_started[0]
        q = np.array(sd.GetODE2Coordinates())[:n]
        qd = np.array(sd.GetODE2Coordinates_t())[:n]
        self.check_state(steps, q, qd)
        self.record_limits(q)
        if not ok:
            raise PlantError("exudyn solver stopped before the end of the run")
        return q, qd
