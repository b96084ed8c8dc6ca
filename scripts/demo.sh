#!/usr/bin/env bash
# Set up a virtual environment with gaitlab and run the demo end to end on a simulated
# walker session. Outputs go to demo-output/; running it again replaces the demo's own
# outputs there (and reuses the simulated session when nothing changed).
set -euo pipefail
cd "$(dirname "$0")/.."
[ -x .venv/bin/python ] || python3 -m venv .venv
# the video extra too: the README's `analyze … --video` and `gaitlab overlay` need it
.venv/bin/python -m pip install -q --disable-pip-version-check -e '.[video]'
.venv/bin/gaitlab demo --out demo-output "$@"
echo "The gaitlab command is .venv/bin/gaitlab; 'source .venv/bin/activate' puts it on the PATH" \
     "for the README's examples."
