"""The run-folder module: files written by results.write_run read back by load_run, and
the old import paths of the moved names."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rrr_pin import run_folder as rf
from rrr_pin.errors import InputFileError
from rrr_pin.params import Config
from rrr_pin.results import atomic_write_text, csv_text, write_run


def synthetic_columns(n: int = 7, seed: int = 3):
    """Every contract column, random floats (seeded) and a valid phase per row."""
    rng = np.random.default_rng(seed)
    cols = {c: rng.normal(size=n) for c in rf.NUMERIC_COLUMNS}
    cols["t"] = np.arange(n) * 0.005
    cols["phase"] = np.array([rf.PHASES[k % len(rf.PHASES)] for k in range(n)])
    return cols


def test_write_then_load_round_trips_exactly(tmp_path):
    cfg = Config()
    cols = synthetic_columns()
    summary = {"parameters": cfg.to_dict(), "peak_tau": np.array([1.0, 2.0, 3.0])}
    write_run(tmp_path / "r", cols, summary, rf.CSV_COLUMNS)
    header = (tmp_path / "r" / rf.TRAJECTORY_NAME).read_text().splitlines()[0]
    assert header == ",".join(rf.CSV_COLUMNS)
    back_cfg, back = rf.load_run(tmp_path / "r")
    assert back_cfg == cfg
    assert list(back) == rf.CSV_COLUMNS
    for c in rf.NUMERIC_COLUMNS:
        # floats are written in round-trip form: exact, atol 0
        assert_allclose(back[c], cols[c], rtol=0, atol=0)
    assert list(back["phase"]) == list(cols["phase"])
    text = (tmp_path / "r" / rf.SUMMARY_NAME).read_text()
    assert text == rf.summary_json_text(summary)
    assert json.loads(text)["peak_tau"] == [1.0, 2.0, 3.0]


def test_summary_errors_name_the_file_and_hint(tmp_path):
    d = tmp_path / "r"
    d.mkdir()
    with pytest.raises(InputFileError, match=r"summary.json not found \(not a run folder\?\)"):
        rf.load_run(d, hint=" (not a run folder?)")
    (d / rf.SUMMARY_NAME).write_text('{"x": 1}')
    with pytest.raises(
        InputFileError,
        match=r'summary.json: summary.json has no "parameters" '
        r"table \(or pass --config\)",
    ):
        rf.load_run(d)
    with pytest.raises(InputFileError, match="run folder not found"):
        rf.load_run(tmp_path / "absent")


def test_old_import_paths_are_the_moved_objects():
    import rrr_pin.figures as figures
    import rrr_pin.results as results
    import rrr_pin.run as run
    import rrr_pin.validation as validation

    assert results.read_motion_csv is rf.read_motion_csv
    assert results.csv_text is rf.csv_text and results.Motion is rf.Motion
    assert figures.read_trajectory_csv is rf.read_trajectory_csv
    assert figures.RESULT_COLUMNS is rf.RESULT_COLUMNS
    assert run.CSV_COLUMNS is rf.CSV_COLUMNS
    assert validation.load_run is rf.load_run
    assert rf.CSV_COLUMNS == list(rf.RESULT_COLUMNS)


def test_one_missing_extra_error():
    from rrr_pin import dxf_path, errors, mujoco_model, sweep, visualization

    for alias in (
        visualization.MeshcatMissingError,
        dxf_path.DxfMissingError,
        sweep.SweepDependencyError,
        mujoco_model.MissingExtraError,
    ):
        assert alias is errors.MissingExtraError
    assert issubclass(errors.MissingExtraError, ImportError)
    assert errors.MissingExtraError.exit_code == 1
    assert errors.ValidationError.exit_code == 9


# ---------------------------------------------------------------------------------------
# one cell parser, plain numbers only; the row limit counted before parsing


ACCEPTED = {
    "0": 0.0,
    " 1.5 ": 1.5,
    "-2.5e-3": -2.5e-3,
    "+3E+02": 300.0,
    ".5": 0.5,
    "5.": 5.0,
    "1.e5": 1e5,
    "\t-0\t": 0.0,
}
REFUSED = ["1_000", "0x10", "1e", ".", "", "1.2.3", "1,5", "--1", "e5", "\u0661", "1 000", "½"]
NON_FINITE = ["nan", "inf", "-Infinity", "+NaN", "1e999"]


def test_parse_cell():
    for text, value in ACCEPTED.items():
        assert rf.parse_cell(text, path="f", row=1, column="x") == value
    for text in REFUSED:
        for finite in (True, False):
            with pytest.raises(InputFileError, match=r"^f, row 4, column 'x': not a number: "):
                rf.parse_cell(text, path="f", row=4, column="x", finite=finite)
    for text in NON_FINITE:
        with pytest.raises(InputFileError, match="not a finite number"):
            rf.parse_cell(text, path="f", row=1, column="x")
        assert not math.isfinite(rf.parse_cell(text, path="f", row=1, column="x", finite=False))


def test_numeric_cells_fast_path_is_parse_cell():
    # numeric_cells reads a column at once when it can; every column of random strings
    # over the characters of numbers (and a few others) must give parse_cell's answer:
    # the same values, or the error of the first bad cell in row order. Seeded.
    rng = np.random.default_rng(20)
    alphabet = list("0123456789eE.+-") + ["_", " ", "x", "n"]
    for _ in range(400):
        cells = [
            "".join(rng.choice(alphabet, size=rng.integers(0, 5)))
            if rng.random() < 0.3
            else repr(float(rng.normal() * 10.0 ** rng.integers(-5, 5)))
            for _ in range(6)
        ]
        rows = [[c] for c in cells]
        try:
            want = [rf.parse_cell(c, path="f", row=r, column="x") for r, c in enumerate(cells, 1)]
        except InputFileError as e:
            with pytest.raises(InputFileError) as got:
                rf.numeric_cells(rows, ["x"], ["x"], "f")
            assert str(got.value) == str(e)
        else:
            assert rf.numeric_cells(rows, ["x"], ["x"], "f")[:, 0].tolist() == want


def test_result_reader_uses_the_same_parser(tmp_path):
    # read_trajectory_csv (validate, viz, track): non-finite values allowed (a result may
    # hold them), anything else not plain refused in a contract column; an extra column
    # that is not all plain numbers is kept as text
    header = [*rf.RESULT_COLUMNS, "note"]
    row = ["0.0"] * len(rf.NUMERIC_COLUMNS) + ["ramp", "1_0"]
    p = _write_csv(tmp_path / "t.csv", header, [row, row])
    cols = rf.read_trajectory_csv(p)
    assert cols["note"].tolist() == ["1_0", "1_0"]
    row[header.index("tau1")] = "nan"
    cols = rf.read_trajectory_csv(_write_csv(tmp_path / "n.csv", header, [row]))
    assert math.isnan(cols["tau1"][0])
    row[header.index("tau2")] = "2_0"
    with pytest.raises(InputFileError, match=r"row 1, column 'tau2': not a number: '2_0'"):
        rf.read_trajectory_csv(_write_csv(tmp_path / "b.csv", header, [row]))


@pytest.mark.parametrize(
    "text, rows, over",
    [
        ("t,x\n1,2\n3,4\n5,6\n", 3, False),
        ("t,x\n1,2\n3,4\n5,6\n7,8\n", 3, True),
        ("t,x\r\n1,2\r\n\r\n3,4\r\n\n\n5,6\r\n", 3, False),  # blank lines are not rows
        ('t,x\n1,"a\nb\nc\nd"\n3,4\n', 2, False),  # a quoted line end is not a row
        ("t,x\n1,2\n3,4\n5,6", 2, True),  # no final line end
    ],
)
def test_row_limit_counts_records(tmp_path, text, rows, over):
    p = tmp_path / "m.csv"
    p.write_bytes(text.encode())
    if over:
        with pytest.raises(InputFileError, match=f"more than {rows} data rows"):
            rf.read_csv_table(p, "motion", max_rows=rows)
    else:
        header, table = rf.read_csv_table(p, "motion", max_rows=rows)
        assert header == ["t", "x"] and len(table) - 1 <= rows


def _write_csv(path, header, rows):
    atomic_write_text(path, csv_text(list(header), rows))
    return path
