"""Paper-style figures, phase spans and reading a result CSV back."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib import image as mpimg

from rrr_pin.errors import InputFileError, OutputError
from rrr_pin.figures import (
    FIGURE_FILES,
    NUMERIC_COLUMNS,
    PHASE_COLOURS,
    RESULT_COLUMNS,
    phase_spans,
    read_trajectory_csv,
    write_figures,
)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def synthetic_columns(n: int = 200, dt: float = 0.005) -> dict:
    """Made-up smooth signals on n steps, with runs of every phase."""
    t = np.arange(n) * dt
    w = 2 * np.pi / (n * dt)
    c = {"t": t}
    c["x"] = 1.0 + 0.085 * np.sin(w * t)
    c["y"] = 0.4 + 0.085 * (1 - np.cos(w * t))
    c["phi"] = np.zeros(n)
    c["xd"] = 0.085 * w * np.cos(w * t)
    c["yd"] = 0.085 * w * np.sin(w * t)
    c["phid"] = np.zeros(n)
    c["xdd"] = -0.085 * w**2 * np.sin(w * t)
    c["ydd"] = 0.085 * w**2 * np.cos(w * t)
    c["phidd"] = np.zeros(n)
    for i in (1, 2, 3):
        c[f"theta{i}"] = 0.3 * i + 0.1 * np.sin(w * t + i)
        c[f"beta{i}"] = 1.5 * i + 0.1 * np.cos(w * t + i)
        c[f"s{i}"] = 0.2 * np.sin(2 * w * t + i)
        c[f"sd{i}"] = 0.4 * w * np.cos(2 * w * t + i)
        c[f"sdd{i}"] = -0.8 * w**2 * np.sin(2 * w * t + i)
        c[f"tau{i}"] = 2.0 * np.sin(w * t + 0.7 * i)
        c[f"taubar{i}"] = 3.5 * np.sin(w * t + 0.7 * i)
        c[f"f{i}"] = 5.0 * np.cos(3 * w * t + i)
    phase = np.empty(n, dtype=object)
    cuts = [0, n // 10, 3 * n // 10, n // 2, 7 * n // 10, 8 * n // 10, n]
    names = ["ramp", "corner", "return", "hold", "corner", "ramp"]
    for name, a, b in zip(names, cuts[:-1], cuts[1:], strict=True):
        phase[a:b] = name
    c["phase"] = phase.astype(str)
    assert set(c) == set(RESULT_COLUMNS)
    return c


# --------------------------------------------------------------------------- phase_spans


def test_phase_spans_uniform_steps():
    t = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]
    ph = ["ramp", "ramp", "corner", "corner", "corner", "hold"]
    assert phase_spans(t, ph) == [("ramp", 0.0, 1.5), ("corner", 1.5, 4.5), ("hold", 4.5, 5.0)]


def test_phase_spans_uneven_steps_and_repeated_phase():
    t = [0.0, 0.2, 0.6, 0.8, 1.0]
    ph = ["ramp", "corner", "corner", "ramp", "ramp"]
    spans = phase_spans(t, ph)
    assert [s[0] for s in spans] == ["ramp", "corner", "ramp"]
    np.testing.assert_allclose(
        [s[1:] for s in spans], [(0.0, 0.1), (0.1, 0.7), (0.7, 1.0)], rtol=0, atol=1e-15
    )


def test_phase_spans_single_run_single_sample_and_empty():
    assert phase_spans([0.0, 0.5, 1.0], ["hold"] * 3) == [("hold", 0.0, 1.0)]
    assert phase_spans([2.0], ["return"]) == [("return", 2.0, 2.0)]
    assert phase_spans([2.0, 3.0], ["return", "hold"]) == [("return", 2.0, 2.5), ("hold", 2.5, 3.0)]
    assert phase_spans([], []) == []


def test_phase_spans_tile_the_data_range():
    c = synthetic_columns()
    spans = phase_spans(c["t"], c["phase"])
    assert [s[0] for s in spans] == ["ramp", "corner", "return", "hold", "corner", "ramp"]
    assert spans[0][1] == c["t"][0] and spans[-1][2] == c["t"][-1]
    for (_, _, hi), (_, lo, _) in zip(spans[:-1], spans[1:], strict=True):
        assert hi == lo


def test_phase_spans_length_mismatch():
    with pytest.raises(ValueError):
        phase_spans([0.0, 1.0], ["ramp"])


# --------------------------------------------------------------------------- figures


def _image(path: Path) -> np.ndarray:
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE, path
    return mpimg.imread(path)


def _pixels_near(img: np.ndarray, hex_colour: str, tol: float = 0.02) -> int:
    rgb = np.array([int(hex_colour[k : k + 2], 16) / 255 for k in (1, 3, 5)])
    return int(np.sum(np.all(np.abs(img[..., :3] - rgb) < tol, axis=-1)))


@pytest.fixture(scope="module")
def figures(tmp_path_factory):
    out = tmp_path_factory.mktemp("figs")
    paths = write_figures(synthetic_columns(), out, title="synthetic run", baseline="none", lam=0.5)
    return out, paths


def test_write_figures_files(figures):
    out, paths = figures
    assert paths == [out / name for name in FIGURE_FILES]
    assert [p.name for p in paths] == [
        "fig2_position.png",
        "fig3_speed.png",
        "fig4_torques.png",
        "fig5_sliders.png",
    ]
    for p in paths:
        img = _image(p)
        assert img.ndim == 3 and img.shape[0] > 300 and img.shape[1] > 300
        assert float(img[..., :3].std()) > 0.01, f"{p.name} looks blank"
        # no text chunks (the Software entry names the matplotlib version)
        assert b"tEXt" not in p.read_bytes() and b"Software" not in p.read_bytes()
    # only the four PNGs, no temporary files left behind
    assert sorted(q.name for q in out.iterdir()) == sorted(FIGURE_FILES)


def test_phases_are_shaded(figures):
    out, _ = figures
    for name in ("fig4_torques.png", "fig5_sliders.png"):
        img = _image(out / name)
        for phase, colour in PHASE_COLOURS.items():
            assert _pixels_near(img, colour) > 500, (name, phase)


@pytest.mark.slow
def test_write_figures_byte_identical(figures, tmp_path):
    out, paths = figures
    again = write_figures(
        synthetic_columns(), tmp_path, title="synthetic run", baseline="none", lam=0.5
    )
    for a, b in zip(paths, again, strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name


@pytest.mark.slow
def test_write_figures_overwrites_in_place(tmp_path):
    c = synthetic_columns()
    first = [p.read_bytes() for p in write_figures(c, tmp_path)]
    c["tau1"] = c["tau1"] * 3.0
    second = write_figures(c, tmp_path)
    assert sorted(q.name for q in tmp_path.iterdir()) == sorted(FIGURE_FILES)
    changed = [p.name for p, old in zip(second, first, strict=True) if p.read_bytes() != old]
    assert changed == ["fig4_torques.png"]


def test_headings_name_each_setting_once(tmp_path, monkeypatch):
    # the headings as drawn (the figures are captured instead of saved): the figure's own
    # title, then one line naming the run, where each setting appears exactly once
    import rrr_pin.figures as figures

    headings = []
    monkeypatch.setattr(
        figures, "save_png", lambda fig, path, dpi=None: headings.append(fig.get_suptitle())
    )
    write_figures(
        synthetic_columns(), tmp_path, title="paper run", baseline="locked", lam=0.5, method="qp"
    )
    runs = {
        2: "paper run",
        3: "paper run",
        4: "paper run, method qp, λ = 0.5, baseline: locked",
        5: "paper run, method qp, λ = 0.5",
    }
    assert len(headings) == 4
    for n, h in zip((2, 3, 4, 5), headings, strict=True):
        what, run = h.split("\n")
        assert what.startswith(f"Fig. {n}: ") and run == runs[n]
        for word in ("qp", "0.5", "locked", "paper run"):
            assert h.count(word) <= 1, h


@pytest.mark.slow
def test_baseline_label_changes_torque_figure(tmp_path):
    c = synthetic_columns()
    a = write_figures(c, tmp_path / "none", baseline="none")
    b = write_figures(c, tmp_path / "locked", baseline="locked")
    assert a[2].read_bytes() != b[2].read_bytes()
    assert a[0].read_bytes() == b[0].read_bytes()  # Fig. 2 does not depend on it


def test_write_figures_bad_input(tmp_path):
    c = synthetic_columns()
    with pytest.raises(ValueError, match="baseline"):
        write_figures(c, tmp_path, baseline="massless")
    bad = dict(c)
    del bad["sdd2"]
    with pytest.raises(ValueError, match="sdd2"):
        write_figures(bad, tmp_path)
    bad = dict(c)
    bad["f3"] = bad["f3"][:-1]
    with pytest.raises(ValueError, match="f3"):
        write_figures(bad, tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_write_figures_unwritable_dir(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    with pytest.raises(OutputError):
        write_figures(synthetic_columns(), blocker / "figs")


@pytest.mark.slow
def test_no_pyplot_imported(tmp_path):
    code = (
        "import sys, numpy as np\n"
        f"sys.path.insert(0, {str(Path(__file__).parent)!r})\n"
        "from test_figures import synthetic_columns\n"
        "from rrr_pin.figures import write_figures\n"
        f"write_figures(synthetic_columns(20), {str(tmp_path)!r})\n"
        "assert 'matplotlib.pyplot' not in sys.modules\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert len(list(tmp_path.glob("*.png"))) == 4


# --------------------------------------------------------------------------- reading


def _write_csv(path: Path, columns: dict, extra: dict | None = None) -> None:
    header = list(RESULT_COLUMNS) + list(extra or {})
    cols = {**columns, **(extra or {})}
    n = len(columns["t"])
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(header)
        for k in range(n):
            w.writerow(
                [
                    repr(float(cols[h][k]))
                    if h in NUMERIC_COLUMNS or isinstance(cols[h][k], float)
                    else cols[h][k]
                    for h in header
                ]
            )


@pytest.mark.slow
def test_read_trajectory_csv_round_trip(tmp_path):
    c = synthetic_columns(50)
    path = tmp_path / "trajectory.csv"
    extra = {"note": ["a"] * 49 + ["b"], "solver_iters": [float(k) for k in range(50)]}
    _write_csv(path, c, extra)
    back = read_trajectory_csv(path)
    assert list(back) == list(RESULT_COLUMNS) + ["note", "solver_iters"]
    for name in NUMERIC_COLUMNS:
        assert back[name].dtype == np.float64, name
        assert np.array_equal(back[name], c[name]), name
    assert back["phase"].tolist() == c["phase"].tolist()
    assert back["note"].tolist() == extra["note"]
    assert np.array_equal(back["solver_iters"], np.arange(50.0))
    # the result feeds write_figures directly
    assert len(write_figures(back, tmp_path / "figs")) == 4


def test_read_trajectory_csv_missing_column(tmp_path):
    path = tmp_path / "t.csv"
    c = synthetic_columns(5)
    _write_csv(path, c)
    lines = path.read_text().splitlines()
    k = RESULT_COLUMNS.index("taubar2")
    cut = [",".join(cell for j, cell in enumerate(line.split(",")) if j != k) for line in lines]
    path.write_text("\n".join(cut) + "\n")
    with pytest.raises(InputFileError) as info:
        read_trajectory_csv(path)
    assert info.value.column == "taubar2"
    assert info.value.path == str(path)
    assert "taubar2" in str(info.value)


def test_read_trajectory_csv_text_cell(tmp_path):
    path = tmp_path / "t.csv"
    c = synthetic_columns(5)
    _write_csv(path, c)
    rows = list(csv.reader(path.open()))
    rows[3][RESULT_COLUMNS.index("sd2")] = "fast"  # data row 3
    with path.open("w", newline="") as fh:
        csv.writer(fh, lineterminator="\n").writerows(rows)
    with pytest.raises(InputFileError) as info:
        read_trajectory_csv(path)
    assert (info.value.row, info.value.column) == (3, "sd2")
    assert "fast" in str(info.value)
    assert info.value.exit_code == 6


def test_read_trajectory_csv_other_errors(tmp_path):
    with pytest.raises(InputFileError, match="not found"):
        read_trajectory_csv(tmp_path / "absent.csv")
    path = tmp_path / "t.csv"
    _write_csv(path, synthetic_columns(4))
    text = path.read_text()
    lines = text.splitlines()
    assert lines[1].rsplit(",", 1)[1] in ("ramp", "corner", "return", "hold")
    path.write_text(
        "\n".join([lines[0], lines[1].rsplit(",", 1)[0] + ",cruise"] + lines[2:]) + "\n"
    )
    with pytest.raises(InputFileError) as info:
        read_trajectory_csv(path)
    assert info.value.column == "phase" and info.value.row == 1
    path.write_text(text.splitlines()[0] + "\n")
    with pytest.raises(InputFileError, match="no data rows"):
        read_trajectory_csv(path)
    lines = text.splitlines()
    lines[2] = lines[2] + ",1.0"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputFileError) as info:
        read_trajectory_csv(path)
    assert info.value.row == 2


def test_comparison_figure(tmp_path):
    from rrr_pin.figures import write_comparison_figure

    a = synthetic_columns()
    b = dict(a)
    for i in (1, 2, 3):
        b[f"tau{i}"] = 0.5 * a[f"tau{i}"]
    out = write_comparison_figure(
        {"plan a": a, "plan b": b}, tmp_path / "cmp.png", title="synthetic"
    )
    assert out.read_bytes()[:8] == PNG_SIGNATURE
    img = mpimg.imread(out)
    assert img.shape[0] > img.shape[1] > 500  # four stacked panels
    # byte-identical when redrawn (no metadata, no global state)
    again = write_comparison_figure(
        {"plan a": a, "plan b": b}, tmp_path / "cmp2.png", title="synthetic"
    )
    assert again.read_bytes() == out.read_bytes()
    shifted = dict(a)
    shifted["t"] = a["t"] + 0.001
    with pytest.raises(ValueError, match="another time grid"):
        write_comparison_figure({"a": a, "b": shifted}, tmp_path / "x.png")
    with pytest.raises(ValueError, match="no runs"):
        write_comparison_figure({}, tmp_path / "y.png")
    assert not (tmp_path / "x.png").exists() and not (tmp_path / "y.png").exists()


def test_comparison_figure_counts_the_actuators(tmp_path):
    """A two-actuator table (the five-bar's) gets two torque panels and the peak panel:
    the figure is three panels tall, shorter than the 3-RRR's four, and draws only the
    columns it has (tau3 absent is not an error)."""
    from rrr_pin.figures import write_comparison_figure

    three = synthetic_columns()
    two = {k: v for k, v in three.items() if not k.endswith("3")}
    halved = {**two, "tau1": 0.5 * two["tau1"], "tau2": 0.5 * two["tau2"]}
    out3 = write_comparison_figure({"a": three}, tmp_path / "three.png")
    out2 = write_comparison_figure({"a": two, "b": halved}, tmp_path / "two.png")
    h3, h2 = mpimg.imread(out3).shape[0], mpimg.imread(out2).shape[0]
    # heights in proportion to the panels (2.75 in each), to a pixel's rounding
    assert abs(h2 / h3 - 3 / 4) < 0.01
