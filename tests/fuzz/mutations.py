"""Strategies that turn a valid shipped file into the bad inputs a user can produce.

Three layers, each drawn by hypothesis:

- a *tree* (parsed TOML or JSON) gets keys deleted, renamed or added and
  values replaced: other types, extreme numbers, near-valid numbers scaled by
  a power of ten, odd strings (markup, NUL, non-ASCII, very long), huge lists;
- a *table* (CSV rows) gets columns deleted, renamed, made constant or
  collinear, cells replaced by odd tokens, rows deleted or repeated;
- the *bytes* of the result are encoded as a user's editor might: UTF-8, with
  a byte-order mark, UTF-16, a Latin-1 byte, CRLF, truncated, bytes flipped
  or inserted, or replaced by random bytes altogether.

Zero mutations is allowed, so every strategy also yields the valid file.
"""

from __future__ import annotations

import copy
import csv
import datetime
import io
import json
import math
from collections.abc import Sequence
from typing import Any

from hypothesis import strategies as st

EXTREME_FLOATS = (
    0.0,
    -0.0,
    1e-300,
    -1e-300,
    5e-324,
    35e-9,
    1e-3,
    1e6,
    1e6 + 1.0,
    1e20,
    -1e20,
    1e200,
    -1e200,
    1e300,
    1.7976931348623157e308,
    math.inf,
    -math.inf,
    math.nan,
)
EXTREME_INTS = (0, -1, 1, 2, 3, 64, 65, 100_000, 2**31, 2**40, 2**63 - 1, 2**63, -(2**63), 2**64, 10**30)
ODD_STRINGS = (
    "",
    " ",
    "[/x]",
    "[bold]x[/bold]",
    "\x00",
    "a\x00b",
    "two\nlines",
    "\r",
    "tab\there",
    "../x",
    "/",
    "a/b",
    "~nobody-here/x",
    "é",
    "名前",
    "🤖",
    "\u202e",
    "\ufeff",
    "x" * 10_000,
    "nan",
    "inf",
    "1e300",
    "-0",
    "%s%n",
    "{0}",
    "\\",
    '"',
    "\x7f",
)
DATES = (
    datetime.datetime(1979, 5, 27, 7, 32, tzinfo=datetime.UTC),
    datetime.datetime(1979, 5, 27, 7, 32),
    datetime.date(1979, 5, 27),
    datetime.time(7, 32),
)
SCALES = (0.0, -1.0, 1e-9, 1e-3, 0.5, 2.0, 1e3, 1e6, 1e20, 1e300)
"""Factors that move a valid number just or far out of range."""

_TEXT = st.text(st.characters(exclude_categories=("Cs",)), max_size=20)
"""Any text that UTF-8 can encode (no lone surrogates)."""


def weighted(draw: st.DrawFn, options: Sequence[tuple[int, st.SearchStrategy[Any]]]) -> Any:
    """Draw from one of ``options``, chosen with the given integer weights (shrinks to the first)."""
    # sampled_from draws about uniformly; st.integers would favour small numbers, hence the first option.
    pick = draw(st.sampled_from([i for i, (w, _) in enumerate(options) for _ in range(w)]))
    return draw(options[pick][1])


def position(draw: st.DrawFn, n: int) -> int:
    """An index in ``range(n)``, drawn about uniformly."""
    return int(draw(st.sampled_from(range(n))))


def edits(draw: st.DrawFn) -> int:
    """How many edits to make: mostly one or two, sometimes none (the valid file) or up to four."""
    return int(weighted(draw, [(1, st.just(0)), (5, st.just(1)), (3, st.just(2)), (1, st.integers(3, 4))]))


scalars = st.one_of(
    st.sampled_from(EXTREME_FLOATS),
    st.sampled_from(EXTREME_INTS),
    st.floats(),
    st.integers(-(2**70), 2**70),
    st.booleans(),
    st.sampled_from(ODD_STRINGS),
    _TEXT,
    st.sampled_from(DATES),
)
"""One value of any TOML type, biased to the extremes."""

huge_lists = st.sampled_from(
    (
        lambda: [0.0] * 1_000,
        lambda: [1.0] * 20_000,
        lambda: [[0.0, 0.01] for _ in range(10_000)],
        lambda: [[[]] for _ in range(1_000)],
        lambda: list(range(1_000)),
    )
).map(lambda make: make())
"""Long lists, built afresh for every draw (a later edit may change them in place)."""

values = st.recursive(
    scalars,
    lambda inner: st.lists(inner, max_size=6) | st.dictionaries(_TEXT, inner, max_size=4),
    max_leaves=12,
)
"""Any TOML value: a scalar, or lists and tables of them."""


def _slots(tree: Any) -> list[tuple[Any, Any]]:
    """Every (container, key or index) of the tree, depth first."""
    found: list[tuple[Any, Any]] = []
    items = tree.items() if isinstance(tree, dict) else enumerate(tree) if isinstance(tree, list) else ()
    for key, value in list(items):
        found.append((tree, key))
        found.extend(_slots(value))
    return found


def _swapped(draw: st.DrawFn, value: Any) -> Any:
    """The same value in another type: text, a list, a table, a bool, an int."""
    kind = draw(st.integers(0, 5))
    if kind == 0:
        return str(value)
    if kind == 1:
        return [value]
    if kind == 2:
        return {"value": value}
    if kind == 3:
        return bool(value) if not isinstance(value, dict | list) else True
    if kind == 4 and isinstance(value, float) and math.isfinite(value):
        return int(value)
    if kind == 4 and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return None if kind == 5 and isinstance(value, list) else value


def _near(draw: st.DrawFn, value: Any) -> Any:
    """A number scaled out of range, or every number of a list scaled alike."""
    factor = draw(st.sampled_from(SCALES))
    if isinstance(value, bool):
        return value
    if isinstance(value, float):
        return value * factor
    if isinstance(value, int):
        scaled = value * factor
        return int(scaled) if math.isfinite(scaled) else 2**64
    if isinstance(value, list):
        return [_near_item(v, factor) for v in value]
    return value


def _near_item(value: Any, factor: float) -> Any:
    if isinstance(value, list):
        return [_near_item(v, factor) for v in value]
    if isinstance(value, float):
        return value * factor
    return value


@st.composite
def mutated_tree(draw: st.DrawFn, base: dict[str, Any], vocabulary: Sequence[str] = ()) -> dict[str, Any]:
    """``base`` (a parsed document) after 0–4 random edits; ``vocabulary`` holds keys worth adding."""
    tree = copy.deepcopy(base)
    for _ in range(edits(draw)):
        slots = _slots(tree)
        if not slots:
            break
        # Mostly a leaf (a number, a string): the edits that get past the parser and the first checks.
        leaves = [(c, k) for c, k in slots if not isinstance(c[k], dict | list)]
        pool = leaves if leaves and weighted(draw, [(4, st.just(True)), (1, st.just(False))]) else slots
        container, key = pool[position(draw, len(pool))]
        op = draw(st.sampled_from(("delete", "replace", "near", "swap", "rename", "add", "list")))
        if op == "delete":
            del container[key]
        elif op == "replace":
            container[key] = draw(values)
        elif op == "near":
            container[key] = _near(draw, container[key])
        elif op == "swap":
            container[key] = _swapped(draw, container[key])
        elif op == "rename" and isinstance(container, dict):
            new = draw(st.sampled_from([*vocabulary, key.upper(), key + "_", " " + key, *ODD_STRINGS[:8]]))
            container[new] = container.pop(key)
        elif op == "add":
            target = container[key] if isinstance(container[key], dict) else container
            if isinstance(target, dict):
                target[draw(st.sampled_from([*vocabulary, "extra", *ODD_STRINGS[:8]]))] = draw(values)
            else:
                target.append(draw(values))
        elif op == "list":
            value = container[key]
            if isinstance(value, list):
                how = draw(st.integers(0, 3))
                container[key] = (
                    value[: position(draw, len(value) + 1)]
                    if how == 0
                    else value * draw(st.sampled_from((2, 3, 10, 1000)))
                    if how == 1
                    else [*value, draw(values)]
                    if how == 2
                    else draw(huge_lists)
                )
            else:
                container[key] = draw(huge_lists)
    return tree


# ---------------------------------------------------------------- TOML and JSON writers


def _toml_key(key: str) -> str:
    return _toml_string(key)


def _toml_string(text: str) -> str:
    out = []
    for ch in text:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def toml_value(value: Any) -> str:
    """A TOML value (inline tables and arrays for containers)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, datetime.date | datetime.time):
        return value.isoformat()
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_toml_key(str(k))} = {toml_value(v)}" for k, v in value.items()) + "}"
    return _toml_string(str(value))  # None and anything else TOML lacks: written as text


def toml_document(tree: dict[str, Any]) -> str:
    """A TOML document: scalar keys first, then ``[table]`` and ``[[array of tables]]`` sections."""
    lines: list[str] = []
    sections: list[str] = []
    for key, value in tree.items():
        if isinstance(value, dict):
            sections.append(f"[{_toml_key(key)}]")
            sections.extend(f"{_toml_key(k)} = {toml_value(v)}" for k, v in value.items())
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            for table in value:
                sections.append(f"[[{_toml_key(key)}]]")
                sections.extend(f"{_toml_key(k)} = {toml_value(v)}" for k, v in table.items())
        else:
            lines.append(f"{_toml_key(key)} = {toml_value(value)}")
    return "\n".join(lines + sections) + "\n"


def json_document(tree: Any) -> str:
    """JSON text; NaN and infinities as JavaScript's NaN/Infinity (Python's json reads them)."""
    return json.dumps(tree, default=str, indent=1)


# ---------------------------------------------------------------- CSV tables

CSV_TOKENS = (
    "nan",
    "inf",
    "-inf",
    "1e300",
    "-1e300",
    "1e400",
    "1e-300",
    "0",
    "-0.0",
    "720",
    "-720",
    "1e6",
    "",
    " ",
    "abc",
    "1,5",
    "0x10",
    "1_000",
    "١٢٣",
    "\x00",
    "[/x]",
    "é",
    "12 34",
)


def _column(rows: list[list[str]], draw: st.DrawFn) -> int | None:
    width = max((len(r) for r in rows), default=0)
    return position(draw, width) if width else None


def _number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


@st.composite
def mutated_table(draw: st.DrawFn, rows: list[list[str]]) -> list[list[str]]:
    """CSV rows (the header first) after 0–4 random edits."""
    table = [list(r) for r in rows]
    for _ in range(edits(draw)):
        if not table:
            break
        op = draw(
            st.sampled_from(
                (
                    "cell",
                    "delete_column",
                    "rename_column",
                    "constant_column",
                    "scale_column",
                    "collinear",
                    "swap_columns",
                    "delete_cell",
                    "add_cell",
                    "delete_rows",
                    "repeat_rows",
                    "duplicate_row",
                    "duplicate_header",
                )
            )
        )
        j = _column(table, draw)
        i = position(draw, len(table))
        if j is None:
            break
        if op == "cell" and j < len(table[i]):
            table[i][j] = draw(st.sampled_from(CSV_TOKENS) | _TEXT | st.floats().map(repr))
        elif op == "delete_column":
            for r in table:
                if j < len(r):
                    del r[j]
        elif op == "rename_column" and j < len(table[0]):
            name = table[0][j]
            table[0][j] = draw(
                st.sampled_from((name.upper(), name + " ", "\ufeff" + name, name[:-1], *ODD_STRINGS[:6]))
            )
        elif op == "constant_column":
            token = draw(st.sampled_from(("0", "45", "720", "nan", "1e-300")))
            for r in table[1:]:
                if j < len(r):
                    r[j] = token
        elif op == "scale_column":
            factor = draw(st.sampled_from(SCALES))
            for r in table[1:]:
                if j < len(r) and (x := _number(r[j])) is not None:
                    r[j] = repr(x * factor)
        elif op == "collinear" and len(table[0]) > 1:
            k = (j + 1) % len(table[0])
            factor = draw(st.sampled_from((1.0, 2.0, -1.0)))
            for r in table[1:]:
                if max(j, k) < len(r) and (x := _number(r[j])) is not None:
                    r[k] = repr(x * factor)
        elif op == "swap_columns":
            k = _column(table, draw)
            for r in table:
                if k is not None and max(j, k) < len(r):
                    r[j], r[k] = r[k], r[j]
        elif op == "delete_cell" and j < len(table[i]):
            del table[i][j]
        elif op == "add_cell":
            table[i].append(draw(st.sampled_from(CSV_TOKENS)))
        elif op == "delete_rows":
            table = table[: position(draw, len(table) + 1)]
        elif op == "repeat_rows":
            # At most a few thousand rows: a loader that compares rows pairwise needs n^2 memory, and a
            # 20,000-row table would take gigabytes from the machine the suite runs on.
            table = table[:1] + table[1:] * draw(st.sampled_from((2, 50, 200)))
        elif op == "duplicate_row":
            table.insert(i, list(table[i]))
        elif op == "duplicate_header":
            table.append(list(table[0]))
    return table


def csv_text(rows: list[list[str]], comments: Sequence[str] = ()) -> str:
    """Comment lines, then the rows as CSV (quoted where needed)."""
    out = io.StringIO()
    out.writelines(f"{c}\n" for c in comments)
    csv.writer(out, lineterminator="\n").writerows(rows)
    return out.getvalue()


def csv_rows(text: str) -> tuple[list[str], list[list[str]]]:
    """A shipped CSV's comment lines and rows."""
    lines = text.splitlines()
    comments = [line for line in lines if line.lstrip().startswith("#")]
    body = [line for line in lines if line.strip() and not line.lstrip().startswith("#")]
    return comments, [list(r) for r in csv.reader(body)]


# ---------------------------------------------------------------- bytes


@st.composite
def encoded(draw: st.DrawFn, text: str) -> bytes:
    """``text`` as the bytes of a file: mostly UTF-8, sometimes mangled."""
    data = text.encode("utf-8")
    how = weighted(
        draw,
        [
            (24, st.just("utf-8")),
            (1, st.just("bom")),
            (1, st.just("utf-16")),
            (1, st.just("latin-1")),
            (1, st.just("crlf")),
            (1, st.just("truncate")),
            (1, st.just("flip")),
            (1, st.just("insert")),
            (1, st.just("random")),
        ],
    )
    if how == "utf-8":
        return data
    if how == "bom":
        return b"\xef\xbb\xbf" + data
    if how == "utf-16":
        return text.encode("utf-16")
    if how == "latin-1":
        at = position(draw, len(data) + 1)
        return data[:at] + b"\xe9" + data[at:]
    if how == "crlf":
        return data.replace(b"\n", b"\r\n")
    if how == "truncate":
        return data[: position(draw, len(data) + 1)]
    if how == "flip":
        mangled = bytearray(data)
        for _ in range(draw(st.integers(1, 4))):
            if mangled:
                mangled[position(draw, len(mangled))] = draw(st.integers(0, 255))
        return bytes(mangled)
    if how == "insert":
        at = position(draw, len(data) + 1)
        return data[:at] + draw(st.binary(min_size=1, max_size=16)) + data[at:]
    assert how == "random"
    return draw(st.binary(max_size=512))


@st.composite
def damaged_binary(draw: st.DrawFn, data: bytes, header_bytes: int) -> bytes:
    """A binary file (HDF5, SQLite) with up to three edits: bytes flipped, zeroed, cut, inserted or
    deleted, half of them within its first ``header_bytes`` (superblock, root group, page one)."""
    out = bytearray(data)
    for _ in range(draw(st.integers(0, 3))):
        how = weighted(
            draw,
            [
                (4, st.just("flip")),
                (1, st.just("zero")),
                (1, st.just("truncate")),
                (1, st.just("insert")),
                (1, st.just("delete")),
            ],
        )
        span = len(out) if draw(st.booleans()) else min(len(out), header_bytes)
        at = position(draw, max(span, 1))
        if how == "flip" and out:
            out[at] = draw(st.integers(0, 255))
        elif how == "zero":
            n = draw(st.sampled_from((8, 64, 512)))
            out[at : at + n] = bytes(len(out[at : at + n]))
        elif how == "truncate":
            del out[at:]
        elif how == "insert":
            out[at:at] = draw(st.binary(min_size=1, max_size=16))
        else:
            del out[at : at + draw(st.integers(1, 64))]
    return bytes(out)
