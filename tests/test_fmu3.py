"""The FMI 3.0 FMU (`brace fmu --fmi-version 3`) through fmpy's FMU3Slave, beside the FMI 2.0 FMU
of the same scenario: the same torques for the same states, arrays for q, qd and tau, and the same
refusals of bad calls (fmi3Error, a log line naming the call and the variable, the importer lives
on)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import (
    FMU3Slave,
    fmi3Boolean,
    fmi3InstanceEnvironment,
    fmi3IntermediateUpdateCallback,
    fmi3LogMessageCallback,
    fmi3ValueReference,
)
from fmpy.util import read_csv
from fmpy.validation import validate_fmu

from conftest import SCENARIOS, Packed, pack
from test_fmu import columns, initialised, replay

# Every shipped scenario: the three of the 2.0 tests and the real-arm ones.
ALL_SCENARIOS = [*SCENARIOS, "heavy-lift-payload", "heavy-lift-real", "heavy-lift-overload"]


@pytest.fixture(scope="session")
def packed3(release_bin: Path, repo: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Packed]:
    """`brace fmu --fmi-version 3` of every shipped scenario (method proposed), unzipped once."""
    return {name: pack(release_bin, repo, tmp_path_factory.mktemp(f"{name}-fmi3"), name, "--fmi-version", "3") for name in ALL_SCENARIOS}


class Log:
    """fmi3 log messages (plain text, no printf format)."""

    def __init__(self) -> None:
        self.messages: list[tuple[int, str, str]] = []

    def __call__(self, env, status, category, message) -> None:  # noqa: ANN001 - ctypes callback
        self.messages.append((int(status), category.decode(), message.decode()))

    def last(self) -> str:
        return self.messages[-1][2] if self.messages else ""


def slave3(p: Packed, name: str = "brace3", log: Log | None = None) -> FMU3Slave:
    s = FMU3Slave(guid=p.model.guid, unzipDirectory=str(p.unzipped), modelIdentifier=p.identifier, instanceName=name)
    if log is None:
        s.instantiate()
    else:
        s.instantiate(loggingOn=True, logMessage=log)
    return s


def initialised3(p: Packed, log: Log | None = None) -> FMU3Slave:
    s = slave3(p, log=log)
    s.enterInitializationMode(startTime=0.0)
    s.exitInitializationMode()
    return s


def replay3(p: Packed, s: FMU3Slave, inputs: np.ndarray, rows: range) -> np.ndarray:
    """Per row: setFloat64 q and qd (two arrays), getFloat64 tau (one array), doStep."""
    vr = p.vr
    q_names = [n for n in columns(inputs) if n.startswith("q.")]
    qd_names = [n for n in columns(inputs) if n.startswith("qd.")]
    n = p.size("q")
    assert len(q_names) == len(qd_names) == n == p.size("tau")
    h = float(p.model.defaultExperiment.stepSize)
    result = []
    for k in rows:
        row = inputs[k]
        s.setFloat64([vr["q"], vr["qd"]], [float(row[c]) for c in q_names + qd_names])
        result.append(s.getFloat64([vr["tau"]], n))
        s.doStep(currentCommunicationPoint=float(row["time"]), communicationStepSize=h)
    return np.array(result)


@pytest.mark.parametrize("name", ALL_SCENARIOS)
def test_validate_fmu_finds_no_problem_in_the_fmi3_fmu(packed3: dict[str, Packed], name: str) -> None:
    p = packed3[name]
    assert validate_fmu(str(p.fmu)) == []
    assert p.model.fmiVersion == "3.0"
    with __import__("zipfile").ZipFile(p.fmu) as z:
        assert f"binaries/x86_64-linux/{p.identifier}.so" in z.namelist()


def test_the_fmi3_variables_are_arrays_named_by_joint(packed3: dict[str, Packed]) -> None:
    p = packed3["blasting-b"]
    by_name = {v.name: v for v in p.model.modelVariables}
    assert by_name["time"].causality == "independent" and by_name["time"].valueReference == 0
    joints = by_name["q"].description.split("[")[1].rstrip("]").split(", ")
    assert len(joints) == p.size("q") == p.size("qd") == p.size("tau") == p.size("tau_R")
    assert p.size("q_virtual") >= 1 and p.size("kp") == 6 and p.size("torque_weight") == len(joints) + p.size("q_virtual")
    assert by_name["method"].type == "Enumeration" and by_name["method"].declaredType.name == "Method"
    assert by_name["saturated"].type == "Boolean" and p.size("saturated") == len(joints)
    assert by_name["kp"].variability == "tunable"
    assert p.size("reference.position") == 3 and p.size("reference.orientation") == 4
    # Every output is in ModelStructure, each an Output and an InitialUnknown.
    outputs = {v.valueReference for v in p.model.modelVariables if v.causality == "output"}
    assert {u.variable.valueReference for u in p.model.outputs} == outputs
    assert {u.variable.valueReference for u in p.model.initialUnknowns} == outputs


@pytest.mark.parametrize("name", SCENARIOS)
def test_fmu3slave_gives_the_fmi2_fmus_torques(packed: dict[str, Packed], packed3: dict[str, Packed], name: str) -> None:
    """brace simulate's recorded states (the cross-check inputs) into both FMUs: the same torques."""
    p2, p3 = packed[name], packed3[name]
    inputs = read_csv(str(p2.cross_check("_in.csv")))
    rows = range(min(len(inputs), 600))
    s2, s3 = initialised(p2), initialised3(p3)
    tau2 = replay(p2, s2, inputs, rows)
    tau3 = replay3(p3, s3, inputs, rows)
    assert np.max(np.abs(tau2 - tau3)) <= 1e-12
    np.testing.assert_array_equal(tau2, tau3)
    for s in (s2, s3):
        s.terminate()
        s.freeInstance()


def test_simulate_fmu_runs_the_fmi3_fmu(packed: dict[str, Packed], packed3: dict[str, Packed]) -> None:
    """fmpy's own driver: with no inputs it holds q and qd at their start values; the torques are
    the 2.0 FMU's under the same driver."""
    results = []
    for p in (packed["heavy-lift"], packed3["heavy-lift"]):
        step = float(p.model.defaultExperiment.stepSize)
        results.append(fmpy.simulate_fmu(str(p.unzipped.resolve()), start_time=0.0, stop_time=0.05, step_size=step, output_interval=step,
                                         output=["h", "sum_abs_tau"], model_description=p.model, fmi_type="CoSimulation"))
    r2, r3 = results
    assert len(r3) == len(r2) > 40
    np.testing.assert_array_equal(r2["h"], r3["h"])
    np.testing.assert_array_equal(r2["sum_abs_tau"], r3["sum_abs_tau"])
    assert np.all(np.isfinite(r3["sum_abs_tau"])) and r3["sum_abs_tau"][0] > 1.0


def refused(call, log: Log, *named: str) -> None:  # noqa: ANN001 - any fmpy call
    with pytest.raises(FMICallException) as e:
        call()
    assert e.value.status == 3
    for what in named:
        assert what in log.last(), (what, log.last())


def test_bad_calls_return_fmi3error_and_fmpy_lives_on(packed3: dict[str, Packed]) -> None:
    p = packed3["heavy-lift"]
    vr = p.vr
    n = p.size("q")
    log = Log()
    s = slave3(p, log=log)
    # Out of order: step before initialization; an output set; time set.
    refused(lambda: s.doStep(0.0, 1e-3), log, "fmi3DoStep", "state instantiated")
    s.enterInitializationMode(startTime=0.0)
    s.exitInitializationMode()
    refused(lambda: s.setFloat64([vr["tau"]], [0.0] * n), log, "fmi3SetFloat64", "output")
    refused(lambda: s.setFloat64([0], [1.0]), log, "fmi3SetFloat64", "time")
    # NaN and implausible array elements: named by element.
    q = s.getFloat64([vr["q"]], n)
    bad = list(q)
    bad[3] = math.nan
    refused(lambda: s.setFloat64([vr["q"]], bad), log, "fmi3SetFloat64", "q.right_j3")
    refused(lambda: s.setFloat64([vr["qd"]], [0.0] * (n - 1) + [3.16e154]), log, "qd.right_j6", "plausible range")
    # Wrong array lengths, unknown value references, wrong types.
    refused(lambda: s.setFloat64([vr["q"]], list(q)[:-1]), log, "fmi3SetFloat64", f"nValues = {n - 1}", f"have {n} values")
    refused(lambda: s.getFloat64([vr["tau"], vr["h"]], n), log, "fmi3GetFloat64", f"have {n + 1} values")
    refused(lambda: s.getFloat64([99999], 1), log, "99999")
    refused(lambda: s.getFloat64([vr["method"]], 1), log, "'method'", "Float64")
    refused(lambda: s.getInt32([vr["method"]], 1), log, "fmi3GetInt32", "no Int32 variable")
    refused(lambda: s.setInt64([vr["method"]], [7]), log, "method")
    # A fixed parameter after initialization; event mode; a corrupt serialized state.
    refused(lambda: s.setFloat64([vr["virtual_inertia"]], [1e-3]), log, "fixed parameter")
    refused(lambda: s.enterEventMode(), log, "fmi3EnterEventMode", "no event mode")
    refused(lambda: s.deserializeFMUState(b"BRACEFMU\x01\x00\x00\x00{not json"), log, "fmi3DeserializeFMUState", "corrupt")
    # The instance was left as it was: it answers exactly like a fresh one.
    fresh = initialised3(p)
    for x in (s, fresh):
        x.setFloat64([vr["q"], vr["qd"]], list(q) + [0.0] * n)
    np.testing.assert_array_equal(s.getFloat64([vr["tau"]], n), fresh.getFloat64([vr["tau"]], n))
    for x in (s, fresh):
        x.terminate()
        x.freeInstance()


def test_instantiation_refuses_event_mode_bad_paths_and_tokens(packed3: dict[str, Packed], tmp_path: Path) -> None:
    p = packed3["heavy-lift"]
    resources = str(p.unzipped / "resources") + "/"

    def attempt(token: str, path: str, event_mode: bool = False) -> tuple[int, str]:
        """fmi3InstantiateCoSimulation called directly (fmpy's instantiate builds the path itself)."""
        log = Log()
        s = FMU3Slave(guid=token, unzipDirectory=str(p.unzipped), modelIdentifier=p.identifier, instanceName="bad")
        callback = fmi3LogMessageCallback(log)
        component = s.fmi3InstantiateCoSimulation(
            b"bad", token.encode(), path.encode(), fmi3Boolean(False), fmi3Boolean(True), fmi3Boolean(event_mode),
            fmi3Boolean(False), (fmi3ValueReference * 0)(), 0, fmi3InstanceEnvironment(), callback, fmi3IntermediateUpdateCallback(),
        )
        if component:
            s.component = component
            s.freeInstance()
            return 1, log.last()
        return 0, log.last()

    assert attempt(p.model.guid, resources, event_mode=True)[0] == 0
    assert "eventModeUsed" in attempt(p.model.guid, resources, event_mode=True)[1]
    assert "does not match" in attempt("{00000000-0000-0000-0000-000000000000}", resources)[1]
    assert "URI" in attempt(p.model.guid, (p.unzipped / "resources").as_uri())[1]
    assert "cannot read the resources" in attempt(p.model.guid, str(tmp_path) + "/")[1]
    assert "not an absolute path" in attempt(p.model.guid, "resources/")[1]
    assert attempt(p.model.guid, resources)[0] == 1


def test_two_interleaved_fmi3_instances_stay_independent(packed3: dict[str, Packed], packed: dict[str, Packed]) -> None:
    p = packed3["blasting-b"]
    inputs = read_csv(str(packed["blasting-b"].cross_check("_in.csv")))
    alone = initialised3(p)
    want = replay3(p, alone, inputs, range(0, 60))
    a, b = initialised3(p), initialised3(p)
    got_a, got_b = [], []
    for k in range(60):
        got_a.append(replay3(p, a, inputs, range(k, k + 1))[0])
        got_b.append(replay3(p, b, inputs, range(k, k + 1))[0])
    np.testing.assert_array_equal(np.array(got_a), want)
    np.testing.assert_array_equal(np.array(got_b), want)
    for s in (alone, a, b):
        s.terminate()
        s.freeInstance()


def test_state_serialisation_round_trips_through_fmu3slave(packed3: dict[str, Packed], packed: dict[str, Packed]) -> None:
    p = packed3["blasting-b"]
    inputs = read_csv(str(packed["blasting-b"].cross_check("_in.csv")))
    s = initialised3(p)
    replay3(p, s, inputs, range(0, 40))
    state = s.getFMUState()
    blob = s.serializeFMUState(state)
    after = replay3(p, s, inputs, range(40, 70))
    s.setFMUState(s.deserializeFMUState(blob))
    np.testing.assert_array_equal(replay3(p, s, inputs, range(40, 70)), after)
    s.reset()
    s.enterInitializationMode(startTime=0.0)
    s.exitInitializationMode()
    fresh = initialised3(p)
    np.testing.assert_array_equal(replay3(p, s, inputs, range(0, 20)), replay3(p, fresh, inputs, range(0, 20)))
    for x in (s, fresh):
        x.terminate()
        x.freeInstance()


def test_logging_categories_of_the_fmi3_face(packed3: dict[str, Packed]) -> None:
    p = packed3["heavy-lift"]
    log = Log()
    s = slave3(p, log=log)
    s.setDebugLogging(True, ["logCalls"])
    s.enterInitializationMode(startTime=0.0)
    assert log.messages[-1] == (0, "logCalls", "fmi3EnterInitializationMode (state instantiated)"), log.messages[-1]
    refused(lambda: s.setDebugLogging(True, ["nonsense"]), log, "fmi3SetDebugLogging", "unknown category 'nonsense'", "logAll")
    s.freeInstance()


def harness_run(repo: Path, release_bin: Path, out: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "brace_harness", "run", "robots/scenarios/blasting-b.toml", "--plant", "mujoco", "--method", "proposed",
         "--duration", "0.5", "--out", str(out), "--brace-bin", str(release_bin), "--no-plots", *args],
        cwd=repo, capture_output=True, text=True, timeout=300, stdin=subprocess.DEVNULL,
    )


def test_harness_run_via_fmu3_gives_the_run_via_fmu(repo: Path, release_bin: Path, tmp_path: Path) -> None:
    """`python -m brace_harness run ... --via fmu3` against `--via fmu`: the same recorded run,
    byte for byte, and the same summary; a 2.0 FMU handed to --fmu3 is refused by name."""
    for via in ("fmu", "fmu3"):
        done = harness_run(repo, release_bin, tmp_path / via, "--via", via)
        assert done.returncode == 0, done.stderr
    assert (tmp_path / "fmu" / "timeseries.csv").read_bytes() == (tmp_path / "fmu3" / "timeseries.csv").read_bytes()
    summaries = [json.loads((tmp_path / via / "summary.json").read_text()) for via in ("fmu", "fmu3")]
    for s in summaries:
        s.pop("wall_time_s", None)
    assert summaries[0] == summaries[1]
    two = next((tmp_path / "fmu").glob("*.fmu"))
    done = harness_run(repo, release_bin, tmp_path / "wrong", "--via", "fmu3", "--fmu3", str(two))
    assert done.returncode == 1 and "not an FMI 3.0 co-simulation FMU (fmiVersion 2.0)" in done.stderr, done.stderr


def test_each_face_serves_only_the_instances_it_made(packed3: dict[str, Packed], packed: dict[str, Packed]) -> None:
    """The library exports both APIs: an FMI 3.0 instance given to an fmi2 call, or an FMI 2.0
    instance to an fmi3 call, is refused (Error, a message saying which face made it), never
    served, freed or crashed on. Both instances come from one loaded copy of the library (an
    instance of another loaded FMU is no pointer this one returned)."""
    import ctypes

    p3, p2 = packed3["heavy-lift"], packed["heavy-lift"]
    log = Log()
    s3 = initialised3(p3, log=log)
    # The library s3 runs on (the same file: one loaded copy), with function objects of our own.
    lib = ctypes.CDLL(str(p3.unzipped / "binaries" / "x86_64-linux" / f"{p3.identifier}.so"))
    value = (ctypes.c_double * 1)()
    vr = (ctypes.c_uint32 * 1)(0)
    for name in ("fmi2GetReal", "fmi2SetReal"):
        f = getattr(lib, name)
        f.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint32), ctypes.c_size_t, ctypes.POINTER(ctypes.c_double)]
        f.restype = ctypes.c_int
        assert f(s3.component, vr, 1, value) == 3, name
        assert "is a call of the FMI 2.0 API" in log.last() and "fmi3InstantiateCoSimulation" in log.last(), log.last()
    lib.fmi2DoStep.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
    lib.fmi2DoStep.restype = ctypes.c_int
    assert lib.fmi2DoStep(s3.component, 0.0, 1e-3, 1) == 3
    lib.fmi2FreeInstance.argtypes = [ctypes.c_void_p]
    lib.fmi2FreeInstance(s3.component)  # refused: the instance lives on
    assert s3.getFloat64([0], 1) == [0.0]
    # An FMI 2.0 instance of the same loaded library (no logger: nothing to call back).
    class Callbacks(ctypes.Structure):
        _fields_ = [("logger", ctypes.c_void_p), ("allocate", ctypes.c_void_p), ("free", ctypes.c_void_p),
                    ("step_finished", ctypes.c_void_p), ("env", ctypes.c_void_p)]

    callbacks = Callbacks()
    lib.fmi2Instantiate.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p, ctypes.POINTER(Callbacks), ctypes.c_int, ctypes.c_int]
    lib.fmi2Instantiate.restype = ctypes.c_void_p
    c2 = lib.fmi2Instantiate(b"two", 1, p2.model.guid.encode(), (p3.unzipped / "resources").as_uri().encode(), ctypes.byref(callbacks), 0, 0)
    assert c2, "fmi2Instantiate on the 3.0 FMU's resources"
    flags = [ctypes.c_bool() for _ in range(3)]
    last = ctypes.c_double()
    lib.fmi3DoStep.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_bool] + [ctypes.c_void_p] * 4
    lib.fmi3DoStep.restype = ctypes.c_int
    assert lib.fmi3DoStep(c2, 0.0, 1e-3, True, *[ctypes.addressof(f) for f in flags], ctypes.addressof(last)) == 3
    lib.fmi3FreeInstance.argtypes = [ctypes.c_void_p]
    lib.fmi3FreeInstance(c2)  # refused: the instance lives on
    for name in ("fmi2SetupExperiment",):
        f = getattr(lib, name)
        f.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_double, ctypes.c_double, ctypes.c_int, ctypes.c_double]
        f.restype = ctypes.c_int
        assert f(c2, 0, 0.0, 0.0, 0, 0.0) == 0, "still served by its own face"
    lib.fmi2FreeInstance(c2)
    s3.terminate()
    s3.freeInstance()
