"""Start a `brace-service` on a free loopback port and stop it by its PID (SIGTERM, exit code 0)."""

from __future__ import annotations

import queue
import signal
import subprocess
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from conftest import free_port


@contextmanager
def running_service(release_bin: Path, args: list[str]) -> Iterator[int]:
    """Yields the port once the service has printed its `serving` line (at most 30 s)."""
    port = free_port()
    proc = subprocess.Popen(
        [str(release_bin / "brace-service"), *args, "--listen", f"tcp/127.0.0.1:{port}"],
        stdout=subprocess.PIPE, text=True,
    )
    try:
        lines: queue.Queue[str] = queue.Queue()
        threading.Thread(target=lambda: [lines.put(line) for line in proc.stdout], daemon=True).start()
        deadline = time.monotonic() + 30
        while True:
            line = lines.get(timeout=max(0.1, deadline - time.monotonic()))
            if line.startswith("serving"):
                assert f"tcp/127.0.0.1:{port}" in line, line
                break
        yield port
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=10) == 0, "brace-service exits 0 on SIGTERM"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
