"""What a controller shell (the FMU, the Zenoh service) offers the coupled loop."""

from __future__ import annotations

from abc import ABC, abstractmethod
from types import TracebackType

from ..outputs import OutputLayout, ShellOutput
from ..spatial import Mat


class ShellError(RuntimeError):
    """The shell is missing, corrupt, silent or refused a step; the message says which and when."""


class Shell(ABC):
    kind: str = ""
    #: The names of the shell's outputs, in the order of each step's output vector (set by the
    #: shell once it has read them from the FMU or the service).
    outputs: OutputLayout

    def __init__(self) -> None:
        #: Seconds spent in the shell's calls (for the benchmark).
        self.shell_seconds = 0.0

    @abstractmethod
    def start(self) -> tuple[Mat, Mat]:
        """The start configuration the shell solved: physical joints, virtual joints."""

    @abstractmethod
    def step(self, k: int, t: float, q: Mat, qd: Mat) -> ShellOutput:
        """The controller's answer to the state at control step k (t = k dt)."""

    def finish(self, steps: int) -> None:  # noqa: B027 - a hook, deliberately not abstract
        """Completes the last period (the FMU's last doStep); nothing to do for the other shells."""

    @abstractmethod
    def close(self) -> None:
        """Releases everything (instances, processes, sessions); safe to call twice."""

    def __enter__(self) -> Shell:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None, tb: TracebackType | None) -> None:
        self.close()
