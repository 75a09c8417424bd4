"""sweep.csv's cells read back on resume (``rrr_pin.sweep_table``, ``rrr_pin.sweep_heatmap``)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("distributed")

from rrr_pin.errors import InputFileError  # noqa: E402
from rrr_pin.sweep_heatmap import torque_ratio  # noqa: E402
from rrr_pin.sweep_table import METRIC_COLUMNS, _finished, read_sweep_csv  # noqa: E402

HEAD = ["case", "robot.ms", "status", *METRIC_COLUMNS, "inputs_sha256"]


def _sweep_csv(path: Path, rows) -> Path:
    lines = [",".join(HEAD)] + [",".join(r) for r in rows]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _row(case: str, status: str = "ok", metric: str = "1.5"):
    return [case, "1.5", status, *([metric] * len(METRIC_COLUMNS)), "ab" * 32]


@pytest.mark.parametrize("cell", ["1_000", "abc", "", "0x10", "1,5"])
def test_a_bad_metric_cell_of_an_ok_row_is_refused_naming_row_and_column(tmp_path, cell):
    rows = [_row("a"), _row("b")]
    rows[1][3] = cell if cell != "1,5" else '"1,5"'
    path = _sweep_csv(tmp_path / "sweep.csv", rows)
    with pytest.raises(InputFileError) as e:
        read_sweep_csv(path)
    assert e.value.exit_code == 6
    assert str(e.value).startswith(f"{path}, row 2, column 'peak_tau1': not a number")


def test_failed_rows_and_non_finite_metrics_are_read_and_run_again(tmp_path):
    """A failed case's metric cells are empty (not read); nan in an ok row is a number
    (what the writer writes for it) but not a finished case: run again."""
    path = _sweep_csv(tmp_path / "sweep.csv", [_row("a", "failed: x", ""), _row("b", "ok", "nan")])
    rows = read_sweep_csv(path)
    assert not _finished(rows["a"]) and not _finished(rows["b"])
    assert _finished(read_sweep_csv(_sweep_csv(tmp_path / "ok.csv", [_row("c")]))["c"])


def test_torque_ratio_reads_cells_with_the_package_parser():
    row = {"status": "ok", **{f"peak_tau{i}": "2.0" for i in (1, 2, 3)}}
    row.update({f"peak_taubar{i}": "4.0" for i in (1, 2, 3)})
    assert torque_ratio(row) == 0.5
    assert torque_ratio({**row, "peak_tau2": 3.0}) == 0.75  # a float cell (a result row)
    # 1_000 is 1000.0 to float(); not a number here (NaN: the case shows as failed)
    assert torque_ratio({**row, "peak_tau2": "1_000"}) != torque_ratio({**row, "peak_tau2": "1000"})


@pytest.mark.slow
def test_resume_refuses_a_corrupted_sweep_csv_and_leaves_it(tmp_path):
    """Through the console script: a sweep, then a cell of its sweep.csv edited to
    ``1_000``; the resume refuses with status 6 naming the file, row and column, before
    any case runs, and sweep.csv is left as it was."""
    spec = tmp_path / "spec.toml"
    spec.write_text(
        '[base.trajectory]\ndt = 0.02\nside = 0.08\nramp_time = 0.1\n\n[grid]\n"robot.ms" = '
        "[1.5, 3.0]\n",
        encoding="utf-8",
    )
    out = tmp_path / "out"
    exe = Path(sys.executable).with_name("rrr-pin")
    args = [str(exe), "sweep", str(spec), "--out", str(out), "--workers", "1"]
    r = subprocess.run(args, capture_output=True, text=True, timeout=300, check=False)
    assert r.returncode == 0, r.stderr
    csv_path = out / "sweep.csv"
    lines = csv_path.read_text(encoding="utf-8").splitlines()
    head = lines[0].split(",")
    col = head.index("rms_tau2")
    cells = lines[2].split(",")
    cells[col] = "1_000"
    lines[2] = ",".join(cells)
    edited = "\n".join(lines) + "\n"
    csv_path.write_text(edited, encoding="utf-8")
    r = subprocess.run(args, capture_output=True, text=True, timeout=300, check=False)
    assert r.returncode == 6, r.stderr
    err = r.stderr.strip().splitlines()
    assert len(err) == 1
    assert err[0].endswith(
        f"{csv_path}, row 2, column 'rms_tau2': not a number: '1_000' (a cell holds a plain "
        "decimal number such as -1.5e-3)"
    ), err[0]
    assert csv_path.read_text(encoding="utf-8") == edited
