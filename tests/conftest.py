"""Shared fixtures of the cross-language tests: where the repository and the release binaries are,
and free loopback ports. Every test that starts a process stops it by the PID it started."""

from __future__ import annotations

import os
import socket
from pathlib import Path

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
