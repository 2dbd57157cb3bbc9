"""`python -m brace_harness`: see cli.py."""

import sys

from .cli import main

sys.exit(main())
