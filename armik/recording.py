"""Rerun recordings of IK solves and simulated reaches, laid out for the viewer.

    >>> armik.record([r_dls, r_mink], "compare.rrd")        # two IK solves, overlaid
    >>> armik.record(sim, "reach.rrd", arm=arm)            # a simulated reach on a user MJCF arm

Entity layout, for each run under a root named by its label (default: the method name, made
unique when repeated: `dls`, `dls_2`, ...):

    <label>/joints/<joint>       joint angle (deg; m for a slide joint), one scalar series per joint
    <label>/distance             endpoint-to-target distance (m)
    <label>/sigma_min            smallest singular value of the position Jacobian (m/rad), IK runs
    <label>/manipulability       product of its singular values, IK runs
    <label>/orientation_error    site orientation error (rad), IK runs with an orientation target
    <label>/torque/<joint>       joint torque (N·m), simulated reaches
    <label>/muscles/<muscle>     muscle activation (0-1), muscle-driven reaches
    <label>/arm/<body>           world pose of each MuJoCo body with geoms (Transform3D per step)
    <label>/arm/<body>/<geom>    its geoms in the body frame (static): capsules, spheres,
                                 ellipsoids, boxes, cylinders, meshes (planes and height fields
                                 are left out; only geom groups 0-2, as MuJoCo's viewer shows)
    <label>/endpoint/path        the endpoint's trail (m, static line strip)
    <label>/endpoint/desired     the desired endpoint trail of a simulated reach (static)
    <label>/endpoint/frame       the endpoint site's x, y, z axes (red, green, blue arrows) at every
                                 step, IK runs with an orientation target
    <label>/endpoint/target_frame  the target orientation's axes at the target (static), the same runs
    <label>/status               a text log entry with the final status, at the last step
    target                       the target point(s) (m, static)

Timelines: `iteration` (sequence: the row of `IKResult.history`, 0 = the start) for IK runs,
`time` (duration, the simulation's seconds) for simulated reaches. The viewer opens on the first run's
timeline; in a recording that holds both kinds, the other kind's traces show when the time panel's
timeline menu (bottom left) is switched to theirs. Every per-step series is sent
as one column with `send_columns`. The file carries a default blueprint: the joint angles, the
distance and (for simulations) the torques, one view per joint group, as time series, and the arm
and target in 3D; several runs share these views, trace by trace, each run in a hue of its own
(`joint_color`). Each time series view has a fixed value range the viewer labels with three numbers
or more (`value_range`) and a time axis that runs `LEGEND_ROOM` beyond the data, where its legend is.

A run is duck-typed: one with a `history` is an IK solve (`armik.IKResult`), one with a `time`
array is a simulated reach (`armik.simulate.SimResult`: `time` s, `q` rad, `endpoint` m,
`distance` m, `torque` N·m, optionally `endpoint_desired`).
"""

from __future__ import annotations

import colorsys
import math
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.parse
import urllib.request
import uuid
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from armik import files, tables
from armik.arm import Arm
from armik.errors import ArmikError
from armik.ik.options import as_quat

APP_ID = "armik"

# Series colours (RGB). A recording of one run gives its joints distinct hues, JOINT_COLORS[j]. When
# runs overlay, each run gets a hue of its own (RUN_HUES[k]) and its joints shades of that hue, from
# dark to light (`joint_color`), so that a run reads as one colour and the legend's names ("shoulder
# (dls)") say which joint a trace is; its distance, σ_min and trail get the hue at full saturation
# (`run_color`). Saturated colours that the viewer's own dark-grey UI does not use.
JOINT_COLORS: tuple[tuple[int, int, int], ...] = (
    (230, 57, 70), (42, 185, 120), (70, 120, 245), (250, 160, 40), (160, 90, 230), (0, 200, 220),
    (240, 90, 180), (180, 200, 40), (150, 110, 80), (200, 200, 200),
)
RUN_HUES: tuple[float, ...] = (0.58, 0.08, 0.33, 0.83, 0.0, 0.5)  # blue, orange, green, magenta, red, teal
RUN_COLORS: tuple[tuple[int, int, int], ...] = tuple(
    tuple(round(255 * c) for c in colorsys.hls_to_rgb(h, 0.5, 1.0)) for h in RUN_HUES)  # type: ignore[misc]
LEGEND_ROOM = 0.35
"""Each time series view shows its time axis this fraction beyond the data's end: the legend sits there
(top right), over no data."""
Y_MARGIN = 0.04
"""Each time series view's fixed value range (`value_range`) is widened by this fraction on both sides,
so that the labels at its ends are drawn."""
TARGET_COLOR = (255, 80, 0)

_LABEL_OK = re.compile(r"[A-Za-z0-9_.\-]+")
_RESERVED = {"target"}
# MuJoCo geom types drawn with a Rerun archetype; the rest (plane, hfield, sdf, ...) are skipped.
_G = mujoco.mjtGeom
_DRAWN = {int(_G.mjGEOM_CAPSULE), int(_G.mjGEOM_SPHERE), int(_G.mjGEOM_ELLIPSOID), int(_G.mjGEOM_BOX),
          int(_G.mjGEOM_CYLINDER), int(_G.mjGEOM_MESH)}


@dataclass
class _Run:
    """One run, checked and reduced to arrays: what is recorded for it."""

    label: str
    kind: str                       # "ik" or "sim"
    method: str
    status: str
    summary: str                    # "5 iterations" or "1151 steps, 2.3 s", for the status entry
    arm: Arm
    joint_names: tuple[str, ...]
    ticks: np.ndarray               # the run's timeline: sequence ints (IK) or timedelta64[ns] (sim)
    q: np.ndarray                   # (T, n) rad
    distance: np.ndarray            # (T,) m
    endpoint: np.ndarray            # (T, 3) m
    target: np.ndarray              # (3,) m
    extra: dict[str, np.ndarray] = field(default_factory=dict)  # sigma_min, manipulability, torque, ...
    muscles: tuple[str, ...] = ()   # the muscles of extra["activation"] (T, m)

    @property
    def timeline(self) -> str:
        return "iteration" if self.kind == "ik" else "time"

    def index(self, row: int | None = None) -> rr.TimeColumn:
        """The timeline column of every step, or of one row."""
        ticks = self.ticks if row is None else self.ticks[[row]]
        if self.kind == "ik":
            return rr.TimeColumn("iteration", sequence=ticks)
        return rr.TimeColumn("time", duration=ticks)


# --- public API ----------------------------------------------------------------------------

def record(runs: Any, path: str | os.PathLike | None = None, labels: Sequence[str] | None = None,
           spawn: bool = False, arm: Arm | Sequence[Arm] | None = None) -> Path:
    """Record IK solves and simulated reaches in one Rerun `.rrd` file.

    The file is written to a temporary file in the same directory and renamed into place, so that
    a failure leaves no partial file and an existing file at `path` as it was. Angles are recorded
    in degrees, distances in m, torques in N·m, against the iteration (IK) or the time (s).

    Args:
        runs: one result or a list of them: `armik.IKResult` (has `history`) and simulated
            reaches (have `time`), in any mix; each gets a root entity named by its label.
        path: where to write the file; None with spawn=True: a temporary file.
        labels: one per run (letters, digits, `_ . -`; unique; not "target"); default: the method
            name, with `_2`, `_3`, ... appended when repeated.
        spawn: also open the file in the Rerun viewer (a separate process, listening on 127.0.0.1).
        arm: the `armik.Arm` the runs come from (one for all, or one per run), for the 3D
            geometry; default: `Arm.load(run.arm)` for a bundled model name. Pass it for an MJCF
            file or a bundled model built with options (e.g. `Arm.load("planar", lengths=[1, 1])`).

    Returns:
        The path of the file written.

    Raises:
        ArmikError: (nothing written) for an empty list, a run with no steps or no target, labels
            of the wrong number or form, a missing/mismatched arm, or a path that cannot be written.
    """
    prepared = _prepare_all(runs, labels, arm)
    if path is None:
        if not spawn:
            raise ArmikError("record needs a path to write to, or spawn=True to open the viewer")
        fd, tmp = tempfile.mkstemp(prefix="armik-", suffix=".rrd")
        os.close(fd)
        out = Path(tmp)
    else:
        out = _check_writable(path)
    blueprint = _blueprint(prepared)
    _write_atomic(out, prepared, blueprint)
    if spawn:
        view(out)
    return out


def _prepare_all(runs: Any, labels: Sequence[str] | None, arm: Arm | Sequence[Arm] | None) -> list[_Run]:
    """The runs checked and reduced to what is recorded (see `record` for the arguments)."""
    items = [runs] if _is_run(runs) else _as_list(runs)
    if not items:
        raise ArmikError("record needs at least one run (an IK result or a simulated reach); got an empty list")
    arms = _arms_for(items, arm)
    names = _labels(items, labels)
    return [_prepare(run, i, names[i], arms[i]) for i, run in enumerate(items)]


def show(runs: Any, labels: Sequence[str] | None = None, arm: Arm | Sequence[Arm] | None = None,
         width: int | Literal["auto"] = "auto", height: int | Literal["auto"] = 560) -> None:
    """Show runs in the Rerun viewer inline, in a Jupyter notebook cell (the `rerun-notebook` widget).

    The same recording as `record` writes (entities, layout, colours), sent to the notebook's viewer
    instead of a file; it appears when the cell has run.

    Args:
        runs: one result or a list of them (see `record`).
        labels: one per run (see `record`).
        arm: the arm(s) the runs come from (see `record`).
        width: the viewer's width in pixels, or "auto" (the cell's width).
        height: its height in pixels.

    Raises:
        ArmikError: for the runs `record` refuses, or without rerun-notebook
            (`pip install "armik[notebooks]"`).
    """
    prepared = _prepare_all(runs, labels, arm)
    try:
        from rerun.notebook import Viewer
    except ImportError:
        raise ArmikError('the inline viewer needs rerun-notebook: pip install "armik[notebooks]"') from None
    rec = rr.RecordingStream(APP_ID, recording_id=uuid.uuid4())
    try:
        viewer = Viewer(width=width, height=height, recording=rec, blueprint=_blueprint(prepared))
    except Exception as exc:  # rerun raises its own error class when the widget package is missing
        raise ArmikError(f'the inline viewer needs rerun-notebook: pip install "armik[notebooks]" ({exc})') from None
    _send(rec, prepared)
    rec.flush()
    viewer.display()


def check_recording(path: str | os.PathLike) -> Path:
    """The path of an existing `.rrd` recording, or ArmikError saying what is wrong with it.

    Args:
        path: the file to open.

    Returns:
        `path` as a Path.

    Raises:
        ArmikError: when the name does not end in .rrd or there is no such file.
    """
    p = Path(path)
    if p.suffix.lower() != ".rrd":
        raise ArmikError(f"{p} is not a Rerun recording (.rrd); armik writes those with armik reach or armik.record")
    if not p.is_file():
        raise ArmikError(f"no recording at {p}")
    return p


def display_missing() -> str | None:
    """Why the native viewer cannot open a window here (Linux without DISPLAY or WAYLAND_DISPLAY), or None."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return "no display here (neither DISPLAY nor WAYLAND_DISPLAY is set)"
    return None


def view(path: str | os.PathLike, wait: bool = False) -> subprocess.Popen:
    """Open a `.rrd` file in the native Rerun viewer (listening on 127.0.0.1 only).

    Args:
        path: the recording.
        wait: wait until the viewer is closed (else it runs on in a session of its own, and only a
            failure within its first second is reported).

    Returns:
        The viewer process.

    Raises:
        ArmikError: if the file is not an existing .rrd, there is no display (then `view_web` or
            `armik view --web` serves it to a browser instead), or the viewer fails.
    """
    p = check_recording(path)
    why = display_missing()
    if why:
        raise ArmikError(f"cannot open the viewer: {why}; serve it to a browser instead: armik view --web {p}")
    log = tempfile.TemporaryFile(mode="w+")
    proc = subprocess.Popen(_rerun_cmd("--bind", "127.0.0.1", str(p)), start_new_session=not wait,
                            stderr=log, stdout=subprocess.DEVNULL)
    try:
        proc.wait(timeout=None if wait else 1.0)
    except subprocess.TimeoutExpired:
        return proc  # still running: the window is up
    if proc.returncode != 0:
        raise ArmikError(f"the Rerun viewer failed (exit code {proc.returncode}): {_last_line(log)}")
    return proc


def _last_line(log: Any) -> str:
    """The last non-empty line of a process's captured output, without colour codes."""
    log.seek(0)
    lines = [re.sub(r"\x1b\[[0-9;]*m", "", ln).strip() for ln in log.read().splitlines()]
    lines = [ln for ln in lines if ln]
    return lines[-1] if lines else "no message"


def web_url(web_port: int, grpc_port: int, host: str = "127.0.0.1") -> str:
    """The address to open in a browser for `view_web`'s servers.

    Args:
        web_port: the web viewer's HTTP port.
        grpc_port: the gRPC server's port, which holds the recording.
        host: the host name in the URL.

    Returns:
        `http://<host>:<web_port>/?url=rerun+http://<host>:<grpc_port>/proxy` (the inner URL quoted).
    """
    inner = f"rerun+http://{host}:{grpc_port}/proxy"
    return f"http://{host}:{web_port}/?url={urllib.parse.quote(inner, safe='')}"


def free_port() -> int:
    """A TCP port that is free on 127.0.0.1 now (the OS's pick).

    Returns:
        The port number.
    """
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass(frozen=True)
class WebViewer:
    """A running `view_web` server: its process, the URL to open and its two ports on 127.0.0.1."""

    proc: subprocess.Popen
    url: str
    web_port: int
    grpc_port: int


def view_web(path: str | os.PathLike, web_port: int = 9090, grpc_port: int = 9876, timeout: float = 60.0,
             env: Mapping[str, str] | None = None) -> WebViewer:
    """Serve a recording to the Rerun web viewer, on 127.0.0.1 only, and wait until it answers.

    Runs `rerun --serve-web --bind 127.0.0.1 --web-viewer-port W --port G FILE`: an HTTP server
    with the web viewer on port W and a gRPC server with the recording on port G, both bound to the
    loopback address (nothing is reachable from another machine; see the README for ssh -L).

    Args:
        path: the recording (.rrd).
        web_port: the web viewer's HTTP port (0: a free one).
        grpc_port: the recording's gRPC port (0: a free one).
        timeout: how long the servers may take to answer (s).
        env: the servers' environment (default this process's), e.g. `isolated_viewer_env`.

    Returns:
        The `WebViewer`: its process runs in a session of its own; stop it with `stop(viewer.proc)`.

    Raises:
        ArmikError: for a file that is not an existing .rrd, a port in use, or servers that fail or do
            not answer within `timeout`.
    """
    p = check_recording(path)
    web_port, grpc_port = web_port or free_port(), grpc_port or free_port()
    for port in {web_port, grpc_port}:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                raise ArmikError(f"port {port} on 127.0.0.1 is in use; choose others with --port and --grpc-port")
    log = tempfile.TemporaryFile(mode="w+")
    cmd = _rerun_cmd("--serve-web", "--bind", "127.0.0.1", "--web-viewer-port", str(web_port),
                     "--port", str(grpc_port), str(p))
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=log, start_new_session=True,
                            env=None if env is None else dict(env))
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise ArmikError(f"the Rerun web viewer failed (exit code {proc.returncode}): {_last_line(log)}")
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{web_port}/", timeout=2):
                return WebViewer(proc, web_url(web_port, grpc_port), web_port, grpc_port)
        except OSError:
            time.sleep(0.2)
    stop(proc)
    raise ArmikError(f"the Rerun web viewer did not answer on 127.0.0.1:{web_port} within {timeout:g} s")


def stop(proc: subprocess.Popen, timeout: float = 10.0) -> None:
    """Stop a viewer or server process started here (and its process group), and wait for it.

    Args:
        proc: the process (`view` or `view_web`'s).
        timeout: how long to wait after SIGTERM before SIGKILL (s).
    """
    if proc.poll() is not None:
        return
    try:
        group = os.getpgid(proc.pid) == proc.pid  # a session of its own: stop its children too
    except ProcessLookupError:
        group = False
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig) if group else proc.send_signal(sig)
        except ProcessLookupError:
            pass
        try:
            proc.wait(timeout=timeout)
            return
        except subprocess.TimeoutExpired:
            continue


def screenshot(path: str | os.PathLike, out: str | os.PathLike, size: tuple[int, int] = (1600, 900),
               timeout: float = 180.0, env: Mapping[str, str] | None = None, notices: bool = False) -> Path:
    """Open a recording in the real Rerun viewer, headless, and save a screenshot (PNG) to `out`.

    The file is streamed to the viewer on its standard input (`rerun -`), which loads all of it
    into memory before the screenshot is taken; a file named on the command line goes through the
    viewer's catalog, which fetches chunks on demand, and a screenshot can then catch a view half
    drawn. The viewer needs a Vulkan driver (Debian: `mesa-vulkan-drivers`, CPU rendering by
    llvmpipe) and listens on 127.0.0.1 only.

    Args:
        path: the recording (.rrd).
        out: the PNG to write (replaced).
        size: the window (width, height) in logical points (the PNG has pixels_per_point times as
            many pixels, 2 headless).
        timeout: how long the viewer may take (s).
        env: the viewer's environment (default this process's), e.g. `isolated_viewer_env`.
        notices: keep the viewer's notices ("Software rasterizer detected", the graphics adapter,
            "Headless viewer running"), which it shows over the top right of the window; by default its
            log is limited to errors (RUST_LOG=error), which keeps them out of the picture.

    Returns:
        `out`, written.

    Raises:
        ArmikError: when there is no recording, or the viewer fails or writes no screenshot within
            `timeout` seconds.
    """
    src, out = Path(path), Path(out)
    if not src.is_file():
        raise ArmikError(f"no recording at {src}")
    out.unlink(missing_ok=True)
    cmd = _rerun_cmd("--headless", "--new", "--bind", "127.0.0.1", "--hide-welcome-screen",
                     "--window-size", f"{size[0]}x{size[1]}", "--screenshot-to", str(out.resolve()), "-")
    run_env = dict(os.environ if env is None else env)
    if not notices:
        run_env["RUST_LOG"] = "error"
    with src.open("rb") as stdin:  # a session of its own: a timeout stops the viewer binary too, not only `python -m`
        proc = subprocess.Popen(cmd, stdin=stdin, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env=run_env, start_new_session=True)
        try:
            stdout, stderr = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            stop(proc)
            raise ArmikError(f"the Rerun viewer took more than {timeout:g} s to take a screenshot") from None
    if proc.returncode != 0 or not out.is_file():
        tail = "\n".join((stderr or stdout).strip().splitlines()[-5:])
        raise ArmikError(f"the Rerun viewer failed (exit code {proc.returncode}) and wrote no screenshot: {tail}")
    return out


def isolated_viewer_env(directory: str | os.PathLike) -> dict[str, str]:
    """Environment for running the viewer with its settings under `directory` and analytics off.

    The Rerun CLI keeps its analytics settings in the user's config directory: this points the
    XDG directories into `directory` and runs `rerun analytics disable` there, so that tests and
    CI neither send usage data nor touch the user's own settings.

    Args:
        directory: where the viewer's config, data, cache and runtime directories go (created).

    Returns:
        A copy of this process's environment with the XDG variables pointing there.
    """
    root = Path(directory)
    env = dict(os.environ)
    for var, sub in (("XDG_CONFIG_HOME", "config"), ("XDG_DATA_HOME", "data"), ("XDG_CACHE_HOME", "cache"),
                     ("XDG_RUNTIME_DIR", "runtime")):
        (root / sub).mkdir(parents=True, exist_ok=True, mode=0o700)
        env[var] = str(root / sub)
    subprocess.run(_rerun_cmd("analytics", "disable"), env=env, capture_output=True, check=True, timeout=60)
    return env


# --- checking the runs ---------------------------------------------------------------------

def _rerun_cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "rerun", *args]


def _is_run(obj: Any) -> bool:
    return hasattr(obj, "history") or hasattr(obj, "time")


def _as_list(runs: Any) -> list[Any]:
    try:
        return list(runs)
    except TypeError:
        return [runs]  # not a run and not a list of runs: _kind says so


def _kind(run: Any, i: int) -> str:
    if hasattr(run, "history"):
        return "ik"
    if hasattr(run, "time"):
        return "sim"
    raise ArmikError(f"run {i} ({type(run).__name__}) is neither an IK result (with a history) "
                     "nor a simulated reach (with a time array)")


def _arms_for(items: list[Any], arm: Arm | Sequence[Arm] | None) -> list[Arm]:
    """The Arm of each run: the one given, one per run, or loaded by the run's bundled model name."""
    if isinstance(arm, Arm):
        return [arm] * len(items)
    if arm is not None:
        if not isinstance(arm, Sequence):
            raise ArmikError(f"arm must be one armik.Arm or one per run ({len(items)}), got {arm!r}")
        arm = list(arm)
        if len(arm) != len(items) or not all(isinstance(a, Arm) for a in arm):
            raise ArmikError(f"arm must be one armik.Arm or one per run ({len(items)}), got {len(arm)} items")
        return arm
    from armik import models

    loaded: dict[str, Arm] = {}
    out = []
    for i, run in enumerate(items):
        name = str(getattr(run, "arm", "") or "")
        if name not in models.BUNDLED and name not in models.VARIANTS:
            raise ArmikError(f"run {i} comes from arm {name!r}, not a bundled model "
                             f"({', '.join(models.BUNDLED)}): pass arm=armik.Arm.load(...) for its geometry")
        if name not in loaded:
            loaded[name] = _default_arm(name)
        if not _same_arm(loaded[name], run):
            raise ArmikError(f"run {i} comes from a {name!r} arm other than the default one (scaled, or built with "
                             "options): pass the arm it comes from as arm=, for its geometry")
        out.append(loaded[name])
    return out


_DEFAULT_ARMS = threading.local()


def _default_arm(name: str) -> Arm:
    """The bundled arm `name` with its default options, loaded once per thread (an Arm is single-threaded,
    and loading one searches its reach: some 50 ms, as long as writing a small recording), at the posture
    it was loaded with (a run drawn before may have moved joints the next one does not set)."""
    arms: dict[str, tuple[Arm, np.ndarray]] = _DEFAULT_ARMS.__dict__.setdefault("arms", {})
    if name not in arms:
        arm = Arm.load(name)
        arms[name] = (arm, arm.data.qpos.copy())
    arm, qpos = arms[name]
    arm.data.qpos[:] = qpos
    mujoco.mj_kinematics(arm.model, arm.data)
    return arm


def _same_arm(arm: Arm, run: Any) -> bool:
    """Whether the run's final endpoint is where `arm` puts its final posture (within 1 µm): a run from
    an arm scaled or built with other options, under the same name, would be drawn wrong. A run too
    malformed to tell is left to `_prepare`, which says what is wrong with it."""
    try:
        q, seen = np.asarray(run.q, dtype=float), np.asarray(run.endpoint, dtype=float)
        q, seen = (q[-1], seen[-1]) if q.ndim == 2 else (q, seen)  # a simulated reach: its last step
    except (AttributeError, TypeError, ValueError, IndexError):
        return True
    if q.shape != (arm.n,) or seen.shape != (3,) or not (np.all(np.isfinite(q)) and np.all(np.isfinite(seen))):
        return True
    return bool(np.linalg.norm(arm.forward(q) - seen) <= 1e-6)


def _labels(items: list[Any], labels: Sequence[str] | None) -> list[str]:
    if labels is not None:
        if isinstance(labels, (str, bytes)) or not isinstance(labels, Sequence):
            raise ArmikError(f"labels must be a list of strings, one per run, got {labels!r}")
        labels = list(labels)
        if len(labels) != len(items):
            raise ArmikError(f"labels must have one entry per run: {len(items)} runs, {len(labels)} labels")
        for lb in labels:
            if not isinstance(lb, str) or not _LABEL_OK.fullmatch(lb) or lb in _RESERVED or lb.startswith("__"):
                raise ArmikError(f"bad label {lb!r}: use letters, digits and _ . - (not 'target')")
        if len(set(labels)) != len(labels):
            raise ArmikError(f"labels must be unique, got {labels}")
        return labels
    out: list[str] = []
    for run in items:
        base = re.sub(r"[^A-Za-z0-9_.\-]", "_", str(getattr(run, "method", "") or "run"))
        if base in _RESERVED or base.startswith("__"):
            base = f"run_{base.strip('_')}"
        label, k = base, 1
        while label in out:
            k += 1
            label = f"{base}_{k}"
        out.append(label)
    return out


def _array(run: Any, name: str, i: int, shape: tuple[int | None, ...]) -> np.ndarray:
    """run.<name> as a float array of the given shape (None: any length)."""
    try:
        a = np.asarray(getattr(run, name), dtype=float)
    except AttributeError:
        raise ArmikError(f"run {i} has no {name}") from None
    except (TypeError, ValueError):
        raise ArmikError(f"run {i}: {name} is not an array of numbers") from None
    if a.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, a.shape, strict=True)):
        want = "×".join("T" if s is None else str(s) for s in shape)
        raise ArmikError(f"run {i}: {name} has shape {a.shape}, expected ({want})")
    return a


def _prepare(run: Any, i: int, label: str, arm: Arm) -> _Run:
    kind = _kind(run, i)
    src = run.history if kind == "ik" else run
    try:
        steps = len(src.distance) if kind == "ik" else len(run.time)
    except TypeError:
        steps = 0
    if steps == 0:
        what = "an empty history" if kind == "ik" else "no simulation steps"
        raise ArmikError(f"run {i} ({label}) has {what}: nothing to record")
    names = tuple(getattr(run, "joint_names", ()) or arm.joint_names)
    if names != arm.joint_names:
        raise ArmikError(f"run {i} ({label}) moves joints {list(names)} but the arm has {list(arm.joint_names)}: "
                         "pass the arm it comes from as arm=")
    n = arm.n
    q = _array(src, "q", i, (steps, n))
    distance = _array(src, "distance", i, (steps,))
    endpoint = _array(src, "endpoint", i, (steps, 3))
    if getattr(run, "target", None) is None:
        raise ArmikError(f"run {i} ({label}) has no target")
    target = arm.check_target(run.target)  # (3,) m; a planar arm's (x, y) too
    extra: dict[str, np.ndarray] = {}
    if kind == "ik":
        ticks = np.arange(steps, dtype=np.int64)
        summary = f"{getattr(run, 'iterations', steps - 1)} iterations"
        for key in ("sigma_min", "manipulability", "orientation_error"):
            if getattr(src, key, None) is not None:
                extra[key] = _array(src, key, i, (steps,))
        if getattr(run, "target_orientation", None) is not None:
            extra.update(_pose_frames(run, arm, q, i))
    else:
        t = _array(run, "time", i, (steps,))
        if not np.all(np.isfinite(t)):
            raise ArmikError(f"run {i} ({label}): time must be finite")
        ns = np.round(t * 1e9).astype(np.int64)  # the viewer's durations are integer nanoseconds
        ticks = ns.astype("timedelta64[ns]")
        summary = f"{steps} steps, {t[-1]:.3g} s"
        if getattr(run, "torque", None) is not None:
            extra["torque"] = _array(run, "torque", i, (steps, n))
        if getattr(run, "endpoint_desired", None) is not None:
            extra["endpoint_desired"] = _array(run, "endpoint_desired", i, (steps, 3))
        muscles = tuple(str(m) for m in getattr(run, "muscles", ()) or ())
        if muscles:
            extra["activation"] = _array(run, "activation", i, (steps, len(muscles)))
    status = getattr(run, "status", "")
    return _Run(label=label, kind=kind, method=str(getattr(run, "method", "")),
                status=str(getattr(status, "value", status)), summary=summary, arm=arm, joint_names=names,
                ticks=ticks, q=q, distance=distance, endpoint=endpoint, target=target, extra=extra,
                muscles=tuple(str(m) for m in getattr(run, "muscles", ()) or ()) if kind == "sim" else ())


def _pose_frames(run: Any, arm: Arm, q: np.ndarray, i: int) -> dict[str, np.ndarray]:
    """A pose run's orientations: the target's (3, 3) from its quaternion and the endpoint site's at every
    step (T, 3, 3), from forward kinematics on data of its own."""
    try:
        quat = as_quat(_array(run, "target_orientation", i, (4,)))  # normalised and checked as `solve` does
    except ArmikError as exc:
        raise ArmikError(f"run {i}: target_{exc}") from None
    target = np.empty(9)
    mujoco.mju_quat2Mat(target, quat)
    frames = np.empty((len(q), 3, 3))
    for t, d in _kinematics_along(arm, q):
        frames[t] = d.site_xmat[arm.site_id].reshape(3, 3)
    return {"target_frame": target.reshape(3, 3), "frames": frames}


AXIS_COLORS = np.array([[220, 50, 50], [50, 170, 50], [50, 90, 220]], dtype=np.uint8)
"""The colours of a frame's x, y and z axes (red, green, blue) in the 3D view."""


def _send_frames(rec: rr.RecordingStream, run: _Run, scale: float) -> None:
    """A pose run's axes in the 3D view: the target orientation's at the target (static), and the endpoint
    site's at every step (`frame`), each axis 0.15 × the reach long."""
    length, frames = 0.15 * scale, run.extra["frames"]
    rec.log(f"{run.label}/endpoint/target_frame", rr.Arrows3D(origins=np.repeat(run.target[None], 3, axis=0),
                                                              vectors=length * run.extra["target_frame"].T,
                                                              colors=AXIS_COLORS), static=True)
    columns = rr.Arrows3D.columns(origins=np.repeat(run.endpoint, 3, axis=0),
                                  vectors=length * np.transpose(frames, (0, 2, 1)).reshape(-1, 3),
                                  colors=np.tile(AXIS_COLORS, (len(frames), 1)))
    rec.send_columns(f"{run.label}/endpoint/frame", indexes=[run.index()], columns=columns.partition([3] * len(frames)))


def _check_writable(path: Any) -> Path:
    return files.output_path(path, "the recording")


# --- writing -------------------------------------------------------------------------------

def _write_atomic(path: Path, runs: list[_Run], blueprint: rrb.Blueprint) -> None:
    """Write the recording to a temporary file beside `path`, check it, then rename it into place."""
    with files.writing(path, f"the recording to {path}") as tmp:
        rec = rr.RecordingStream(APP_ID, recording_id=uuid.uuid4())
        if not rr.is_enabled(rec):
            raise ArmikError("Rerun logging is switched off in this environment (RERUN=off?): "
                             "unset it to write recordings")
        rec.save(tmp, default_blueprint=blueprint)
        _send(rec, runs)
        rec.flush()
        rec.disconnect()  # closes the file sink: writes the footer
        _check_file(tmp)


def _check_file(path: Path) -> None:
    """The file holds a recording and a blueprint (it was written to the end)."""
    from rerun.chunk import RrdReader

    try:
        reader = RrdReader(path)
        ok = bool(reader.recordings()) and bool(reader.blueprints())
    except Exception as exc:  # a truncated or unreadable file
        raise OSError(f"the written recording is unreadable ({exc})") from None
    if not ok:
        raise OSError("the written recording is incomplete")


def _send(rec: rr.RecordingStream, runs: list[_Run]) -> None:
    rec.send_recording_name("armik: " + ", ".join(r.label for r in runs))
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    targets = np.unique(np.array([r.target for r in runs]), axis=0)
    scale = _scale(runs)
    rec.log("target", rr.Points3D(targets, radii=0.035 * scale, colors=[TARGET_COLOR]), static=True)
    several = len(runs) > 1
    for k, run in enumerate(runs):
        _send_run(rec, run, k, several, scale)


def _scale(runs: list[_Run]) -> float:
    reach = max(r.arm.max_reach for r in runs)
    return float(reach) if np.isfinite(reach) and reach > 0 else 1.0


def _shade(rgb: Sequence[int], k: int) -> list[int]:
    """The k-th variant of a colour: lighter for every later k (the desired trail of a simulation)."""
    f = min(0.6, 0.3 * k)
    return [round(c + (255 - c) * f) for c in rgb]


def joint_color(joint: int, run: int = 0, joints: int = 1, overlaid: bool = False) -> list[int]:
    """The colour of a joint's angle and torque series.

    Args:
        joint: the joint's index in the arm.
        run: the run's index in the recording.
        joints: the run's number of joints (for the shades of an overlaid run).
        overlaid: whether several runs share the views: then every joint of run k is a shade of the
            run's hue (dark to light by joint), else each joint has a hue of its own.

    Returns:
        [r, g, b], 0-255.
    """
    if not overlaid:
        return list(JOINT_COLORS[joint % len(JOINT_COLORS)])
    hue = RUN_HUES[run % len(RUN_HUES)]
    light = 0.55 + 0.30 * joint / max(joints - 1, 1)  # lighter than the run colour (0.5): a line's blended
    # edges, darker, are not taken for another series' colour
    sat = 0.9 if joint % 2 == 0 else 0.65  # neighbours differ in saturation too
    return [round(255 * c) for c in colorsys.hls_to_rgb(hue, light, sat)]


def run_color(run: int) -> list[int]:
    """The colour of a run's distance, σ_min and manipulability series and endpoint trail.

    Args:
        run: the run's index in the recording.

    Returns:
        [r, g, b], 0-255: the run's hue at full saturation.
    """
    return list(RUN_COLORS[run % len(RUN_COLORS)])


def _series(rec: rr.RecordingStream, entity: str, index: rr.TimeColumn, values: np.ndarray, name: str,
            color: Sequence[int]) -> None:
    rec.log(entity, rr.SeriesLines(names=[name], colors=[color], widths=[2.0]), static=True)
    rec.send_columns(entity, indexes=[index], columns=rr.Scalars.columns(scalars=values))


def _send_run(rec: rr.RecordingStream, run: _Run, k: int, several: bool, scale: float) -> None:
    lb, idx = run.label, run.index()
    degrees = tables.readable(run.q, run.arm.slides)
    for j, jn in enumerate(run.joint_names):
        color = joint_color(j, k, len(run.joint_names), several)
        name = f"{jn} ({lb})" if several else jn
        part = rr.escape_entity_path_part(jn)
        _series(rec, f"{lb}/joints/{part}", idx, degrees[:, j], name, color)
        if "torque" in run.extra:
            _series(rec, f"{lb}/torque/{part}", idx, run.extra["torque"][:, j], name, color)
    for i, mn in enumerate(run.muscles):
        name = f"{mn} ({lb})" if several else mn
        _series(rec, f"{lb}/muscles/{rr.escape_entity_path_part(mn)}", idx, run.extra["activation"][:, i], name,
                joint_color(i, k, len(run.muscles), several))
    color = run_color(k)
    _series(rec, f"{lb}/distance", idx, run.distance, lb, color)
    for key in ("sigma_min", "manipulability", "orientation_error"):
        if key in run.extra:
            _series(rec, f"{lb}/{key}", idx, run.extra[key], lb, color)
    rec.log(f"{lb}/endpoint/path", rr.LineStrips3D([run.endpoint], radii=0.003 * scale, colors=[color]),
            static=True)
    if "endpoint_desired" in run.extra:
        rec.log(f"{lb}/endpoint/desired", rr.LineStrips3D([run.extra["endpoint_desired"]], radii=0.002 * scale,
                                                          colors=[_shade(color, 2)]), static=True)
    if "target_frame" in run.extra:
        _send_frames(rec, run, scale)
    _send_arm(rec, run, f"{lb}/arm")
    text = f"{lb}: {run.status or 'done'} ({run.method}, {run.summary}, final distance {run.distance[-1]:.3g} m)"
    level = "INFO" if run.status in ("converged", "reached", "") else "WARN"
    rec.send_columns(f"{lb}/status", indexes=[run.index(-1)], columns=rr.TextLog.columns(text=[text], level=[level]))


# --- the arm in 3D -------------------------------------------------------------------------

def body_poses(arm: Arm, q: np.ndarray, bodies: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The world poses of some bodies over a joint trajectory, on data of their own.

    Args:
        arm: the arm; its other joints keep their values in `arm.data.qpos`.
        q: joint angles (T, n) rad, one posture per row.
        bodies: body ids (nb,).

    Returns:
        (positions (T, nb, 3) m, quaternions (T, nb, 4) as (x, y, z, w)).
    """
    pos = np.empty((len(q), len(bodies), 3))
    quat = np.empty((len(q), len(bodies), 4))
    for t, d in _kinematics_along(arm, q):
        pos[t] = d.xpos[bodies]
        quat[t] = d.xquat[bodies]
    return pos, quat[..., [1, 2, 3, 0]]


def _kinematics_along(arm: Arm, q: np.ndarray) -> Iterator[tuple[int, mujoco.MjData]]:
    """(t, data) after `mj_kinematics` at each posture q[t] (rad), on data of its own (the arm's other joints
    at their values in `arm.data.qpos`; the joints the IK's drive set with them: couplings)."""
    m = arm.model
    d = mujoco.MjData(m)
    d.qpos[:] = arm.data.qpos
    for t, row in enumerate(q):
        arm.write_q(d.qpos, row)
        mujoco.mj_kinematics(m, d)
        yield t, d


def _visible_geoms(arm: Arm) -> dict[int, list[int]]:
    """Geoms to draw, by body: the drawable types, in groups 0-2 (where no moving body has any there: the
    geoms in the other groups too, as a robot's collision geoms, so that an arm whose visual meshes were
    left out is still drawn), not fully transparent, and not scenery: a geom of the world body that reaches farther
    than 2·max_reach + 1 m from the shoulder (MyoSuite's room and logo meshes) would frame the 3D view
    around itself instead of the arm."""
    m = arm.model
    d = mujoco.MjData(m)  # (the world body's geoms do not move: their place at any posture)
    mujoco.mj_kinematics(m, d)
    far = 2.0 * arm.max_reach + 1.0
    out: dict[int, list[int]] = {}
    hidden: dict[int, list[int]] = {}  # a body's geoms in groups 3-5 (a model's collision geoms, usually)
    for g in range(m.ngeom):
        rgba = m.mat_rgba[m.geom_matid[g]] if m.geom_matid[g] >= 0 else m.geom_rgba[g]
        if int(m.geom_type[g]) not in _DRAWN or not rgba[3] > 0:
            continue
        if m.geom_bodyid[g] == 0 and np.linalg.norm(d.geom_xpos[g] - arm.base) + m.geom_rbound[g] > far:
            continue
        (out if m.geom_group[g] <= 2 else hidden).setdefault(int(m.geom_bodyid[g]), []).append(g)
    if not any(m.body_weldid[b] != 0 for b in out):  # no moving body to show (the visual meshes left out)
        for body, geoms in hidden.items():
            out.setdefault(body, geoms)
    return out


def _send_arm(rec: rr.RecordingStream, run: _Run, root: str) -> None:
    m = run.arm.model
    geoms = _visible_geoms(run.arm)
    bodies = np.array(sorted(geoms), dtype=int)
    if bodies.size == 0:
        return
    pos, quat = body_poses(run.arm, run.q, bodies)
    for b_i, b in enumerate(bodies):
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(b)) or f"body{b}"
        entity = f"{root}/{rr.escape_entity_path_part(name)}"
        p, qt = pos[:, b_i], quat[:, b_i]
        if np.ptp(p, axis=0).max() == 0 and np.ptp(qt, axis=0).max() == 0:
            rec.log(entity, rr.Transform3D(translation=p[0], quaternion=qt[0]), static=True)
        else:
            rec.send_columns(entity, indexes=[run.index()],
                             columns=rr.Transform3D.columns(translation=p, quaternion=qt))
        for g in geoms[int(b)]:
            gname = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
            rec.log(f"{entity}/{rr.escape_entity_path_part(gname)}", _geom_archetype(m, g), static=True)


def _geom_archetype(m: mujoco.MjModel, g: int) -> Any:
    """A Rerun archetype drawing MuJoCo geom g in its body's frame."""
    t = int(m.geom_type[g])
    size, p = m.geom_size[g], m.geom_pos[g]
    w, x, y, z = m.geom_quat[g]
    qt = rr.Quaternion(xyzw=[x, y, z, w])
    rgba = m.mat_rgba[m.geom_matid[g]] if m.geom_matid[g] >= 0 else m.geom_rgba[g]
    color = [np.round(np.clip(rgba, 0, 1) * 255).astype(np.uint8)]
    solid = rr.components.FillMode.Solid
    if t == _G.mjGEOM_CAPSULE:  # MuJoCo: centred, half-length size[1] along z; Rerun: from one end along +z
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, m.geom_quat[g])
        end = p - rot.reshape(3, 3)[:, 2] * size[1]
        return rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]], translations=[end], quaternions=[qt],
                             colors=color, fill_mode=solid)
    if t == _G.mjGEOM_CYLINDER:
        return rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], centers=[p], quaternions=[qt],
                              colors=color, fill_mode=solid)
    if t == _G.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size], centers=[p], quaternions=[qt], colors=color, fill_mode=solid)
    if t in (_G.mjGEOM_SPHERE, _G.mjGEOM_ELLIPSOID):
        half = [size[0]] * 3 if t == _G.mjGEOM_SPHERE else size
        return rr.Ellipsoids3D(half_sizes=[half], centers=[p], quaternions=[qt], colors=color, fill_mode=solid)
    # A mesh: its vertices are in the mesh frame, which geom_pos/geom_quat place in the body.
    mid = int(m.geom_dataid[g])
    v0, nv = m.mesh_vertadr[mid], m.mesh_vertnum[mid]
    f0, nf = m.mesh_faceadr[mid], m.mesh_facenum[mid]
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, m.geom_quat[g])
    verts = m.mesh_vert[v0:v0 + nv] @ rot.reshape(3, 3).T + p
    return rr.Mesh3D(vertex_positions=verts, triangle_indices=m.mesh_face[f0:f0 + nf], albedo_factor=color[0])


# --- the default blueprint -----------------------------------------------------------------

JOINT_GROUPS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("shoulder", ("shoulder",)), ("elbow and forearm", ("elbow", "forearm")), ("wrist", ("wrist",)))
"""Torque views, one per group of joints (by the joint name's first word); other joints get a view each."""


def joint_groups(names: Sequence[str]) -> list[tuple[str, list[int]]]:
    """The joints grouped for the torque views: shoulder, elbow and forearm, wrist, then any other.

    Args:
        names: the joint names.

    Returns:
        (title, joint indices) per non-empty group, in the arm's order.
    """
    groups: dict[str, list[int]] = {}
    for j, name in enumerate(names):
        word = name.split("_")[0]
        title = next((t for t, words in JOINT_GROUPS if word in words), name)
        groups.setdefault(title, []).append(j)
    return list(groups.items())


def value_range(arrays: Sequence[np.ndarray]) -> tuple[float, float]:
    """A view's fixed value range: from a multiple of a power of ten below the data to one above it,
    at least two of those steps apart, then widened by `Y_MARGIN`.

    The viewer labels a value axis at powers of ten only (…, 0.1, 1, 10, …), at the finest step whose
    grid lines are about 20 points apart or more; an automatic range that spans just over one such step
    (torques from −3.3 to 8.8 N·m: one label, "0") cannot be read. A range from k·10ᵐ to (k + K)·10ᵐ with
    2 ≤ K and K (1 + 2 Y_MARGIN) ≤ 11 (else the next power of ten is the step) has K + 1 ≥ 3 labels
    when the view is at least 11 × 20 points high (as in the default layout at the viewer's default
    window size).

    Args:
        arrays: the values shown in the view (any shapes, one unit).

    Returns:
        (low, high) with low < high.
    """
    finite = np.concatenate([np.asarray(a, dtype=float).ravel() for a in arrays])
    finite = finite[np.isfinite(finite)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    if hi - lo < 1e-9 * max(abs(lo), abs(hi), 1e-300):  # a constant (or nearly): a decade around it
        lo, hi = lo - (0.1 * abs(lo) or 1.0), hi + (0.1 * abs(hi) or 1.0)
    step = 10.0 ** math.floor(math.log10(hi - lo))
    low, high = math.floor(lo / step) * step, math.ceil(hi / step) * step
    if round((high - low) / step) * (1 + 2 * Y_MARGIN) > 11:  # with the margins, too many steps to label
        step *= 10.0
        low, high = math.floor(lo / step) * step, math.ceil(hi / step) * step
    if round((high - low) / step) < 2:  # one step: add the next one on the side nearer the data
        low, high = (low - step, high) if lo - low < high - hi else (low, high + step)
    pad = Y_MARGIN * (high - low)
    return low - pad, high + pad


def _time_axis(runs: list[_Run], timeline: str) -> rrb.TimeAxis | None:
    """The x axis of a view over runs: from 0 to `LEGEND_ROOM` beyond the last step, unlinked (None when
    none of the runs is on the shown timeline)."""
    ends = [r.ticks[-1] for r in runs if r.timeline == timeline]
    if not ends:
        return None
    boundary = rr.TimeRangeBoundary.absolute
    if timeline == "iteration":
        end = int(max(ends))
        start_b, end_b = boundary(seq=0), boundary(seq=max(end + 2, math.ceil(end * (1 + LEGEND_ROOM))))
    else:
        seconds = float(max(ends) / np.timedelta64(1, "s"))
        start_b, end_b = boundary(seconds=0.0), boundary(seconds=seconds * (1 + LEGEND_ROOM))
    return rrb.TimeAxis(link=rrb.components.LinkAxis.Independent, view_range=rr.TimeRange(start=start_b, end=end_b),
                        zoom_lock=False)


def _series_view(name: str, contents: list[str], values: list[np.ndarray], runs: list[_Run],
                 timeline: str) -> rrb.TimeSeriesView:
    """A time series view with a fixed value range around `values`, the legend top right in the room
    the time axis leaves beyond the data, and every series named in it."""
    lo, hi = value_range(values)
    kw: dict[str, Any] = {}
    axis = _time_axis(runs, timeline)
    if axis is not None:
        kw["axis_x"] = axis
    return rrb.TimeSeriesView(name=name, origin="/", contents=contents,
                              axis_y=rrb.ScalarAxis(range=(lo, hi), zoom_lock=False),
                              plot_legend=rrb.PlotLegend(corner=rrb.components.Corner2D.RightTop, visible=True),
                              **kw)


def _torque_views(runs: list[_Run], timeline: str) -> list[rrb.View]:
    """One torque view per joint group (`joint_groups` of the first simulated run's joints)."""
    sims = [r for r in runs if "torque" in r.extra]
    views: list[rrb.View] = []
    for title, idx in joint_groups(sims[0].joint_names):
        names = [sims[0].joint_names[j] for j in idx]
        contents, values = [], []
        for r in sims:
            for j, jn in enumerate(r.joint_names):
                if jn in names:
                    contents.append(f"/{r.label}/torque/{rr.escape_entity_path_part(jn)}")
                    values.append(r.extra["torque"][:, j])
        views.append(_series_view(f"Torque, {title} (N·m)", contents, values, sims, timeline))
    return views


_STATUS_COLUMNS = rrb.archetypes.TextLogColumns(timeline_columns=[
    rrb.encodings.TimelineColumn(name, visible=False) for name in ("iteration", "time")], text_log_columns=[
    rrb.encodings.TextLogColumn(rrb.encodings.TextLogColumnKind.EntityPath, visible=False),
    rrb.encodings.TextLogColumn(rrb.encodings.TextLogColumnKind.LogLevel),
    rrb.encodings.TextLogColumn(rrb.encodings.TextLogColumnKind.Body)])
"""The status log's columns: no entity path (the text starts with the run's label) and no timeline (the
text gives the steps and the time), so that the text has the panel's width (beside the distance plot of
a simulation it was cut off)."""


def _blueprint(runs: list[_Run]) -> rrb.Blueprint:
    """Joint angles, distance (and torques per joint group, σ_min, manipulability, status) as time series,
    each with a fixed value range and its legend beyond the data's end; the arm in 3D."""
    labels = [r.label for r in runs]
    timeline = runs[0].timeline
    slides = any(r.arm.slides for r in runs)
    angles = _series_view("Joint angles (deg; slide joints m)" if slides else "Joint angles (deg)",
                          [f"/{lb}/joints/**" for lb in labels], [tables.readable(r.q, r.arm.slides) for r in runs],
                          runs, timeline)
    dist = _series_view("Distance to target (m)", [f"/{lb}/distance" for lb in labels],
                        [np.zeros(1), *(r.distance for r in runs)], runs, timeline)
    more: list[rrb.View] = []
    for key, title in (("sigma_min", "σ_min (m/rad)"), ("manipulability", "Manipulability"),
                       ("orientation_error", "Orientation error (rad)")):
        have = [r for r in runs if key in r.extra]
        if have:
            more.append(_series_view(title, [f"/{r.label}/{key}" for r in have], [r.extra[key] for r in have],
                                     have, timeline))
    more.append(rrb.TextLogView(name="Status", origin="/", contents=[f"/{lb}/status" for lb in labels],
                                columns=_STATUS_COLUMNS))
    contents = ["/target", *(f"/{lb}/arm/**" for lb in labels), *(f"/{lb}/endpoint/**" for lb in labels)]
    space = rrb.Spatial3DView(name="Arm", origin="/", contents=contents, eye_controls=_eye(runs))
    layout: rrb.Container
    if any("torque" in r.extra for r in runs):  # the torque views in a row of their own, the full width
        plots = rrb.Vertical(angles, rrb.Horizontal(dist, rrb.Tabs(*more), column_shares=[1, 1]), row_shares=[3, 2])
        bottom = _torque_views(runs, timeline)
        muscled = [r for r in runs if r.muscles]
        if muscled:  # activations beside the torques, from 0 to just above the largest
            bottom.append(_series_view("Muscle activation (0-1)", [f"/{r.label}/muscles/**" for r in muscled],
                                       [np.zeros(1), *(r.extra["activation"] for r in muscled)], muscled,
                                       timeline))
        layout = rrb.Vertical(rrb.Horizontal(plots, space, column_shares=[3, 2]),
                              rrb.Horizontal(*bottom), row_shares=[3, 2])
    else:
        plots = rrb.Vertical(angles, dist, rrb.Tabs(*more), row_shares=[3, 2, 2])
        layout = rrb.Horizontal(plots, space, column_shares=[3, 2])
    return rrb.Blueprint(layout,
                         rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(state="collapsed", timeline=timeline))


def _eye(runs: list[_Run]) -> rrb.EyeControls3D:
    """A camera on everything drawn (the geoms at the first and last step, the trails, the targets):
    from above for planar arms, from the front-right otherwise."""
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for r in runs:
        m = r.arm.model
        d = mujoco.MjData(m)
        d.qpos[:] = r.arm.data.qpos
        geoms = [g for gs in _visible_geoms(r.arm).values() for g in gs]
        for row in (r.q[0], r.q[-1]):
            r.arm.write_q(d.qpos, row)
            mujoco.mj_kinematics(m, d)
            rad = m.geom_rbound[geoms, None]
            lo = np.minimum(lo, (d.geom_xpos[geoms] - rad).min(axis=0, initial=np.inf))
            hi = np.maximum(hi, (d.geom_xpos[geoms] + rad).max(axis=0, initial=-np.inf))
        pts = np.vstack([r.endpoint, r.target[None]])
        lo, hi = np.minimum(lo, pts.min(axis=0)), np.maximum(hi, pts.max(axis=0))
    centre = 0.5 * (lo + hi)
    span = max(float(np.max(hi - lo)), 0.1)
    if all(r.arm.task_dims == 2 for r in runs):
        eye = centre + np.array([0.0, -0.3, 1.6]) * span
    else:
        eye = centre + np.array([1.4, -1.1, 0.5]) * span
    return rrb.EyeControls3D(position=eye, look_target=centre, eye_up=[0.0, 0.0, 1.0])
