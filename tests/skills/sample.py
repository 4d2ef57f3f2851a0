"""Skill parts for the store's tests: every allowed dtype and shape, each value a function of a seed."""

from __future__ import annotations

from typing import Any

import numpy as np


def sample_meta(seed: int = 0) -> dict[str, Any]:
    """A meta document as a skill would hand it over (with a tuple, which JSON turns into a list)."""
    return {
        "summary": {
            "duration_s": 10.0 + seed,
            "phases": [
                {"t0": 0.0, "t1": 2.5, "contacts": [{"role": "thumb", "finger": "thumb", "state": "fixed"}]},
                {
                    "t0": 2.5,
                    "t1": 10.0,
                    "contacts": [{"role": "opposing", "finger": "index", "state": "sliding"}],
                },
            ],
            "object_path_length_m": 0.012,
            "object_rotation_deg": 14.5,
            "total_normal_n": {"min": 0.4, "max": 2.25},
        },
        "provenance": {"recording": f"demo{seed}.h5", "user": "ann", "hand": "human", "calibration": 2},
        "contact_model": ("point", "friction"),
        "mu": 0.25,
        "mass_kg": None,
    }


def sample_arrays(seed: int = 0, n_samples: int = 50) -> dict[str, np.ndarray]:
    """Arrays of every allowed dtype, including a 0-d, an empty and a big-endian one."""
    rng = np.random.default_rng(seed)
    return {
        "t_s": np.linspace(0.0, 10.0, n_samples),
        "p_object": rng.standard_normal((n_samples, 3)),
        "c_n": rng.uniform(0.1, 2.0, (n_samples, 4)).astype(">f8"),
        "phase_index": rng.integers(0, 3, n_samples),
        "in_contact": rng.random((n_samples, 4)) > 0.5,
        "state": rng.integers(0, 3, (n_samples, 4)).astype(np.uint8),
        "mass_kg": np.array(0.05 + seed),
        "no_slips": np.zeros((0, 3)),
    }


def sample_tags(seed: int = 0) -> dict[str, str]:
    return {
        "task": "pen-slide",
        "object": "pen",
        "user": f"user{seed % 3}",
        "hand": "human",
        "take": str(seed),
    }
