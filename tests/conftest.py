"""Shared fixtures of the cross-language tests: where the repository and the release binaries are,
and free loopback ports. Every test that starts a process stops it by the PID it started."""

from __future__ import annotations

import os
import socket
import subprocess
from dataclasses import dataclass
from pathlib import Path

import fmpy
import pytest

REPO = Path(__file__).resolve().parent.parent


def release_dir() -> Path:
    """The cargo release output folder (honours CARGO_TARGET_DIR)."""
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    if not target.is_absolute():
        target = REPO / target
    return target / "release"


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture(scope="session")
def release_bin() -> Path:
    path = release_dir()
    if not (path / "brace").exists():
        pytest.fail(f"{path / 'brace'} is missing: build with `cargo build --release --workspace` first")
    return path


#: The scenarios the FMU tests pack (method proposed).
SCENARIOS = ["heavy-lift", "blasting-a", "blasting-b"]


@dataclass
class Packed:
    fmu: Path
    identifier: str
    unzipped: Path
    model: fmpy.model_description.ModelDescription

    @property
    def vr(self) -> dict[str, int]:
        return {v.name: v.valueReference for v in self.model.modelVariables}

    def cross_check(self, suffix: str) -> Path:
        return self.fmu.parent / f"{self.identifier}{suffix}"

    def size(self, name: str) -> int:
        """The number of elements of a variable (1 for a scalar; FMI 3.0 arrays have more)."""
        v = next(v for v in self.model.modelVariables if v.name == name)
        return int(v.dimensions[0].start) if v.dimensions else 1


def pack(release_bin: Path, repo: Path, folder: Path, name: str, *extra: str) -> Packed:
    """`brace fmu` of one shipped scenario (method proposed, `extra` arguments), unzipped."""
    fmu = folder / f"{name}.fmu"
    subprocess.run(
        [str(release_bin / "brace"), "fmu", str(repo / "robots" / "scenarios" / f"{name}.toml"), "-o", str(fmu), *extra],
        check=True, capture_output=True, text=True, timeout=300,
    )
    model = fmpy.read_model_description(str(fmu))
    unzipped = Path(fmpy.extract(str(fmu), unzipdir=str(folder / "unzipped")))
    return Packed(fmu, model.coSimulation.modelIdentifier, unzipped, model)


@pytest.fixture(scope="session")
def packed(release_bin: Path, repo: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Packed]:
    """`brace fmu` of every scenario (method proposed), unzipped once."""
    return {name: pack(release_bin, repo, tmp_path_factory.mktemp(name), name) for name in SCENARIOS}
