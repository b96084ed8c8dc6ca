"""The walker's odometry (``nav_msgs/Odometry``) from a session bag, as a table.

The metrics engine takes the walker's forward speed from here when a bag has it (gait speed
is then measured by the walker, not inferred from the feet).
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
import pandas as pd

from gaitlab.bags.read import SessionReader
from gaitlab.errors import BagError

__all__ = ["ODOMETRY_COLUMNS", "read_odometry"]

log = logging.getLogger(__name__)

ODOMETRY_TYPE = "nav_msgs/msg/Odometry"
"""The message type of the odometry topic (rosbags' name; ROS1's ``nav_msgs/Odometry``)."""
ODOMETRY_COLUMNS = ("stamp_ns", "linear_x_m_s", "linear_y_m_s", "angular_z_rad_s")
"""Columns of the odometry table: header stamp (ns) and the twist in the walker frame."""


def read_odometry(reader: SessionReader, /) -> pd.DataFrame | None:
    """Read the odometry topic of an open session.

    Parameters
    ----------
    reader : SessionReader
        An open session; its ``topics.odom`` names the topic (``None``: none is read).

    Returns
    -------
    DataFrame or None
        :data:`ODOMETRY_COLUMNS`, sorted by stamp; ``None`` when the bag has no odometry.
    """
    topic = reader.topics.odom
    if not topic:
        return None
    conns = [c for c in reader.reader.connections if c.topic == topic]
    if not conns:
        return None
    wrong = [c.msgtype for c in conns if c.msgtype != ODOMETRY_TYPE]
    if wrong:
        raise BagError(
            f"odometry topic {topic} in {reader.name} is {wrong[0]}, expected {ODOMETRY_TYPE}"
        )
    rows: list[tuple[int, float, float, float]] = []

    def failure(err: BaseException) -> str:
        return f"{reader.name}: cannot read odometry topic {topic}: {err}"

    for _, _, msg in reader.read_messages(conns, failure=failure):
        odom: Any = msg
        stamp, twist = odom.header.stamp, odom.twist.twist
        rows.append((
            int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec),
            float(twist.linear.x), float(twist.linear.y), float(twist.angular.z),
        ))
    if len(rows) < 2:
        log.warning(
            "%s: odometry topic %s has %d message(s); not used", reader.name, topic, len(rows)
        )
        return None
    table = pd.DataFrame(rows, columns=list(ODOMETRY_COLUMNS))
    table = table.sort_values("stamp_ns", kind="stable").reset_index(drop=True)
    if not np.isfinite(table[list(ODOMETRY_COLUMNS[1:])].to_numpy()).all():
        raise BagError(f"odometry topic {topic} in {reader.name} has non-finite twist values")
    return table
