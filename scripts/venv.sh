#!/usr/bin/env bash
# Creates (or refreshes) the project's Python virtual environment in .venv with the pinned
# versions of py-harness/requirements.txt and py-harness/constraints.txt. Prints the venv's python.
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
echo "$PWD/$venv/bin/python"
