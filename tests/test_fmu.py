"""The FMU through an independent importer, fmpy (and fmutool's checker).

The FMUs are packed by the release `brace fmu` into a temporary folder; each test loads them
with fmpy as any FMI 2.0 master would. The torques are compared with the cross-check files that
`brace fmu` writes beside each FMU (a `brace simulate` run of the same scenario and method).
"""

from __future__ import annotations

import math
import struct
import subprocess
from ctypes import byref
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.util import read_csv
from fmpy.validation import validate_fmu

from conftest import SCENARIOS, Packed

TOLERANCE = 1e-9


#: Every logger handed to fmpy's printf proxy, kept for the life of the process. The proxy
#: (fmpy/logging, `addLoggerProxy`) keeps ONE process-wide pointer to the last logger registered
#: and sends every FMI 2.0 log message through it, fmpy's default callbacks' included: once that
#: logger's ctypes thunk is garbage-collected, the next message any FMU logs through the default
#: callbacks jumps to freed memory (SIGSEGV in fmpy's logMessage). Kept alive, a later message
#: lands in the last test's list instead.
KEPT_LOGGERS: list[object] = []


class Logged:
    """fmpy callbacks whose logger keeps every message (through fmpy's printf proxy)."""

    def __init__(self) -> None:
        self.messages: list[tuple[int, str, str]] = []
        self.callbacks = fmi2CallbackFunctions()
        logger = fmi2CallbackLoggerTYPE(self._log)
        KEPT_LOGGERS.append(logger)  # the thunk itself (reading the field back gives a copy)
        self.callbacks.logger = logger
        try:
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(byref(self.callbacks))
        except ImportError:  # pragma: no cover - older fmpy
            pass

    def _log(self, env, name, status, category, message) -> None:  # noqa: ANN001 - ctypes callback
        self.messages.append((int(status), category.decode(), message.decode()))

    def last(self) -> str:
        return self.messages[-1][2] if self.messages else ""


def slave(p: Packed, name: str = "brace", logged: Logged | None = None) -> FMU2Slave:
    s = FMU2Slave(guid=p.model.guid, unzipDirectory=str(p.unzipped), modelIdentifier=p.identifier, instanceName=name)
    s.instantiate(loggingOn=True, callbacks=logged.callbacks if logged else None)
    return s


def initialised(p: Packed, logged: Logged | None = None) -> FMU2Slave:
    s = slave(p, logged=logged)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    return s


def columns(table: np.ndarray) -> list[str]:
    return [n for n in table.dtype.names if n != "time"]


def replay(p: Packed, s: FMU2Slave, inputs: np.ndarray, rows: range) -> np.ndarray:
    """The documented order per row: setReal inputs, getReal outputs, doStep."""
    vr = p.vr
    in_names = columns(inputs)
    out_names = [n.replace("q.", "tau.", 1) for n in in_names if n.startswith("q.")]
    in_vrs = [vr[n] for n in in_names]
    out_vrs = [vr[n] for n in out_names]
    h = float(p.model.defaultExperiment.stepSize)
    result = []
    for k in rows:
        row = inputs[k]
        s.setReal(in_vrs, [float(row[n]) for n in in_names])
        result.append(s.getReal(out_vrs))
        s.doStep(currentCommunicationPoint=float(row["time"]), communicationStepSize=float(h))
    return np.array(result)


@pytest.mark.parametrize("name", SCENARIOS)
def test_validate_fmu_finds_no_problem(packed: dict[str, Packed], name: str) -> None:
    assert validate_fmu(str(packed[name].fmu)) == []


@pytest.mark.parametrize("name", SCENARIOS)
def test_fmutool_check_passes(packed: dict[str, Packed], name: str) -> None:
    fmutool = Path(__import__("sys").executable).parent / "fmutool"
    run = subprocess.run([str(fmutool), "-input", str(packed[name].fmu), "-check"], capture_output=True, text=True, timeout=120)
    text = run.stdout + run.stderr
    assert run.returncode == 0, text
    assert "compliant with FMI-2.0" in text, text
    assert "No semantic error" in text, text


@pytest.mark.parametrize("name", SCENARIOS)
def test_cross_check_files_follow_the_rules(packed: dict[str, Packed], name: str) -> None:
    p = packed[name]
    inputs, ref = read_csv(str(p.cross_check("_in.csv"))), read_csv(str(p.cross_check("_ref.csv")))
    assert len(inputs) == len(ref) > 100
    for suffix in ["_in.csv", "_ref.csv"]:
        assert p.cross_check(suffix).stat().st_size <= 1_000_000
    np.testing.assert_array_equal(inputs["time"], ref["time"])
    opt = dict(line.split(",", 1) for line in p.cross_check("_ref.opt").read_text().splitlines())
    assert float(opt["StepSize"]) == float(p.model.defaultExperiment.stepSize)
    assert float(opt["StopTime"]) == ref["time"][-1]
    assert float(opt["StartTime"]) == 0.0
    # Every q.* input of the FMU is a column, and a tau.* reference for each.
    joints = [v.name[2:] for v in p.model.modelVariables if v.causality == "input" and v.name.startswith("q.")]
    assert columns(inputs) == [f"q.{j}" for j in joints] + [f"qd.{j}" for j in joints]
    assert columns(ref) == [f"tau.{j}" for j in joints]


@pytest.mark.parametrize("name", SCENARIOS)
def test_fmu2slave_fed_the_inputs_reproduces_the_reference(packed: dict[str, Packed], name: str) -> None:
    p = packed[name]
    inputs, ref = read_csv(str(p.cross_check("_in.csv"))), read_csv(str(p.cross_check("_ref.csv")))
    s = initialised(p)
    got = replay(p, s, inputs, range(len(inputs)))
    s.terminate()
    s.freeInstance()
    want = np.array([[row[n] for n in columns(ref)] for row in ref])
    assert np.max(np.abs(got - want)) <= TOLERANCE


def test_simulate_fmu_answers_one_sample_late(packed: dict[str, Packed]) -> None:
    p = packed["heavy-lift"]
    inputs, ref = read_csv(str(p.cross_check("_in.csv"))), read_csv(str(p.cross_check("_ref.csv")))
    outputs = columns(ref)
    result = fmpy.simulate_fmu(
        str(p.unzipped.resolve()), start_time=0.0, stop_time=float(ref["time"][-1]),
        step_size=float(p.model.defaultExperiment.stepSize), output_interval=float(p.model.defaultExperiment.stepSize),
        input=inputs, output=outputs, model_description=p.model, fmi_type="CoSimulation",
    )
    assert len(result) == len(ref)
    np.testing.assert_allclose(result["time"], ref["time"], rtol=0, atol=1e-12)
    got = np.array([[row[n] for n in outputs] for row in result])
    want = np.array([[row[n] for n in outputs] for row in ref])
    # simulate_fmu reads the outputs right after doStep: the row at t_k shows the answer to the
    # inputs of t_(k-1) (docs/fmu.md). The first row is read before any step.
    assert np.max(np.abs(got[0] - want[0])) <= TOLERANCE
    assert np.max(np.abs(got[1:] - want[:-1])) <= TOLERANCE
    # And it is really late, not equal: the torques move from row to row.
    assert np.max(np.abs(got[1:] - want[1:])) > 1e-6


def test_state_serialisation_round_trips_through_fmpy(packed: dict[str, Packed]) -> None:
    p = packed["blasting-b"]
    inputs = read_csv(str(p.cross_check("_in.csv")))
    s = initialised(p)
    replay(p, s, inputs, range(0, 50))
    state = s.getFMUstate()
    blob = s.serializeFMUstate(state)
    after = replay(p, s, inputs, range(50, 80))
    s.setFMUstate(state)
    np.testing.assert_array_equal(replay(p, s, inputs, range(50, 80)), after)
    restored = s.deSerializeFMUstate(blob)
    s.setFMUstate(restored)
    np.testing.assert_array_equal(replay(p, s, inputs, range(50, 80)), after)
    s.freeFMUstate(state)
    s.freeFMUstate(restored)
    # fmi2Reset: a second run equal to the first.
    s.reset()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    first = replay(p, s, inputs, range(0, 80))
    fresh = initialised(p)
    np.testing.assert_array_equal(replay(p, fresh, inputs, range(0, 80)), first)
    for x in (s, fresh):
        x.terminate()
        x.freeInstance()


def refused(call, status: int = 3) -> None:  # noqa: ANN001 - any fmpy call
    with pytest.raises(FMICallException) as e:
        call()
    assert e.value.status == status


def test_bad_inputs_return_errors_and_fmpy_keeps_running(packed: dict[str, Packed]) -> None:
    p = packed["heavy-lift"]
    vr = p.vr
    inputs = read_csv(str(p.cross_check("_in.csv")))
    log = Logged()
    s = slave(p, logged=log)
    # Before initialisation: out-of-range, NaN and wrongly typed parameters; calls out of order.
    refused(lambda: s.setReal([vr["kp.x"]], [-1.0]))
    assert "kp.x" in log.last()
    refused(lambda: s.setReal([vr["alpha2"]], [math.nan]))
    assert "alpha2" in log.last()
    refused(lambda: s.setInteger([vr["method"]], [7]))
    assert "method" in log.last()
    refused(lambda: s.exitInitializationMode())
    assert "fmi2ExitInitializationMode is not allowed in state instantiated" in log.last()
    refused(lambda: s.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3))
    assert "fmi2DoStep" in log.last()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    # Inputs: NaN, Inf, outputs, unknown value references.
    refused(lambda: s.setReal([vr["q.right_j2"]], [math.nan]))
    assert "q.right_j2" in log.last()
    refused(lambda: s.setReal([vr["qd.right_j6"]], [math.inf]))
    assert "qd.right_j6" in log.last()
    refused(lambda: s.setReal([vr["tau.right_j0"]], [0.0]))
    assert "output" in log.last()
    # Finite garbage, outside the inputs' plausibility bounds (it used to give 1e306 N m as OK).
    refused(lambda: s.setReal([vr["qd.right_j6"]], [3.16e154]))
    assert "qd.right_j6" in log.last() and "outside its plausible range" in log.last()
    refused(lambda: s.setReal([vr["reference.position.x"]], [1e300]))
    assert "reference.position.x" in log.last()
    refused(lambda: s.getReal([99999]))
    assert "99999" in log.last()
    # A fixed parameter after initialisation (a tunable's wrong state), a tunable out of bounds.
    refused(lambda: s.setReal([vr["virtual_inertia"]], [1e-3]))
    assert "fixed parameter" in log.last()
    refused(lambda: s.setBoolean([vr["use_measured_wrench"]], [True]))
    refused(lambda: s.setReal([vr["dls_threshold"]], [7.0]))
    assert "dls_threshold" in log.last()
    # Steps: h <= 0, the wrong time; a corrupt serialized state.
    refused(lambda: s.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.0))
    refused(lambda: s.doStep(currentCommunicationPoint=0.0, communicationStepSize=-1e-3))
    refused(lambda: s.doStep(currentCommunicationPoint=3.0, communicationStepSize=1e-3))
    assert "expected 0 s" in log.last()
    refused(lambda: s.deSerializeFMUstate(b"BRACEFMU\x01\x00\x00\x00{not json"))
    assert "corrupt" in log.last()
    foreign = initialised(packed["blasting-a"])
    blob = foreign.serializeFMUstate(foreign.getFMUstate())
    refused(lambda: s.deSerializeFMUstate(blob))
    assert "this FMU is" in log.last()
    foreign.freeInstance()
    # The instance was left as it was: it answers exactly like a fresh one.
    fresh = initialised(p)
    np.testing.assert_array_equal(replay(p, s, inputs, range(0, 20)), replay(p, fresh, inputs, range(0, 20)))
    s.terminate()
    s.freeInstance()
    fresh.terminate()
    fresh.freeInstance()


def test_an_implausible_answer_is_an_error_and_no_torque(packed: dict[str, Packed]) -> None:
    """Inputs within their bounds whose answer is not (1000 rad/s on every joint gives millions of
    N m): fmi2GetReal returns fmi2Error naming the output, fmi2DoStep is refused, fmi2Reset
    recovers."""
    p = packed["heavy-lift"]
    vr = p.vr
    log = Logged()
    s = initialised(p, logged=log)
    joints = [name[3:] for name in vr if name.startswith("qd.")]
    s.setReal([vr[f"qd.{j}"] for j in joints], [1e3] * len(joints))
    refused(lambda: s.getReal([vr[f"tau.{j}"] for j in joints]))
    assert "output tau." in log.last() and "outside its plausible range [-1000000, 1000000]" in log.last(), log.last()
    refused(lambda: s.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3))
    s.reset()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    tau = s.getReal([vr[f"tau.{j}"] for j in joints])
    assert all(math.isfinite(t) and abs(t) < 1e3 for t in tau), tau
    s.terminate()
    s.freeInstance()


def elf_section_names(path: Path) -> list[str]:
    """The section names of a 64-bit little-endian ELF file, from its header (no tool needed)."""
    data = path.read_bytes()
    assert data[:4] == b"\x7fELF" and data[4] == 2 and data[5] == 1, "a 64-bit little-endian ELF"
    shoff, = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum, shstrndx = struct.unpack_from("<HHH", data, 0x3A)
    def header(i: int) -> tuple[int, int, int]:
        name, _, _, _, offset, size = struct.unpack_from("<IIQQQQ", data, shoff + i * shentsize)
        return name, offset, size
    _, names_at, names_size = header(shstrndx)
    names = data[names_at:names_at + names_size]
    return [names[n:names.index(b"\0", n)].decode() for n, _, _ in (header(i) for i in range(shnum))]


def test_the_packed_library_carries_no_debug_info(packed: dict[str, Packed]) -> None:
    p = packed["heavy-lift"]
    library = p.unzipped / "binaries" / "linux64" / f"{p.identifier}.so"
    sections = elf_section_names(library)
    assert ".text" in sections and ".dynsym" in sections, sections
    assert not [s for s in sections if s.startswith(".debug")], sections
    assert library.stat().st_size < 6_000_000, library.stat().st_size


def test_wrong_guid_and_missing_resources_fail_instantiate(packed: dict[str, Packed], tmp_path: Path) -> None:
    p = packed["heavy-lift"]
    log = Logged()
    wrong = FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=str(p.unzipped), modelIdentifier=p.identifier, instanceName="wrong")
    with pytest.raises(Exception, match="instantiate"):
        wrong.instantiate(loggingOn=True, callbacks=log.callbacks)
    assert "does not match" in log.last()
    # The same binary, but no resources folder.
    import shutil

    bare = tmp_path / "bare"
    shutil.copytree(p.unzipped, bare)
    shutil.rmtree(bare / "resources")
    missing = FMU2Slave(guid=p.model.guid, unzipDirectory=str(bare), modelIdentifier=p.identifier, instanceName="missing")
    with pytest.raises(Exception, match="instantiate"):
        missing.instantiate(loggingOn=True, callbacks=log.callbacks)
    assert "brace-fmu.toml" in log.last()
    # fmpy is still fine: a good instance runs.
    s = initialised(p)
    s.terminate()
    s.freeInstance()


def test_a_message_through_the_default_callbacks_after_a_finished_logger(packed: dict[str, Packed]) -> None:
    """fmpy's printf proxy keeps one process-wide pointer to the last logger registered (see
    KEPT_LOGGERS): after a test's logger is gone, an error the FMU logs through fmpy's default
    callbacks must not crash the process (it did, in fmpy's logMessage, before the loggers were
    kept)."""
    import gc

    Logged()  # registered with the proxy, then dropped
    gc.collect()
    p = packed["heavy-lift"]
    s = slave(p)  # fmpy's default callbacks
    try:
        with pytest.raises(Exception, match="fmi2SetReal"):
            s.setReal([p.vr["tau.right_j0"]], [1.0])  # an output: refused with a logged error
    finally:
        s.freeInstance()
