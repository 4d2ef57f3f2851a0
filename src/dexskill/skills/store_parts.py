"""A skill's parts as the store keeps them: checked meta, arrays and tags, their hash and blob.

The store does not know the skill model: a skill hands it ``meta`` (a JSON
document with a ``summary`` and a ``provenance``), ``arrays`` (named numpy
arrays) and ``tags`` (str → str). The content hash covers meta and arrays and
not the blob's compression, so a skill has one hash wherever it is stored.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import struct
import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import zstandard

from dexskill.core.errors import ConfigError, StoreError
from dexskill.core.io import check_name

ARRAY_DTYPES: tuple[np.dtype[Any], ...] = (
    np.dtype("<f8"),
    np.dtype("<i8"),
    np.dtype("|u1"),
    np.dtype("|b1"),
)
"""The dtypes an array may have (float64, int64, uint8, bool), stored little-endian."""

SUMMARY_NUMBERS = ("duration_s", "object_path_length_m", "object_rotation_deg")
"""The numbers ``meta["summary"]`` must hold, besides ``phases`` and ``total_normal_n``."""

TAG_VALUE_MAX_CHARS = 256
BLOB_FORMAT = 2
"""The first byte of every blob written: the framing below with a zstd stream (format 1, still
read, had a zlib stream)."""

ZSTD_LEVEL = 1
"""zstd's level for the high byte planes: 4× faster than zlib's level 1 on the benchmark's
skills, and its output 18 % smaller."""

_ZLIB_FORMAT = 1

_TAG_VALUE = re.compile(r"[^\x00-\x1f\x7f]{1," + str(TAG_VALUE_MAX_CHARS) + "}")


@dataclass(frozen=True)
class SkillParts:
    """A skill as the store sees it, checked and in canonical form.

    Attributes:
        meta: the JSON document, as `canonical_json` reads back.
        arrays: name → C-contiguous little-endian array, in name order.
        tags: key → value, in key order.
        hash: sha256 (hex) of meta and arrays, see `content_hash`.
    """

    meta: dict[str, Any]
    arrays: dict[str, np.ndarray]
    tags: dict[str, str]
    hash: str


def canonical_json(value: Any) -> str:
    """``value`` as compact JSON with sorted keys: the text the hash and the store use.

    Args:
        value: a JSON-able value (checked by `check_parts`).

    Returns:
        The text.
    """
    return json.dumps(value, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False)


def _check_text(text: str, where: str) -> None:
    """Refuse a lone surrogate: JSON's "\\ud800" escape or h5py's decoding makes one, and
    SQLite, which stores UTF-8, cannot take it (a UnicodeEncodeError in the insert)."""
    try:
        text.encode("utf-8")
    except UnicodeEncodeError as exc:
        raise ConfigError(
            f"{where} holds a lone surrogate (U+{ord(text[exc.start]):04X}); allowed: Unicode text"
        ) from None


def _check_json(value: Any, where: str) -> None:
    if isinstance(value, str):
        _check_text(value, where)
        return
    if value is None or isinstance(value, bool | int):
        return
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ConfigError(f"{where} is {value}; allowed: a finite number (JSON has no NaN or inf)")
        return
    if isinstance(value, list | tuple):
        for i, item in enumerate(value):
            _check_json(item, f"{where}[{i}]")
        return
    if isinstance(value, dict):
        for key, item in value.items():
            if not isinstance(key, str):
                raise ConfigError(f"{where} has the key {key!r}; allowed: str keys only")
            _check_text(key, f"{where}: a key")
            _check_json(item, f"{where}[{key!r}]")
        return
    raise ConfigError(
        f"{where} is a {type(value).__name__}; allowed: str, int, float, bool, None, list or dict"
    )


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def check_meta(meta: Mapping[str, Any]) -> dict[str, Any]:
    """Meta checked and made canonical (tuples become lists).

    Args:
        meta: a dict with ``summary`` (``duration_s``, ``phases``, ``object_path_length_m``,
            ``object_rotation_deg``, ``total_normal_n`` {``min``, ``max``}) and ``provenance``.

    Returns:
        The canonical copy.

    Raises:
        ConfigError: a value is not JSON-able or a summary field is missing or of the wrong type;
            the message names the field.
    """
    if not isinstance(meta, Mapping):
        raise ConfigError(f"meta is a {type(meta).__name__}; allowed: a dict")
    _check_json(dict(meta), "meta")
    summary = meta.get("summary")
    if not isinstance(summary, Mapping):
        raise ConfigError("meta['summary'] is missing; it must be a dict (see docs/skills.md)")
    for key in SUMMARY_NUMBERS:
        if not _is_number(summary.get(key)):
            raise ConfigError(f"meta['summary'][{key!r}] must be a number, got {summary.get(key)!r}")
    if not isinstance(summary.get("phases"), list | tuple):
        raise ConfigError("meta['summary']['phases'] must be a list of phases")
    normal = summary.get("total_normal_n")
    # null where no sample had feasible forces (a grasp that leans on the palm, say).
    bounds = (normal.get("min"), normal.get("max")) if isinstance(normal, Mapping) else (0, "")
    if not all(b is None or _is_number(b) for b in bounds) or (bounds[0] is None) != (bounds[1] is None):
        raise ConfigError(
            "meta['summary']['total_normal_n'] must be {'min': number, 'max': number} [N] (both null "
            "when no sample has feasible forces)"
        )
    if not isinstance(meta.get("provenance"), Mapping):
        raise ConfigError("meta['provenance'] is missing; it must be a dict (source, user, hand, ...)")
    canonical: dict[str, Any] = json.loads(canonical_json(meta))
    return canonical


def check_array(name: str, value: Any) -> np.ndarray:
    """One array in the stored form: an allowed dtype, little-endian, C-contiguous.

    Args:
        name: its name, for messages.
        value: a numpy array (or a numpy scalar, stored with shape ()).

    Returns:
        The array (a copy where the byte order or layout had to change).

    Raises:
        ConfigError: not a numpy array, or its dtype is not float64, int64, uint8 or bool.
    """
    if not isinstance(value, np.ndarray | np.generic):
        raise ConfigError(f"array {name!r} is a {type(value).__name__}; allowed: a numpy array")
    value = np.asarray(value)
    dtype = value.dtype.newbyteorder("<") if value.dtype.byteorder == ">" else value.dtype
    if dtype not in ARRAY_DTYPES:
        raise ConfigError(f"array {name!r} has dtype {value.dtype}; allowed: float64, int64, uint8, bool")
    return np.asarray(value, dtype=dtype, order="C")  # ascontiguousarray would make a 0-d array 1-d


def check_tags(tags: Mapping[str, str]) -> dict[str, str]:
    """Tags checked, in key order.

    Args:
        tags: key → value; a key is a name (letters, digits, ``.``, ``_``, ``-``), a value
            1-256 characters without control characters.

    Returns:
        The tags sorted by key.

    Raises:
        ConfigError: a key or value is not allowed; the message names it.
    """
    checked = {}
    for key, value in tags.items():
        check_name(str(key), what="tag key")
        if not (isinstance(value, str) and _TAG_VALUE.fullmatch(value)):
            raise ConfigError(
                f"tag {key}={value!r} is not allowed: the value must be 1-{TAG_VALUE_MAX_CHARS} "
                "characters without control characters"
            )
        _check_text(value, f"tag {key}")
        checked[key] = value
    return dict(sorted(checked.items()))


def content_hash(meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray]) -> str:
    """sha256 (hex) of the canonical JSON of meta, then of each array by name.

    For each array, in sorted name order: the canonical JSON of ``[name, dtype, shape]``
    and its little-endian C-order bytes. Every part ends with a newline.

    Args:
        meta: canonical meta (from `check_meta`).
        arrays: arrays in the stored form (from `check_array`).

    Returns:
        64 hex digits.
    """
    h = hashlib.sha256()
    h.update(canonical_json(meta).encode() + b"\n")
    for name in sorted(arrays):
        a = arrays[name]
        h.update(canonical_json([name, a.dtype.str, list(a.shape)]).encode() + b"\n")
        h.update(a.reshape(-1).view(np.uint8).data)  # the bytes themselves, not a copy
        h.update(b"\n")
    return h.hexdigest()


def check_parts(
    meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray], tags: Mapping[str, str]
) -> SkillParts:
    """Every part checked, made canonical and hashed.

    Args:
        meta: the JSON document (see `check_meta`).
        arrays: name → numpy array; names as `core.io.check_name` allows.
        tags: key → value (see `check_tags`).

    Returns:
        The parts with their hash.

    Raises:
        ConfigError: a part is not allowed; the message names it.
    """
    canonical_meta = check_meta(meta)
    stored = {check_name(n, what="array name"): check_array(n, arrays[n]) for n in sorted(arrays)}
    return SkillParts(canonical_meta, stored, check_tags(tags), content_hash(canonical_meta, stored))


def _raw_planes(dtype: np.dtype[Any]) -> int:
    """How many low byte planes of ``dtype`` are stored uncompressed: six of a float64's, none of the rest.

    A float64's top two bytes hold its sign, exponent and first 4 mantissa bits,
    which repeat along a smooth signal; the 48 bits below carry a measured or
    computed value's noise, which zlib does not shrink and where it spent most of its time.
    """
    return dtype.itemsize - 2 if dtype.kind == "f" else 0


def pack_arrays(arrays: Mapping[str, np.ndarray]) -> bytes:
    """Arrays as one compressed, deterministic blob.

    Each array is split into byte planes (all first bytes of its little-endian
    elements, then all second bytes, ...). The high planes, where a float's sign,
    exponent and leading mantissa repeat, go through zstd (`ZSTD_LEVEL`); a
    float64's six low planes are kept as they are (`_raw_planes`).
    Framing: the format byte (`BLOB_FORMAT`); a 4-byte little-endian length and the
    header (canonical JSON ``[[name, dtype, shape], ...]``); a 4-byte length and the
    zstd frame of every array's high planes; every array's low planes.

    Args:
        arrays: arrays in the stored form, in name order.

    Returns:
        The blob.
    """
    header = canonical_json([[n, a.dtype.str, list(a.shape)] for n, a in arrays.items()]).encode()
    high, low = [], []
    for a in arrays.values():
        planes = a.reshape(-1).view(np.uint8).reshape(-1, a.itemsize).T
        k = _raw_planes(a.dtype)
        low.append(planes[:k].tobytes())
        high.append(planes[k:].tobytes())
    packed = zstandard.ZstdCompressor(level=ZSTD_LEVEL).compress(b"".join(high))
    return b"".join(
        [
            bytes([BLOB_FORMAT]),
            struct.pack("<I", len(header)),
            header,
            struct.pack("<I", len(packed)),
            packed,
            *low,
        ]
    )


def unpack_arrays(blob: bytes, *, source: str) -> dict[str, np.ndarray]:
    """The arrays of a blob made by `pack_arrays`, or by its format 1 (a zlib stream).

    Args:
        blob: the blob.
        source: where it came from (the store and the skill), for messages.

    Returns:
        name → array, in name order.

    Raises:
        StoreError: the blob is damaged or of an unknown format.
    """
    try:
        if not blob or blob[0] not in (BLOB_FORMAT, _ZLIB_FORMAT):
            raise ValueError(f"unknown blob format {blob[:1]!r}, expected {_ZLIB_FORMAT} or {BLOB_FORMAT}")
        (n_header,) = struct.unpack_from("<I", blob, 1)
        header = json.loads(blob[5 : 5 + n_header])
        (n_packed,) = struct.unpack_from("<I", blob, 5 + n_header)
        start = 9 + n_header
        stream = blob[start : start + n_packed]
        high = zlib.decompress(stream) if blob[0] == _ZLIB_FORMAT else _unzstd(stream)
        low = memoryview(blob)[start + n_packed :]
        arrays = {}
        at_high = at_low = 0
        for name, dtype_str, shape in header:
            dtype = np.dtype(dtype_str)
            if dtype not in ARRAY_DTYPES:
                raise ValueError(f"array {name!r} has dtype {dtype}")
            count, k = math.prod(shape), _raw_planes(dtype)
            planes = np.empty((dtype.itemsize, count), np.uint8)
            planes[:k] = np.frombuffer(low, np.uint8, count=k * count, offset=at_low).reshape(k, count)
            n_high = (dtype.itemsize - k) * count
            planes[k:] = np.frombuffer(high, np.uint8, count=n_high, offset=at_high).reshape(
                dtype.itemsize - k, count
            )
            arrays[name] = planes.T.copy().view(dtype).reshape(shape)
            at_low += k * count
            at_high += n_high
        if at_high != len(high) or at_low != len(low):
            raise ValueError(f"{len(high) - at_high + len(low) - at_low} bytes after the last array")
    except (ValueError, TypeError, KeyError, struct.error, zlib.error, zstandard.ZstdError) as exc:
        raise StoreError(f"{source}: the arrays' blob is damaged ({exc})") from None
    return arrays


def _unzstd(frame: bytes) -> bytes:
    """A zstd frame's content; the frame carries its size (``ZstdCompressor.compress`` writes it)."""
    return zstandard.ZstdDecompressor().decompress(frame)
