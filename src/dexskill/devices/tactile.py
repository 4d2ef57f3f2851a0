"""The Weiss WTS-FT tactile fingertip frame (seed 001 §II, fig. 2).

A WTS-FT pad is a matrix of 4 × 8 square texels of 3.8 mm (15.2 × 30.4 mm).
Each texel reports a 12-bit count, 0 … 4095, for a normal force of 0 … 1.23 N.
Seed 001 treats the contact as a point: the barycentre of the contact region
and the sum of the texel forces. Pad frame (``pad``): origin at the centre of
the sensing area, x across (4 columns), y towards the tip (8 rows), z out of
the finger; ``counts`` are indexed ``[row, column]``, row 0 proximal, column
0 at −x (docs/world.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dexskill.core.config import MAX_MAGNITUDE, as_float
from dexskill.core.errors import ConfigError, SafetyStop

ROWS = 8
COLUMNS = 4
TEXEL_PITCH_M = 0.0038
FULL_SCALE_COUNTS = 4095
FULL_SCALE_FORCE_N = 1.23
NEWTONS_PER_COUNT = FULL_SCALE_FORCE_N / FULL_SCALE_COUNTS
PAD_WIDTH_M = COLUMNS * TEXEL_PITCH_M
PAD_LENGTH_M = ROWS * TEXEL_PITCH_M
DEFAULT_THRESHOLD_N = 0.01
"""Texels below this force are treated as noise when locating the contact (≈ 33 counts)."""


def texel_centres_pad() -> np.ndarray:
    """Texel centres in the pad frame [m], shape (ROWS, COLUMNS, 3), z = 0."""
    x = (np.arange(COLUMNS) - (COLUMNS - 1) / 2) * TEXEL_PITCH_M
    y = (np.arange(ROWS) - (ROWS - 1) / 2) * TEXEL_PITCH_M
    grid = np.zeros((ROWS, COLUMNS, 3))
    grid[..., 0] = x[None, :]
    grid[..., 1] = y[:, None]
    return grid


def quantise(forces_n: np.ndarray) -> np.ndarray:
    """Texel forces as 12-bit counts, rounded and saturated at full scale.

    Args:
        forces_n: texel forces [N], any shape.

    Returns:
        Counts 0 … 4095 (uint16), the shape of ``forces_n``.
    """
    # Clip before dividing so a huge force saturates instead of overflowing.
    counts = np.rint(np.clip(forces_n, 0.0, 2 * FULL_SCALE_FORCE_N) / NEWTONS_PER_COUNT)
    return np.minimum(counts, FULL_SCALE_COUNTS).astype(np.uint16)


_TEXEL_CENTRES = texel_centres_pad()
_TEXEL_CENTRES.setflags(write=False)
_TEXEL_CENTRES_FLAT = _TEXEL_CENTRES.reshape(-1, 3)


@dataclass(frozen=True, eq=False)
class TactileContact:
    """The point contact seed 001 reads from one frame.

    ``point_pad`` [m] is the force-weighted barycentre of the texels above the
    threshold, in the pad frame (z = 0); ``force_n`` the sum of their forces.
    ``saturated`` is true when any of those texels is at full scale: the force
    is then a lower bound.
    """

    point_pad: np.ndarray
    force_n: float
    n_texels: int
    saturated: bool

    def __post_init__(self) -> None:
        point = np.array(self.point_pad, dtype=float)
        if point.shape != (3,) or not np.all(np.isfinite(point)):
            raise ConfigError(f"point_pad must be a finite 3-vector [m], got {self.point_pad}")
        point.setflags(write=False)
        object.__setattr__(self, "point_pad", point)

    def point_in(self, T_frame_pad: np.ndarray) -> np.ndarray:
        """The contact point in another frame.

        Args:
            T_frame_pad: that frame's pose of the pad, shape (4, 4) [m].

        Returns:
            The point in that frame [m], shape (3,).

        Raises:
            ConfigError: ``T_frame_pad`` is not (4, 4).
        """
        T = np.asarray(T_frame_pad, dtype=float)
        if T.shape != (4, 4):
            raise ConfigError(f"T_frame_pad must be a 4x4 homogeneous transform, got shape {T.shape}")
        return np.asarray(T[:3, :3] @ self.point_pad + T[:3, 3])


@dataclass(frozen=True, eq=False)
class TactileFrame:
    """One WTS-FT reading: counts (ROWS, COLUMNS) in 0 … 4095 and a timestamp [s].

    A frame that is not finite, has the wrong shape or holds counts outside
    the 12-bit range is corrupt: constructing it raises ``SafetyStop`` so it
    never reaches a controller.
    """

    counts: np.ndarray
    timestamp_s: float = 0.0
    _forces_n: np.ndarray = field(init=False, repr=False, compare=False)
    _contacts: dict[float, TactileContact | None] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        raw = np.asarray(self.counts)
        if raw.shape != (ROWS, COLUMNS):
            raise SafetyStop(f"tactile frame must have shape ({ROWS}, {COLUMNS}), got {raw.shape}")
        if raw.dtype.kind not in "iuf":
            raise SafetyStop(
                f"tactile frame must hold numeric (integer or real) counts, got dtype {raw.dtype}"
            )
        if not np.all(np.isfinite(raw)):
            raise SafetyStop("tactile frame contains NaN or infinite counts")
        if raw.min() < 0 or raw.max() > FULL_SCALE_COUNTS:
            raise SafetyStop(f"tactile counts must lie in 0…{FULL_SCALE_COUNTS}, got {raw.min()}…{raw.max()}")
        if not np.all(raw == np.round(raw)):
            raise SafetyStop("tactile counts must be whole numbers")
        if not isinstance(self.timestamp_s, (int, float, np.integer, np.floating)) or not np.isfinite(
            self.timestamp_s
        ):
            raise SafetyStop(f"tactile frame timestamp must be a finite number [s], got {self.timestamp_s!r}")
        counts = raw.astype(np.uint16)
        counts.setflags(write=False)
        forces = counts * NEWTONS_PER_COUNT
        forces.setflags(write=False)
        object.__setattr__(self, "counts", counts)
        object.__setattr__(self, "timestamp_s", float(self.timestamp_s))
        object.__setattr__(self, "_forces_n", forces)
        object.__setattr__(self, "_contacts", {})

    @classmethod
    def from_forces(
        cls,
        forces_n: np.ndarray,
        timestamp_s: float = 0.0,
        *,
        noise_std_n: float = 0.0,
        rng: np.random.Generator | None = None,
    ) -> TactileFrame:
        """Quantise texel forces as the sensor would.

        Gaussian noise is added before quantisation; the result is rounded to
        counts and clipped to 0 … 4095, so a texel above 1.23 N reads full scale.

        Args:
            forces_n: texel forces [N], shape (ROWS, COLUMNS), each ≥ 0.
            timestamp_s: the frame's time [s].
            noise_std_n: standard deviation of the noise [N].
            rng: the noise source, needed when ``noise_std_n`` > 0.

        Returns:
            The frame.

        Raises:
            SafetyStop: forces of the wrong shape, not finite, or negative.
            ConfigError: a bad ``noise_std_n``, or noise without ``rng``.
        """
        forces = np.asarray(forces_n, dtype=float)
        if forces.shape != (ROWS, COLUMNS):
            raise SafetyStop(f"texel forces must have shape ({ROWS}, {COLUMNS}), got {forces.shape}")
        if not np.all(np.isfinite(forces)):
            raise SafetyStop("texel forces contain NaN or infinite values")
        if np.any(forces < 0):
            raise SafetyStop(f"texel forces must be ≥ 0 N (a pad cannot pull), got minimum {forces.min()}")
        if not (np.isfinite(noise_std_n) and noise_std_n >= 0):
            raise ConfigError(f"noise_std_n must be a finite value ≥ 0, got {noise_std_n}")
        if noise_std_n > 0:
            if rng is None:
                raise ConfigError("noise_std_n > 0 needs a numpy.random.Generator in rng")
            forces = forces + rng.normal(0.0, noise_std_n, size=forces.shape)
        return cls(quantise(forces), timestamp_s)

    @classmethod
    def stack_unchecked(cls, counts: np.ndarray, timestamp_s: float) -> tuple[TactileFrame, ...]:
        """One frame per pad from counts already known to be valid (a simulator's own).

        The same frames as the constructor would build pad by pad (without its
        checks), with one copy and one conversion to forces for all pads: the
        frames are read-only views into them.

        Args:
            counts: counts of P pads, shape (P, ROWS, COLUMNS), in 0 … 4095.
            timestamp_s: the frames' time [s].

        Returns:
            P frames.
        """
        c = counts.astype(np.uint16, copy=True)
        c.setflags(write=False)
        forces = c * NEWTONS_PER_COUNT
        forces.setflags(write=False)
        t = float(timestamp_s)
        frames = []
        for i in range(c.shape[0]):
            frame = object.__new__(cls)
            # A frozen dataclass: fill its instance dict directly, as object.__setattr__ would.
            vars(frame).update(counts=c[i], timestamp_s=t, _forces_n=forces[i], _contacts={})
            frames.append(frame)
        return tuple(frames)

    @classmethod
    def zeros(cls, timestamp_s: float = 0.0) -> TactileFrame:
        """A frame with no contact.

        Args:
            timestamp_s: the frame's time [s].

        Returns:
            A frame of zero counts.
        """
        return cls(np.zeros((ROWS, COLUMNS), dtype=np.uint16), timestamp_s)

    @property
    def forces_n(self) -> np.ndarray:
        """Texel forces [N], shape (ROWS, COLUMNS)."""
        return self._forces_n

    @property
    def total_force_n(self) -> float:
        """Sum of all texel forces [N] (seed 001's contact force, before thresholding)."""
        return float(self._forces_n.sum())

    @property
    def saturated_mask(self) -> np.ndarray:
        """Texels at full scale, shape (ROWS, COLUMNS), bool."""
        return np.asarray(self.counts >= FULL_SCALE_COUNTS)

    @property
    def saturated(self) -> bool:
        """True when any texel reads full scale: forces are then lower bounds."""
        return bool(self.saturated_mask.any())

    def contact(self, *, threshold_n: float = DEFAULT_THRESHOLD_N) -> TactileContact | None:
        r"""The point contact: the barycentre and the summed force of the texels above the threshold.

        .. math::

            F = \sum_{f_k > f_{th}} f_k, \qquad p = \frac{1}{F} \sum_{f_k > f_{th}} f_k \, p_k

        Args:
            threshold_n: texels at or below it [N] are noise and take no part.

        Returns:
            The contact, or None when no texel exceeds the threshold.

        Raises:
            ConfigError: ``threshold_n`` negative or not a finite number.
        """
        if not (type(threshold_n) is float and 0.0 <= threshold_n <= MAX_MAGNITUDE):  # the common case, fast
            threshold_n = as_float(threshold_n, "threshold_n", minimum=0.0, unit="N")
        # A frame is immutable, so its contact at a given threshold is computed once.
        if threshold_n in self._contacts:
            return self._contacts[threshold_n]
        result = self._locate(threshold_n)
        self._contacts[threshold_n] = result
        return result

    def _locate(self, threshold_n: float) -> TactileContact | None:
        forces = self._forces_n.ravel()
        active = forces > threshold_n
        n = int(np.count_nonzero(active))
        if n == 0:
            return None
        weights = forces * active
        force = float(weights.sum())
        point = (weights @ _TEXEL_CENTRES_FLAT) / force
        # A positive sum of finite texel forces gives a finite point: skip TactileContact's checks.
        point.setflags(write=False)
        contact = object.__new__(TactileContact)
        vars(contact).update(
            point_pad=point,
            force_n=force,
            n_texels=n,
            saturated=bool((self.counts.ravel()[active] >= FULL_SCALE_COUNTS).any()),
        )
        return contact
