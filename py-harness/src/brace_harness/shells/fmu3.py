"""The FMI 3.0 FMU coupling (`brace fmu --fmi-version 3`) through fmpy's `FMU3Slave`, in the call
order of the FMI 2.0 shell (shells/fmu.py) and docs/fmu.md:

    at t_k:  setFloat64([q, qd])  ->  get every output  ->  plant steps  ->  doStep(t_k, dt)

The FMU's q, qd and tau are arrays (one value reference each, the joints in chain order, named
in each variable's description); every output array is read element by element into one vector
named as the FMI 2.0 FMU names its scalars (`tau.<joint>`), so the recorded columns are those
`brace simulate` writes.
"""

from __future__ import annotations

import re
import shutil
import time
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from ..outputs import OutputLayout, OutputLayoutError, ShellOutput, as_index
from ..robot import PhysicalRobot
from ..spatial import Mat
from .base import Shell, ShellError

STATUS_NAMES = {0: "fmi3OK", 1: "fmi3Warning", 2: "fmi3Discard", 3: "fmi3Error", 4: "fmi3Fatal"}
#: The `status` enumeration's item "failed".
STATUS_FAILED = 3
#: FMI 3.0 type -> the getter that reads it.
GETTERS = {"Float64": "fmi3GetFloat64", "Boolean": "fmi3GetBoolean", "Enumeration": "fmi3GetInt64"}


def elements(variable: Any) -> list[str]:
    """The element names of an array variable, from its description's `[a, b, c]` (how our FMU
    lists them); none for a scalar."""
    if not variable.dimensions:
        return []
    found = re.search(r"\[([^\]]*)\]\s*$", variable.description or "")
    names = [n.strip() for n in found.group(1).split(",")] if found else []
    size = int(variable.dimensions[0].start)
    if len(names) != size:
        raise ShellError(f"output array '{variable.name}' of {size} elements names {len(names)} in its description")
    return names


class Fmu3Shell(Shell):
    kind = "fmu3"

    def __init__(self, fmu: Path, robot: PhysicalRobot, method: str, control_rate: float, stop_time: float) -> None:
        super().__init__()
        import fmpy
        from fmpy.fmi3 import FMU3Slave, fmi3Boolean, fmi3Float64, fmi3Int64, fmi3ValueReference

        self.fmu_path = Path(fmu)
        if not self.fmu_path.is_file() or not zipfile.is_zipfile(self.fmu_path):
            raise ShellError(f"{self.fmu_path} is not an FMU file (pack one with `brace fmu SCENARIO --output FILE --fmi-version 3`)")
        try:
            md = fmpy.read_model_description(str(self.fmu_path), validate=False)
        except Exception as e:
            raise ShellError(f"{self.fmu_path}: cannot read modelDescription.xml: {e}") from None
        if md.fmiVersion != "3.0" or md.coSimulation is None:
            raise ShellError(f"{self.fmu_path}: not an FMI 3.0 co-simulation FMU (fmiVersion {md.fmiVersion})")
        self.dt = 1.0 / control_rate
        variables = {v.name: v for v in md.modelVariables}
        phys, virt = robot.joint_names, robot.virtual_joints
        for name in ("q", "qd", "method"):
            if name not in variables:
                raise ShellError(f"{self.fmu_path}: has no variable '{name}' (built for '{md.modelName}')")
        if elements(variables["q"]) != phys:
            raise ShellError(f"{self.fmu_path}: its q array is {elements(variables['q'])}, the plant's joints are {phys}")
        outputs = [v for v in md.modelVariables if v.causality == "output"]
        names: list[str] = []
        groups: dict[str, tuple[list[int], list[int]]] = {}
        for v in outputs:
            getter = GETTERS.get(v.type)
            if getter is None:
                raise ShellError(f"{self.fmu_path}: output '{v.name}' is of type {v.type}")
            parts = elements(v)
            at = list(range(len(names), len(names) + max(1, len(parts))))
            names.extend(f"{v.name}.{p}" for p in parts) if parts else names.append(v.name)
            vrs, positions = groups.setdefault(getter, ([], []))
            vrs.append(int(v.valueReference))
            positions.extend(at)
        try:
            self.outputs = OutputLayout(names, phys, virt)
        except OutputLayoutError as e:
            raise ShellError(f"{self.fmu_path}: {e}") from None
        self._status_at = self.outputs.names.index("status") if "status" in self.outputs.names else None
        self.n = len(phys)
        start = variables["q"].start
        self._start = np.array([float(x) for x in (start.split() if isinstance(start, str) else start)])
        declared = variables["method"].declaredType.items if variables["method"].declaredType is not None else []
        items = {item.name: int(item.value) for item in declared}
        if method not in items:
            raise ShellError(f"{self.fmu_path}: method '{method}' is not one of {', '.join(items)}")
        self.unzip = Path(fmpy.extract(str(self.fmu_path)))
        self.fmu: Any = None
        types = {"fmi3GetFloat64": fmi3Float64, "fmi3GetBoolean": fmi3Boolean, "fmi3GetInt64": fmi3Int64}
        try:
            self.fmu = FMU3Slave(guid=md.guid, unzipDirectory=str(self.unzip), modelIdentifier=md.coSimulation.modelIdentifier, instanceName="brace_harness")
            self.fmu.instantiate()
            self.fmu.setInt64([int(variables["method"].valueReference)], [items[method]])
            self.fmu.enterInitializationMode(startTime=0.0, stopTime=stop_time)
            self.fmu.exitInitializationMode()
            # The per-step path: preallocated ctypes buffers and the FMU's own fmi3 functions (the
            # ctypes function pointers fmpy loaded, argument types set; fmpy's methods build
            # arrays from lists and wrap every call).
            functions = self.fmu._functions
            self._groups = []
            for getter, (vrs, positions) in groups.items():
                buffer = (types[getter] * len(positions))()
                self._groups.append((getter, functions[getter], (fmi3ValueReference * len(vrs))(*vrs), len(vrs), buffer,
                                     np.ctypeslib.as_array(buffer), as_index(positions)))
            self.values = np.zeros(len(names))
            status, function = self._read()
            if status > 1:
                raise ShellError(f"{self.fmu_path}: {function} returned {STATUS_NAMES.get(status, str(status))} after initialisation")
        except ShellError:
            self.close()
            raise
        except Exception as e:
            self.close()
            raise ShellError(f"{self.fmu_path}: FMI call failed while instantiating and initialising: {e}") from None
        self._start_virtual = self.values[self.outputs.q_virtual].copy()
        self._in_vr = (fmi3ValueReference * 2)(int(variables["q"].valueReference), int(variables["qd"].valueReference))
        self._in = (fmi3Float64 * (2 * self.n))()
        self._in_np = np.ctypeslib.as_array(self._in)
        self._set = self.fmu._functions["fmi3SetFloat64"]
        self._do_step = self.fmu._functions["fmi3DoStep"]
        self._flags = (fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Float64())

    def _read(self) -> tuple[int, str]:
        worst, worst_function = 0, ""
        c = self.fmu.component
        for getter, call, vrs, nvr, buffer, view, at in self._groups:
            s = call(c, vrs, nvr, buffer, len(buffer))
            if s > worst:
                worst, worst_function = s, getter
            self.values[at] = view
        return worst, worst_function

    def start(self) -> tuple[Mat, Mat]:
        return self._start.copy(), self._start_virtual.copy()

    def _failed(self, function: str, status: int, k: int, t: float) -> ShellError:
        return ShellError(f"FMU at t = {t:.4f} s (step {k}): {function} returned {STATUS_NAMES.get(status, str(status))} (see the FMU's log)")

    def _step_call(self, t: float) -> int:
        import ctypes

        event, terminate, early, last = self._flags
        return self._do_step(self.fmu.component, t, self.dt, True, ctypes.byref(event), ctypes.byref(terminate), ctypes.byref(early), ctypes.byref(last))

    def step(self, k: int, t: float, q: Mat, qd: Mat) -> ShellOutput:
        started = time.perf_counter()
        try:
            if k > 0:
                s = self._step_call((k - 1) * self.dt)
                if s > 1:
                    raise self._failed("fmi3DoStep", s, k, t)
            n = self.n
            self._in_np[:n] = q
            self._in_np[n:] = qd
            s = self._set(self.fmu.component, self._in_vr, 2, self._in, 2 * n)
            if s > 1:
                raise self._failed("fmi3SetFloat64", s, k, t)
            s, function = self._read()
            if s > 1:
                raise self._failed(function, s, k, t)
            values = self.values.copy()
            if self._status_at is not None and values[self._status_at] == STATUS_FAILED:
                raise ShellError(f"FMU at t = {t:.4f} s (step {k}): status 'failed' (the controller refused the step; see the FMU's log)")
        finally:
            self.shell_seconds += time.perf_counter() - started
        return ShellOutput(values, self.outputs)

    def finish(self, steps: int) -> None:
        if self.fmu is not None and steps > 0:
            s = self._step_call((steps - 1) * self.dt)
            if s > 1:
                raise ShellError(f"FMU final fmi3DoStep returned {STATUS_NAMES.get(s, str(s))}")

    def close(self) -> None:
        if self.fmu is not None:
            for call in (self.fmu.terminate, self.fmu.freeInstance):
                try:
                    call()
                except Exception:
                    pass
            self.fmu = None
        if getattr(self, "unzip", None) is not None:
            shutil.rmtree(self.unzip, ignore_errors=True)
            self.unzip = None
