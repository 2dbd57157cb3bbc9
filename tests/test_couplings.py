"""The controller through its shells on the MuJoCo and exudyn plants against the built-in
simulation (`brace simulate`, the Rust plant): for blasting-b and heavy-lift with `proposed` and
`mke-damped`, FMU x MuJoCo, FMU x exudyn and Zenoh lock-step x MuJoCo give a mean sum|tau| within
2 % of the built-in run, the same joint- and torque-limit verdicts (which joints), and tracking
within 1 mm / 0.5 deg of it. The start configuration comes from the shell. Runs are the first
RUN_SECONDS of each scenario (CI's budget); the main job (scripts/main.sh) runs blasting-b whole.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from brace_harness.coupling import RunResult, run_coupled
from brace_harness.plants.factory import make_plant
from brace_harness.results import read_timeseries
from brace_harness.scenario import Scenario

RUN_SECONDS = {"blasting-b": 10.0, "heavy-lift": 13.0}
METHODS = ["proposed", "mke-damped"]


def shortened(repo: Path, tmp: Path, name: str, seconds: float) -> Path:
    """The scenario with `timing.duration = seconds` and its robot path made absolute."""
    path = repo / "robots" / "scenarios" / f"{name}.toml"
    text = path.read_text()
    robot = re.search(r'^robot = "(.*)"$', text, re.M)
    assert robot is not None
    text = text.replace(robot.group(0), f'robot = "{(path.parent / robot.group(1)).resolve()}"')
    text, count = re.subn(r"^duration = [0-9.]+$", f"duration = {seconds}", text, flags=re.M)
    assert count == 1
    out = tmp / f"{name}.toml"
    out.write_text(text)
    return out


def builtin(release_bin: Path, scenario: Path, method: str, out: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    subprocess.run([str(release_bin / "brace"), "simulate", str(scenario), "--method", method, "--out", str(out), "--no-plots"],
                   check=True, capture_output=True, timeout=300)
    return json.loads((out / "summary.json").read_text()), read_timeseries(out / "timeseries.csv")


def verdicts(summary: dict[str, Any]) -> tuple[list[str], list[str]]:
    return [v["joint"] for v in summary["joint_limit_violations"]], [v["joint"] for v in summary["torque_limit_violations"]]


def assert_matches_builtin(result: RunResult, ref: dict[str, Any], ref_series: dict[str, np.ndarray], what: str) -> None:
    s = result.summary
    assert set(s) >= set(ref), f"{what}: summary keys missing: {set(ref) - set(s)}"
    assert s["steps"] == ref["steps"]
    ratio = s["mean_sum_abs_tau"] / ref["mean_sum_abs_tau"]
    assert abs(ratio - 1.0) < 0.02, f"{what}: mean sum|tau| {s['mean_sum_abs_tau']:.4f} vs built-in {ref['mean_sum_abs_tau']:.4f}"
    assert verdicts(s) == verdicts(ref), f"{what}: verdicts {verdicts(s)} vs built-in {verdicts(ref)}"
    assert abs(s["max_position_error_m"] - ref["max_position_error_m"]) < 1e-3, what
    assert abs(math.degrees(s["max_orientation_error_rad"] - ref["max_orientation_error_rad"])) < 0.5, what
    header = result.recorder.header()
    rows = np.array(result.recorder.rows)
    assert header == list(ref_series), f"{what}: timeseries columns differ from brace simulate's"
    assert rows.shape == (len(ref_series["t"]), len(header))
    pos = rows[:, header.index("position_error")]
    ori = rows[:, header.index("orientation_error")]
    assert np.max(np.abs(pos - ref_series["position_error"])) < 1e-3, what
    assert np.degrees(np.max(np.abs(ori - ref_series["orientation_error"]))) < 0.5, what


@pytest.fixture(scope="module")
def cases(repo: Path, release_bin: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """Per scenario: the shortened file, its FMU (packed by `brace fmu`), the built-in runs."""
    tmp = tmp_path_factory.mktemp("couplings")
    out: dict[str, Any] = {}
    for name, seconds in RUN_SECONDS.items():
        path = shortened(repo, tmp, name, seconds)
        fmu, fmu3 = tmp / f"{name}.fmu", tmp / f"{name}-fmi3.fmu"
        subprocess.run([str(release_bin / "brace"), "fmu", str(path), "--output", str(fmu)], check=True, capture_output=True, timeout=300)
        subprocess.run([str(release_bin / "brace"), "fmu", str(path), "--output", str(fmu3), "--fmi-version", "3"], check=True, capture_output=True, timeout=300)
        refs = {m: builtin(release_bin, path, m, tmp / f"{name}-{m}") for m in METHODS}
        out[name] = {"path": path, "fmu": fmu, "fmu3": fmu3, "refs": refs}
    return out


@pytest.mark.parametrize("plant_kind", ["mujoco", "exudyn"])
@pytest.mark.parametrize("name", list(RUN_SECONDS))
def test_fmu_on_plant_matches_builtin(cases: dict[str, Any], release_bin: Path, tmp_path: Path, name: str, plant_kind: str) -> None:
    from brace_harness.shells.fmu import FmuShell

    case = cases[name]
    scenario = Scenario.load(case["path"])
    plant, _ = make_plant(plant_kind, scenario, release_bin / "brace", tmp_path, states=5)
    for method in METHODS:
        with FmuShell(case["fmu"], plant.robot, method, scenario.timing.control_rate, scenario.timing.duration) as shell:
            q0, _ = shell.start()
            result = run_coupled(scenario, plant, shell, method)
        ref, series = case["refs"][method]
        first = series["t"] == 0.0
        start = np.array([series[f"q.{j}"][first][0] for j in plant.joint_names])
        assert np.allclose(q0, start, atol=1e-12), "the FMU's start values are the built-in run's start"
        assert_matches_builtin(result, ref, series, f"{name} {method} fmu x {plant_kind}")
        if plant_kind == "mujoco":  # MuJoCo's Euler is the built-in plant's scheme: the same run
            assert abs(result.summary["mean_sum_abs_tau"] - ref["mean_sum_abs_tau"]) < 1e-9 * ref["mean_sum_abs_tau"]


@pytest.mark.parametrize("name", list(RUN_SECONDS))
def test_fmi3_fmu_on_mujoco_gives_the_fmi2_fmus_run(cases: dict[str, Any], release_bin: Path, tmp_path: Path, name: str) -> None:
    """The FMI 3.0 FMU (arrays through FMU3Slave) closed on MuJoCo: the built-in run's figures, and
    every recorded value of the FMI 2.0 FMU's run, bit for bit."""
    from brace_harness.shells.fmu import FmuShell
    from brace_harness.shells.fmu3 import Fmu3Shell

    case = cases[name]
    scenario = Scenario.load(case["path"])
    plant, _ = make_plant("mujoco", scenario, release_bin / "brace", tmp_path, states=5)
    for method in METHODS:
        results = []
        for shell_type, fmu in ((FmuShell, case["fmu"]), (Fmu3Shell, case["fmu3"])):
            with shell_type(fmu, plant.robot, method, scenario.timing.control_rate, scenario.timing.duration) as shell:
                results.append(run_coupled(scenario, plant, shell, method))
        two, three = results
        ref, series = case["refs"][method]
        assert_matches_builtin(three, ref, series, f"{name} {method} fmu3 x mujoco")
        timeless = [{k: v for k, v in r.summary.items() if k != "wall_time_s"} for r in (two, three)]
        assert timeless[0] == timeless[1], f"{name} {method}"
        assert two.recorder.layout.names == three.recorder.layout.names, f"{name} {method}: the output columns differ"
        for what in ("q", "qd", "out"):
            assert np.array_equal(getattr(two.recorder, what), getattr(three.recorder, what)), f"{name} {method}: recorded {what} differs"


@pytest.mark.parametrize("plant_kind", ["mujoco", "exudyn"])
def test_payload_body_through_the_fmu_matches_builtin(repo: Path, release_bin: Path, tmp_path: Path, plant_kind: str) -> None:
    """heavy-lift-payload: the plant carries the 6.1 kg body (weight and inertia, no wrench) as the
    built-in plant does; the controller keeps F_R. Same figures within the same bounds."""
    from brace_harness.shells.fmu import FmuShell

    path = shortened(repo, tmp_path, "heavy-lift-payload", 13.0)
    scenario = Scenario.load(path)
    assert scenario.payload is not None and scenario.payload.mass == 6.1
    fmu = tmp_path / "p.fmu"
    subprocess.run([str(release_bin / "brace"), "fmu", str(path), "--output", str(fmu)], check=True, capture_output=True, timeout=300)
    ref, series = builtin(release_bin, path, "proposed", tmp_path / "ref")
    plant, _ = make_plant(plant_kind, scenario, release_bin / "brace", tmp_path, states=5)
    assert plant.payload is not None and not plant.apply_wrench
    with FmuShell(fmu, plant.robot, "proposed", scenario.timing.control_rate, scenario.timing.duration) as shell:
        result = run_coupled(scenario, plant, shell, "proposed")
    assert_matches_builtin(result, ref, series, f"heavy-lift-payload proposed fmu x {plant_kind}")
    if plant_kind == "mujoco":  # same scheme as the built-in plant: the same run
        assert abs(result.summary["mean_sum_abs_tau"] - ref["mean_sum_abs_tau"]) < 1e-9 * ref["mean_sum_abs_tau"]


@pytest.mark.parametrize("coupling", ["fmu", "zenoh"])
def test_virtual_joint_columns_are_the_shells_and_equal_builtin(repo: Path, release_bin: Path, tmp_path: Path, coupling: str) -> None:
    """blasting-b (three virtual joints), `proposed`, 1.5 s on MuJoCo (the built-in plant's scheme):
    the harness's `q_virtual.<joint>` and `qd_virtual.<joint>` columns (the shell's outputs, in the
    written timeseries.csv) equal `brace simulate`'s to 1e-12, and `qd_virtual` is the
    controller's own velocity, not the backward difference of `q_virtual`."""
    from brace_harness.coupling import write_run
    from brace_harness.shells.fmu import FmuShell
    from brace_harness.shells.zenoh_service import ZenohShell

    path = shortened(repo, tmp_path, "blasting-b", 1.5)
    scenario = Scenario.load(path)
    ref, series = builtin(release_bin, path, "proposed", tmp_path / "ref")
    plant, _ = make_plant("mujoco", scenario, release_bin / "brace", tmp_path, states=3)
    virtual = plant.robot.virtual_joints
    assert len(virtual) == 3
    if coupling == "fmu":
        fmu = tmp_path / "b.fmu"
        subprocess.run([str(release_bin / "brace"), "fmu", str(path), "--output", str(fmu)], check=True, capture_output=True, timeout=300)
        shell = FmuShell(fmu, plant.robot, "proposed", scenario.timing.control_rate, scenario.timing.duration)
    else:
        shell = ZenohShell.open(scenario, plant.robot, "proposed", None, True, release_bin, "lockstep", 20.0, tmp_path)
    with shell:
        result = run_coupled(scenario, plant, shell, "proposed")
    out = tmp_path / "run"
    out.mkdir()
    write_run(out, scenario, result, plots=False)
    ours = read_timeseries(out / "timeseries.csv")
    assert list(ours) == list(series)
    assert np.array_equal(ours["t"], series["t"])
    rows = result.recorder.rows
    dt = 1.0 / scenario.timing.control_rate
    for j in virtual:
        for column in (f"q_virtual.{j}", f"qd_virtual.{j}"):
            worst = float(np.max(np.abs(ours[column] - series[column])))
            assert worst <= 1e-12, f"{coupling}: {column} differs from brace simulate's by {worst:.3e}"
        i = result.recorder.header().index(f"qd_virtual.{j}")
        assert np.array_equal(rows[:, i], ours[f"qd_virtual.{j}"])
    # Every control step (the CSV is decimated): the shell's velocity against the difference.
    layout = result.recorder.layout
    qv, qdv = result.recorder.column(layout.q_virtual), result.recorder.column(layout.qd_virtual)
    assert np.max(np.abs(qdv)) > 1e-3, "the virtual joints move"
    backward = (qv[1:] - qv[:-1]) / dt
    assert np.max(np.abs(qdv[1:] - backward)) > 1e-6, "qd_virtual is not the backward difference of q_virtual"
