"""The console's lines about a measured walk, shared by ``analyze`` and ``metrics``."""

from __future__ import annotations

from typing import Any

__all__ = ["key_numbers"]


def _number(value: Any, fmt: str) -> str:
    return format(value, fmt) if isinstance(value, int | float) else "n/a"


def key_numbers(summary: dict[str, Any], /) -> str:
    """Valid cycles per side, cadence, speed and step length per side, from ``summary.json``.

    Means over the valid cycles, in the units printed; ``n/a`` where a number could not be
    measured. The report gives each with its spread and the number of cycles it rests on.
    """
    cycles = summary.get("n_cycles", {})
    params = summary.get("parameters", {})
    cadence = params.get("cadence_steps_per_min", {}).get("both", {}).get("mean")
    step = params.get("step_length_m", {})
    left, right = (step.get(side, {}).get("mean") for side in ("left", "right"))
    speed = summary.get("speed", {})
    return (
        f"{cycles.get('valid_left', 0)}+{cycles.get('valid_right', 0)} valid cycles "
        f"(left+right), cadence {_number(cadence, '.1f')} steps/min, speed "
        f"{_number(speed.get('mean_m_s'), '.2f')} m/s ({speed.get('source', 'n/a')}), step "
        f"length left {_number(left * 100 if left is not None else None, '.1f')} / right "
        f"{_number(right * 100 if right is not None else None, '.1f')} cm"
    )
