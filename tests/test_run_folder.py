"""The run-folder module: files written by results.write_run read back by load_run, and
the old import paths of the moved names."""

from __future__ import annotations

import importlib
import json
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

import rrr_pin.robots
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
    # the column lists are computed at each access (the default robot's): equal, not one
    # object
    assert figures.RESULT_COLUMNS == rf.RESULT_COLUMNS
    assert run.CSV_COLUMNS == rf.CSV_COLUMNS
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


# --- the legacy column lists: the default robot's (the 3-RRR's) columns -------------------


def _legs(*prefixes: str, n: int = 3) -> list:
    return [f"{p}{i}" for p in prefixes for i in range(1, n + 1)]


#: The 3-RRR's result contract, written out (docs/results.md, "The full header line is").
CONTRACT_3RRR = (
    ["t", "x", "y", "phi", "xd", "yd", "phid", "xdd", "ydd", "phidd"]
    + _legs("theta", "beta", "s", "sd", "sdd", "tau", "taubar", "f")
    + ["phase"]
)
#: The five-bar's (docs/results.md: two actuators and sliders, no orientation).
CONTRACT_FIVE_BAR = (
    "t,x,y,xd,yd,xdd,ydd,theta1,theta2,beta1,beta2,s1,s2,sd1,sd2,sdd1,sdd2,"
    "tau1,tau2,taubar1,taubar2,f1,f2,phase"
).split(",")
PLATFORM_3RRR = ["x", "y", "phi", "xd", "yd", "phid", "xdd", "ydd", "phidd"]


def _default_robot():
    from rrr_pin import robots

    return robots.mechanism(robots.DEFAULT_KIND)


def _of_default(what: str):
    """What the default mechanism gives for a legacy constant, by its own members."""
    from rrr_pin.validation import recomputed_columns

    robot = _default_robot()
    result = robot.result_columns()
    motion = rf.motion_columns(robot)
    platform = 3 * len(robot.task_names)  # the task, its rates, its accelerations
    return {
        "NUMERIC_COLUMNS": tuple(c for c in result if c != "phase"),
        "RESULT_COLUMNS": result,
        "CSV_COLUMNS": list(result),
        "PLATFORM_COLUMNS": motion[:platform],
        "SLIDER_COLUMNS": motion[platform:],
        "MOTION_COLUMNS": motion,
        "RECOMPUTED_COLUMNS": recomputed_columns(robot),
    }[what]


#: (module, name, the literal value and its type): every legacy constant where it lives.
LEGACY = [
    ("run_folder", "NUMERIC_COLUMNS", tuple(CONTRACT_3RRR[:-1])),
    ("run_folder", "RESULT_COLUMNS", tuple(CONTRACT_3RRR)),
    ("run_folder", "CSV_COLUMNS", list(CONTRACT_3RRR)),
    ("run_folder", "PLATFORM_COLUMNS", tuple(PLATFORM_3RRR)),
    ("run_folder", "SLIDER_COLUMNS", tuple(_legs("s", "sd", "sdd"))),
    ("run_folder", "MOTION_COLUMNS", tuple(PLATFORM_3RRR + _legs("s", "sd", "sdd"))),
    ("results", "PLATFORM_COLUMNS", tuple(PLATFORM_3RRR)),
    ("results", "SLIDER_COLUMNS", tuple(_legs("s", "sd", "sdd"))),
    ("results", "MOTION_COLUMNS", tuple(PLATFORM_3RRR + _legs("s", "sd", "sdd"))),
    ("figures", "NUMERIC_COLUMNS", tuple(CONTRACT_3RRR[:-1])),
    ("figures", "RESULT_COLUMNS", tuple(CONTRACT_3RRR)),
    ("run", "CSV_COLUMNS", list(CONTRACT_3RRR)),
    ("validation", "RECOMPUTED_COLUMNS", tuple(_legs("theta", "beta", "taubar", "tau", "f"))),
]


@pytest.mark.parametrize(
    ("module", "name", "literal"), LEGACY, ids=[f"{m}.{n}" for m, n, _ in LEGACY]
)
def test_legacy_column_lists_are_the_default_robots(module, name, literal):
    mod = importlib.import_module(f"rrr_pin.{module}")
    assert name in mod.__all__
    value = getattr(mod, name)
    # the same type (CSV_COLUMNS a list, the others tuples) and the same names in order
    assert type(value) is type(literal)
    assert list(value) == list(literal)
    assert value == _of_default(name)
    # `from module import NAME` reaches it too
    namespace: dict = {}
    exec(f"from rrr_pin.{module} import {name}", namespace)
    assert namespace[name] == literal


def test_default_column_functions_are_the_default_robots():
    robot = _default_robot()
    assert rf.motion_columns() == rf.motion_columns(robot) == rf.MOTION_COLUMNS
    assert rf.torque_columns() == rf.torque_columns(robot)
    assert rf.torque_columns() == _legs("theta", "beta", "tau", "f")
    assert robot.result_columns() == tuple(CONTRACT_3RRR)


def test_the_five_bar_has_its_own_columns():
    from rrr_pin import robots
    from rrr_pin.validation import recomputed_columns

    five = robots.mechanism("five_bar")
    assert list(five.result_columns()) == CONTRACT_FIVE_BAR != list(rf.RESULT_COLUMNS)
    assert rf.motion_columns(five) == tuple(
        ["x", "y", "xd", "yd", "xdd", "ydd"] + _legs("s", "sd", "sdd", n=2)
    )
    assert rf.motion_columns(five) != rf.MOTION_COLUMNS
    assert rf.torque_columns(five) == _legs("theta", "beta", "tau", "f", n=2)
    assert recomputed_columns(five) == tuple(_legs("theta", "beta", "taubar", "tau", "f", n=2))


def test_legacy_column_lists_follow_the_default_kind_at_each_access(monkeypatch):
    # computed from the default kind's mechanism when read, nothing kept: with another
    # default kind they are that robot's (DEFAULT_KIND is restored after the test)
    from rrr_pin import robots

    before = {(m, n): getattr(importlib.import_module(f"rrr_pin.{m}"), n) for m, n, _ in LEGACY}
    monkeypatch.setattr(robots, "DEFAULT_KIND", "five_bar")
    for module, name, literal in LEGACY:
        value = getattr(importlib.import_module(f"rrr_pin.{module}"), name)
        assert value == _of_default(name) != literal, (module, name)
    assert rf.CSV_COLUMNS == CONTRACT_FIVE_BAR
    assert rf.torque_columns() == _legs("theta", "beta", "tau", "f", n=2)
    monkeypatch.undo()
    for module, name, literal in LEGACY:
        assert before[module, name] == literal
        assert getattr(importlib.import_module(f"rrr_pin.{module}"), name) == literal


def test_csv_columns_is_a_new_list_at_each_access():
    # a caller appending to its copy changes no one else's
    mine = rf.CSV_COLUMNS
    mine.append("note")
    assert rf.CSV_COLUMNS == CONTRACT_3RRR and mine[-1] == "note"


def test_an_unknown_name_is_still_an_attribute_error():
    import rrr_pin.figures as figures
    import rrr_pin.results as results
    import rrr_pin.run as run
    import rrr_pin.validation as validation

    for mod in (rf, figures, results, run, validation):
        with pytest.raises(AttributeError, match=f"module '{mod.__name__}' has no attribute"):
            mod.TORQUE_COLUMNS  # noqa: B018
        assert not hasattr(mod, "COLUMNS")


@pytest.mark.parametrize(
    "module, names",
    [
        ("rrr_pin.run_folder", ("CSV_COLUMNS", "MOTION_COLUMNS", "RESULT_COLUMNS")),
        ("rrr_pin.run", ("CSV_COLUMNS",)),
        ("rrr_pin.results", ("MOTION_COLUMNS", "SLIDER_COLUMNS")),
        ("rrr_pin.figures", ("NUMERIC_COLUMNS", "RESULT_COLUMNS")),
        ("rrr_pin.validation", ("RECOMPUTED_COLUMNS",)),
    ],
)
def test_the_lazy_column_lists_are_in_dir(module, names):
    # a name served by the module's __getattr__ is listed by dir() like any other
    mod = importlib.import_module(module)
    listed = dir(mod)
    assert set(names) <= set(listed) and listed == sorted(listed)
    assert "__getattr__" in listed and "__dir__" in listed


def test_column_list_access_serves_only_the_lists_it_is_given():
    # the helper behind the re-exporting modules' __getattr__/__dir__: the names it is
    # given (the default robot's values), an AttributeError naming the module otherwise,
    # and a ValueError for a name that is not one of run_folder's lists
    namespace = {"x": 1}
    access = rf.column_list_access("pkg.mod", ("CSV_COLUMNS",), lambda: namespace)
    assert access.getattr("CSV_COLUMNS") == list(
        rrr_pin.robots.mechanism(rrr_pin.robots.DEFAULT_KIND).result_columns()
    )
    with pytest.raises(AttributeError, match="module 'pkg.mod' has no attribute 'MOTION_COLUMNS'"):
        access.getattr("MOTION_COLUMNS")
    assert access.dir() == ["CSV_COLUMNS", "x"]
    with pytest.raises(ValueError, match="not column lists of rrr_pin.run_folder: NOPE"):
        rf.column_list_access("pkg.mod", ("NOPE",), lambda: namespace)
