"""Meshcat visualization of a run folder (behind the ``viz`` extra).

The robot is the run's (``config.mechanism``): any mechanism with a URDF and the
viewer's members of :class:`~rrr_pin.mechanism.Mechanism` (:meth:`tree_configurations`,
:meth:`base_points`, :meth:`workspace_points`, :meth:`visual_width`,
:meth:`torque_marker_radius`), the 3-RRR and the five-bar among them. The scene is built
from the URDF's visual geometry through Pinocchio's
``pinocchio.visualize.MeshcatVisualizer`` (the 3-RRR's base triangle, proximal links,
distal tracks, sliding masses (orange) and platform; the five-bar's base bar, legs,
sliders and end point), plus the planned path (the ``x, y`` columns) drawn in the plane
as a line and, optionally, one disc per base actuator at G_i whose radius scales with
|tau_i| (red for tau_i > 0, purple for tau_i < 0). The run plays as a meshcat
animation with one key frame per CSV row at the run's time stamps, so it plays at real
speed and meshcat's "Animations" controls replay and scrub it.

Two outputs:

- :func:`serve`: a live meshcat server; prints the URL and serves until Ctrl-C, then
  kills the server process.
- :func:`write_static_html`: meshcat's self-contained static page (three.js and the
  scene inlined), which plays offline with no server; the server used to build it is
  killed before returning.

meshcat is imported only inside the functions, so importing this module never needs it.
"""

from __future__ import annotations

import contextlib
import io
import math
import signal
import time as _time
import webbrowser
from pathlib import Path
from typing import Any, Callable, Dict, Iterator, NamedTuple, Optional, Tuple, Union

import numpy as np

from .errors import (
    InputFileError,
    MechanismError,
    MissingExtraError,
    RRRError,
    format_value,
)
from .mechanism import Mechanism
from .params import Config, RobotTable
from .run_folder import load_run as _load_run_folder
from .signals import TERMINATION_SIGNALS, extension_imports_deferred, signal_handlers

__all__ = [
    "INSTALL_HINT",
    "MeshcatMissingError",
    "RunData",
    "build_scene",
    "camera_target_and_height",
    "load_run",
    "meshcat_server",
    "serve",
    "server_processes",
    "static_html",
    "torque_marker_radius",
    "torque_marker_scale",
    "workspace_points",
    "write_static_html",
]

#: Message of :class:`MeshcatMissingError`.
INSTALL_HINT = "meshcat is not installed: pip install 'rrr-pin[viz]'"
#: Root node of the robot in the meshcat tree (``/meshcat/<ROOT>/visuals/<geometry>``).
ROBOT_NODE = "rrr"
#: Node of the planned path.
PATH_NODE = "planned_path"
#: Node holding the torque markers (``<TORQUE_NODE>/leg<i>_pos``, ``.../leg<i>_neg``).
TORQUE_NODE = "torque_markers"
#: Marker colours: tau_i > 0 (counter-clockwise) and tau_i < 0.
TORQUE_COLOURS = (0xD62728, 0x8E44AD)
#: Colour of the planned path.
PATH_COLOUR = 0x111111
#: Background gradient (top, bottom), RGB in [0, 1].
BACKGROUND = ((1.0, 1.0, 1.0), (0.82, 0.84, 0.87))
#: Vertical field of view of meshcat's default camera [deg].
CAMERA_FOV_DEG = 75.0
#: Aspect ratio (width / height) assumed when framing the workspace.
CAMERA_ASPECT = 4.0 / 3.0
#: Scale given to a hidden marker (a zero scale would make a singular matrix).
_HIDDEN = 1e-4


#: meshcat (the ``viz`` extra) is not installed: the package's one missing-extra error.
MeshcatMissingError = MissingExtraError


class RunData(NamedTuple):
    """What the visualization needs from a run folder.

    Attributes:
        config: The run's configuration (from summary.json's ``parameters``).
        t: Row times [s] (N,).
        dt: Time step of the run [s].
        pose: (N, task) task coordinates (the 3-RRR's x, y, phi; the five-bar's x, y)
            [m, rad].
        twist: (N, task) their rates [m/s, rad/s].
        acc: (N, task) their accelerations [m/s^2, rad/s^2].
        s: (N, internal) slider positions [m].
        sd: (N, internal) slider velocities [m/s].
        sdd: (N, internal) slider accelerations [m/s^2].
        tau: (N, actuated) base torques [N m].
        taubar: (N, actuated) baseline torques [N m].
        columns: The table's numeric columns by name (the robot's result columns but
            ``phase``), (N,) each.
        mechanism: The run's robot (``config.mechanism``).
        q: (N, nq) the tree configuration of the mechanism's URDF at each row
            (:meth:`~rrr_pin.mechanism.Mechanism.tree_configurations`).
        workspace: (M, 2) points the robot covers [m]
            (:meth:`~rrr_pin.mechanism.Mechanism.workspace_points`): what the camera frames.
    """

    config: Config
    t: np.ndarray
    dt: float
    pose: np.ndarray
    twist: np.ndarray
    acc: np.ndarray
    s: np.ndarray
    sd: np.ndarray
    sdd: np.ndarray
    tau: np.ndarray
    taubar: np.ndarray
    columns: Dict[str, np.ndarray]
    mechanism: Mechanism
    q: np.ndarray
    workspace: np.ndarray

    @property
    def robot(self) -> RobotTable:
        """The run's robot parameters (``config.robot``: the 3-RRR's or the five-bar's)."""
        return self.config.robot


def load_run(run_dir: Union[str, Path]) -> RunData:
    """Read a run folder written by ``rrr-pin run`` (trajectory.csv and summary.json).

    The files are read by :func:`rrr_pin.run_folder.load_run`; this adds the arrays the
    scene needs, the rows' tree configurations and workspace from the run's mechanism
    (so a robot the viewer cannot draw is refused before a server starts).

    Args:
        run_dir: The folder.

    Returns:
        The run's configuration and motion.

    Raises:
        InputFileError: Missing or malformed summary.json or trajectory.csv.
        ConfigError: summary.json's parameters are invalid.
        MechanismError: The run's robot has no URDF or lacks a viewer member.
        KinematicsError: A row cannot be placed (names its time).
    """
    folder = Path(run_dir)
    config, c = _load_run_folder(folder, hint=" (not a run folder?)")
    mech = config.mechanism
    t = np.asarray(c["t"], dtype=float)
    if t.size > 1 and not np.all(np.diff(t) > 0):
        raise InputFileError("t does not increase", path=str(folder / "trajectory.csv"), column="t")
    columns = {k: np.asarray(v, dtype=float) for k, v in c.items() if k != "phase"}
    task = mech.task_names
    act, internal = range(1, mech.sizes.actuated + 1), range(1, mech.sizes.internal + 1)

    def cols(names: Any) -> np.ndarray:
        return np.column_stack([columns[n] for n in names]).reshape(len(t), -1)

    mech.urdf()  # (a mechanism without one has no scene: refused here, before a server)
    q = np.asarray(mech.tree_configurations(columns), dtype=float)
    if q.ndim != 2 or q.shape[0] != len(t):
        raise MechanismError(
            f"mechanism {format_value(mech.kind)} gave tree configurations of shape "
            f"{q.shape} for {len(t)} rows"
        )
    return RunData(
        config=config,
        t=t,
        dt=float(config.trajectory.dt),
        pose=cols(task),
        twist=cols(c + "d" for c in task),
        acc=cols(c + "dd" for c in task),
        s=cols(f"s{i}" for i in internal),
        sd=cols(f"sd{i}" for i in internal),
        sdd=cols(f"sdd{i}" for i in internal),
        tau=cols(f"tau{i}" for i in act),
        taubar=cols(f"taubar{i}" for i in act),
        columns=columns,
        mechanism=mech,
        q=q,
        workspace=np.asarray(mech.workspace_points(columns), dtype=float).reshape(-1, 2),
    )


def _import_meshcat() -> Tuple[Any, Any, Any]:
    """meshcat, meshcat.geometry and Pinocchio's MeshcatVisualizer, or a clear error."""
    try:
        import meshcat
        import meshcat.animation  # noqa: F401  (used through the package)
        import meshcat.geometry as mg
        from pinocchio.visualize import MeshcatVisualizer
    except ImportError as e:
        raise MeshcatMissingError(INSTALL_HINT) from e
    return meshcat, mg, MeshcatVisualizer


@contextlib.contextmanager
def meshcat_server() -> Iterator[Any]:
    """A ``meshcat.Visualizer`` on a fresh server process, killed on exit.

    meshcat's own start-up message is swallowed (the caller prints ``vis.url()``).

    Yields:
        The visualizer; ``vis.url()`` is its web address, ``vis.window.server_proc`` the
        server process.

    Raises:
        MeshcatMissingError: meshcat is not installed.
        RRRError: The server cannot be started.
    """
    meshcat, _, _ = _import_meshcat()
    proc = None
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            if _die_with_parent_fn() is not None:
                proc, zmq_url = _start_server()
                vis = meshcat.Visualizer(zmq_url=zmq_url)
                vis.window.server_proc = proc
            else:  # pragma: no cover - not Linux: meshcat starts its own server
                vis = meshcat.Visualizer()
    except Exception as e:  # meshcat raises RuntimeError / zmq errors
        if proc is not None:
            proc.kill()
            proc.wait()
        raise RRRError(f"cannot start the meshcat server: {e}") from e
    try:
        yield vis
    finally:
        _stop(vis)


def _die_with_parent_fn() -> Optional[Callable[[], None]]:
    """A ``preexec_fn`` that makes the child get SIGKILL when this process dies
    (Linux prctl PR_SET_PDEATHSIG), so even a SIGKILLed ``rrr-pin viz`` leaves no
    server; None where prctl is unavailable."""
    import ctypes
    import os
    import sys

    if not sys.platform.startswith("linux"):
        return None  # pragma: no cover
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):  # pragma: no cover
        return None
    parent = os.getpid()
    pr_set_pdeathsig = 1

    def die_with_parent() -> None:
        prctl(pr_set_pdeathsig, int(signal.SIGKILL), 0, 0, 0)
        if os.getppid() != parent:  # the parent died before prctl took effect
            os._exit(1)

    return die_with_parent


def _start_server() -> Tuple[Any, str]:
    """Start meshcat's ZMQ server the way ``meshcat.Visualizer()`` does
    (``python -u -m meshcat.servers.zmqserver``, a new session) but tied to this process
    by :func:`_die_with_parent_fn`.

    Returns:
        The server process and its ZMQ address.

    Raises:
        RuntimeError: The server exits before printing its addresses.
    """
    import os
    import subprocess
    import sys

    import meshcat
    from meshcat.servers.zmqserver import match_zmq_url

    env = dict(os.environ)
    # as meshcat does: the server imports meshcat from where this process found it
    env["PYTHONPATH"] = os.path.dirname(os.path.dirname(os.path.abspath(meshcat.__file__)))
    proc = subprocess.Popen(
        [sys.executable, "-u", "-m", "meshcat.servers.zmqserver"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
        start_new_session=True,
        preexec_fn=_die_with_parent_fn(),
    )
    out, errs = proc.stdout, proc.stderr
    assert out is not None and errs is not None  # both are pipes (PIPE above)
    line = ""
    while "zmq_url" not in line:
        line = out.readline().strip().decode("utf-8", "replace")
        if proc.poll() is not None:
            err = errs.read().decode("utf-8", "replace").strip().splitlines()
            raise RuntimeError(
                f"the meshcat server exited with status {proc.returncode}"
                + (f": {err[-1]}" if err else "")
            )
    zmq_url = match_zmq_url(line)
    out.readline()  # web_url=...; the visualizer asks the server for it
    return proc, zmq_url


def _stop(vis: Any) -> None:
    """Kill a visualizer's server process and close its socket."""
    window = vis.window
    proc = getattr(window, "server_proc", None)
    if proc is not None:
        proc.kill()
        try:
            proc.wait(timeout=10)
        except Exception:  # pragma: no cover - a process that ignores SIGKILL
            pass
        for stream in (proc.stdout, proc.stderr):
            if stream is not None:
                stream.close()
    with contextlib.suppress(Exception):
        window.zmq_socket.close(linger=0)


def workspace_points(run: RunData) -> np.ndarray:
    """Points the robot reaches (M, 2) [m], what the camera frames: the mechanism's
    :meth:`~rrr_pin.mechanism.Mechanism.workspace_points` of the run (the base joints,
    the path, and the joints and track ends at 50 instants)."""
    return run.workspace


def camera_target_and_height(run: RunData, margin: float = 1.12) -> Tuple[np.ndarray, float]:
    """Where a camera looking straight down must stand to frame the whole run.

    Args:
        run: The run.
        margin: Extra room around the bounding box of the robot's points (> 1).

    Returns:
        The centre (x, y) of the bounding box [m] and the camera height above it [m]
        for meshcat's default camera (:data:`CAMERA_FOV_DEG`, :data:`CAMERA_ASPECT`).
    """
    pts = workspace_points(run)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    reach = 2.0 * run.mechanism.visual_width()  # link widths, markers
    half = (hi - lo) / 2.0 + reach
    half_h = max(half[1], half[0] / CAMERA_ASPECT) * margin
    return (lo + hi) / 2.0, half_h / math.tan(math.radians(CAMERA_FOV_DEG) / 2.0)


def _set_camera(vis: Any, run: RunData) -> None:
    """Top-down view of the plane, +x to the right and +y up on screen.

    meshcat's orbit controls look at the world origin, so the user scene (``/meshcat``)
    and the grid are shifted to put the centre of the workspace there; the camera stands
    above it.
    """
    centre, height = camera_target_and_height(run)
    T = np.eye(4)
    T[:2, 3] = -centre
    vis.set_transform(T)
    vis["/Grid"].set_transform(T)
    vis["/Axes"].set_property("visible", False)
    vis["/Background"].set_property("top_color", list(BACKGROUND[0]))
    vis["/Background"].set_property("bottom_color", list(BACKGROUND[1]))
    # The camera lives in meshcat's y-up "rotated" frame: (x, y, z) there is (x, -z, y) in
    # the world. A slight offset toward -y keeps the view direction off the up axis.
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [0.0, float(height), float(1e-3 * height)]
    )


def _draw_path(vis: Any, mg: Any, run: RunData, z: float) -> None:
    xyz = np.vstack([run.pose[:, 0], run.pose[:, 1], np.full(len(run.t), z)])
    vis[PATH_NODE].set_object(
        mg.Line(
            mg.PointsGeometry(xyz.astype(np.float32)),
            mg.LineBasicMaterial(color=PATH_COLOUR, linewidth=2),
        )
    )


def torque_marker_scale(run: RunData) -> float:
    """Torque [N m] whose marker has the largest radius: peak |tau| and |taubar| of the run."""
    peak = float(np.nanmax(np.abs(np.concatenate([run.tau, run.taubar]))))
    return peak if math.isfinite(peak) and peak > 0 else 1.0


def torque_marker_radius(run: RunData) -> float:
    """Radius [m] of a torque marker at :func:`torque_marker_scale` (the mechanism's
    :meth:`~rrr_pin.mechanism.Mechanism.torque_marker_radius`)."""
    return float(run.mechanism.torque_marker_radius())


def _marker_pose(g: np.ndarray, z: float, r: float) -> np.ndarray:
    """Pose of a torque marker at G_i with radius scale r (the scale is part of the pose)."""
    T = np.eye(4)
    T[:3, :3] = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]]) @ np.diag([r, 1.0, r])
    T[:3, 3] = [g[0], g[1], z]  # cylinder axis (y) along world z
    return T


def _torque_markers(vis: Any, mg: Any, run: RunData, z: float, thickness: float, k0: int) -> None:
    r_max, peak = torque_marker_radius(run), torque_marker_scale(run)
    for i, (g, scales) in enumerate(
        zip(run.mechanism.base_points(), _marker_scales(run, k0, peak), strict=True)
    ):
        for sign, colour, r in zip(("pos", "neg"), TORQUE_COLOURS, scales, strict=True):
            node = vis[f"{TORQUE_NODE}/leg{i + 1}_{sign}"]
            node.set_object(
                mg.Cylinder(thickness, r_max), mg.MeshLambertMaterial(color=colour, opacity=0.55)
            )
            node.set_transform(_marker_pose(g, z, r))


def _marker_scales(run: RunData, k: int, peak: float) -> list:
    """Per leg, (positive, negative) marker radius scales at row k (|tau| / peak)."""
    out = []
    for i in range(run.tau.shape[1]):
        tau = float(run.tau[k, i])
        r = abs(tau) / peak if math.isfinite(tau) else 0.0
        r = max(r, _HIDDEN)
        out.append((r if tau > 0 else _HIDDEN, r if tau < 0 else _HIDDEN))
    return out


def build_scene(
    vis: Any,
    run: RunData,
    *,
    show_robot: bool = True,
    show_path: bool = True,
    torque_markers: bool = True,
    play: bool = True,
    time: Optional[float] = None,
) -> Dict[str, Any]:
    """Draw a run into a meshcat visualizer and give it the run's animation.

    Args:
        vis: A ``meshcat.Visualizer``.
        run: The run (:func:`load_run`).
        show_robot: Draw the manipulator (from the URDF's visual geometry).
        show_path: Draw the planned path (x, y) as a line in the plane.
        torque_markers: Draw a disc at each G_i (the mechanism's base points) scaling
            with |tau_i|.
        play: Start the animation as soon as a browser shows the scene; with ``False``
            the animation is loaded paused (meshcat's controls still play it).
        time: Time [s] of the row the scene shows before the animation runs (and while
            it is paused); the first row if omitted.

    Returns:
        A description: ``frames`` (key frames), ``fps``, ``duration`` [s], ``nodes``
        (animated meshcat paths), ``torque_scale`` [N m] and ``marker_radius`` [m].

    Raises:
        MeshcatMissingError: meshcat is not installed.
        MechanismError: The run's tree configurations do not fit its URDF's model.
    """
    import pinocchio as pin

    meshcat, mg, MeshcatVisualizer = _import_meshcat()
    from pinocchio.visualize.meshcat_visualizer import applyScalingOnHomegeneousTransform

    from .robots.loop_urdf import load_urdf_text

    n = len(run.t)
    k0 = 0 if time is None else int(np.argmin(np.abs(run.t - time)))
    w = run.mechanism.visual_width()  # link width of the URDF visuals
    _set_camera(vis, run)
    fps = 1.0 / run.dt
    anim = meshcat.animation.Animation(default_framerate=fps)
    nodes = []
    if show_robot:
        # a URDF mechanism's meshes are named relative to its file
        dirs = getattr(run.mechanism, "urdf_package_dirs", None)
        lm = load_urdf_text(run.mechanism.urdf(), package_dirs=dirs() if dirs else None)
        qs = run.q
        if qs.shape[1] != lm.model.nq:
            raise MechanismError(
                f"mechanism {format_value(run.mechanism.kind)} gave tree configurations of "
                f"{qs.shape[1]} coordinates for a URDF with nq = {lm.model.nq}"
            )
        viz = MeshcatVisualizer(lm.model, visual_model=lm.visual_model)
        viz.initViewer(viewer=vis)
        viz.loadViewerModel(rootNodeName=ROBOT_NODE)
        viz.display(qs[k0])
        moving = [g for g in viz.visual_model.geometryObjects if g.parentJoint != 0]
        names = [viz.getViewerNodeName(g, pin.GeometryType.VISUAL) for g in moving]
        ids = [viz.visual_model.getGeometryId(g.name) for g in moving]
        nodes += names
        for k in range(n):
            pin.forwardKinematics(viz.model, viz.data, qs[k])
            pin.updateGeometryPlacements(viz.model, viz.data, viz.visual_model, viz.visual_data)
            frame = anim.at_frame(vis, float(run.t[k]) * fps)
            for g, name, gid in zip(moving, names, ids, strict=True):
                T = applyScalingOnHomegeneousTransform(
                    viz.visual_data.oMg[gid].homogeneous, g.meshScale
                )
                frame[name].set_transform(T)
    if show_path:
        _draw_path(vis, mg, run, 3 * w)
    if torque_markers:
        _torque_markers(vis, mg, run, -3.5 * w, 0.5 * w, k0)
        peak = torque_marker_scale(run)
        for k in range(n):
            frame = anim.at_frame(vis, float(run.t[k]) * fps)
            for i, (rp, rn) in enumerate(_marker_scales(run, k, peak)):
                for sign, r in (("pos", rp), ("neg", rn)):
                    frame[f"{TORQUE_NODE}/leg{i + 1}_{sign}"].set_property(
                        "scale", "vector3", [r, 1.0, r]
                    )
        nodes += [
            f"{TORQUE_NODE}/leg{i + 1}_{sign}"
            for i in range(run.tau.shape[1])
            for sign in ("pos", "neg")
        ]
    if anim.clips:
        vis.set_animation(anim, play=play, repetitions=1)
    return {
        "frames": n,
        "fps": fps,
        "duration": float(run.t[-1] - run.t[0]),
        "nodes": nodes,
        "torque_scale": torque_marker_scale(run),
        "marker_radius": torque_marker_radius(run),
    }


def static_html(run: Optional[RunData], **scene: Any) -> str:
    """meshcat's self-contained static page of a run (plays offline, no server).

    Args:
        run: The run; ``None`` gives an empty scene (meshcat's default grid and lights).
        **scene: Options of :func:`build_scene`.

    Returns:
        The HTML text.

    Raises:
        MeshcatMissingError: meshcat is not installed.
    """
    with meshcat_server() as vis:
        if run is not None:
            build_scene(vis, run, **scene)
        return vis.static_html()


def write_static_html(run_dir: Union[str, Path], path: Union[str, Path], **scene: Any) -> Path:
    """Write the static page of a run folder atomically.

    Args:
        run_dir: Folder written by ``rrr-pin run``.
        path: The HTML file to write.
        **scene: Options of :func:`build_scene`.

    Returns:
        The written path.

    Raises:
        MeshcatMissingError: meshcat is not installed.
        InputFileError: The run folder cannot be read.
        OutputError: The file cannot be written.
    """
    from .results import atomic_write_text

    run = load_run(run_dir)
    text = static_html(run, **scene)
    atomic_write_text(path, text)
    return Path(path)


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


@contextlib.contextmanager
def _termination_as_interrupt() -> Iterator[Dict[int, Any]]:
    """SIGTERM and SIGHUP raise KeyboardInterrupt (so cleanup runs) inside the block,
    where extension modules load with the interrupts deferred (see
    :func:`~rrr_pin.signals.extension_imports_deferred`)."""
    with (
        signal_handlers(dict.fromkeys(TERMINATION_SIGNALS, _raise_interrupt)) as replaced,
        extension_imports_deferred(),
    ):
        yield replaced


def serve(
    run_dir: Union[str, Path],
    *,
    open_browser: bool = False,
    echo: Callable[[str], None] = lambda m: print(m, flush=True),
    poll_s: float = 0.5,
    **scene: Any,
) -> None:
    """Serve a run's scene on a live meshcat server until Ctrl-C.

    Prints the URL to open (``vis.url()``; meshcat moves to the next free port when its
    default ones are taken). On Ctrl-C (KeyboardInterrupt), SIGTERM or SIGHUP the server
    process is killed and the function returns normally; an interruption while the scene
    is still being built propagates (after killing the server).

    Args:
        run_dir: Folder written by ``rrr-pin run``.
        open_browser: Also open the URL in the default web browser.
        echo: Where messages go.
        poll_s: How often [s] to check that the server is still alive.
        **scene: Options of :func:`build_scene`.

    Raises:
        MeshcatMissingError: meshcat is not installed.
        InputFileError: The run folder cannot be read.
        RRRError: The meshcat server dies while serving.
    """
    run = load_run(run_dir)
    with _termination_as_interrupt(), meshcat_server() as vis:
        info = build_scene(vis, run, **scene)
        echo(
            f"meshcat scene of {run_dir}: {info['frames']} frames at {info['fps']:g} fps "
            f"({info['duration']:.3f} s, real speed)"
        )
        if scene.get("torque_markers", True):
            echo(
                f"torque markers: disc at G_i, radius {info['marker_radius']:g} m at "
                f"|tau_i| = {info['torque_scale']:.4g} N m; red tau_i > 0, purple tau_i < 0"
            )
        url, proc = vis.url(), vis.window.server_proc
        try:
            echo(f"open {url}  (Ctrl-C to stop)")
            if open_browser:
                webbrowser.open(url, new=2)
            while proc.poll() is None:
                _time.sleep(poll_s)
        except KeyboardInterrupt:
            echo("stopped")
            return
        raise RRRError(f"the meshcat server exited (status {proc.returncode})")


def server_processes() -> Dict[int, str]:
    """Running meshcat server processes: ``meshcat-server`` or ``python -m
    meshcat.servers.zmqserver`` (what ``meshcat.Visualizer()`` spawns).

    Reads /proc (Linux); an empty mapping elsewhere. Zombies (exited, not yet reaped)
    are not counted.

    Returns:
        pid -> command line.
    """
    out: Dict[int, str] = {}
    proc = Path("/proc")
    if not proc.is_dir():
        return out
    for d in proc.iterdir():
        if not d.name.isdigit():
            continue
        try:
            raw = (d / "cmdline").read_bytes()
            state = (d / "stat").read_text().rsplit(")", 1)[-1].split()[0]
        except OSError:
            continue
        if state == "Z":  # a zombie has exited; only its parent's wait is missing
            continue
        argv = [a.decode("utf-8", "replace") for a in raw.split(b"\0") if a]
        if "meshcat.servers.zmqserver" in argv or any(
            Path(a).name == "meshcat-server" for a in argv[:2]
        ):
            out[int(d.name)] = " ".join(argv)
    return out
