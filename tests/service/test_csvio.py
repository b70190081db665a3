"""The CSV files of the command line, read and written directly (not only through the CLI)."""

import csv
import io
import math

import numpy as np
import pytest

from service.csvio import CsvInputError, csv_lines, read_numeric_csv, write_csv


def _file(tmp_path, text, name="in.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_reads_the_named_columns_in_their_order_whatever_the_file_order(tmp_path):
    p = _file(tmp_path, "y, xdot ,extra\n1.3,2,a\n\n1.5,3e0,b\n")
    assert read_numeric_csv(p, ["xdot", "y"]).tolist() == [[2.0, 1.3], [3.0, 1.5]]  # blank line skipped


@pytest.mark.parametrize("text, message", [
    ("", "line 1: the file is empty; expected a header xdot,y"),
    ("xdot\n1\n", "line 1: missing column(s) y"),
    ("xdot,y\n1,2,3\n", "line 2: expected 2 fields, found 3"),
    ("xdot,y\n1,2\n1,abc\n", "line 3, column y: 'abc' is not a number"),
    ("xdot,y\n1,inf\n", "line 2, column y: 'inf' is not a finite number"),
    ("xdot,y\n", "no data rows after the header"),
    ('xdot,y\n"1,2\n', "not valid CSV"),
])
def test_malformed_files_name_line_and_column(tmp_path, text, message):
    with pytest.raises(CsvInputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        read_numeric_csv(_file(tmp_path, text), ["xdot", "y"])


def test_binary_and_missing_files_are_refused_with_the_reason(tmp_path):
    (tmp_path / "b.csv").write_bytes(b"xdot,y\n\xff\xfe\n")
    with pytest.raises(CsvInputError, match="not a text file"):
        read_numeric_csv(tmp_path / "b.csv", ["xdot", "y"])
    (tmp_path / "z.csv").write_bytes(b"xdot,y\n1,\x002\n")
    with pytest.raises(CsvInputError, match="NUL bytes"):
        read_numeric_csv(tmp_path / "z.csv", ["xdot", "y"])
    with pytest.raises(CsvInputError, match="cannot read"):
        read_numeric_csv(tmp_path / "missing.csv", ["xdot", "y"])


def test_written_numbers_read_back_to_the_last_bit(tmp_path):
    rng = np.random.default_rng(3)
    rows = rng.normal(size=(50, 2)) * 10.0 ** rng.integers(-12, 12, size=(50, 2))
    buf = io.StringIO()
    write_csv(buf, ["xdot", "y"], rows.tolist())
    back = read_numeric_csv(_file(tmp_path, buf.getvalue()), ["xdot", "y"])
    assert np.array_equal(back, rows)  # repr(float) round-trips exactly


def test_streamed_lines_equal_the_written_file_with_nan_and_none_as_empty_cells():
    rows = [(i, float(i) / 3, i % 2 == 0, math.nan if i == 4 else None) for i in range(1203)]
    buf = io.StringIO()
    write_csv(buf, ["n", "third", "even", "gap"], rows)
    chunks = list(csv_lines(["n", "third", "even", "gap"], rows, batch=500))
    assert "".join(chunks) == buf.getvalue() and len(chunks) == 3  # 500, 500 and the rest
    lines = buf.getvalue().splitlines()
    assert lines[0] == "n,third,even,gap" and lines[1] == "0,0.0,true," and lines[5] == "4,1.3333333333333333,true,"


@pytest.mark.parametrize("lead", ["=", "+", "-", "@", "\t", "\r"])
def test_a_text_cell_a_spreadsheet_would_run_as_a_formula_is_quoted(lead):
    # OWASP's CSV injection list: each of these leads makes a spreadsheet evaluate the cell
    buf = io.StringIO()
    write_csv(buf, ["name", "n", "x"], [(lead + "SUM(A1)", -3, -1.5)])
    row = buf.getvalue().removeprefix("name,n,x\n")
    cell = f"'{lead}SUM(A1)" if lead != "\r" else f'"\'{lead}SUM(A1)"'  # a CR is also CSV-quoted (next test)
    assert row == f"{cell},-3,-1.5\n", f"a cell led by {lead!r} is not quoted: {row!r}"  # numbers stay numbers


@pytest.mark.parametrize("text", ["a\rb", "a\nb", "a\r\nb", "end\r", "x,\"y\"\r"])
def test_a_text_cell_holding_a_line_break_reads_back_as_one_cell_of_one_row(text):
    # Python 3.11's csv quotes only the terminator's characters: with "\n" a CR went out bare, and a reader
    # cut the row there
    rows = [("first", 1), (text, 2), ("last", 3)]
    buf = io.StringIO()
    write_csv(buf, ["name", "n"], rows)
    assert "".join(csv_lines(["name", "n"], rows)) == buf.getvalue()
    back = list(csv.reader(io.StringIO(buf.getvalue(), newline="")))
    assert back == [["name", "n"], ["first", "1"], [text, "2"], ["last", "3"]]
