"""One name per quantity across the interfaces (docs/interface.md): the harness reads the FMU's
output names from its modelDescription.xml, and its recorder's header is exactly `brace
simulate`'s timeseries.csv header, `t`, `q.<joint>`, `qd.<joint>`, then every output of the FMU
in modelDescription order; for a scenario with virtual joints (blasting-b) and one without
(heavy-lift). The service's command description gives the same output names."""

from __future__ import annotations

import csv
import subprocess
from pathlib import Path
from typing import Any

import fmpy
import numpy as np
import pytest

from brace_harness.coupling import run_coupled, write_run
from brace_harness.plants.factory import make_plant
from brace_harness.results import Recorder, read_timeseries
from brace_harness.robot import PhysicalRobot
from brace_harness.scenario import Scenario
from brace_harness.shells.fmu import FmuShell
from test_couplings import shortened

SCENARIOS = {"blasting-b": 3, "heavy-lift": 0}  # name: virtual joints
METHOD = "proposed"
# Past the first waypoint (1 s in both): a run must reach the moving part of its task.
SECONDS = 1.1


@pytest.fixture(scope="module")
def packed(repo: Path, release_bin: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, Any]]:
    """Per scenario: the shortened file, its FMU, and `brace simulate`'s CSV header."""
    tmp = tmp_path_factory.mktemp("names")
    out: dict[str, dict[str, Any]] = {}
    for name in SCENARIOS:
        path = shortened(repo, tmp, name, SECONDS)
        fmu = tmp / f"{name}.fmu"
        subprocess.run([str(release_bin / "brace"), "fmu", str(path), "--output", str(fmu)], check=True, capture_output=True, timeout=300)
        run = tmp / f"{name}-sim"
        subprocess.run([str(release_bin / "brace"), "simulate", str(path), "--method", METHOD, "--out", str(run), "--no-plots"],
                       check=True, capture_output=True, timeout=300)
        with (run / "timeseries.csv").open() as f:
            header = next(csv.reader(f))
        out[name] = {"path": path, "fmu": fmu, "header": header, "series": read_timeseries(run / "timeseries.csv")}
    return out


def fmu_variables(fmu: Path) -> list[Any]:
    return list(fmpy.read_model_description(str(fmu), validate=False).modelVariables)


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_csv_header_is_the_fmus_variables(packed: dict[str, dict[str, Any]], name: str) -> None:
    case = packed[name]
    variables = fmu_variables(case["fmu"])
    inputs = [v.name for v in variables if v.causality == "input"]
    outputs = [v.name for v in variables if v.causality == "output"]
    header = case["header"]
    assert set(outputs) <= set(header), f"outputs missing from timeseries.csv: {sorted(set(outputs) - set(header))}"
    # The recorded state is the measured one (q, qd); the wrench and reference inputs are the
    # scenario's in a simulated run, so they are not columns.
    state = [n for n in inputs if n.startswith(("q.", "qd."))]
    assert header == ["t", *state, *outputs]
    assert sum(h.startswith("q_virtual.") for h in header) == SCENARIOS[name]
    assert "status" in header and any(h.startswith("saturated.") for h in header)


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_recorder_header_is_brace_simulates(packed: dict[str, dict[str, Any]], name: str) -> None:
    case = packed[name]
    scenario = Scenario.load(case["path"])
    robot = PhysicalRobot.from_urdf(scenario.robot, scenario.base, scenario.task_frame)
    assert len(robot.virtual_joints) == SCENARIOS[name]
    with FmuShell(case["fmu"], robot, METHOD, scenario.timing.control_rate, scenario.timing.duration) as shell:
        outputs = [v.name for v in fmu_variables(case["fmu"]) if v.causality == "output"]
        assert shell.outputs.names == outputs, "the shell reads every output, in modelDescription order"
        recorder = Recorder(robot, METHOD, scenario.timing.control_rate, 1, 10, shell.outputs)
        assert recorder.header() == case["header"]


def test_coupled_run_writes_brace_simulates_columns(packed: dict[str, dict[str, Any]], release_bin: Path, tmp_path: Path) -> None:
    """blasting-b through the FMU on MuJoCo (the built-in plant's scheme): the written CSV has the
    same columns and rows as `brace simulate`'s, the Boolean and status columns included."""
    case = packed["blasting-b"]
    scenario = Scenario.load(case["path"])
    plant, _ = make_plant("mujoco", scenario, release_bin / "brace", tmp_path, states=3)
    with FmuShell(case["fmu"], plant.robot, METHOD, scenario.timing.control_rate, scenario.timing.duration) as shell:
        result = run_coupled(scenario, plant, shell, METHOD)
    write_run(tmp_path / "run", scenario, result, plots=False)
    ours, ref = read_timeseries(tmp_path / "run" / "timeseries.csv"), case["series"]
    assert list(ours) == list(ref)
    assert np.array_equal(ours["t"], ref["t"])
    for column in ("status", *(c for c in ref if c.startswith(("saturated.", "rate_limited.")))):
        assert np.array_equal(ours[column], ref[column]), column
    assert set(np.unique(ours["status"])) <= {1.0, 2.0, 3.0}
    for column in ("sum_abs_tau", "position_error", "singularity_damping"):
        assert np.max(np.abs(ours[column] - ref[column])) <= 1e-9 * max(1.0, float(np.max(np.abs(ref[column])))), column


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_service_command_names_are_the_fmus_outputs(packed: dict[str, dict[str, Any]], release_bin: Path, tmp_path: Path, name: str) -> None:
    """The harness's output names for the service (its config's command description) are the
    FMU's outputs in modelDescription order."""
    from brace_harness.shells.zenoh_service import ZenohShell

    if not (release_bin / "brace-service").exists():
        pytest.fail(f"{release_bin / 'brace-service'} is missing: build with `cargo build --release --workspace` first")
    case = packed[name]
    scenario = Scenario.load(case["path"])
    robot = PhysicalRobot.from_urdf(scenario.robot, scenario.base, scenario.task_frame)
    outputs = [v.name for v in fmu_variables(case["fmu"]) if v.causality == "output"]
    with ZenohShell.open(scenario, robot, METHOD, None, True, release_bin, "lockstep", 20.0, tmp_path) as shell:
        assert shell.outputs.names == outputs
