#!/usr/bin/env bash
# Set up a virtual environment with gaitlab and run the demo end to end on a simulated
# walker session. Outputs go to demo-output/; running it again replaces the demo's own
# outputs there (and reuses the simulated session when nothing changed).
set -euo pipefail
cd "$(dirname "$0")/.."
[ -x .venv/bin/python ] || python3 -m venv .venv
.venv/bin/python -m pip install -q --disable-pip-version-check -e .
.venv/bin/gaitlab demo --out demo-output "$@"
