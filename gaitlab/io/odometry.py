"""The walker's odometry (``nav_msgs/Odometry``) from a session bag, as a table.

The metrics engine takes the walker's forward speed from here when a bag has it (gait speed
is then measured by the walker, not inferred from the feet).
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
import pandas as pd

from gaitlab.errors import BagError
from gaitlab.io.bagread import SessionReader

__all__ = ["ODOMETRY_COLUMNS", "read_odometry"]

log = logging.getLogger(__name__)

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
    bag = reader.reader
    conns = [c for c in bag.connections if c.topic == topic]
    if not conns:
        return None
    rows: list[tuple[int, float, float, float]] = []
    try:
        for conn, _, raw in bag.messages(connections=conns):
            msg: Any = bag.deserialize(raw, conn.msgtype)
            st = msg.header.stamp
            tw = msg.twist.twist
            rows.append(
                (
                    int(st.sec) * 1_000_000_000 + int(st.nanosec),
                    float(tw.linear.x),
                    float(tw.linear.y),
                    float(tw.angular.z),
                )
            )
    except (AttributeError, ValueError, KeyError, AssertionError) as err:
        raise BagError(
            f"odometry topic {topic} in {reader.name} is not nav_msgs/Odometry as expected ({err})"
        ) from err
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
