"""The plants with real actuators (`[actuators]` and `[plant]`, heavy-lift-real.toml): the same
facts as the built-in plant, checked against `brace inspect --scenario` (armature on M's diagonal)
and the FMU's parameters, the effort clamp and its clamped time, Coulomb friction that holds a
joint below its friction and lets it slide above, the named parse errors, and one closed loop of
the whole heavy-lift-real through the FMU on the high-fidelity `mujoco-real` plant.
"""

from __future__ import annotations

import csv
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import fmpy
import mujoco
import numpy as np
import pytest

from brace_harness.actuators import model_actuators
from brace_harness.binaries import inspect_states
from brace_harness.check import PlantCheckFailed, check_plant
from brace_harness.plants.base import Plant
from brace_harness.plants.factory import make_plant, plant_class
from brace_harness.plants.mujoco_plant import HEAD_COM, HEAD_INERTIA, HEAD_MASS
from brace_harness.robot import PhysicalRobot
from brace_harness.scenario import Scenario, ScenarioError
from test_plants import hold_torque

PLANTS = ["mujoco", "mujoco-real", "exudyn"]
REAL = "heavy-lift-real"


def variant(repo: Path, tmp: Path, name: str = REAL, edits: tuple[tuple[str, str], ...] = (), extra: str = "", file: str = "variant.toml") -> Path:
    """A copy of a shipped scenario with its robot path made absolute, `edits` (old, new; each must
    occur) applied and `extra` appended."""
    path = repo / "robots" / "scenarios" / f"{name}.toml"
    text = path.read_text()
    robot = re.search(r'^robot = "(.*)"$', text, re.M)
    assert robot is not None
    text = text.replace(robot.group(0), f'robot = "{(path.parent / robot.group(1)).resolve()}"')
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new)
    out = tmp / file
    out.write_text(text + extra)
    return out


def real(repo: Path) -> Scenario:
    return Scenario.load(repo / "robots" / "scenarios" / f"{REAL}.toml")


#: heavy-lift-real's (and heavy-lift-overload's) force ranges, N m, chain order.
EFFORT = [80.0, 80.0, 40.0, 40.0, 9.0, 9.0, 9.0]


def harness_compare(repo: Path, release_bin: Path, scenario: str, out: Path, *options: str) -> tuple[str, dict]:
    """`python -m brace_harness compare SCENARIO --out OUT --brace-bin ... OPTIONS --no-plots`,
    which must succeed: its stdout and comparison.json."""
    done = subprocess.run(
        [sys.executable, "-m", "brace_harness", "compare", scenario, "--out", str(out), "--brace-bin", str(release_bin), *options, "--no-plots"],
        cwd=repo, capture_output=True, text=True, timeout=900, stdin=subprocess.DEVNULL,
    )
    assert done.returncode == 0, done.stderr
    return done.stdout, json.loads((out / "comparison.json").read_text())


@pytest.mark.parametrize("plant_kind", PLANTS)
def test_actuated_plant_agrees_with_brace_inspect_including_armature(repo: Path, release_bin: Path, tmp_path: Path, plant_kind: str) -> None:
    """The check against `brace inspect --scenario` passes to 1e-9, and it is not vacuous: the
    plant's M is the URDF robot's (brace inspect --robot) plus diag(armature) = I."""
    s = real(repo)
    plant, report = make_plant(plant_kind, s, release_bin / "brace", tmp_path, states=25)
    for quantity in ("mass matrix", "coriolis", "gravity"):
        assert report.worst[quantity] <= 1e-9, (quantity, report)
    robot = plant.robot
    checked = plant_class(plant_kind).for_check(s, robot)
    rng = np.random.default_rng(4)
    states = [robot.random_state(rng) for _ in range(3)]
    ref = inspect_states(release_bin / "brace", robot.file, robot.base, robot.tip, [{"q": q.tolist(), "qd": qd.tolist()} for q, qd in states], tmp_path)
    for (q, qd), r in zip(states, ref, strict=True):
        got = checked.dynamics(q, qd)
        assert np.allclose(got.mass_matrix - np.array(r["mass_matrix"]), np.eye(robot.nv), rtol=0.0, atol=1e-12)
        assert np.allclose(got.gravity, r["gravity"], rtol=0.0, atol=1e-9)


@pytest.mark.parametrize("plant_kind", ["mujoco", "exudyn"])
def test_a_wrong_armature_is_refused_and_a_scaled_one_is_checked(repo: Path, release_bin: Path, tmp_path: Path, plant_kind: str) -> None:
    """A one-ppm armature error on one joint is caught; with plant.armature_scale = 0.8 the plant
    runs with 0.8 and is checked against brace inspect's M + diag((0.8 - 1) I_a)."""
    s = real(repo)
    robot = PhysicalRobot.from_urdf(s.robot, s.base, s.task_frame)
    plant = plant_class(plant_kind)(s, robot, None)
    if plant_kind == "mujoco":
        plant.model.dof_armature[plant.dofs[4]] *= 1.0 + 1e-6  # type: ignore[attr-defined]
    else:
        import exudyn as exu

        wrong = exu.MatrixContainer()
        wrong.SetWithDenseMatrix(np.diag([1.0, 1.0, 1.0, 1.0, 1.0 + 1e-6, 1.0, 1.0]))
        plant.mbs.SetObjectParameter(plant.armature_object, "massMatrix", wrong)  # type: ignore[attr-defined]
    with pytest.raises(PlantCheckFailed, match=r"refused: mass matrix differs"):
        check_plant(plant, release_bin / "brace", tmp_path, states=3)
    scaled = Scenario.load(variant(repo, tmp_path, edits=(("clamp_effort = true", "clamp_effort = true\narmature_scale = 0.8"),)))
    plant, report = make_plant(plant_kind, scaled, release_bin / "brace", tmp_path, states=5)
    assert [a.armature for a in plant.actuators] == [0.8] * 7 and [a.armature for a in plant.model_actuators] == [1.0] * 7
    assert report.worst["mass matrix"] <= 1e-9
    q, qd = robot.random_state(np.random.default_rng(1))
    diag_unscaled = np.diag(plant_class(plant_kind)(s, robot, None).dynamics(q, qd).mass_matrix)
    assert np.allclose(diag_unscaled - np.diag(plant.dynamics(q, qd).mass_matrix), 0.2, rtol=0.0, atol=1e-12)


def test_mujoco_real_adds_only_the_head(repo: Path, release_bin: Path, tmp_path: Path) -> None:
    """mujoco-real is checked without the head and runs with it: the head (absent from
    robots/sawyer.urdf) changes M_00 by its inertia about right_j0's axis and nothing else; the
    integrator is implicitfast, the joints have stops, contacts are off."""
    s = real(repo)
    plant, _ = make_plant("mujoco-real", s, release_bin / "brace", tmp_path, states=3)
    assert "head" not in plant.robot.frames and plant.head  # type: ignore[attr-defined]
    checked = plant_class("mujoco-real").for_check(s, plant.robot)
    m = plant.model  # type: ignore[attr-defined]
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert all(m.jnt_limited) and not m.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_LIMIT)
    assert m.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    expected = HEAD_INERTIA[2] + HEAD_MASS * (HEAD_COM[0] ** 2 + HEAD_COM[1] ** 2)
    rng = np.random.default_rng(9)
    for _ in range(5):
        q, qd = plant.robot.random_state(rng)
        a, b = plant.dynamics(q, qd), checked.dynamics(q, qd)
        diff = a.mass_matrix - b.mass_matrix
        assert abs(diff[0, 0] - expected) < 1e-12
        diff[0, 0] = 0.0
        assert np.max(np.abs(diff)) < 1e-12
        assert np.max(np.abs(a.gravity - b.gravity)) < 1e-9 and np.max(np.abs(a.coriolis - b.coriolis)) < 1e-9


def test_mujoco_real_joints_sit_on_their_stops(repo: Path, release_bin: Path, tmp_path: Path) -> None:
    """Pushed into its upper limit (2 N m over the holding torque from 1 mrad short of it), right_j4
    stops there on mujoco-real (a soft stop: under 1 mrad past it) and the time it sat on the stop is
    counted, about the 0.3 s run less the 33 ms to reach it; the plain mujoco plant has no stop."""
    s = real(repo)
    robot = PhysicalRobot.from_urdf(s.robot, s.base, s.task_frame)
    q0, _ = robot.random_state(np.random.default_rng(7))
    upper = robot.joints[4].upper
    q0[4] = upper - 1e-3
    _, hold = hold_torque(release_bin, tmp_path, s, robot, q0)
    tau = hold.copy()
    tau[4] += 2.0
    real_plant, _ = make_plant("mujoco-real", s, release_bin / "brace", tmp_path, states=2)
    q, qd = real_plant.run(q0, np.zeros(7), 300, lambda k, t, q, qd: tau)
    assert 0.0 < q[4] - upper < 1e-3 and abs(qd[4]) < 1e-3, (q[4] - upper, qd[4])
    assert [x["joint"] for x in real_plant.stops()] == ["right_j4"]
    assert 0.25 < real_plant.stop_time[4] <= 0.3 - 0.03, real_plant.stop_time
    twin, _ = make_plant("mujoco", s, release_bin / "brace", tmp_path, states=2)
    q, _ = twin.run(q0, np.zeros(7), 300, lambda k, t, q, qd: tau)
    assert q[4] - upper > 0.05 and not twin.stops() and not twin.has_stops


def test_actuator_facts_are_those_the_fmu_is_given(repo: Path, release_bin: Path, tmp_path: Path) -> None:
    """Our merge of [actuators] over the URDF equals brace's: the FMU's armature, damping, friction
    and effort_limit parameters (heavy-lift-real: all overridden; heavy-lift: the URDF's values,
    friction included)."""
    for name in (REAL, "heavy-lift"):
        s = Scenario.load(variant(repo, tmp_path, name=name, file=f"{name}.toml"))
        fmu = tmp_path / f"{name}.fmu"
        subprocess.run([str(release_bin / "brace"), "fmu", str(s.file), "--output", str(fmu)], check=True, capture_output=True, timeout=300)
        start = {v.name: v.start for v in fmpy.read_model_description(str(fmu), validate=False).modelVariables}
        robot = PhysicalRobot.from_urdf(s.robot, s.base, s.task_frame)
        for j, a in zip(robot.joint_names, model_actuators(robot, s.actuators), strict=True):
            for parameter, value in (("armature", a.armature), ("damping", a.damping), ("friction", a.friction), ("effort_limit", a.effort)):
                assert float(start[f"{parameter}.{j}"]) == value, (name, parameter, j)


@pytest.mark.parametrize("plant_kind", PLANTS)
def test_effort_clamp_holds_and_counts_the_time(repo: Path, release_bin: Path, tmp_path: Path, plant_kind: str) -> None:
    """A huge command is applied as the effort limit (the same motion as commanding +-effort), and
    every control period of it counts as clamped time; a command within the limits is applied as
    it is and counts nothing."""
    s = real(repo)
    plant, _ = make_plant(plant_kind, s, release_bin / "brace", tmp_path, states=2)
    q0, _ = plant.robot.random_state(np.random.default_rng(2))
    effort = np.array([a.effort for a in plant.actuators])
    assert effort.tolist() == EFFORT
    signs = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0])
    steps = 20
    q_huge, qd_huge = plant.run(q0, np.zeros(7), steps, lambda k, t, q, qd: 1e4 * signs)
    assert plant.saturated_time.tolist() == pytest.approx([steps * 1e-3] * 7, abs=1e-12)
    assert plant.saturation() == [{"joint": j, "seconds": pytest.approx(steps * 1e-3, abs=1e-12)} for j in plant.joint_names]
    applied = applied_torque(plant)
    assert np.array_equal(applied, effort * signs), applied
    q_eff, qd_eff = plant.run(q0, np.zeros(7), steps, lambda k, t, q, qd: effort * signs)
    assert np.array_equal(q_huge, q_eff) and np.array_equal(qd_huge, qd_eff)
    assert not plant.saturation()  # exactly at the limit is not over it
    plant.run(q0, np.zeros(7), 3, lambda k, t, q, qd: 0.5 * effort * signs)
    assert np.array_equal(applied_torque(plant), 0.5 * effort * signs) and not plant.saturation()


def applied_torque(plant: Plant) -> np.ndarray:
    """The torque the plant applied over its last control period, read back from the simulator."""
    if plant.kind.startswith("mujoco"):
        return np.array(plant.data.qfrc_applied[plant.dofs])  # type: ignore[attr-defined]
    return np.array(plant.mbs.GetObjectParameter(plant.tree, "jointForceVector"))  # type: ignore[attr-defined]


@pytest.mark.parametrize("plant_kind", PLANTS)
def test_coulomb_friction_holds_below_and_slides_above(repo: Path, release_bin: Path, tmp_path: Path, plant_kind: str) -> None:
    """Held still against gravity and the wrench (g + J^T nu from brace inspect), a joint given
    0.5 F_c more stays at rest up to the friction model's creep (MuJoCo's soft frictionloss, exudyn's
    regularised friction: below 1e-4 rad/s), while 1.5 F_c moves it (and 0.5 F_c moves it without
    plant.friction)."""
    s = real(repo)
    plant, _ = make_plant(plant_kind, s, release_bin / "brace", tmp_path, states=2)
    frictionless, _ = make_plant(plant_kind, Scenario.load(variant(repo, tmp_path, edits=(("clamp_effort = true\nfriction = true", "clamp_effort = true\nfriction = false"),))),
                                 release_bin / "brace", tmp_path, states=2)
    q0, _ = plant.robot.random_state(np.random.default_rng(7))
    _, hold = hold_torque(release_bin, tmp_path, s, plant.robot, q0)
    steps = 500  # 0.5 s
    for j in (1, 4):  # a shoulder joint (F_c = 0.3 N m) and a wrist joint (0.1 N m)
        friction = plant.actuators[j].friction
        moved = {}
        for label, runner, share in (("below", plant, 0.5), ("above", plant, 1.5), ("no friction", frictionless, 0.5)):
            tau = hold.copy()
            tau[j] += share * friction
            q, qd = runner.run(q0, np.zeros(7), steps, lambda k, t, q, qd, tau=tau: tau)
            moved[label] = (abs(q[j] - q0[j]), abs(qd[j]))
        dq, v = moved["below"]
        assert v < 1e-4 and dq < 0.5e-4, (j, moved)
        assert moved["above"][0] > 100 * dq and moved["above"][0] > 3e-3, (j, moved)
        assert moved["no friction"][0] > 100 * dq, (j, moved)


@pytest.mark.parametrize("plant_kind", PLANTS)
def test_wrench_scale_scales_the_plants_push(repo: Path, release_bin: Path, tmp_path: Path, plant_kind: str) -> None:
    """plant.wrench_scale = 0.5: g + 0.5 J^T nu (nu the scenario's) holds the arm still; friction off
    so that it is the wrench that balances, not the friction."""
    path = variant(repo, tmp_path, edits=(("clamp_effort = true\nfriction = true", "clamp_effort = true\nfriction = false\nwrench_scale = 0.5"),))
    s = Scenario.load(path)
    assert s.plant.wrench_scale == 0.5 and s.plant_wrench.force.tolist() == [0.0, 0.0, 19.6] and s.wrench.force.tolist() == [0.0, 0.0, 39.2]
    plant, _ = make_plant(plant_kind, s, release_bin / "brace", tmp_path, states=2)
    q0, _ = plant.robot.random_state(np.random.default_rng(8))
    gravity, hold = hold_torque(release_bin, tmp_path, s, plant.robot, q0)
    q, qd = plant.run(q0, np.zeros(7), 100, lambda k, t, q, qd: gravity + 0.5 * (hold - gravity))
    assert np.max(np.abs(qd)) < 1e-7 and np.max(np.abs(q - q0)) < 1e-9


def test_actuator_and_plant_errors_name_the_field(repo: Path, tmp_path: Path) -> None:
    cases = {
        "actuators.right_j9": ((), "\n[actuators.right_j9]\narmature = 1.0\n", "no physical joint of that name; expected one of right_j0"),
        "actuators.right_j4.armature": ((("armature = 1.0\ndamping = 0.1\nfriction = 0.1", "armature = -1.0\ndamping = 0.1\nfriction = 0.1"),), "",
                                        "expected a finite number >= 0, got -1.0"),
        "actuators.right_j0.frction": ((("[actuators.right_j0]\n", "[actuators.right_j0]\nfrction = 0.3\n"),), "", "unknown key; expected one of armature"),
        "actuators.right_j5.effort": ((("friction = 0.1\neffort = 9.0\n\n[actuators.right_j6]", "friction = 0.1\neffort = 0.0\n\n[actuators.right_j6]"),), "",
                                      "expected a finite number > 0, got 0.0"),
        "actuators.right_j1.damping": ((("[actuators.right_j1]\narmature = 1.0\ndamping = 0.1", "[actuators.right_j1]\narmature = 1.0\ndamping = 2e6"),), "",
                                       "expected at most 1e6"),
        "plant.friction_scale": ((("clamp_effort = true", "clamp_effort = true\nfriction_scale = -0.5"),), "", "expected a finite number >= 0, got -0.5"),
        "plant.armature_scale": ((("clamp_effort = true", 'clamp_effort = true\narmature_scale = "big"'),), "", "expected a finite number"),
        "plant.clamp": ((("clamp_effort = true", "clamp = true"),), "", "unknown key; expected one of friction, clamp_effort"),
        "plant.clamp_effort": ((("clamp_effort = true", "clamp_effort = 1"),), "", "expected true or false"),
        "plant.friction": ((('integrator = "semi-implicit-euler"', 'integrator = "rk4"'),), "", "needs timing.integrator"),
        "plant.wrench_scale": ((("clamp_effort = true", "clamp_effort = true\nwrench_scale = 2.0"),),
                               '\n[payload]\nframe = "right_hand"\nmass = 4.0\ninertia = [0.01, 0.01, 0.01, 0.0, 0.0, 0.0]\n', "scales the [wrench] the plant applies, but with a [payload] body"),
    }
    for field, (edits, extra, problem) in cases.items():
        path = variant(repo, tmp_path, edits=edits, extra=extra)
        with pytest.raises(ScenarioError, match=re.escape(f"field `{field}`: {problem}")):
            Scenario.load(path)
    blasting = variant(repo, tmp_path, name="blasting-b", extra="\n[actuators.virtual_joint7]\narmature = 1.0\n")
    with pytest.raises(ScenarioError, match=re.escape("field `actuators.virtual_joint7`: is a virtual joint: it has no actuator")):
        Scenario.load(blasting)


def test_heavy_lift_real_on_mujoco_real_through_the_fmu(repo: Path, release_bin: Path, tmp_path: Path) -> None:
    """The whole heavy-lift-real (13 s) through the FMU on mujoco-real (implicitfast, stops, head,
    Menagerie's actuators) for proposed and mke-damped, by `python -m brace_harness compare`:
    finishes, commands within every effort limit, tracking within 2 mm and 1 deg, torque rate
    within 1000 N m/s; the clamped time and stop time are in each summary and in the table; the
    service (Zenoh lock-step) on the same plant gives the FMU's run. On the
    plain mujoco plant (the built-in plant's scheme; only the friction model differs) the run is
    the built-in one's: mean sum|tau| within 0.1 %, the same clamped joints."""
    out = tmp_path / "cmp"
    stdout, comparison = harness_compare(repo, release_bin, "robots/scenarios/heavy-lift-real.toml", out, "--methods", "proposed,mke-damped", "--runs", "fmu:mujoco-real,fmu:mujoco,zenoh:mujoco-real", "--start-service", "--check-states", "5")
    assert "plant clamped (s)" in stdout and "on stops (s)" in stdout, stdout
    for method in ("proposed", "mke-damped"):
        s = comparison[method]["fmu:mujoco-real"]
        assert set(s) >= set(comparison[method]["builtin"]), f"summary keys missing: {set(comparison[method]['builtin']) - set(s)}"
        what = f"{method}: {json.dumps({k: s[k] for k in ('peak_abs_tau', 'max_position_error_m', 'max_orientation_error_rad', 'max_torque_rate', 'plant_saturation', 'plant_stop_time')})}"
        assert s["steps"] == 13000, what
        assert s["torque_limit_violations"] == [], what
        assert all(p <= e for p, e in zip(s["peak_abs_tau"], EFFORT, strict=True)), what
        assert s["max_position_error_m"] <= 2e-3, what
        assert math.degrees(s["max_orientation_error_rad"]) <= 1.0, what
        assert s["max_torque_rate"] <= 1000.0, what
        assert isinstance(s["plant_saturation"], list) and isinstance(s["plant_stop_time"], list), what
        run = json.loads((out / method / "fmu-mujoco-real" / "run.json").read_text())
        assert run["plant"] == "mujoco-real" and run["plant_actuators"]["clamp_effort"] and run["plant_actuators"]["friction"]
        # The service on the same plant: the FMU's run (to 1e-9: 13,000 closed-loop steps carry
        # the last bits of the two shells' arithmetic).
        served = comparison[method]["zenoh:mujoco-real"]
        assert abs(served["mean_sum_abs_tau"] - s["mean_sum_abs_tau"]) <= 1e-9 * s["mean_sum_abs_tau"], (method, served["mean_sum_abs_tau"], s["mean_sum_abs_tau"])
        assert np.allclose(served["peak_abs_tau"], s["peak_abs_tau"], rtol=1e-9, atol=0.0), (method, served["peak_abs_tau"], s["peak_abs_tau"])
        assert abs(served["max_position_error_m"] - s["max_position_error_m"]) <= 1e-9, method
        twin, ref = comparison[method]["fmu:mujoco"], comparison[method]["builtin"]
        assert abs(twin["mean_sum_abs_tau"] / ref["mean_sum_abs_tau"] - 1.0) < 1e-3, (method, twin["mean_sum_abs_tau"], ref["mean_sum_abs_tau"])
        assert [x["joint"] for x in twin["plant_saturation"]] == [x["joint"] for x in ref["plant_saturation"]], method
        assert twin["torque_limit_violations"] == ref["torque_limit_violations"] == [], method


def test_without_the_safety_layer_the_plants_clamp_as_the_built_in_plant(repo: Path, release_bin: Path, tmp_path: Path) -> None:
    """heavy-lift-real with [safety] off: `proposed` then asks right_j4 and right_j6 for more than
    9 N m, which every plant clamps; the clamped joints and times (plant_saturation) and the
    torque-limit verdicts are the built-in plant's (times within 20 ms of its 0.36 s and 0.025 s)."""
    path = variant(repo, tmp_path, edits=(("saturate_effort = true", "saturate_effort = false"), ("null_space_saturation = true", "null_space_saturation = false")))
    out = tmp_path / "cmp"
    stdout, comparison = harness_compare(repo, release_bin, str(path), out, "--methods", "proposed", "--runs", "fmu:mujoco,fmu:exudyn", "--check-states", "3")
    runs = comparison["proposed"]
    ref = runs["builtin"]["plant_saturation"]
    assert [x["joint"] for x in ref] == ["right_j4", "right_j6"], ref
    for label in ("fmu:mujoco", "fmu:exudyn"):
        s = runs[label]
        assert [x["joint"] for x in s["plant_saturation"]] == [x["joint"] for x in ref], (label, s["plant_saturation"])
        for got, want in zip(s["plant_saturation"], ref, strict=True):
            assert abs(got["seconds"] - want["seconds"]) <= 0.02, (label, got, want)
        assert [x["joint"] for x in s["torque_limit_violations"]] == [x["joint"] for x in runs["builtin"]["torque_limit_violations"]], label
        assert f"right_j4 {s['plant_saturation'][0]['seconds']:.3f}" in stdout


def test_heavy_lift_overload_on_mujoco_real_degrades_within_the_limits(repo: Path, release_bin: Path, tmp_path: Path) -> None:
    """The paper's 60 N on mujoco-real through the FMU: every command within the force ranges and
    1000 N m/s, no joint on a stop, the plant never clamps; `proposed-descent` carries the load
    across the wrist's overload with the task kept within 2 mm and 1 degree (TSID: 21.5 mm /
    3.1 degrees) and is within them over the last 1.5 s; `mke-damped`, clamped, drifts as a clamped
    computed-torque controller (under 40 mm / 15 degrees), and says so (`task_degraded_s`)."""
    out = tmp_path / "cmp"
    _, comparison = harness_compare(repo, release_bin, "robots/scenarios/heavy-lift-overload.toml", out, "--methods", "proposed-descent,mke-damped", "--runs", "fmu:mujoco-real", "--check-states", "3")
    for method in ("proposed-descent", "mke-damped"):
        s = comparison[method]["fmu:mujoco-real"]
        what = f"{method}: {json.dumps({k: s[k] for k in ('peak_abs_tau', 'max_position_error_m', 'max_orientation_error_rad', 'max_torque_rate', 'plant_stop_time', 'safety_active_s', 'task_degraded_s')})}"
        assert s["steps"] == 13000 and s["torque_limit_violations"] == [] and s["plant_saturation"] == [], what
        assert all(p <= e for p, e in zip(s["peak_abs_tau"], EFFORT, strict=True)), what
        assert s["max_torque_rate"] <= 1000.0 and s["plant_stop_time"] == [] and s["joint_limit_violations"] == [], what
        assert s["safety_active_s"] > 1.0, what
        if method == "proposed-descent":
            assert s["max_position_error_m"] <= 2e-3 and math.degrees(s["max_orientation_error_rad"]) <= 1.0, what
            with (out / method / "fmu-mujoco-real" / "timeseries.csv").open() as f:
                rows = [r for r in csv.DictReader(f) if float(r["t"]) >= 13.0 - 1.5]
            assert rows and max(float(r["position_error"]) for r in rows) <= 2e-3, what
            assert max(math.degrees(float(r["orientation_error"])) for r in rows) <= 1.0, what
        else:
            assert s["max_position_error_m"] <= 0.04 and math.degrees(s["max_orientation_error_rad"]) <= 15.0 and s["task_degraded_s"] > 0.5, what


@pytest.mark.parametrize("plant_error", [
    "armature_scale = 0.8\nfriction_scale = 2.0\ndamping_scale = 3.0",
    "armature_scale = 1.25\nfriction_scale = 0.5",
    "wrench_scale = 1.1",
], ids=["armature-0.8-friction-2-damping-3", "armature-1.25-friction-0.5", "payload-10pc-heavier"])
def test_heavy_lift_real_on_mujoco_real_differing_from_the_model(repo: Path, release_bin: Path, tmp_path: Path, plant_error: str) -> None:
    """heavy-lift-real through the FMU on mujoco-real whose actuators or load differ from what the
    controller is told (the `[plant]` scales, in combination): within the force ranges at every
    step, the plant never clamps, no stop, within 5 mm and 2 degrees and 1000 N m/s;
    proposed-descent at or below 0.9 x mke-damped on the same plant."""
    path = variant(repo, tmp_path, edits=(("[plant]\n", f"[plant]\n{plant_error}\n"),))
    out = tmp_path / "cmp"
    _, comparison = harness_compare(repo, release_bin, str(path), out, "--methods", "proposed-descent,mke-damped", "--runs", "fmu:mujoco-real", "--check-states", "3")
    runs = {m: comparison[m]["fmu:mujoco-real"] for m in ("proposed-descent", "mke-damped")}
    for method, s in runs.items():
        what = f"{method}: {json.dumps({k: s[k] for k in ('peak_abs_tau', 'max_position_error_m', 'max_orientation_error_rad', 'max_torque_rate', 'plant_saturation', 'plant_stop_time')})}"
        assert s["steps"] == 13000 and s["torque_limit_violations"] == [] and s["plant_saturation"] == [] and s["plant_stop_time"] == [], what
        assert all(p <= e for p, e in zip(s["peak_abs_tau"], EFFORT, strict=True)), what
        assert s["max_position_error_m"] <= 5e-3 and math.degrees(s["max_orientation_error_rad"]) <= 2.0, what
        assert s["max_torque_rate"] <= 1000.0 and s["joint_limit_violations"] == [], what
    ratio = runs["proposed-descent"]["mean_sum_abs_tau"] / runs["mke-damped"]["mean_sum_abs_tau"]
    assert ratio <= 0.9, ratio
