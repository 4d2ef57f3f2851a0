"""The object's turn, truth and touch estimate, as a recording's optional series for the replay's plot.

The rotation run writes one sample per controller sample (:func:`record_rotation`);
:func:`rotation_series` reads it back, strided to a plot's size, and None for a
recording without it (those of ``sim grasp``, and every one written before).
"""

from __future__ import annotations

import h5py
import numpy as np

from dexskill.sim import Recorder
from dexskill.sim.recording_series import read_series

ROTATION_SERIES = "object_rotation_deg"
"""The series' name: (k, 2), the true turn and the tactile estimate [deg], NaN where unknown."""


def record_rotation(
    recorder: Recorder, t_s: float, true_angle_rad: float, estimated_angle_rad: float
) -> None:
    """Append the object's turn to the open episode's optional series.

    Args:
        recorder: the recorder, an episode open.
        t_s: the simulation time [s].
        true_angle_rad: the object's true turn since the rotation began [rad].
        estimated_angle_rad: the controller's touch-only estimate of it [rad]; NaN where none.

    Raises:
        ConfigError: no episode is open.
        StoreError: the series cannot be written.
    """
    recorder.append_series(
        ROTATION_SERIES,
        t_s,
        np.degrees([true_angle_rad, estimated_angle_rad]),
        unit="deg",
        frame="object",
        description="the object's turn since the rotation began: the truth, then the touch-only estimate",
    )


def rotation_series(episode: h5py.Group, max_points: int) -> tuple[np.ndarray, np.ndarray] | None:
    """The episode's recorded turn, at most ``max_points`` samples, evenly strided.

    Args:
        episode: the episode's group, open for reading.
        max_points: most samples returned (> 0).

    Returns:
        The times [s] (k,) and the truth and the estimate [deg] (k, 2); None when the episode
        holds no such series, or one of another shape.
    """
    found = read_series(episode, ROTATION_SERIES)
    if found is None or found[1].shape[1:] != (2,) or len(found[0]) == 0:
        return None
    t_s, values = found
    rows = slice(0, len(t_s), max(1, -(-len(t_s) // max_points)))
    return t_s[rows], values[rows]
