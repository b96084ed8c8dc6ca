#!/usr/bin/env bash
# Set up a virtual environment with gaitlab and run the demo end to end on a simulated
# walker session. Outputs go to demo-output/.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv
.venv/bin/python -m pip install -q --disable-pip-version-check -e .
.venv/bin/gaitlab demo --out demo-output "$@"
