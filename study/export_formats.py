"""The decision export as CSV, JSON Lines, Parquet or Weka ARFF, streamed in constant memory.

``stream_export(rows, fmt)`` turns rows (the mappings of ``study.export.decision_rows``)
into chunks of bytes, for an HTTP response or a file (``write_export``);
``stream_decisions(session, fmt, **filters)`` and ``write_decisions`` do the same straight
from the database, column-wise, which is faster.  Whatever the number of rows, at most one
chunk is held: the text formats yield every :data:`TEXT_CHUNK_ROWS` rows and Parquet one
row group of :data:`PARQUET_ROW_GROUP_ROWS` rows.  The columns, their order and types are
those of the data dictionary (:mod:`study.dictionary`).

Floats are written in the shortest form that reads back to the same double (Arrow's
formatter: ``1e-7`` where Python's ``repr`` says ``1e-07``); missing values are an empty
CSV cell, JSON ``null``, a Parquet null and ARFF ``?``.  A text value that a spreadsheet
would run as a formula gets a ``'`` in front in the text formats (``study.cell_text``).
"""

from __future__ import annotations

import io
import json
import os
import re
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from operator import itemgetter
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
from sqlalchemy.orm import Session

from study.cell_text import neutralised
from study.dictionary import Column, columns
from study.export import EXPORT_COLUMNS, decision_columns

__all__ = [
    "FILE_SUFFIXES",
    "FORMATS",
    "MEDIA_TYPES",
    "PARQUET_ROW_GROUP_ROWS",
    "arff_header",
    "parquet_schema",
    "stream_decisions",
    "stream_export",
    "write_decisions",
    "write_export",
]

FORMATS: tuple[str, ...] = ("csv", "jsonl", "parquet", "arff")
MEDIA_TYPES: dict[str, str] = {
    "csv": "text/csv; charset=utf-8",
    "jsonl": "application/x-ndjson; charset=utf-8",
    "parquet": "application/vnd.apache.parquet",
    "arff": "text/plain; charset=utf-8",
}
FILE_SUFFIXES: dict[str, str] = {
    "csv": ".csv",
    "jsonl": ".jsonl",
    "parquet": ".parquet",
    "arff": ".arff",
}
TEXT_CHUNK_ROWS = 10_000  # rows per chunk of the text formats (a few MB)
PARQUET_ROW_GROUP_ROWS = 50_000  # rows per Parquet row group, the unit held in memory
ARFF_RELATION = "giveway_decisions"

Row = Mapping[str, Any]
Columns = Sequence[Sequence[Any]]  # one sequence of values per column of EXPORT_COLUMNS
_values = itemgetter(*EXPORT_COLUMNS)  # row -> tuple of values in column order


class BinaryWriter(Protocol):
    """Where the writers write: a binary file, a socket wrapper, a counting sink."""

    def write(self, data: bytes, /) -> object: ...

    def flush(self) -> object: ...


def stream_export(rows: Iterable[Row], fmt: str) -> Iterator[bytes]:
    """The rows (mappings with the ``EXPORT_COLUMNS`` keys) encoded as ``fmt``, in chunks.

    Raises ``ValueError`` at once for an unknown format, before any row is read.  The rows
    are read lazily, as the chunks are consumed.
    """
    encode = _encoder(fmt)
    return encode(_column_pages(rows, TEXT_CHUNK_ROWS))


def stream_decisions(session: Session, fmt: str, **filters: Any) -> Iterator[bytes]:
    """The stored decisions matching ``filters`` encoded as ``fmt``: what a route streams.

    ``filters`` are those of ``study.export.decision_rows`` (``study_id``, ``scenario``,
    ``participant_id``, ``decided_by``, ``include_practice``).  The same bytes as
    ``stream_export(decision_rows(session, **filters), fmt)``, read column-wise, faster.
    """
    encode = _encoder(fmt)
    return encode(decision_columns(session, batch=TEXT_CHUNK_ROWS, **filters))


def write_export(rows: Iterable[Row], fmt: str, out: str | os.PathLike[str] | BinaryWriter) -> int:
    """Write the rows as ``fmt`` to a path or a binary file; returns the number of rows."""
    counted = _Counted(_column_pages(rows, TEXT_CHUNK_ROWS))
    _write(_encoder(fmt)(counted), out)
    return counted.count


def write_decisions(
    session: Session, fmt: str, out: str | os.PathLike[str] | BinaryWriter, **filters: Any
) -> int:
    """Write the stored decisions matching ``filters`` as ``fmt``; returns the row count."""
    counted = _Counted(decision_columns(session, batch=TEXT_CHUNK_ROWS, **filters))
    _write(_encoder(fmt)(counted), out)
    return counted.count


def _encoder(fmt: str) -> Callable[[Iterable[Columns]], Iterator[bytes]]:
    encoders: dict[str, Callable[[Iterable[Columns]], Iterator[bytes]]] = {
        "csv": _csv_chunks,
        "jsonl": _jsonl_chunks,
        "parquet": _parquet_chunks,
        "arff": _arff_chunks,
    }
    if fmt not in encoders:
        raise ValueError(f"unknown export format {fmt!r}; one of {', '.join(FORMATS)}")
    return encoders[fmt]


def _write(chunks: Iterable[bytes], out: str | os.PathLike[str] | BinaryWriter) -> None:
    if isinstance(out, str | os.PathLike):
        with Path(out).open("wb") as file:
            for chunk in chunks:
                file.write(chunk)
        return
    for chunk in chunks:
        out.write(chunk)
    out.flush()


class _Counted:
    """Column pages passed through, counting their rows."""

    def __init__(self, pages: Iterable[Columns]) -> None:
        self._pages = pages
        self.count = 0

    def __iter__(self) -> Iterator[Columns]:
        for page in self._pages:
            self.count += len(page[0])
            yield page


def _column_pages(rows: Iterable[Row], size: int) -> Iterator[Columns]:
    """Mappings regrouped as column pages of up to ``size`` rows."""
    batch: list[tuple[Any, ...]] = []
    for row in rows:
        batch.append(_values(row))
        if len(batch) == size:
            yield list(zip(*batch, strict=True))
            batch = []
    if batch:
        yield list(zip(*batch, strict=True))


def _record_batch(page: Columns, schema: pa.Schema) -> pa.RecordBatch:
    arrays = [pa.array(values, type=field.type) for values, field in zip(page, schema, strict=True)]
    return pa.RecordBatch.from_arrays(arrays, schema=schema)


# --- the text formats, assembled by Arrow kernels ----------------------------------------
# Formatting a float in Python costs ~10x what Arrow's cast does; per row, Python only
# regroups values.  Arrow writes floats in the shortest form that reads back exactly.


@dataclass(frozen=True)
class _TextFormat:
    prefixes: tuple[str, ...]  # written before each column's value
    line_end: str
    null: str  # a missing value
    quote: Callable[[Column, str], str]  # a string or category value as written


def _float_text(array: pa.Array) -> pa.Array:
    text = pc.cast(array, pa.string())
    # Arrow writes 3.0 as "3": add ".0" so that readers still see a float.  Below 1e9 an
    # integral value is always written as plain digits (larger ones may become "1e+10").
    integral = pc.and_(pc.equal(array, pc.floor(array)), pc.less(pc.abs(array), 1e9))
    if not pc.any(integral).as_py():
        return text
    return pc.if_else(integral, pc.binary_join_element_wise(text, ".0", ""), text)


def _string_text(array: pa.Array, column: Column, fmt: _TextFormat) -> pa.Array:
    encoded = pc.dictionary_encode(array)  # quote each distinct value once
    distinct = encoded.dictionary.to_pylist()
    if column.type == "string":  # free text: no spreadsheet formulas (study.cell_text)
        distinct = [None if value is None else neutralised(value) for value in distinct]
    quoted = pa.array([fmt.quote(column, value) for value in distinct], type=pa.string())
    return pc.take(quoted, encoded.indices)


def _text_chunks(pages: Iterable[Columns], fmt: _TextFormat) -> Iterator[bytes]:
    schema = parquet_schema()
    dictionary = columns()
    for page in pages:
        batch = _record_batch(page, schema)
        parts: list[Any] = []
        for prefix, column, array in zip(fmt.prefixes, dictionary, batch.columns, strict=True):
            if column.type == "float":
                text = _float_text(array)
            elif column.type == "int":
                text = pc.cast(array, pa.string())
            else:
                text = _string_text(array, column, fmt)
            if prefix:
                parts.append(prefix)
            parts.append(pc.fill_null(text, fmt.null) if column.nullable else text)
        parts += [fmt.line_end, ""]  # the last argument is the separator
        lines = pc.binary_join_element_wise(*parts)
        yield _string_bytes(lines)


def _string_bytes(lines: pa.Array) -> bytes:
    """The concatenation of a string array's values, straight from its data buffer."""
    if len(lines) == 0:
        return b""
    if lines.null_count:
        raise ValueError("a required export value is missing")
    _, offsets, data = lines.buffers()
    bounds = np.frombuffer(offsets, dtype=np.int32)
    start, end = int(bounds[lines.offset]), int(bounds[lines.offset + len(lines)])
    return bytes(data.slice(start, end - start).to_pybytes())


_CSV_SPECIAL = re.compile(r'[",\r\n]')


def _csv_quote(column: Column, value: str) -> str:
    # The csv module's minimal quoting, as study.export.write_csv writes.
    if value == "" or not _CSV_SPECIAL.search(value):
        return value
    return '"' + value.replace('"', '""') + '"'


_CSV = _TextFormat(
    prefixes=("", *("," for _ in EXPORT_COLUMNS[1:])),
    line_end="\r\n",
    null="",
    quote=_csv_quote,
)


def _csv_chunks(pages: Iterable[Columns]) -> Iterator[bytes]:
    yield (",".join(_csv_quote(c, c.name) for c in columns()) + "\r\n").encode("utf-8")
    yield from _text_chunks(pages, _CSV)


_JSONL = _TextFormat(
    prefixes=tuple(
        ("{" if i == 0 else ",") + json.dumps(name) + ":" for i, name in enumerate(EXPORT_COLUMNS)
    ),
    line_end="}\n",
    null="null",
    quote=lambda column, value: json.dumps(value, ensure_ascii=False),
)


def _jsonl_chunks(pages: Iterable[Columns]) -> Iterator[bytes]:
    yield from _text_chunks(pages, _JSONL)


# --- Parquet -----------------------------------------------------------------------------

_ARROW_TYPES: dict[str, pa.DataType] = {
    "float": pa.float64(),
    "int": pa.int64(),
    "string": pa.string(),
    "category": pa.string(),
}


def parquet_schema() -> pa.Schema:
    """The Arrow schema of the export; each field carries its meaning and unit as metadata."""
    return pa.schema(
        [
            pa.field(
                c.name,
                _ARROW_TYPES[c.type],
                nullable=c.nullable,
                metadata={"kind": c.kind, "unit": c.unit, "meaning": c.meaning},
            )
            for c in columns()
        ]
    )


class _ByteSink(io.RawIOBase):
    """A write-only file that keeps what was written until :meth:`drain` takes it."""

    def __init__(self) -> None:
        super().__init__()
        self._chunks: list[bytes] = []
        self._position = 0

    def writable(self) -> bool:
        return True

    def write(self, data: Any) -> int:
        chunk = bytes(data)
        self._chunks.append(chunk)
        self._position += len(chunk)
        return len(chunk)

    def tell(self) -> int:
        return self._position

    def drain(self) -> bytes:
        data = b"".join(self._chunks)
        self._chunks.clear()
        return data


def _parquet_chunks(pages: Iterable[Columns]) -> Iterator[bytes]:
    schema = parquet_schema()
    sink = _ByteSink()
    writer = pq.ParquetWriter(sink, schema)
    pending: list[pa.RecordBatch] = []
    rows = 0

    def flush() -> None:
        nonlocal rows
        table = pa.Table.from_batches(pending, schema=schema)
        writer.write_table(table, row_group_size=PARQUET_ROW_GROUP_ROWS)
        pending.clear()
        rows = 0

    try:
        for page in pages:
            pending.append(_record_batch(page, schema))
            rows += pending[-1].num_rows
            if rows >= PARQUET_ROW_GROUP_ROWS:
                flush()
                yield sink.drain()
        if pending:
            flush()
    finally:
        writer.close()
    yield sink.drain()


# --- Weka ARFF ---------------------------------------------------------------------------

_ARFF_SPECIAL = re.compile(r"[\s\"'\\%,{}\x00-\x1f]")
_ARFF_ESCAPES = {"\\": "\\\\", "'": "\\'", '"': '\\"', "%": "\\%", "\n": "\\n", "\r": "\\r"}
_ARFF_ESCAPES["\t"] = "\\t"
_ARFF_ESCAPED = re.compile(r"[\\'\"%\x00-\x1f]")


def _arff_quote(value: str) -> str:
    """A string as an ARFF value: single-quoted with backslash escapes when it needs it."""
    if value and value != "?" and not _ARFF_SPECIAL.search(value):
        return value
    escaped = _ARFF_ESCAPED.sub(
        lambda m: _ARFF_ESCAPES.get(m.group(), f"\\{ord(m.group()):03o}"), value
    )
    return f"'{escaped}'"


def _arff_value(column: Column, value: str) -> str:
    if column.type == "category" and value not in column.values:
        raise ValueError(
            f"{column.name} value {value!r} is not declared in the ARFF header "
            f"({', '.join(column.values)})"
        )
    return _arff_quote(value)


def _arff_type(column: Column) -> str:
    if column.type == "category":
        return "{" + ",".join(_arff_quote(v) for v in column.values) + "}"
    return {"float": "NUMERIC", "int": "INTEGER", "string": "STRING"}[column.type]


def arff_header() -> str:
    """The ARFF header: the data dictionary as comments, one @ATTRIBUTE per column."""
    lines = [f"% {ARFF_RELATION}: one row per game the robot played (giveway export)."]
    for c in columns():
        unit = f" [{c.unit}]" if c.unit else ""
        lines.append(f"% {c.name}{unit}: {c.meaning}")
    lines += ["", f"@RELATION {ARFF_RELATION}", ""]
    lines += [f"@ATTRIBUTE {_arff_quote(c.name)} {_arff_type(c)}" for c in columns()]
    lines += ["", "@DATA", ""]
    return "\n".join(lines)


_ARFF = _TextFormat(
    prefixes=("", *("," for _ in EXPORT_COLUMNS[1:])),
    line_end="\n",
    null="?",
    quote=_arff_value,
)


def _arff_chunks(pages: Iterable[Columns]) -> Iterator[bytes]:
    yield arff_header().encode("utf-8")
    yield from _text_chunks(pages, _ARFF)
