#!/usr/bin/env bash
# Creates (or refreshes) the project's Python virtual environment in .venv with the pinned
# versions of py-harness/requirements.txt and py-harness/constraints.txt, plus the harness package
# (py-harness/src). Prints the venv's python.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=.venv
stamp="$venv/.brace-requirements"
want=$(cat py-harness/requirements.txt py-harness/constraints.txt | sha256sum | cut -d' ' -f1)
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv" >&2
fi
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
    "$venv/bin/python" -m pip install -q --disable-pip-version-check \
        -r py-harness/requirements.txt -c py-harness/constraints.txt >&2
    echo "$want" > "$stamp"
fi
# The harness package itself (py-harness/src/brace_harness), importable from this checkout: a .pth
# path entry (what an editable install amounts to, without needing build tools in the venv).
site=$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
echo "$PWD/py-harness/src" > "$site/brace_harness.pth"
echo "$PWD/$venv/bin/python"
