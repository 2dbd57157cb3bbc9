"""The MuJoCo and exudyn plants against `brace inspect` (an independent program: our Rust model) and
against physics: the check every plant passes, its refusal of a wrong plant, the wrench applied at
the right point with the right sign, the payload body, and a clear error when a plant diverges."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from brace_harness.binaries import inspect_states
from brace_harness.check import PlantCheckFailed, check_plant
from brace_harness.plants.base import PlantDiverged, PlantError
from brace_harness.plants.factory import make_plant, plant_class
from brace_harness.robot import PhysicalRobot, RobotError
from brace_harness.scenario import Scenario, ScenarioError
from brace_harness.spatial import skew

SCENARIOS = ["blasting-b", "heavy-lift"]
PLANTS = ["mujoco", "exudyn"]


def scenario(repo: Path, name: str) -> Scenario:
    return Scenario.load(repo / "robots" / "scenarios" / f"{name}.toml")


@pytest.mark.parametrize("plant_kind", PLANTS)
@pytest.mark.parametrize("name", SCENARIOS)
def test_plant_agrees_with_brace_inspect(repo: Path, release_bin: Path, tmp_path: Path, name: str, plant_kind: str) -> None:
    s = scenario(repo, name)
    plant, report = make_plant(plant_kind, s, release_bin / "brace", tmp_path, states=25)
    expected = {"blasting-b": [f"joint{i}" for i in range(1, 7)], "heavy-lift": [f"right_j{i}" for i in range(7)]}[name]
    assert plant.joint_names == expected  # the physical arm only: no virtual joints
    assert report.states == 25
    for quantity in ("mass matrix", "coriolis", "gravity", f"frame {s.wrench.frame} pose", f"frame {s.wrench.frame} jacobian"):
        assert report.worst[quantity] <= 1e-9, (quantity, report)


def test_wrong_plants_are_refused(repo: Path, release_bin: Path, tmp_path: Path) -> None:
    s = scenario(repo, "heavy-lift")
    robot = PhysicalRobot.from_urdf(s.robot, s.base, s.task_frame)
    mj = plant_class("mujoco")(s, robot, None)
    body = mj.model.body("right_l4").id
    mj.model.body_mass[body] *= 1.0 + 1e-6  # a one-ppm mass error is caught
    with pytest.raises(PlantCheckFailed, match=r"mujoco plant refused: (mass matrix|coriolis|gravity) differs"):
        check_plant(mj, release_bin / "brace", tmp_path, states=5)
    ex = plant_class("exudyn")(s, robot, None)
    ex.mbs.SetObjectParameter(ex.tree, "gravity", [0.0, 0.0, -9.80665])
    with pytest.raises(PlantCheckFailed, match=r"exudyn plant refused: gravity differs"):
        check_plant(ex, release_bin / "brace", tmp_path, states=5)


def hold_torque(release_bin: Path, tmp_path: Path, s: Scenario, robot: PhysicalRobot, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """From brace inspect: g(q) and g(q) + J^T nu (the torque that holds the arm still while it
    exerts nu at the wrench frame), physical joints."""
    chain = robot.chain()
    full = dict(zip(robot.joint_names, q, strict=True))
    ref = inspect_states(release_bin / "brace", robot.file, robot.base, robot.tip, [{"q": [full.get(n, 0.0) for n in chain]}], tmp_path)[0]
    gravity = np.array(ref["gravity"])[[chain.index(n) for n in robot.joint_names]]
    frame_chain = robot.chain(s.wrench.frame)
    at = inspect_states(release_bin / "brace", robot.file, robot.base, s.wrench.frame, [{"q": [full.get(n, 0.0) for n in frame_chain]}], tmp_path)[0]
    jac = np.zeros((6, robot.nv))
    for c, n in enumerate(frame_chain):
        jac[:, robot.joint_names.index(n)] = np.array(at["jacobian"])[:, c]
    rot = np.eye(3) if s.wrench.axes == "base" else np.array(at["fk"])[:3, :3]
    assert s.wrench.axes in ("base", s.wrench.frame)
    nu = np.concatenate([rot @ s.wrench.force, rot @ s.wrench.moment])
    return gravity, gravity + jac.T @ nu


@pytest.mark.parametrize("plant_kind", PLANTS)
@pytest.mark.parametrize("name", SCENARIOS)
def test_wrench_is_the_environments_push_at_the_frame(repo: Path, release_bin: Path, tmp_path: Path, name: str, plant_kind: str) -> None:
    """Holding g + J^T nu keeps the arm at rest against the push -nu; holding g alone does not."""
    s = scenario(repo, name)
    plant, _ = make_plant(plant_kind, s, release_bin / "brace", tmp_path, states=3)
    q0, _ = plant.robot.random_state(np.random.default_rng(7))
    gravity, hold = hold_torque(release_bin, tmp_path, s, plant.robot, q0)
    steps = 100  # 0.1 s
    q, qd = plant.run(q0, np.zeros_like(q0), steps, lambda k, t, q, qd: hold)
    assert np.max(np.abs(qd)) < 1e-7, qd
    assert np.max(np.abs(q - q0)) < 1e-9
    drift_plant = plant_class(plant_kind)(s, plant.robot, None)
    q, qd = drift_plant.run(q0, np.zeros_like(q0), steps, lambda k, t, q, qd: gravity)
    assert np.max(np.abs(qd)) > 1e-2  # without J^T nu the push moves the arm


@pytest.mark.parametrize("name", SCENARIOS)
def test_mujoco_wrench_actuator_is_minus_jt_nu(repo: Path, release_bin: Path, tmp_path: Path, name: str) -> None:
    s = scenario(repo, name)
    robot = PhysicalRobot.from_urdf(s.robot, s.base, s.task_frame)
    mj = plant_class("mujoco")(s, robot, None)
    rng = np.random.default_rng(2)
    for _ in range(5):
        q, _ = robot.random_state(rng)
        gravity, hold = hold_torque(release_bin, tmp_path, s, robot, q)
        expected = -(hold - gravity)
        assert np.linalg.norm(mj.wrench_generalized_force(q) - expected) <= 1e-12 * np.linalg.norm(expected)


def payload_scenario(repo: Path, tmp_path: Path) -> Scenario:
    text = (repo / "robots" / "scenarios" / "heavy-lift.toml").read_text()
    text = text.replace('robot = "../sawyer.urdf"', f'robot = "{repo / "robots" / "sawyer.urdf"}"')
    text += '\n[payload]\nframe = "right_hand"\nmass = 2.5\ncom = [0.01, -0.02, 0.08]\ninertia = [0.004, 0.005, 0.003, 0.0002, -0.0001, 0.0003]\n'
    path = tmp_path / "payload.toml"
    path.write_text(text)
    return Scenario.load(path)


def test_payload_is_the_same_body_in_every_plant(repo: Path, release_bin: Path, tmp_path: Path) -> None:
    s = payload_scenario(repo, tmp_path)
    assert s.payload is not None and s.payload.mass == 2.5
    mj, _ = make_plant("mujoco", s, release_bin / "brace", tmp_path, states=3)
    ex, _ = make_plant("exudyn", s, release_bin / "brace", tmp_path, states=3)
    alone = plant_class("mujoco")(s, mj.robot, None)
    rng = np.random.default_rng(11)
    p = s.payload
    for _ in range(5):
        q, qd = mj.robot.random_state(rng)
        a, b, c = mj.dynamics(q, qd), ex.dynamics(q, qd), alone.dynamics(q, qd)
        for f in ("mass_matrix", "coriolis", "gravity"):
            x, y = getattr(a, f), getattr(b, f)
            assert np.linalg.norm(x - y) <= 1e-9 * np.linalg.norm(x), f
        # The payload's weight m g at its centre of mass: g_payload - g_alone = -J_com^T (m g_vec).
        frame = mj.frame_pose(p.frame, q)
        rot = frame.pose[:3, :3]
        offset = rot @ p.com
        j_com = frame.jacobian[:3] - skew(offset) @ frame.jacobian[3:]
        expected = -j_com.T @ np.array([0.0, 0.0, -9.81 * p.mass])
        assert np.allclose(a.gravity - c.gravity, expected, rtol=1e-9, atol=1e-9)
        assert np.linalg.norm(a.mass_matrix - c.mass_matrix) > 1e-3
    # Carrying the body replaces the wrench: g of the carrying arm (from the other plant) holds it still.
    q0, _ = mj.robot.random_state(rng)
    for runner, other in ((mj, ex), (ex, mj)):
        hold = other.dynamics(q0, np.zeros_like(q0)).gravity
        q, qd = runner.run(q0, np.zeros_like(q0), 50, lambda k, t, q, qd: hold)
        assert np.max(np.abs(qd)) < 1e-8 and np.max(np.abs(q - q0)) < 1e-10


@pytest.mark.parametrize("plant_kind", PLANTS)
def test_diverging_plant_is_a_clear_error(repo: Path, release_bin: Path, tmp_path: Path, plant_kind: str) -> None:
    s = scenario(repo, "heavy-lift")
    plant, _ = make_plant(plant_kind, s, release_bin / "brace", tmp_path, states=2)
    q0, _ = plant.robot.random_state(np.random.default_rng(3))
    with pytest.raises(PlantError, match=r"diverged|non-finite|solver") as info:
        plant.run(q0, np.zeros_like(q0), 50, lambda k, t, q, qd: np.full(plant.robot.nv, 1e300))
    if plant_kind == "mujoco":
        assert isinstance(info.value, PlantDiverged)
    with pytest.raises(PlantError, match=r"non-finite torque at t = 0.0000 s"):
        plant.run(q0, np.zeros_like(q0), 5, lambda k, t, q, qd: np.full(plant.robot.nv, np.nan))


def test_plant_refuses_loads_on_virtual_links(repo: Path, tmp_path: Path) -> None:
    s = scenario(repo, "blasting-b")
    robot = PhysicalRobot.from_urdf(s.robot, s.base, s.task_frame)
    assert robot.virtual_joints == ["virtual_joint7", "virtual_joint8", "virtual_joint9"]
    with pytest.raises(RobotError, match=r"payload.frame 'virtual_ee' is moved by virtual joints"):
        robot.frame("virtual_ee", "payload.frame")


def test_scenario_errors_name_the_field(repo: Path, tmp_path: Path) -> None:
    good = (repo / "robots" / "scenarios" / "heavy-lift.toml").read_text()
    cases = {
        "wrench.force": good.replace("force = [0.0, 0.0, 60.0]", "force = [0.0, 60.0]"),
        "timing.plant_rate": good.replace("plant_rate = 2000.0", "plant_rate = 1500.0"),
        "payload.mass": good + '\n[payload]\nframe = "right_hand"\nmass = -1.0\n',
        "payload.inertia": good + '\n[payload]\nframe = "right_hand"\nmass = 1.0\ninertia = [1.0, 0.1, 0.1, 0.0, 0.0, 0.0]\n',
    }
    for field, text in cases.items():
        path = tmp_path / "bad.toml"
        path.write_text(text)
        with pytest.raises(ScenarioError, match=f"field `{field}`"):
            Scenario.load(path)


@pytest.mark.parametrize("plant_kind", PLANTS)
def test_controller_sees_the_state_at_each_control_instant(repo: Path, release_bin: Path, tmp_path: Path, plant_kind: str) -> None:
    """The zero-delay loop: at step k the controller gets the plant's state at t_k = k dt, the
    state a run of k steps ends in; a state-dependent torque (a PD law) is applied over [t_k, t_k+dt]."""
    s = scenario(repo, "heavy-lift")
    plant, _ = make_plant(plant_kind, s, release_bin / "brace", tmp_path, states=2)
    q0, _ = plant.robot.random_state(np.random.default_rng(5))
    seen: list[tuple[float, np.ndarray, np.ndarray]] = []

    def pd(k: int, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        seen.append((t, q.copy(), qd.copy()))
        return -20.0 * (q - q0) - 2.0 * qd

    ends = [plant.run(q0, np.zeros_like(q0), k, pd) for k in (1, 2, 3)]
    runs = [seen[0:1], seen[1:3], seen[3:6]]
    assert [t for t, _, _ in runs[2]] == pytest.approx([0.0, 0.001, 0.002])
    for k in (1, 2):
        q_end, qd_end = ends[k - 1]
        _, q_seen, qd_seen = runs[2][k]
        assert np.array_equal(q_seen, q_end) and np.array_equal(qd_seen, qd_end)
    assert np.max(np.abs(ends[0][1])) > 1e-3  # the arm moved
