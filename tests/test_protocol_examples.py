"""Every Python example of docs/protocol.md runs as written against the quick-start service."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

from service_proc import running_service


def examples(repo: Path) -> list[str]:
    text = (repo / "docs" / "protocol.md").read_text()
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_the_page_has_an_example_per_key(repo: Path) -> None:
    blocks = "\n".join(examples(repo))
    for key in ["state", "command", "step", "config", "reset", "reference", "wrench", "status", "alive"]:
        assert f"brace/sawyer/{key}" in blocks or f"brace/*/{key}" in blocks, key


def test_examples_run(release_bin: Path, repo: Path) -> None:
    args = ["--scenario", str(repo / "robots" / "scenarios" / "heavy-lift.toml"), "--method", "proposed-descent", "--robot-id", "sawyer"]
    with running_service(release_bin, args) as port:
        env = dict(os.environ, BRACE_ENDPOINT=f"tcp/127.0.0.1:{port}")
        for i, code in enumerate(examples(repo)):
            run = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
            assert run.returncode == 0, f"example {i} of docs/protocol.md failed:\n{code}\n{run.stderr}"
