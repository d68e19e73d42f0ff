"""`armik view`: refuses what is not a recording, reports the viewer's failure as its own (one line, exit 2),
and `--web` serves the recording to the Rerun web viewer on 127.0.0.1 only (fetched here, then stopped)."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

import armik
from armik.recording import free_port, isolated_viewer_env, record


def armik_cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "armik.cli", *args]


@pytest.fixture(scope="module")
def rrd(tmp_path_factory, planar) -> Path:
    r = armik.solve(planar, (0.5, 0.5), q0=np.radians([10, 20, 30]))
    return record(r, tmp_path_factory.mktemp("view") / "reach.rrd")


@pytest.fixture(scope="module")
def viewer_env(tmp_path_factory) -> dict[str, str]:
    return isolated_viewer_env(tmp_path_factory.mktemp("rerun-home"))


def one_line_error(p: subprocess.CompletedProcess) -> str:
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr
    return lines[0]


@pytest.mark.parametrize("name", ["arm.xml", "reach.csv", "reach"])
def test_view_refuses_files_that_are_not_recordings(tmp_path, name):
    (tmp_path / name).write_text("<mujoco/>")
    p = subprocess.run(armik_cmd("view", str(tmp_path / name)), capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    assert "not a Rerun recording (.rrd)" in one_line_error(p)


def test_view_without_a_display_exits_2_with_one_line(rrd, viewer_env):
    env = {k: v for k, v in viewer_env.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    p = subprocess.run(armik_cmd("view", str(rrd)), capture_output=True, text=True, timeout=60, env=env)
    assert p.returncode == 2
    line = one_line_error(p)
    assert "no display" in line and "--web" in line


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="an X display that does not exist is a Linux test")
def test_view_reports_the_viewers_own_failure(rrd, viewer_env):
    env = {k: v for k, v in viewer_env.items() if k != "WAYLAND_DISPLAY"}
    env["DISPLAY"] = ":4711"  # set, but no X server answers there: the viewer itself fails
    p = subprocess.run(armik_cmd("view", str(rrd)), capture_output=True, text=True, timeout=120, env=env)
    assert p.returncode == 2
    assert "the Rerun viewer failed (exit code" in one_line_error(p)


def listening(pids: set[int]) -> list[tuple[str, int]]:
    """(address, port) of every TCP socket in LISTEN state owned by one of the processes (Linux /proc)."""
    inodes = set()
    for pid in pids:
        try:
            fds = os.listdir(f"/proc/{pid}/fd")
        except OSError:  # the process has ended
            continue
        for fd in fds:
            try:
                target = os.readlink(f"/proc/{pid}/fd/{fd}")
            except OSError:  # this fd closed meanwhile (a busy server): the others still count
                continue
            if target.startswith("socket:["):
                inodes.add(target[8:-1])
    out = []
    for table, family in (("/proc/net/tcp", 4), ("/proc/net/tcp6", 6)):
        if not os.path.exists(table):
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            f = line.split()
            if f[3] != "0A" or f[9] not in inodes:  # 0A: LISTEN
                continue
            hexaddr, hexport = f[1].split(":")
            if family == 4:
                addr = ".".join(str(int(hexaddr[i:i + 2], 16)) for i in (6, 4, 2, 0))
            else:
                addr = "::1" if hexaddr == "00000000000000000000000001000000" else hexaddr
            out.append((addr, int(hexport, 16)))
    return out


def descendants(pid: int) -> set[int]:
    """pid and every process below it (Linux /proc)."""
    parents: dict[int, int] = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                parents[int(d)] = int(Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
    out, grew = {pid}, True
    while grew:
        new = {p for p, pp in parents.items() if pp in out} - out
        out |= new
        grew = bool(new)
    return out


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="reading the listening sockets needs Linux's /proc")
def test_view_web_serves_on_loopback_only_and_stops(rrd, viewer_env):
    web, grpc = free_port(), free_port()
    proc = subprocess.Popen(armik_cmd("view", "--web", "--port", str(web), "--grpc-port", str(grpc), str(rrd)),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=viewer_env)
    try:
        lines = [proc.stdout.readline() for _ in range(2)]
        url = lines[1].strip()
        assert lines[0].startswith("serving") and "127.0.0.1 only" in lines[0], (lines, proc.stderr)
        m = re.fullmatch(r"http://127\.0\.0\.1:(\d+)/\?url=rerun%2Bhttp%3A%2F%2F127\.0\.0\.1%3A(\d+)%2Fproxy", url)
        assert m and (int(m[1]), int(m[2])) == (web, grpc), url
        with urllib.request.urlopen(url, timeout=30) as page:  # the printed address answers
            assert page.status == 200
            html = page.read().decode("utf-8", "replace")
        assert "<html" in html.lower() and "rerun" in html.lower()
        sockets = listening(descendants(proc.pid))
        assert {port for _, port in sockets} >= {web, grpc}, sockets
        assert all(addr == "127.0.0.1" for addr, _ in sockets), f"bound beyond the loopback address: {sockets}"
    finally:
        proc.send_signal(signal.SIGINT)  # what Ctrl-C does: armik stops the server
        out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert "stopped the web viewer" in out
    time.sleep(0.5)
    for port in (web, grpc):
        with pytest.raises(OSError):
            urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2)


def test_view_web_refuses_a_port_in_use(rrd, viewer_env):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        busy = s.getsockname()[1]
        p = subprocess.run(armik_cmd("view", "--web", "--port", str(busy), str(rrd)), capture_output=True, text=True,
                           timeout=60, env=viewer_env)
    assert p.returncode == 2
    assert f"port {busy} on 127.0.0.1 is in use" in one_line_error(p)


def test_reach_spawn_without_a_display_says_so_and_keeps_the_recording(tmp_path, viewer_env):
    env = {k: v for k, v in viewer_env.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    out = tmp_path / "r.rrd"
    p = subprocess.run(armik_cmd("reach", "--spawn", "--out", str(out)), capture_output=True, text=True, timeout=120,
                       env=env)
    assert p.returncode == 2
    assert "no display" in one_line_error(p) and f"armik view --web {out}" in p.stderr
    assert out.is_file()  # the recording was written before the viewer was asked for


def test_show_sends_the_recording_to_the_notebook_viewer(planar, tmp_path, monkeypatch):
    """armik.recording.show: the same entities and layout as a file, sent to rerun-notebook's widget."""
    notebook = pytest.importorskip("rerun.notebook", reason="the inline viewer needs rerun-notebook (armik[notebooks])")
    from armik.recording import show

    shown = []
    monkeypatch.setattr(notebook.Viewer, "display", lambda self, **kw: shown.append(self))
    runs = [armik.solve(planar, (0.5, 0.5), q0=np.radians([10, 20, 30]), method=m) for m in ("dls", "sdls")]
    show(runs, arm=planar)
    (viewer,) = shown
    time.sleep(0.5)  # the sink's callback runs on Rerun's thread
    sent = [b for _, buffers in viewer._viewer._event_queue for b in (buffers or [])]
    assert sent, "nothing was sent to the widget"
    from rerun.chunk import RrdReader

    paths, blueprints = set(), 0
    for k, data in enumerate(sent):  # each message is an .rrd stream of its own
        (tmp_path / f"sent{k}.rrd").write_bytes(bytes(data))
        reader = RrdReader(tmp_path / f"sent{k}.rrd")
        blueprints += len(reader.blueprints())
        if reader.recordings():
            paths |= {c.entity_path for c in reader.store().stream().to_chunks()}
    assert {"/dls/distance", "/sdls/distance", "/dls/joints/shoulder", "/target"} <= paths
    assert blueprints, "the layout was not sent"
