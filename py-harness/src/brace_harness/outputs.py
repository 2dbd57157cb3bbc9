"""A controller shell's outputs as one flat vector, described by the shell's list of output names.

The names are the FMU's output variables (modelDescription.xml, causality "output", file order) or
the fields of the service's command message expanded the same way (`tau.<joint>`, `h`, ...,
`saturated.<joint>`, `status`): the columns `brace simulate` writes after `t`, `q.*` and `qd.*`.
Booleans are 0.0 or 1.0, the enumeration `status` its 1-based item number.

`OutputLayout` finds the quantities the harness itself reads (torques, tracking errors, virtual
joints) once, as slices where their names are contiguous (numpy views, no copy) or index arrays
otherwise; `ShellOutput` is one step's vector with accessors that use them.
"""

from __future__ import annotations

import numpy as np

from .spatial import Mat

#: Scalar outputs the harness reads (the summary's figures and the plots).
SCALARS = ("h", "sum_abs_tau", "position_error", "orientation_error", "null_space_velocity", "min_singular_value")
#: The items of the `status` enumeration by their 1-based number (docs/interface.md).
STATUS_ITEMS = ("ok", "safety_active", "failed", "task_degraded", "observer_limited")

Index = slice | np.ndarray


class OutputLayoutError(ValueError):
    """The shell's outputs lack a quantity the harness needs, or name one twice."""


def as_index(positions: list[int]) -> Index:
    """`positions` as a slice when they are consecutive (a view when indexing), else an array."""
    if not positions:
        return slice(0, 0)
    first = positions[0]
    if positions == list(range(first, first + len(positions))):
        return slice(first, first + len(positions))
    return np.array(positions, dtype=np.intp)


class OutputLayout:
    """The names of a shell's outputs, in vector order, and where the harness's quantities are."""

    def __init__(self, names: list[str], joints: list[str], virtual_joints: list[str]) -> None:
        self.names = list(names)
        self.joints = list(joints)
        self.virtual_joints = list(virtual_joints)
        position = {name: i for i, name in enumerate(self.names)}
        if len(position) != len(self.names):
            twice = sorted({n for n in self.names if self.names.count(n) > 1})
            raise OutputLayoutError(f"outputs named twice: {', '.join(twice)}")

        def find(name: str) -> int:
            if name not in position:
                raise OutputLayoutError(f"no output '{name}' (outputs: {', '.join(self.names)})")
            return position[name]

        def per_joint(variable: str, of: list[str]) -> Index:
            return as_index([find(f"{variable}.{j}") for j in of])

        self.size = len(self.names)
        self.tau = per_joint("tau", self.joints)
        self.tau_R = per_joint("tau_R", self.joints)
        self.h, self.sum_abs_tau, self.position_error, self.orientation_error, self.null_space_velocity, self.min_singular_value = (
            find(s) for s in SCALARS
        )
        self.q_virtual = per_joint("q_virtual", self.virtual_joints)
        self.qd_virtual = per_joint("qd_virtual", self.virtual_joints)
        self.virtual_limit_excursion = per_joint("virtual_limit_excursion", self.virtual_joints)
        # What the safety layer and the observer report, for the summary's figures of them; None
        # when the shell has no such output (then the figures are 0).
        self.position_shortfall = position.get("position_shortfall")
        self.orientation_shortfall = position.get("orientation_shortfall")
        self.status = position.get("status")

        def optional(variable: str) -> Index | None:
            names = [f"{variable}.{j}" for j in self.joints]
            return as_index([position[n] for n in names]) if all(n in position for n in names) else None

        self.disturbance = optional("disturbance")
        self.saturated = optional("saturated")
        self.rate_limited = optional("rate_limited")

    @classmethod
    def torques_only(cls, joints: list[str], virtual_joints: list[str]) -> OutputLayout:
        """The layout of a shell whose commands carry the torques and nothing else (ROS 2: a
        Float64MultiArray): the outputs are `tau.<joint>`; every other quantity is absent (None),
        and the summary leaves out the figures that need it."""
        layout = cls.__new__(cls)
        layout.names = [f"tau.{j}" for j in joints]
        layout.joints = list(joints)
        layout.virtual_joints = list(virtual_joints)
        layout.size = len(joints)
        layout.tau = slice(0, len(joints))
        for name in ("tau_R", *SCALARS, "q_virtual", "qd_virtual", "virtual_limit_excursion", "position_shortfall", "orientation_shortfall",
                     "status", "disturbance", "saturated", "rate_limited"):
            setattr(layout, name, None)
        return layout

    @property
    def complete(self) -> bool:
        """Whether the shell gives every output the summary reads (not a torques-only layout)."""
        return self.h is not None

    def index(self, name: str) -> int:
        """The vector position of output `name` (not for the hot loop: a list search)."""
        try:
            return self.names.index(name)
        except ValueError:
            raise OutputLayoutError(f"no output '{name}'") from None

    def vector(self, values: dict[str, float]) -> ShellOutput:
        """A step's output from values by name (0 for names not given); for tests and tools."""
        unknown = set(values) - set(self.names)
        if unknown:
            raise OutputLayoutError(f"not outputs: {', '.join(sorted(unknown))}")
        return ShellOutput(np.array([float(values.get(n, 0.0)) for n in self.names]), self)


class ShellOutput:
    """One control step's answer of a controller shell: `values` in `layout.names` order; the
    named accessors are views (or small copies) of it. `age`: 0 when the values answer this step's
    state; n > 0 when they are a held command, the answer to the state of n steps before (a
    free-running plant whose answer missed its period)."""

    __slots__ = ("values", "layout", "age")

    def __init__(self, values: Mat, layout: OutputLayout, age: int = 0) -> None:
        self.values = values
        self.layout = layout
        self.age = age

    @property
    def tau(self) -> Mat:
        return self.values[self.layout.tau]

    @property
    def tau_R(self) -> Mat:
        return self.values[self.layout.tau_R]

    @property
    def h(self) -> float:
        return float(self.values[self.layout.h])

    @property
    def sum_abs_tau(self) -> float:
        return float(self.values[self.layout.sum_abs_tau])

    @property
    def position_error(self) -> float:
        return float(self.values[self.layout.position_error])

    @property
    def orientation_error(self) -> float:
        return float(self.values[self.layout.orientation_error])

    @property
    def null_space_velocity(self) -> float:
        return float(self.values[self.layout.null_space_velocity])

    @property
    def min_singular_value(self) -> float:
        return float(self.values[self.layout.min_singular_value])

    @property
    def q_virtual(self) -> Mat:
        return self.values[self.layout.q_virtual]

    @property
    def qd_virtual(self) -> Mat:
        return self.values[self.layout.qd_virtual]

    @property
    def virtual_limit_excursion(self) -> Mat:
        return self.values[self.layout.virtual_limit_excursion]
