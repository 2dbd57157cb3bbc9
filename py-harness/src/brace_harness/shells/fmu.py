"""The FMU coupling: our FMI 2.0 co-simulation FMU (packed by `brace fmu`) through fmpy's
`FMU2Slave`, in the call order of docs/fmu.md, the zero-delay loop of `brace simulate`:

    at t_k:  setReal(q, qd)  ->  get every output  ->  plant steps over [t_k, t_k + dt]  ->  doStep(t_k, dt)

The plant calls `step(k, t, q, qd)` at each control instant; the `doStep` of the previous period
is made there, after the plant has stepped. The start configuration is the FMU's: the `start`
attributes of the `q.<joint>` inputs (the scenario's start, solved by the shell's IK), and the
virtual joints' `q_virtual.<joint>` outputs after initialisation. Each step's output vector is
every output variable of modelDescription.xml in its order (shells/fmu_outputs.py), so the
recorded columns are the FMU's names, those `brace simulate` writes.
"""

from __future__ import annotations

import shutil
import time
import zipfile
from pathlib import Path

import numpy as np

from ..outputs import OutputLayout, OutputLayoutError, ShellOutput
from ..robot import PhysicalRobot
from ..spatial import Mat
from .base import Shell, ShellError
from .fmu_outputs import FmuOutputs, UnreadableOutput, output_variables

STATUS_NAMES = {0: "fmi2OK", 1: "fmi2Warning", 2: "fmi2Discard", 3: "fmi2Error", 4: "fmi2Fatal", 5: "fmi2Pending"}
#: The `status` enumeration's item "failed" (1 ok, 2 safety_active, 3 failed).
STATUS_FAILED = 3


class FmuShell(Shell):
    kind = "fmu"

    def __init__(self, fmu: Path, robot: PhysicalRobot, method: str, control_rate: float, stop_time: float) -> None:
        super().__init__()
        import fmpy
        from fmpy.fmi2 import FMU2Slave

        self.fmu_path = Path(fmu)
        if not self.fmu_path.is_file():
            raise ShellError(f"FMU file {self.fmu_path} does not exist (pack one with `brace fmu SCENARIO --output FILE`, or leave --fmu out)")
        if not zipfile.is_zipfile(self.fmu_path):
            raise ShellError(f"{self.fmu_path} is not an FMU (not a zip archive)")
        try:
            md = fmpy.read_model_description(str(self.fmu_path), validate=False)
        except Exception as e:
            raise ShellError(f"{self.fmu_path}: cannot read modelDescription.xml: {e}") from None
        if md.coSimulation is None:
            raise ShellError(f"{self.fmu_path}: not a co-simulation FMU")
        self.dt = 1.0 / control_rate
        self.robot = robot
        variables = {v.name: v for v in md.modelVariables}

        def vr(name: str) -> int:
            if name not in variables:
                raise ShellError(f"{self.fmu_path}: has no variable '{name}' (is it the FMU of this scenario? it was built for '{md.modelName}')")
            return int(variables[name].valueReference)

        phys, virt = robot.joint_names, robot.virtual_joints
        self.vr_inputs = [vr(f"q.{j}") for j in phys] + [vr(f"qd.{j}") for j in phys]
        self.output_variables = output_variables(md)
        try:
            self.outputs = OutputLayout([v.name for v in self.output_variables], phys, virt)
        except OutputLayoutError as e:
            raise ShellError(f"{self.fmu_path}: {e} (is it the FMU of this scenario? it was built for '{md.modelName}')") from None
        self._status_at = self.outputs.names.index("status") if "status" in self.outputs.names else None
        self.n = len(phys)
        try:
            q0 = [float(variables[f"q.{j}"].start) for j in phys]
        except (TypeError, ValueError):
            raise ShellError(f"{self.fmu_path}: the q.<joint> inputs carry no start values") from None
        self._start = np.array(q0)
        method_var = variables.get("method")
        if method_var is None:
            raise ShellError(f"{self.fmu_path}: has no 'method' parameter")
        declared = method_var.declaredType.items if method_var.declaredType is not None else []
        items = {item.name: int(item.value) if item.value not in (None, "") else i + 1 for i, item in enumerate(declared)}
        if method not in items:
            raise ShellError(f"{self.fmu_path}: method '{method}' is not one of {', '.join(items)}")
        self.unzip = Path(fmpy.extract(str(self.fmu_path)))
        self.fmu = None
        try:
            self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(self.unzip), modelIdentifier=md.coSimulation.modelIdentifier, instanceName="brace_harness")
            self.fmu.instantiate()
            self.fmu.setupExperiment(startTime=0.0, stopTime=stop_time)
            self.fmu.setInteger([int(method_var.valueReference)], [items[method]])
            self.fmu.enterInitializationMode()
            self.fmu.exitInitializationMode()
            # The per-step path: preallocated ctypes buffers (and numpy views of them), and the
            # FMU's own fmi2 functions (the ctypes function pointers fmpy loaded, argument types
            # set) called directly: fmpy's setReal/getReal build ctypes arrays from Python lists
            # at every call, and its fmi2* methods add a Python wrapper (call logging, status
            # check) per call.
            functions = self.fmu._functions
            self._reader = FmuOutputs(self.output_variables, functions)
            status, function = self._reader.read(self.fmu.component)
            if status > 1:
                raise ShellError(f"{self.fmu_path}: {function} returned {STATUS_NAMES.get(status, str(status))} after initialisation")
        except ShellError:
            self.close()
            raise
        except UnreadableOutput as e:
            self.close()
            raise ShellError(f"{self.fmu_path}: {e}") from None
        except Exception as e:
            self.close()
            raise ShellError(f"{self.fmu_path}: FMI call failed while instantiating and initialising: {e}") from None
        self._start_virtual = self._reader.values[self.outputs.q_virtual].copy()
        from fmpy.fmi2 import fmi2Real, fmi2ValueReference

        self._in_vr = (fmi2ValueReference * len(self.vr_inputs))(*self.vr_inputs)
        self._in = (fmi2Real * len(self.vr_inputs))()
        self._in_np = np.ctypeslib.as_array(self._in)
        self._do_step = functions["fmi2DoStep"]
        self._set_real = functions["fmi2SetReal"]

    def start(self) -> tuple[Mat, Mat]:
        return self._start.copy(), self._start_virtual.copy()

    def _failed(self, function: str, status: int, k: int, t: float) -> ShellError:
        name = STATUS_NAMES.get(status, str(status))
        return ShellError(f"FMU at t = {t:.4f} s (step {k}): {function} returned {name} (see the FMU's log)")

    def step(self, k: int, t: float, q: Mat, qd: Mat) -> ShellOutput:
        assert self.fmu is not None
        started = time.perf_counter()
        c = self.fmu.component
        try:
            if k > 0:
                s = self._do_step(c, (k - 1) * self.dt, self.dt, 1)
                if s > 1:  # worse than fmi2Warning
                    raise self._failed("fmi2DoStep", s, k, t)
            n = self.n
            self._in_np[:n] = q
            self._in_np[n:] = qd
            s = self._set_real(c, self._in_vr, len(self._in_vr), self._in)
            if s > 1:
                raise self._failed("fmi2SetReal", s, k, t)
            s, function = self._reader.read(c)
            if s > 1:
                raise self._failed(function, s, k, t)
            values = self._reader.values.copy()
            # After a failed step our FMU answers with fmi2Warning, the last good outputs and
            # status = failed (docs/fmu.md): no torque to apply.
            if self._status_at is not None and values[self._status_at] == STATUS_FAILED:
                raise ShellError(f"FMU at t = {t:.4f} s (step {k}): status 'failed' (the controller refused the step; see the FMU's log)")
        finally:
            self.shell_seconds += time.perf_counter() - started
        return ShellOutput(values, self.outputs)

    def finish(self, steps: int) -> None:
        if self.fmu is not None and steps > 0:
            try:
                self.fmu.doStep(currentCommunicationPoint=(steps - 1) * self.dt, communicationStepSize=self.dt)
            except Exception as e:
                raise ShellError(f"FMU final doStep: {e}") from None

    def close(self) -> None:
        if self.fmu is not None:
            try:
                self.fmu.terminate()
            except Exception:
                pass
            try:
                self.fmu.freeInstance()
            except Exception:
                pass
            self.fmu = None
        if getattr(self, "unzip", None) is not None:
            shutil.rmtree(self.unzip, ignore_errors=True)
            self.unzip = None
