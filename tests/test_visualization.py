"""``rrr-pin viz``: meshcat scenes of a run, rendered in a real (headless) browser.

Every robot the viewer draws is checked: the 3-RRR's paper run and the five-bar's run of
examples/five_bar.toml (the tests taking ``case`` run on both); the animation's timing
is checked on the 3-RRR's.

Debian's chromium renders the pages with SwiftShader (software WebGL) and takes
screenshots (static pages offline: network requests go to a refusing proxy); the tests
compare pixels, projecting the run's kinematics through the viewer's top-down camera:

- drawn: the run's page differs from an empty scene (same camera, no robot) inside the
  robot's box and at G_i, B_i, A_i and the sliders, which are orange there; the torque
  discs have the sign's colour;
- moves: a still page renders identically twice (no noise), stills at two times differ
  and show the platform and sliders where those times put them; the CLI's playing page
  differs after 2 s and 5 s of browser (virtual) time, shows the platform where the run
  has it near t = 2 s (real speed) and, after 5 s, exactly the last row;
- no server: no meshcat server process is left after ``--html``, after Ctrl-C or
  SIGTERM of the live server (whose page chromium also renders), or after this module;
- placed: the five-bar's tree configurations put both legs' tips on the table's (x, y)
  (Pinocchio's forward kinematics); a robot without the viewer's members is refused
  (exit 8, one line, nothing written).

Skipped (with the reason) when meshcat or chromium is missing.
"""

from __future__ import annotations

import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import NamedTuple, Sequence, Tuple

import numpy as np
import pytest

from rrr_pin.kinematics import inverse_kinematics

# A browser, a meshcat server and subprocess runs: the full tier only.
pytestmark = pytest.mark.slow

pytest.importorskip("meshcat", reason="meshcat is not installed (pip install 'rrr-pin[viz]')")
from children import LineReader, descendants, kill_group, live, read_all, spawn  # noqa: E402
from PIL import Image  # noqa: E402  (a meshcat dependency)

from rrr_pin import visualization as viz  # noqa: E402

#: The window the pages are rendered in.
SIZE = (800, 600)
#: Headless chromium flags (software WebGL). ``--run-all-compositor-stages-before-draw``
#: makes the screenshot wait for a drawn frame; without it chromium intermittently never
#: delivers the screenshot of a WebGL page under a virtual-time budget (measured here:
#: 21 of 30 parallel runs hung without it, 1 of 30 with it; a timeout and retries cover
#: the rest).
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--enable-unsafe-swiftshader",
    "--disable-gpu",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--run-all-compositor-stages-before-draw",
)
#: A pixel "differs" when one channel differs by more than this (0..255).
PIXEL_TOL = 40
#: Times [s] of the still pages (two sides of the square).
T1, T2 = 0.9, 2.2
#: The five-bar's configuration (every key its default).
FIVE_BAR_TOML = Path(__file__).resolve().parent.parent / "examples" / "five_bar.toml"


def rrr_pin(*args: str, **kw) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).with_name("rrr-pin")
    return subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=300, **kw)


@pytest.fixture(scope="module")
def browser() -> str:
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    pytest.skip("chromium is not installed (apt-get install -y chromium)")


def own_servers(pid: int = os.getpid()) -> set:
    """The meshcat servers among the descendants of ``pid`` (this test process by
    default): never another install's viewer, or another test's, on the machine."""
    servers = set(viz.server_processes())
    return {p for p in descendants(pid) if p[0] in servers}


@pytest.fixture(scope="module", autouse=True)
def no_server_left():
    """No meshcat server this module started (in this process or below it) outlives it."""
    yield
    left = own_servers()
    assert not left, f"meshcat server(s) left running: {left}"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("viz") / "paper_run"
    r = rrr_pin("run", "--out", str(out), "--no-figures")
    assert r.returncode == 0, r.stderr
    return out


@pytest.fixture(scope="module")
def run(run_dir):
    return viz.load_run(run_dir)


def make_pages(run, run_dir: Path, d: Path, names: Sequence[str]) -> dict:
    """Static pages: the CLI's (playing) and those of ``names`` among an empty scene,
    stills at T1 and T2, the markers' still and the last row's."""
    r = rrr_pin("viz", str(run_dir), "--html", str(d / "run.html"))
    assert r.returncode == 0, r.stderr
    # (a server the child left is reparented to this process: conftest's subreaper)
    assert not own_servers(), "rrr-pin viz --html left a server"
    out = {"run": d / "run.html", "cli_stdout": r.stdout}
    scenes = {
        "empty": dict(show_robot=False, show_path=False, torque_markers=False),
        "still1": dict(play=False, time=T1, torque_markers=False),
        "still2": dict(play=False, time=T2, torque_markers=False),
        "markers": dict(play=False, time=marker_time(run)),
        "last": dict(play=False, time=float(run.t[-1])),
    }
    for name in names:
        (d / f"{name}.html").write_text(viz.static_html(run, **scenes[name]), encoding="utf-8")
        out[name] = d / f"{name}.html"
    return out


@pytest.fixture(scope="module")
def pages(run, run_dir, tmp_path_factory):
    """The 3-RRR's pages, every scene."""
    names = ("empty", "still1", "still2", "markers", "last")
    return make_pages(run, run_dir, tmp_path_factory.mktemp("pages"), names)


@pytest.fixture(scope="module")
def fb_run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("viz") / "five_bar_run"
    r = rrr_pin("run", "--config", str(FIVE_BAR_TOML), "--out", str(out), "--no-figures")
    assert r.returncode == 0, r.stderr
    return out


@pytest.fixture(scope="module")
def fb_run(fb_run_dir):
    return viz.load_run(fb_run_dir)


@pytest.fixture(scope="module")
def fb_pages(fb_run, fb_run_dir, tmp_path_factory):
    """The five-bar's pages: those the tests on every robot use."""
    names = ("empty", "still2", "markers")
    return make_pages(fb_run, fb_run_dir, tmp_path_factory.mktemp("fb_pages"), names)


class Case(NamedTuple):
    """One robot's run and pages."""

    run_dir: Path
    run: viz.RunData
    pages: dict


@pytest.fixture(scope="module", params=["3rrr", "five_bar"])
def case(request) -> Case:
    """Each robot the viewer draws: the 3-RRR's paper run, the five-bar's."""
    prefix = "" if request.param == "3rrr" else "fb_"
    return Case(*(request.getfixturevalue(prefix + n) for n in ("run_dir", "run", "pages")))


def marker_time(run) -> float:
    """The row time at which the smallest |tau_i| is largest (every marker big)."""
    return float(run.t[int(np.argmax(np.abs(run.tau).min(axis=1)))])


def screenshot(
    browser: str,
    url: str,
    png: Path,
    budget_ms: int = 5000,
    size: Tuple[int, int] = SIZE,
    attempts: int = 3,
    timeout_s: float = 90.0,
) -> np.ndarray:
    """Render ``url`` in headless chromium; the screenshot as an (H, W, 3) int array.

    ``file://`` pages are rendered offline: every network request (loopback included)
    goes to a proxy that refuses connections.
    """
    offline = (
        ["--proxy-server=http://127.0.0.1:9", "--proxy-bypass-list=<-loopback>"]
        if url.startswith("file:")
        else []
    )
    err = ""
    for _ in range(attempts):
        profile = tempfile.mkdtemp(prefix="chromium-profile-")
        png.unlink(missing_ok=True)
        cmd = [
            browser,
            *CHROMIUM_FLAGS,
            *offline,
            f"--user-data-dir={profile}",
            f"--virtual-time-budget={budget_ms}",
            f"--window-size={size[0]},{size[1]}",
            f"--screenshot={png}",
            url,
        ]
        proc = spawn(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        try:
            _, stderr = proc.communicate(timeout=timeout_s)
            err = stderr.decode("utf-8", "replace")[-2000:]
        except subprocess.TimeoutExpired:
            kill_group(proc)  # chromium and its helpers: our session
            err = f"timed out after {timeout_s} s"
            continue
        finally:
            shutil.rmtree(profile, ignore_errors=True)
        if proc.returncode == 0 and png.is_file():
            return np.asarray(Image.open(png).convert("RGB")).astype(int)
    pytest.fail(f"chromium did not render {url}: {err}")


def differs(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Boolean mask of the pixels that differ."""
    return np.abs(a - b).max(axis=-1) > PIXEL_TOL


class Camera:
    """Plane point (x, y[, z]) <-> pixel (column, row) for the viewer's top-down camera."""

    def __init__(self, run, size: Tuple[int, int] = SIZE):
        self.centre, self.height = viz.camera_target_and_height(run)
        self.w, self.h = size
        self.scale = (self.h / 2) / (self.height * math.tan(math.radians(viz.CAMERA_FOV_DEG) / 2))

    def px(self, p: Sequence[float], z: float = 0.0) -> Tuple[int, int]:
        k = self.scale * self.height / (self.height - z)  # nearer the camera: larger
        return (
            int(round(self.w / 2 + (p[0] - self.centre[0]) * k)),
            int(round(self.h / 2 - (p[1] - self.centre[1]) * k)),
        )

    def world(self, col: float, row: float, z: float = 0.0) -> np.ndarray:
        k = self.scale * self.height / (self.height - z)
        return np.array(
            [self.centre[0] + (col - self.w / 2) / k, self.centre[1] - (row - self.h / 2) / k]
        )

    def box(self, pts: np.ndarray, pad: int = 10) -> Tuple[slice, slice]:
        cols, rows = zip(*(self.px(p) for p in pts), strict=True)
        return (
            slice(max(min(rows) - pad, 0), min(max(rows) + pad, self.h)),
            slice(max(min(cols) - pad, 0), min(max(cols) + pad, self.w)),
        )


def robot_points(run, t: float) -> dict:
    """At the row nearest to t: G_i, B_i, the slider centres S_i and the 3-RRR's A_i
    (from its inverse kinematics) or the five-bar's end point C (the row's x, y; its
    legs' B_i and tracks from the table's theta_i, beta_i)."""
    k = int(np.argmin(np.abs(run.t - t)))
    if run.mechanism.kind == "3rrr":
        kin = inverse_kinematics(run.robot, run.pose[k])
        u = (kin.A - kin.B) / run.robot.l2
        return {
            "G": run.robot.base_points[:, :2],
            "B": kin.B,
            "A": kin.A,
            "S": kin.B + run.s[k][:, None] * u,
        }
    assert run.mechanism.kind == "five_bar"
    G = run.mechanism.base_points()
    th, be = (np.array([run.columns[f"{a}{i}"][k] for i in (1, 2)]) for a in ("theta", "beta"))
    B = G + run.robot.l1 * np.column_stack([np.cos(th), np.sin(th)])
    e = np.column_stack([np.cos(be), np.sin(be)])
    return {"G": G, "B": B, "C": run.pose[k : k + 1, :2], "S": B + run.s[k][:, None] * e}


def window(img: np.ndarray, cam: Camera, p, r: int = 3) -> np.ndarray:
    c, row = cam.px(p)
    return img[row - r : row + r + 1, c - r : c + r + 1].reshape(-1, 3)


def is_orange(px: np.ndarray) -> np.ndarray:
    """The sliders' colour (0.90, 0.35, 0.10) under the scene's lights."""
    r, g, b = px[..., 0], px[..., 1], px[..., 2]
    return (r > 170) & (g > 50) & (g < 150) & (b < 90) & (r - b > 120)


def is_green(px: np.ndarray) -> np.ndarray:
    """The platform's colour (0.15, 0.65, 0.35) under the scene's lights."""
    r, g, b = px[..., 0], px[..., 1], px[..., 2]
    return (g > 110) & (g > r + 60) & (g > b + 40)


def platform_time(img: np.ndarray, cam: Camera, run) -> float:
    """The run's time whose platform centre is nearest the drawn platform's centroid."""
    rows, cols = np.nonzero(is_green(img))
    assert rows.size > 50, "no platform drawn"
    z = 0.06 * max(run.robot.l1, run.robot.l2)  # the URDF's platform edges: z = 3 w
    centre = cam.world(cols.mean(), rows.mean(), z)  # edges' centroid = triangle's
    return float(run.t[int(np.argmin(np.linalg.norm(run.pose[:, :2] - centre, axis=1)))])


# --------------------------------------------------------------------------- tests


def test_import_does_not_need_meshcat():
    code = "import sys, rrr_pin.visualization; print('meshcat' in sys.modules)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "False"


def test_missing_meshcat_is_a_clear_error(run_dir, tmp_path, monkeypatch, capsys):
    from rrr_pin.cli import main

    monkeypatch.setitem(sys.modules, "meshcat", None)  # import meshcat -> ImportError
    with pytest.raises(viz.MeshcatMissingError, match=r"pip install 'rrr-pin\[viz\]'"):
        viz._import_meshcat()
    assert main(["viz", str(run_dir), "--html", str(tmp_path / "x.html")]) == 1
    err = capsys.readouterr().err
    assert err.strip() == (
        "rrr-pin viz: error: meshcat is not installed: pip install 'rrr-pin[viz]'"
    )
    assert not (tmp_path / "x.html").exists()


def test_not_a_run_folder(tmp_path):
    r = rrr_pin("viz", str(tmp_path / "missing"), "--html", str(tmp_path / "x.html"))
    assert r.returncode == 6
    assert r.stderr.strip().count("\n") == 0 and "run folder not found" in r.stderr
    (tmp_path / "empty").mkdir()
    r = rrr_pin("viz", str(tmp_path / "empty"), "--html", str(tmp_path / "x.html"))
    assert r.returncode == 6 and "summary.json not found" in r.stderr


def test_html_is_self_contained_and_animated(case):
    pages = case.pages
    text = pages["run"].read_text(encoding="utf-8")
    assert "wrote" in pages["cli_stdout"] and "plays offline" in pages["cli_stdout"]
    assert "new MeshCat.Viewer" in text  # meshcat's viewer inlined ...
    assert "<script src" not in text and "http://" not in text.split("<script>")[0]
    assert len(text) > 500_000  # ... with three.js (no network needed)
    assert not [p for p in pages["run"].parent.iterdir() if p.name.startswith(".")]


#: Per robot, its moving bodies in the URDF: per leg proximal, distal, slider; then the
#: 3-RRR's three platform edges, the five-bar's end point (fixed on leg 1's tip).
MOVING_BODIES = {"3rrr": 3 * 3 + 3, "five_bar": 2 * 3 + 1}


def test_scene_description(case):
    """build_scene animates every moving body once per CSV row, at the run's time step."""
    run = case.run
    with viz.meshcat_server() as vis:
        info = viz.build_scene(vis, run)
        proc = vis.window.server_proc
        assert proc.poll() is None
    assert proc.poll() is not None  # killed on leaving the block
    assert info["frames"] == len(run.t)
    assert info["fps"] == pytest.approx(1.0 / run.dt)
    assert info["duration"] == pytest.approx(run.t[-1])
    moving = [n for n in info["nodes"] if n.startswith(viz.ROBOT_NODE)]
    markers = [n for n in info["nodes"] if n.startswith(viz.TORQUE_NODE)]
    assert len(moving) == MOVING_BODIES[run.mechanism.kind]
    assert len(markers) == 2 * run.mechanism.sizes.actuated  # a disc per sign per actuator
    assert len(moving) + len(markers) == len(info["nodes"])
    top = "platform" if run.mechanism.kind == "3rrr" else "end_effector"
    assert any("mass" in n for n in moving) and any(top in n for n in moving)


def test_robot_is_drawn(browser, case, tmp_path):
    """The robot appears (against an empty scene) where its kinematics puts it."""
    run, pages = case.run, case.pages
    cam = Camera(run)
    empty = screenshot(browser, pages["empty"].as_uri(), tmp_path / "empty.png")
    playing = screenshot(browser, pages["run"].as_uri(), tmp_path / "run.png")
    still = screenshot(browser, pages["still2"].as_uri(), tmp_path / "still2.png")
    rows, cols = cam.box(viz.workspace_points(run))
    n_play = int(differs(playing, empty)[rows, cols].sum())
    n_still = int(differs(still, empty)[rows, cols].sum())
    print(
        f"pixels differing from the empty scene in the robot's box: playing page "
        f"{n_play}, still page {n_still} of {differs(still, empty)[rows, cols].size}"
    )
    assert n_play > 3000 and n_still > 3000
    outside = differs(still, empty).copy()
    outside[rows, cols] = False
    assert outside.sum() < 0.02 * outside.size  # drawn inside the predicted box
    # the base (fixed) is drawn at every G_i on both pages
    for g in run.mechanism.base_points():
        for img in (playing, still):
            assert differs(window(img, cam, g), window(empty, cam, g)).any()
    # the still page at T2: every joint and slider where the kinematics says
    pts = robot_points(run, T2)
    for name in sorted(set(pts) - {"G"}):
        for i, p in enumerate(pts[name]):
            assert differs(window(still, cam, p), window(empty, cam, p)).any(), (name, i)
    for i, p in enumerate(pts["S"]):
        assert is_orange(window(still, cam, p, 2)).any(), f"slider {i + 1} not orange"
    assert is_orange(still).sum() > 30 and not is_orange(empty).any()
    if "C" in pts:  # the five-bar's end point: its green disc on the row's (x, y)
        z = 2.5 * run.mechanism.visual_width()  # the disc's top face (z = 2 w + w / 2)
        c, r = cam.px(pts["C"][0], z)
        disc = is_green(still[r - 3 : r + 4, c - 3 : c + 4])  # radius 2 w: about 8 px
        assert disc.mean() > 0.6, "end point not green"  # (the path line crosses it)


def test_torque_markers_follow_the_sign(browser, case, tmp_path):
    """Discs at G_i: radius |tau_i| / peak * radius, red for tau_i > 0, purple below."""
    run, pages = case.run, case.pages
    cam = Camera(run)
    img = screenshot(browser, pages["markers"].as_uri(), tmp_path / "markers.png")
    k = int(np.argmin(np.abs(run.t - marker_time(run))))
    r_px = viz.torque_marker_radius(run) / viz.torque_marker_scale(run) * cam.scale
    checked = 0
    for i, g in enumerate(run.mechanism.base_points()):
        radius = abs(run.tau[k, i]) * r_px
        if radius < 12:
            continue  # too small to sample around the base joint
        c0, r0 = cam.px(g)
        ring = np.array(
            [
                img[
                    int(round(r0 - 0.7 * radius * math.sin(a))),
                    int(round(c0 + 0.7 * radius * math.cos(a))),
                ]
                for a in np.linspace(0, 2 * math.pi, 36, endpoint=False)
            ]
        )
        red = (ring[:, 0] > ring[:, 1] + 50) & (ring[:, 0] > ring[:, 2] + 50)
        purple = (ring[:, 2] > ring[:, 1] + 30) & (ring[:, 0] > ring[:, 1] + 20)
        want, other = (red, purple) if run.tau[k, i] > 0 else (purple, red)
        print(
            f"marker {i + 1}: tau = {run.tau[k, i]:+.2f} N m, radius {radius:.0f} px, "
            f"{int(red.sum())} red and {int(purple.sum())} purple of 36 ring samples"
        )
        assert want.sum() >= 18 and other.sum() == 0, (i, run.tau[k, i])
        checked += 1
    assert checked == run.mechanism.sizes.actuated


#: The window of the run time the playing page shows after 2 s of browser time [s] (the
#: head start o of its clock: at real speed 2 + o; test_animation_moves_at_real_speed).
MID_LOW, MID_HIGH = 1.5, 3.2


def test_animation_moves_at_real_speed(browser, pages, run, tmp_path):
    """The CLI's page plays the run at real speed in the browser's (virtual) clock."""
    cam = Camera(run)
    rows, cols = cam.box(viz.workspace_points(run))
    # a still page renders the same twice: no noise to mistake for motion
    a = screenshot(browser, pages["still1"].as_uri(), tmp_path / "a.png", budget_ms=500)
    b = screenshot(browser, pages["still1"].as_uri(), tmp_path / "b.png", budget_ms=5000)
    n_noise = int(differs(a, b).sum())
    assert n_noise == 0
    # stills at two times differ, each with its sliders and platform where the run says
    c = screenshot(browser, pages["still2"].as_uri(), tmp_path / "c.png")
    n_still = int(differs(a, c)[rows, cols].sum())
    assert n_still > 300
    t_stills = [platform_time(img, cam, run) for img in (a, c)]
    for img, t, t_hat in ((a, T1, t_stills[0]), (c, T2, t_stills[1])):
        assert abs(t_hat - t) <= 0.15  # ~3 px at 0.2 m/s: the estimator's accuracy
        for i, p in enumerate(robot_points(run, t)["S"]):
            assert is_orange(window(img, cam, p, 2)).any(), (t, i)
    # the playing page: mid-run after 2 s of browser time, on its last row after 5 s
    mid = screenshot(browser, pages["run"].as_uri(), tmp_path / "mid.png", budget_ms=2000)
    t_mid = platform_time(mid, cam, run)
    # under load the screenshot can hold a frame drawn long before the budget ran out (a
    # clean-clone CI once drew the platform at t = 0.100 s after 2 s, with every other
    # check of this test passing): a stale frame only shows an earlier time, never a later
    # one, so the page is rendered again, at most twice, and the latest time kept. A page
    # at half speed still shows at most 1 + o / 2 s in every rendering, one at double
    # speed at least 4 s: the window below refuses both
    renders = 1
    for retry in range(2):
        if t_mid > MID_LOW:
            break
        renders += 1
        again = screenshot(
            browser, pages["run"].as_uri(), tmp_path / f"mid{retry}.png", budget_ms=2000
        )
        t_again = platform_time(again, cam, run)
        if t_again > t_mid:
            mid, t_mid = again, t_again
    end = screenshot(browser, pages["run"].as_uri(), tmp_path / "end.png", budget_ms=5000)
    last = screenshot(browser, pages["last"].as_uri(), tmp_path / "last.png")
    n_play = int(differs(mid, end)[rows, cols].sum())
    n_end = int(differs(end, last).sum())
    print(
        f"pixels differing: still page rendered twice {n_noise}; stills at t = {T1} s "
        f"and {T2} s {n_still}; playing page after 2 s and 5 s {n_play}; playing page "
        f"after 5 s vs still of the last row (t = {run.t[-1]:g} s) {n_end}; platform "
        f"drawn after 2 s where the run has it at t = {t_mid:.3f} s (latest of {renders} "
        f"renderings; stills at {T1} s "
        f"and {T2} s estimated at {t_stills[0]:.3f} s and {t_stills[1]:.3f} s)"
    )
    assert n_play > 300
    assert n_end <= 50  # played to the end and stays on the last row
    # real speed: the page's clock starts while it loads, so the platform runs ahead of
    # the 2 s by that head start o (measured 0.10-0.17 s on an idle machine, 0.95 s once
    # under the CI's load); at real speed t_mid = 2 + o, at half speed 1 + o / 2 and at
    # double speed 4 + 2 o, so for o <= 1 s the window tells them apart
    assert MID_LOW < t_mid <= MID_HIGH


def test_live_server_serves_and_stops_on_ctrl_c(browser, case, tmp_path):
    run, run_dir, pages = case.run, case.run_dir, case.pages
    servers: set = set()
    exe = Path(sys.executable).with_name("rrr-pin")
    # default signal dispositions in the child: a suite run under nohup or by a CI
    # runner has SIGINT ignored, which the child would inherit and keep
    proc = spawn(
        [str(exe), "viz", str(run_dir)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        reader = LineReader(proc.stdout)
        url = reader.until("Ctrl-C", 120).split()[1]
        assert url.startswith("http://") and url.endswith("/static/")
        servers = own_servers(proc.pid)
        assert len(servers) == 1
        cam = Camera(run)
        empty = screenshot(browser, pages["empty"].as_uri(), tmp_path / "empty.png")
        shot = screenshot(browser, url, tmp_path / "live.png")
        rows, cols = cam.box(viz.workspace_points(run))
        n_live = int(differs(shot, empty)[rows, cols].sum())
        print(f"live page: {n_live} pixels differ from the empty scene in the robot's box")
        assert n_live > 3000
        for g in run.mechanism.base_points():
            assert differs(window(shot, cam, g), window(empty, cam, g)).any()
        assert proc.poll() is None  # still serving
        proc.send_signal(signal.SIGINT)  # what Ctrl-C in its terminal sends
        assert proc.wait(timeout=60) == 0, read_all(proc.stderr, 10)
        assert "stopped" in reader.rest()
        assert not live(servers), "server left after Ctrl-C"
    finally:
        kill_group(proc)
        for pid, _ in live(servers):  # its server, if orphaned (by its pid, never a name)
            os.kill(pid, signal.SIGKILL)


def test_live_server_sigterm_leaves_no_server(run_dir):
    servers: set = set()
    exe = Path(sys.executable).with_name("rrr-pin")
    proc = spawn(
        [str(exe), "viz", str(run_dir), "--no-markers"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        reader = LineReader(proc.stdout)
        reader.until("Ctrl-C", 120)
        servers = own_servers(proc.pid)
        assert len(servers) == 1
        proc.terminate()
        assert proc.wait(timeout=60) == 0, read_all(proc.stderr, 10)
        assert "torque markers" not in reader.rest()
        assert not live(servers), "server left after SIGTERM"
    finally:
        kill_group(proc)
        for pid, _ in live(servers):
            os.kill(pid, signal.SIGKILL)


# ----------------------------------------------------------------- the five-bar's scene


def test_five_bar_rows_put_both_tips_on_the_path(fb_run):
    """The tree configurations the scene animates close the five-bar's loop on the
    table's (x, y): forward kinematics through Pinocchio of the URDF the viewer loads."""
    import pinocchio as pin

    from rrr_pin.robots.loop_urdf import load_urdf_text

    run = fb_run
    model = load_urdf_text(run.mechanism.urdf()).model
    data = model.createData()
    tips = [model.getFrameId(f"leg{i}_tip") for i in (1, 2)]
    assert run.q.shape == (len(run.t), model.nq)
    worst = 0.0
    for k in range(len(run.t)):
        pin.framesForwardKinematics(model, data, run.q[k])
        for f in tips:
            p = data.oMf[f].translation
            worst = max(worst, float(np.abs(p[:2] - run.pose[k]).max()), abs(float(p[2])))
    print(f"five-bar tips off the table's (x, y) over {len(run.t)} rows: {worst:.2e} m")
    # the table's angles come from closed-form inverse kinematics of (x, y) and are
    # written in round-trip form: the chains of 1 m links end on (x, y) to round-off
    # (~1e-15 m); 1e-12 m would catch any mislaid coordinate or sign
    assert worst <= 1e-12
    # the sliders ride their tracks at the table's s
    for i in (1, 2):
        jid = model.getJointId(f"leg{i}_slider")
        assert np.array_equal(run.q[:, model.idx_qs[jid]], run.s[:, i - 1])


def test_a_robot_without_the_viewer_members_is_refused(fb_run_dir, tmp_path, monkeypatch, capsys):
    """A mechanism lacking a viewer member (here the five-bar with the interface's default
    tree_configurations) is refused in one line, exit 8, before any server or file."""
    from rrr_pin.cli import main
    from rrr_pin.mechanism import Mechanism
    from rrr_pin.robots.five_bar import FiveBar

    monkeypatch.setattr(FiveBar, "tree_configurations", Mechanism.tree_configurations)
    assert main(["viz", str(fb_run_dir), "--html", str(tmp_path / "x.html")]) == 8
    err = capsys.readouterr().err
    assert err.strip() == (
        "rrr-pin viz: error: mechanism 'five_bar' has no tree configurations "
        "(no meshcat scene for rrr-pin viz)"
    )
    assert not list(tmp_path.iterdir()) and not own_servers()
