"""Small world dicts the tuner's tests share (``world_format`` v1 fields, read by ``world_from_dict``)."""

from __future__ import annotations


def room(name: str, start, goal, circles=()) -> dict:
    """A 6 m x 4 m room with the robot's start (x, y[, theta]), the goal (x, y) and discs (x, y, r)."""
    return {
        "name": name,
        "bounds": [0.0, 0.0, 6.0, 4.0],
        "start": list(start),
        "goal": list(goal),
        "circles": [list(c) for c in circles],
    }
