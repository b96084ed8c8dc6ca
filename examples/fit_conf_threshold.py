"""Fit a 2D-Stage's confidence threshold on held-out session caches and write it to its contract.

Run: ``.venv/bin/python examples/fit_conf_threshold.py MODELS_FOLDER TEST_CACHES [--dry-run]``

Prints the fit (gaitlab.train.calibrate.fit_conf_threshold) as JSON; without ``--dry-run`` also
stores the threshold in ``MODELS_FOLDER/pose2d.onnx``, where ``gaitlab analyze`` reads it.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from gaitlab.errors import GaitlabError
from gaitlab.train.calibrate import fit_conf_threshold, write_conf_threshold


def main(argv: list[str]) -> int:
    if len(argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    models, test = Path(argv[1]), Path(argv[2])
    try:
        fit = fit_conf_threshold(models, [test])
        print(json.dumps(fit, indent=1))
        if "--dry-run" not in argv:
            write_conf_threshold(models / "pose2d.onnx", fit)
    except GaitlabError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
