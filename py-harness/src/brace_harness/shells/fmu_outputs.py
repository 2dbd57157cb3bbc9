"""Every output variable of an FMI 2.0 FMU read into one float vector, in modelDescription order.

Outputs are grouped by FMI type, one preallocated ctypes buffer (and value-reference array) per
type: Real through fmi2GetReal, Boolean through fmi2GetBoolean (0.0 or 1.0), Integer and
Enumeration through fmi2GetInteger (the enumeration's item number). After the calls each group's
values are scattered to their positions in the vector (a slice assignment when a group is
contiguous, as the Real outputs of our FMU mostly are).
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..outputs import Index, as_index

#: FMI type of a variable -> the fmi2Get* function that reads it.
GETTERS = {"Real": "fmi2GetReal", "Boolean": "fmi2GetBoolean", "Integer": "fmi2GetInteger", "Enumeration": "fmi2GetInteger"}


class UnreadableOutput(ValueError):
    """An output of a type the harness does not read (String)."""


@dataclass
class _Group:
    """The outputs read by one fmi2Get* call."""

    function: str
    call: Callable[..., int]
    vrs: Any  # ctypes array of fmi2ValueReference
    buffer: Any  # ctypes array of the function's value type
    view: np.ndarray  # numpy view of `buffer`
    at: Index  # positions in the output vector


def output_variables(model_description: Any) -> list[Any]:
    """The FMU's variables of causality "output", in modelDescription order."""
    return [v for v in model_description.modelVariables if v.causality == "output"]


class FmuOutputs:
    """Reads `variables` (output ModelVariables) of an instantiated FMU through its fmi2 functions
    (`functions`: fmpy's loaded ctypes function pointers, argument types set)."""

    def __init__(self, variables: list[Any], functions: dict[str, Callable[..., int]]) -> None:
        from fmpy.fmi2 import fmi2Boolean, fmi2Integer, fmi2Real, fmi2ValueReference

        value_types = {"fmi2GetReal": fmi2Real, "fmi2GetBoolean": fmi2Boolean, "fmi2GetInteger": fmi2Integer}
        self.names = [v.name for v in variables]
        positions: dict[str, list[int]] = {}
        references: dict[str, list[int]] = {}
        for i, v in enumerate(variables):
            function = GETTERS.get(v.type)
            if function is None:
                raise UnreadableOutput(f"output '{v.name}' is of type {v.type}")
            positions.setdefault(function, []).append(i)
            references.setdefault(function, []).append(int(v.valueReference))
        self.groups: list[_Group] = []
        for function, vrs in references.items():
            buffer = (value_types[function] * len(vrs))()
            self.groups.append(_Group(function, functions[function], (fmi2ValueReference * len(vrs))(*vrs), buffer,
                                      np.ctypeslib.as_array(buffer), as_index(positions[function])))
        self.values = np.zeros(len(variables))

    def read(self, component: ctypes.c_void_p) -> tuple[int, str]:
        """Fills `values`; returns the worst fmi2Status of the calls and the function that gave it."""
        worst, worst_function = 0, ""
        for g in self.groups:
            s = g.call(component, g.vrs, len(g.vrs), g.buffer)
            if s > worst:
                worst, worst_function = s, g.function
            self.values[g.at] = g.view
        return worst, worst_function
