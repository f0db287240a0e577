"""The Rerun viewer: finding its executable, checking that one listens, and opening a recording in it
(`uavctl view`), native or served on 127.0.0.1, stopped with its process group.
"""

from __future__ import annotations

import importlib.util
import os
import signal
import socket
import subprocess
import sys
from pathlib import Path
from urllib.parse import urlparse

CONNECT_TIMEOUT_S = 2.0
RRD_MAGIC = b"RRF2"  # the first bytes of a Rerun recording file


def has_display() -> bool:
    """Whether a native viewer window can open (on Linux: an X11 or Wayland display is set)."""
    if sys.platform != "linux":
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def rerun_binary() -> Path:
    """The Rerun viewer executable shipped with rerun-sdk (the real binary, not the Python wrapper)."""
    spec = importlib.util.find_spec("rerun_cli")
    if spec is None or spec.origin is None:
        raise FileNotFoundError("the rerun_cli package (part of rerun-sdk) is not installed")
    exe = Path(spec.origin).parent / ("rerun.exe" if sys.platform == "win32" else "rerun")
    if not exe.exists():
        raise FileNotFoundError(f"Rerun viewer executable not found at {exe}")
    return exe


def check_reachable(url: str) -> None:
    """Raise ConnectionError at once if nothing listens at `url` (connect_grpc itself would wait ~5 s)."""
    u = urlparse(url)
    port = u.port or (443 if u.scheme in ("rerun", "rerun+https") else 80)
    try:
        socket.create_connection((u.hostname or "127.0.0.1", port), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as e:
        raise ConnectionError(
            f"no Rerun viewer at {url} ({e}); start one with `rerun` or `rerun --web-viewer --bind 127.0.0.1`"
        ) from e


def viewer_command(rrd: Path, web: bool, web_port: int = 9090, grpc_port: int = 9876) -> list[str]:
    """The command that opens `rrd`: the native viewer, or the web viewer served on 127.0.0.1 only."""
    cmd = [str(rerun_binary())]
    if web:
        cmd += [
            "--web-viewer",
            "--bind",
            "127.0.0.1",
            "--web-viewer-port",
            str(web_port),
            "--port",
            str(grpc_port),
        ]
    return [*cmd, str(rrd)]


def recording_file(target: Path) -> Path:
    """The .rrd to open for `target` (a run directory or a file); FileNotFoundError if it is not one."""
    target = Path(target)
    rrd = target / "flight.rrd" if target.is_dir() else target
    if not rrd.is_file():
        raise FileNotFoundError(f"no Rerun recording at {rrd}")
    with open(rrd, "rb") as f:
        head = f.read(len(RRD_MAGIC))
    if head != RRD_MAGIC:
        raise FileNotFoundError(f"{rrd}: not a Rerun recording (a .rrd file starts with {RRD_MAGIC.decode()}); "
                                "give a run directory or its flight.rrd")
    return rrd


def view(target: Path, web: bool = False, web_port: int = 9090, grpc_port: int = 9876) -> int:
    """Open a run directory's flight.rrd (or a given .rrd) in the Rerun viewer; returns its exit code.

    Without a display (or with `web`) the web viewer is served bound to 127.0.0.1 and the viewer prints
    the URL to open ("Hosting a web-viewer at http://127.0.0.1:9090 - connect at ..."). Blocks until
    the viewer exits. Ctrl-C or SIGTERM stops the viewer too: it runs in its own process group, which is
    terminated (an orphaned viewer would keep its ports, and the next `view --web` would fail).
    """
    rrd = recording_file(target)
    serve = web or not has_display()
    if serve:
        why = "" if web else " (no display found: DISPLAY and WAYLAND_DISPLAY are unset)"
        print(f"serving the Rerun web viewer{why}: open http://127.0.0.1:{web_port} in a browser; "
              "Ctrl-C stops it", flush=True)
    # run the binary itself: killing the `rerun` Python wrapper would leave the viewer running
    proc = subprocess.Popen(viewer_command(rrd, serve, web_port, grpc_port), start_new_session=True)

    def stop(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, stop)
    try:
        return proc.wait()
    except KeyboardInterrupt:
        _stop_group(proc)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
        if proc.poll() is None:
            _stop_group(proc)


def _stop_group(proc: subprocess.Popen, grace_s: float = 5.0) -> None:
    """Terminate the viewer's process group, then kill it if it has not exited after `grace_s`."""
    try:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=grace_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    except ProcessLookupError:
        pass
