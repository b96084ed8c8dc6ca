"""Simulate a walker session (ROS bag + ground truth), read it back and look at one frame set.

Run from a checkout::

    python examples/simulate_session.py OUT_DIR [--duration 3] [--image-size 320x240]

writes ``OUT_DIR/session.bag`` and ``OUT_DIR/session.truth/``, then reads the first frame set
back with rosbags and prints what the cameras saw and which keypoints each one sees.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader

from gaitlab.bags.images import decode_color, decode_depth
from gaitlab.simulate import CAMERA_KEYPOINTS, Scenario, simulate_session
from gaitlab.skeleton import CAMERAS, KEYPOINTS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, help="output folder")
    parser.add_argument("--duration", type=float, default=3.0, help="seconds")
    parser.add_argument("--image-size", default="320x240", help="WIDTHxHEIGHT (640x480 = real)")
    args = parser.parse_args()
    width, height = (int(v) for v in args.image_size.split("x"))
    scenario = Scenario(seed=3, duration_s=args.duration, speed_m_s=0.5, height_m=1.70,
                        impairments={"forward_lean": 0.5}, stamp_jitter_ms=1.5,
                        camera_offset_ms=5.0)
    truth = simulate_session(args.out / "session.bag", scenario, overwrite=True,
                             render_size=(width, height), progress=False)
    print(f"bag {truth.bag_path}, truth {truth.truth_dir}")
    print(f"{truth.meta['frame_slots']} frame sets, {len(truth.events)} true gait events")

    first: dict[str, np.ndarray] = {}
    with AnyReader([truth.bag_path]) as reader:
        for conn, _, raw in reader.messages():
            key = conn.topic
            if key in first or not key.endswith("image_raw"):
                continue
            msg = reader.deserialize(raw, conn.msgtype)
            first[key] = decode_depth(msg) if "/depth/" in key else decode_color(msg)
    for cam in CAMERAS:
        depth = first[f"/{cam}/depth/image_raw"]
        valid = depth > 0
        print(f"{cam}: colour {first[f'/{cam}/color/image_raw'].shape}, depth valid "
              f"{100 * valid.mean():.0f} %, median {np.median(depth[valid]):.0f} mm")
        row = truth.keypoints_2d.iloc[0]
        seen = [k for k in KEYPOINTS if row[f"{cam}_{k}_visible"] == 1]
        print(f"  sees {', '.join(seen) or 'nothing'} (meant for: "
              f"{', '.join(CAMERA_KEYPOINTS[cam])})")


if __name__ == "__main__":
    main()
