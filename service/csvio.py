"""Numeric CSV files in and out for the command line, with errors that name line and column."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Sequence

import numpy as np


class CsvInputError(ValueError):
    """A malformed input file; the message names the file, line and column."""


def _checked(reader, path):
    """The reader's rows; a CSV syntax error becomes a CsvInputError naming the line."""
    while True:
        try:
            row = next(reader)
        except StopIteration:
            return
        except csv.Error as exc:
            raise CsvInputError(f"{path}: line {reader.line_num}: not valid CSV ({exc})") from None
        yield row


def read_numeric_csv(path: str | Path, columns: Sequence[str]) -> np.ndarray:
    """Read the named columns (others are ignored) as finite floats, shape (N, len(columns))."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise CsvInputError(f"{path}: not a text file (byte {exc.start} is not UTF-8); expected CSV") from None
    except OSError as exc:
        raise CsvInputError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if "\x00" in text:
        raise CsvInputError(f"{path}: not a text file (it holds NUL bytes); expected CSV")
    reader = _checked(csv.reader(io.StringIO(text), strict=True), path)  # strict: a bad quote is an error
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise CsvInputError(f"{path}: line 1: the file is empty; expected a header {','.join(columns)}") from None
    missing = [c for c in columns if c not in header]
    if missing:
        raise CsvInputError(f"{path}: line 1: missing column(s) {', '.join(missing)}; expected {','.join(columns)}")
    idx = [header.index(c) for c in columns]
    rows = []
    for line_no, row in enumerate(reader, start=2):
        if not row or all(not cell.strip() for cell in row):
            continue
        if len(row) != len(header):
            raise CsvInputError(f"{path}: line {line_no}: expected {len(header)} fields, found {len(row)}")
        values = []
        for name, i in zip(columns, idx):
            cell = row[i].strip()
            try:
                v = float(cell)
            except ValueError:
                raise CsvInputError(f"{path}: line {line_no}, column {name}: {cell!r} is not a number") from None
            if not math.isfinite(v):
                raise CsvInputError(f"{path}: line {line_no}, column {name}: {cell!r} is not a finite number")
            values.append(v)
        rows.append(values)
    if not rows:
        raise CsvInputError(f"{path}: no data rows after the header")
    return np.array(rows, dtype=float)


def _row_text(row) -> str:
    """One CSV line ending in "\n". The writer's terminator is "\r\n" only so that it quotes a cell holding a
    CR as well as one holding a LF (Python 3.11's csv quotes only the terminator's characters); the line's own
    end is then "\n" as before."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\r\n").writerow(row)
    return buf.getvalue()[:-2] + "\n"


def write_csv(stream, header: Sequence[str], rows) -> None:
    stream.write(_row_text(header))
    for row in rows:
        stream.write(_row_text([_fmt(v) for v in row]))


def csv_lines(header: Sequence[str], rows, batch: int = 500):
    """The same CSV as write_csv, as chunks of text (for a streamed response)."""
    lines = [_row_text(header)]
    for i, row in enumerate(rows, 1):
        lines.append(_row_text([_fmt(v) for v in row]))
        if i % batch == 0:
            yield "".join(lines)
            lines = []
    yield "".join(lines)


def _fmt(v) -> str:
    if v is None:  # a missing value (an infeasible row's next state): an empty cell, as NaN
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (float, np.floating)):
        return "" if math.isnan(v) else repr(float(v))
    text = str(v)
    if not isinstance(v, (int, np.integer)) and text.startswith(_FORMULA_STARTS):
        return "'" + text  # a text cell a spreadsheet would run as a formula is quoted (OWASP's CSV injection)
    return text


_FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")
