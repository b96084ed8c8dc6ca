#!/usr/bin/env bash
# Set up a virtual environment with gaitlab and its development extras, then run the whole
# test suite: lint (ruff), types (mypy) and pytest. This is the README's test command and
# exactly what CI runs.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv
.venv/bin/python -m pip install -q --disable-pip-version-check -e '.[dev]'
.venv/bin/ruff check gaitlab tests examples benchmarks scripts cli.py
.venv/bin/mypy
.venv/bin/python -m pytest -q "$@"
