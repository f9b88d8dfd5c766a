"""Command line of the harnesses (see fuzz/__init__.py)."""

import sys

from fuzz.runner import main

sys.exit(main(sys.argv[1:]))
