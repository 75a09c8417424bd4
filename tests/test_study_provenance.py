"""study.json: the record of what produced a study's tables (rrr_pin.studies.study_record),
written in the same old-or-new set as the tables and the figure."""

from __future__ import annotations

import errno
import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import rrr_pin
from rrr_pin.errors import InputFileError, OutputError
from rrr_pin.params import Config, config_from_dict
from rrr_pin.studies import STUDY_JSON, study_record, write_study_files

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
EXE = str(Path(sys.executable).with_name("rrr-pin"))
NAMES = ("peaks.csv", "speeds.csv", "speed_vs_tau_max.png")
OPTIONS = {"speeds": [0.2, 0.3], "tau_max": [10.0], "refine": 0}


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _motion_config(tmp_path: Path) -> tuple[Config, Path]:
    """A configuration naming a motion file (a copy, so the test may edit it)."""
    motion = tmp_path / "motion.csv"
    shutil.copy(EXAMPLES / "motion.csv", motion)
    return config_from_dict({"trajectory": {"motion": str(motion)}}), motion


def _write(out: Path, record, tables=None, figure=None):
    tables = tables or {"peaks.csv": "p\n", "speeds.csv": "s\n"}
    return write_study_files(out, tables, figure, files=NAMES, record=record)


def _read(out: Path) -> dict:
    return json.loads((out / STUDY_JSON).read_text(encoding="utf-8"))


def test_the_record_names_the_configuration_and_the_files_by_content(tmp_path):
    cfg, motion = _motion_config(tmp_path)
    out = tmp_path / "study"
    paths = _write(out, study_record("torque-limit", cfg, OPTIONS))
    assert [p.name for p in paths] == ["peaks.csv", "speeds.csv", STUDY_JSON]
    rec = _read(out)
    assert list(rec) == [
        "study",
        "rrr_pin_version",
        "config",
        "inputs",
        "options",
        "parameters",
    ]
    assert rec["study"] == "torque-limit" and rec["rrr_pin_version"] == rrr_pin.__version__
    assert rec["config"] == {"path": None, "sha256": None}  # the studies take no --config
    assert rec["inputs"] == {"trajectory.motion": {"path": str(motion), "sha256": _sha(motion)}}
    assert rec["options"] == OPTIONS
    # summary.json's parameters block: the configuration's three tables
    assert rec["parameters"] == json.loads(json.dumps(cfg.to_dict()))


def test_a_dxf_drawing_and_a_config_file_are_digested(tmp_path):
    pytest.importorskip("ezdxf")
    shutil.copy(EXAMPLES / "part.dxf", tmp_path / "part.dxf")
    shutil.copy(EXAMPLES / "dxf_part.toml", tmp_path / "dxf_part.toml")
    from rrr_pin.params import load_config

    cfg = load_config(tmp_path / "dxf_part.toml")
    rec = study_record("tracking", cfg, {}, config_path=tmp_path / "dxf_part.toml")
    assert rec["config"]["sha256"] == _sha(tmp_path / "dxf_part.toml")
    assert rec["inputs"]["trajectory.file"]["sha256"] == _sha(tmp_path / "part.dxf")


def test_the_record_changes_with_the_input_s_bytes(tmp_path):
    cfg, motion = _motion_config(tmp_path)
    out = tmp_path / "study"
    _write(out, study_record("torque-limit", cfg, OPTIONS))
    before = _read(out)["inputs"]["trajectory.motion"]["sha256"]
    motion.write_text(motion.read_text() + "\n")  # same name, other bytes
    _write(out, study_record("torque-limit", cfg, OPTIONS))
    after = _read(out)["inputs"]["trajectory.motion"]["sha256"]
    assert after != before and after == _sha(motion)
    # and with an option
    _write(out, study_record("torque-limit", cfg, {**OPTIONS, "refine": 3}))
    assert _read(out)["options"]["refine"] == 3


def _draw():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(1, 1))
    FigureCanvasAgg(fig)
    return fig


def _contents(folder: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


@pytest.mark.parametrize("fail_at", ["study.json", "figure"])
def test_a_fault_halfway_leaves_the_earlier_record_with_the_earlier_tables(
    tmp_path, monkeypatch, fail_at
):
    cfg, _ = _motion_config(tmp_path)
    out = tmp_path / "study"
    _write(out, study_record("torque-limit", cfg, OPTIONS), {"peaks.csv": "old\n"})
    before = _contents(out)
    real_write_text = Path.write_text

    def full_disk(self, *args, **kwargs):
        if self.name == STUDY_JSON:
            real_write_text(self, "{half")  # a partial file, then the disk is full
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_write_text(self, *args, **kwargs)

    def full_disk_png(fig, path, dpi=None):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    if fail_at == "study.json":
        monkeypatch.setattr(Path, "write_text", full_disk)
    monkeypatch.setattr("rrr_pin.figures.save_png", full_disk_png)
    new = study_record("torque-limit", cfg, {**OPTIONS, "refine": 5})
    with pytest.raises(OutputError, match="No space left on device"):
        _write(out, new, {"peaks.csv": "new\n"}, ("speed_vs_tau_max.png", _draw))
    monkeypatch.undo()
    assert _contents(out) == before and _read(out)["options"]["refine"] == 0
    assert sorted(os.listdir(tmp_path)) == ["motion.csv", "study"]  # no build folder left


def test_no_record_this_time_removes_the_earlier_one_with_its_set(tmp_path):
    out = tmp_path / "study"
    _write(out, study_record("torque-limit", Config(), OPTIONS))
    _write(out, None)
    assert sorted(os.listdir(out)) == ["peaks.csv", "speeds.csv"]


def test_a_file_edited_while_the_study_ran_is_refused(tmp_path):
    cfg, motion = _motion_config(tmp_path)
    out = tmp_path / "study"
    _write(out, study_record("torque-limit", cfg, OPTIONS), {"peaks.csv": "old\n"})
    before = _contents(out)
    rec = study_record("torque-limit", cfg, OPTIONS)  # taken at the study's start
    motion.write_text(motion.read_text() + "\n")  # edited before the set is written
    with pytest.raises(InputFileError, match="trajectory.motion changed while the study ran") as e:
        _write(out, rec, {"peaks.csv": "new\n"})
    assert e.value.exit_code == 6 and str(motion) in str(e.value)
    assert _contents(out) == before


def test_another_study_s_folder_is_refused(tmp_path):
    out = tmp_path / "study"
    _write(out, study_record("torque-limit", Config(), OPTIONS))
    before = _contents(out)
    with pytest.raises(OutputError, match="records the torque-limit study's files") as e:
        write_study_files(
            out, {"tracking_study.csv": "t\n"}, record=study_record("tracking", Config(), {})
        )
    assert e.value.exit_code == 7
    assert _contents(out) == before


@pytest.mark.slow
def test_the_command_writes_the_built_in_configuration_s_record(tmp_path):
    args = ["--speeds", "0.2,0.2,0.1", "--tau-max", "10", "--refine", "0", "--no-figure"]
    r = subprocess.run(
        [EXE, "study", "torque-limit", *args, "--out", "s"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    assert str(tmp_path / "s" / STUDY_JSON) in r.stdout  # listed with the files written
    rec = _read(tmp_path / "s")
    assert rec["study"] == "torque-limit"
    assert rec["config"] == {"path": None, "sha256": None} and rec["inputs"] == {}
    assert rec["options"] == {"speeds": [0.2], "tau_max": [10.0], "refine": 0}
    assert rec["parameters"] == json.loads(json.dumps(Config().to_dict()))


@pytest.mark.slow
def test_the_command_refuses_the_other_study_s_folder_before_running(tmp_path):
    out = tmp_path / "s"
    _write(out, study_record("torque-limit", Config(), OPTIONS))
    before = _contents(out)
    r = subprocess.run(
        [EXE, "study", "tracking", "--speeds", "0.2,0.2,0.1", "--tau-max", "10", "--out", "s"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=300,
    )
    assert r.returncode == 7, r.stderr
    line = r.stderr.strip()
    assert "\n" not in line  # one line, and no run was made (no table printed)
    assert line.endswith(
        "error: s/study.json records the torque-limit study's files; the tracking study's "
        "are not written there: name another output folder"
    )
    assert r.stdout == ""
    assert _contents(out) == before


@pytest.mark.slow
def test_the_command_runs_and_records_its_config(tmp_path):
    """``--config`` is the robot and path every run of the study starts from: recorded
    in study.json by path and content, and what the peaks were computed on (a lighter
    sliding mass changes the per-step peak, not the bare robot's)."""
    (tmp_path / "light.toml").write_text("[robot]\nms = 1.0\n")
    args = ["--speeds", "0.2,0.2,0.1", "--tau-max", "10", "--refine", "0", "--no-figure"]

    def study(*extra: str, out: str) -> dict:
        r = subprocess.run(
            [EXE, "study", "torque-limit", *args, "--out", out, *extra],
            capture_output=True,
            text=True,
            cwd=tmp_path,
            timeout=600,
        )
        assert r.returncode == 0, r.stderr
        return _read(tmp_path / out)

    rec = study("--config", "light.toml", out="light")
    assert rec["config"] == {"path": "light.toml", "sha256": _sha(tmp_path / "light.toml")}
    assert rec["parameters"]["robot"]["ms"] == 1.0
    peaks = (tmp_path / "light" / "peaks.csv").read_text().splitlines()
    default = study(out="default")
    assert default["parameters"]["robot"]["ms"] == 3.0
    base = (tmp_path / "default" / "peaks.csv").read_text().splitlines()
    assert peaks[0] == base[0]  # the same columns
    head = peaks[0].split(",")
    row, row0 = peaks[1].split(","), base[1].split(",")
    bare = head.index(next(c for c in head if c.startswith("bare")))
    qp = head.index(next(c for c in head if c.startswith("per_step") or c.startswith("qp")))
    assert row[bare] == row0[bare] and row[qp] != row0[qp]
