"""Run gaitlab from a checkout without installing it: ``python cli.py …``."""

import sys

from gaitlab.cli import main

if __name__ == "__main__":
    sys.exit(main())
