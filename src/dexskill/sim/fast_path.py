"""The world's compiled per-period work (:mod:`dexskill.sim.kernels`): the tactile frames and the record row.

:class:`FastPath` holds the kernels' inputs, grouped as the kernels name them
(:class:`~dexskill.sim.kernels.MujocoViews`, :class:`~dexskill.sim.kernels.PadAddresses`, …),
and the arrays it writes. The world reads its frames, ground truth and counts
from those arrays; ``WorldConfig(compiled=False)`` runs the numpy reference
instead, and the tests hold the two equal.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from dexskill.devices.tactile import COLUMNS, ROWS, texel_centres_pad
from dexskill.hands.allegro import FINGERS
from dexskill.sim import kernels
from dexskill.sim.recorder import Recorder
from dexskill.sim.scene import PAD_CONTACT_SLOTS
from dexskill.sim.step_schema import PACKED_FIELDS, STEP_FIELDS
from dexskill.sim.tactile_synthesis import TactileSynthesizer

NOISE_BLOCK = 256
"""Control periods of tactile noise drawn at once (the same stream as drawing period by period)."""

PadSums = tuple[np.ndarray, np.ndarray, np.ndarray]
"""Per pad: normal force [N] (P,), of it on the sensing area [N] (P,), contact point (world) [m] (P, 3)."""


def record_offsets() -> tuple[np.ndarray, int]:
    """Where :func:`kernels.record_row` writes: each of its float fields' start, and the counts' start.

    Taken from :data:`~dexskill.sim.step_schema.PACKED_FIELDS`; a TypeError names a schema
    field the kernel does not write, or one it expects that the schema lacks or packs apart.
    """
    floats = tuple(spec.name for spec in STEP_FIELDS if spec.dtype == np.float64)
    if sorted(floats) != sorted(kernels.RECORD_FLOAT_FIELDS):
        raise TypeError(
            f"STEP_FIELDS float fields {floats} differ from those kernels.record_row writes "
            f"{kernels.RECORD_FLOAT_FIELDS}"
        )
    counts = PACKED_FIELDS["tactile_counts"]
    if counts.spec.dtype != np.uint16 or len({PACKED_FIELDS[name].pack for name in floats}) != 1:
        raise TypeError("kernels.record_row writes one float64 row and one uint16 row of counts")
    offsets = np.array([PACKED_FIELDS[name].start for name in kernels.RECORD_FLOAT_FIELDS], dtype=np.int64)
    return offsets, counts.start


_RECORD_OFFSETS, _COUNTS_OFFSET = record_offsets()  # a schema the kernel cannot write fails at import
_FLOAT_PACK = PACKED_FIELDS["t_s"].pack
_COUNTS_PACK = PACKED_FIELDS["tactile_counts"].pack


class FastPath:
    """The compiled per-period work of a world with an object: its kernel inputs, its outputs, its noise.

    The MuJoCo views stay valid for the data's life: MuJoCo never moves an MjData's arrays.

    Args:
        model, data: the world's MuJoCo model and data.
        synth: the world's tactile synthesiser.
        pad_sites: the pads' sites (P,).
        object_body, object_qpos, object_qvel: the object's body and free joint's addresses.
        q_target: the world's servo targets (16,), read each period (it is updated in place).
        noise_std_n: the tactile noise [N].
        rng: the world's random stream; the noise is drawn from it a block of periods at a time.
        exact_pad_sums: the pads' sums from MuJoCo's contact list, for a period on which a pad
            touched more often than its sensor holds.
        slots: contacts per pad sensor; fewer than the scene's make every touch fall back (tested).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        synth: TactileSynthesizer,
        *,
        pad_sites: np.ndarray,
        object_body: int,
        object_qpos: int,
        object_qvel: int,
        q_target: np.ndarray,
        noise_std_n: float,
        rng: np.random.Generator,
        exact_pad_sums: Callable[[], PadSums],
        slots: int = PAD_CONTACT_SLOTS,
    ) -> None:
        self._data = data
        self._rng = rng
        self._exact_pad_sums = exact_pad_sums
        sensor_adr = [model.sensor_adr[model.sensor(f"{f.label}_pad_contacts").id] for f in FINGERS]
        self.pads = kernels.PadAddresses(
            sensor_adr=np.array(sensor_adr, dtype=np.int64),
            sites=np.array(pad_sites, dtype=np.int64),
            sensor_slots=slots,
        )
        self.object = kernels.ObjectAddresses(int(object_body), int(object_qpos), int(object_qvel))
        self.mujoco = kernels.MujocoViews(
            data.sensordata, data.site_xpos, data.site_xmat, data.xpos, data.xmat
        )
        self.state = kernels.StateViews(
            data.qpos, data.qvel, data.qfrc_actuator, data.xmat, data.site_xpos, data.site_xmat
        )
        self.layer = kernels.PadLayerInputs(
            inv_counts=synth.inv_counts,
            k_area_n_per_m=synth.k_area_n_per_m,
            reach_m=synth.reach_m,
            samples_per_texel=synth.samples_per_texel,
            texel_centres=np.ascontiguousarray(texel_centres_pad().reshape(-1, 3)[:, :2]),
        )
        sums = np.zeros((len(FINGERS), 5))
        sums[:, 2:] = np.nan
        contacts = np.zeros((len(FINGERS), 4))
        contacts[:, :3] = np.nan
        self.outputs = kernels.PeriodOutputs(
            sums=sums,
            forces=np.zeros((len(FINGERS), ROWS * COLUMNS)),
            counts=np.zeros((len(FINGERS), ROWS * COLUMNS), dtype=np.uint16),
            contacts=contacts,
        )
        self.noise_std_n = noise_std_n
        self.noise = np.zeros((NOISE_BLOCK, len(FINGERS), ROWS * COLUMNS))  # standard normal draws
        self.noise_next = NOISE_BLOCK
        sources = kernels.RecordSources(
            q_target=q_target,
            contacts=contacts,
            counts=self.outputs.counts,
            sums=sums,
            pad_sites=self.pads.sites,
        )
        # The kernels take plain tuples (see kernels.MujocoViews): built once here.
        self._period_args = (
            tuple(self.mujoco),
            tuple(self.pads),
            tuple(self.object),
            tuple(synth.compiled_solid),
            tuple(self.layer),
        )
        self._outputs_arg = tuple(self.outputs)
        self._record_args = (tuple(self.state), tuple(self.object), tuple(sources))

    @property
    def pad_sums(self) -> PadSums:
        """The pads' sums of the last period, as views that each period overwrites."""
        sums = self.outputs.sums
        return sums[:, 0], sums[:, 1], sums[:, 2:]

    @property
    def counts(self) -> np.ndarray:
        """The last period's tactile counts (P, ROWS, COLUMNS) uint16, a view each period overwrites."""
        return self.outputs.counts.reshape(len(FINGERS), ROWS, COLUMNS)

    def tactile(self) -> None:
        """Contacts → pads → texels → noise → counts and tactile contacts, for this period."""
        noise = self._noise_row()
        if kernels.period(*self._period_args, self._outputs_arg, noise, self.noise_std_n, False):
            # More contacts on a pad than its sensor holds: take the sums from MuJoCo's contact list.
            total, sensed, points = self._exact_pad_sums()
            sums = self.outputs.sums
            sums[:, 0], sums[:, 1], sums[:, 2:] = total, sensed, points
            kernels.period(*self._period_args, self._outputs_arg, noise, self.noise_std_n, True)

    def _noise_row(self) -> np.ndarray:
        """This period's standard normal draws (4, texels), from the world's rng a block at a time.

        ``rng.normal(0, σ)`` is σ times ``rng.standard_normal()`` draw for draw, so the frames
        carry the same noise as the numpy path's, which draws period by period.
        """
        if self.noise_next == NOISE_BLOCK:
            if self.noise_std_n > 0:
                self._rng.standard_normal(out=self.noise)
            self.noise_next = 0
        row = self.noise[self.noise_next]
        self.noise_next += 1
        return row

    def record(self, recorder: Recorder) -> None:
        """This period's row, written straight into the recorder's buffers.

        Args:
            recorder: the world's recorder, with an episode open.
        """
        buffers, i = recorder.packed_row()
        kernels.record_row(
            buffers[_FLOAT_PACK], buffers[_COUNTS_PACK], i, self._data.time,
            _RECORD_OFFSETS, _COUNTS_OFFSET, *self._record_args,
        )  # fmt: skip
        recorder.commit_row()
