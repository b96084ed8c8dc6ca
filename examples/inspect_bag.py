"""Inspect a session bag, then stream its synchronised frame sets and filter a trajectory.

Run from a checkout: ``python examples/inspect_bag.py [SESSION.bag]``. Without an argument it
writes a small session first (two seconds of synthetic frames at 160×120) into a temporary
folder, so the example runs anywhere.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from gaitlab.bags.inspect import inspect_session
from gaitlab.bags.read import SessionReader
from gaitlab.bags.sync import iter_frame_sets
from gaitlab.bags.write import SessionBagWriter
from gaitlab.calibration import CameraCalibration, Rig, default_rig
from gaitlab.filters import lowpass, one_euro


def small_session(path: Path) -> None:
    """Write 60 frame sets of a moving blob, compressed, with a dropped gait frame."""
    base = default_rig()
    rig = Rig(
        *(
            CameraCalibration(
                name=c.name,
                intrinsics=c.intrinsics.scaled(160, 120),
                walker_from_camera=c.walker_from_camera,
            )
            for c in (base.posture, base.gait)
        )
    )
    yy, xx = np.mgrid[0:120, 0:160]
    with SessionBagWriter(path, rig=rig, compressed=True) as bag:
        for i in range(60):
            stamp = 1_700_000_000_000_000_000 + i * 33_333_333
            blob = (xx - 80 - 30 * np.sin(i / 5)) ** 2 + (yy - 60) ** 2 < 400
            depth = np.where(blob, 900, 2500).astype(np.uint16)
            color = np.repeat((blob * 200 + 30).astype(np.uint8)[:, :, None], 3, axis=2)
            for cam in ("posture_camera", "gait_camera"):
                if cam == "gait_camera" and i == 30:
                    continue  # a dropped frame: that frame set is lost
                bag.write_image(cam, "color", stamp, color)
                bag.write_image(cam, "depth", stamp + 2_000_000, depth)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("session", nargs="?", type=Path, help="a .bag file or ROS2 bag folder")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        session = args.session
        if session is None:
            session = Path(tmp) / "example.bag"
            small_session(session)
        print(inspect_session(session).to_text())

        # Stream the frame sets: here, track the centre of the near blob in the gait depth.
        stamps, centres = [], []
        with SessionReader(session) as reader:
            stream = iter_frame_sets(reader, threads=2)
            for fs in stream:
                depth = fs.gait_depth
                assert depth is not None
                near = (depth > 0) & (depth < 1500)
                cx = float(np.mean(np.nonzero(near)[1])) if near.any() else np.nan
                stamps.append(fs.time_ns)
                centres.append(cx)
        print(
            f"frame sets: {stream.stats.frame_sets}, dropped images: {stream.stats.dropped}, "
            f"rate {stream.stats.achieved_rate_hz:.2f} Hz"
        )
        t = (np.asarray(stamps) - stamps[0]) / 1e9
        x = np.asarray(centres)
        smooth = lowpass(x, time_s=t, cutoff_hz=3.0)
        causal = one_euro(x, time_s=t)
        print(
            f"blob centre, px: raw {x[10]:.1f}, zero-phase {smooth[10]:.1f}, "
            f"One-Euro {causal[10]:.1f}"
        )


if __name__ == "__main__":
    main()
