"""Look at a Rerun recording: open the viewer, or render a screenshot headless.

:func:`open_viewer` starts the windowed Rerun viewer on a file. :func:`screenshot` starts the
real viewer binary headless (``--headless``, software Vulkan where there is no GPU), loads the
file, puts the time cursor at ``time``, waits for the frame to settle and saves a PNG through
Rerun's viewer-control API (``rerun.experimental.ViewerClient``). Rerun's own
``--screenshot-to`` is not used: it fires before the data has streamed in.

Only this module knows how the viewer is started; the CLI's ``railmr view`` and the render
test call it.
"""

from __future__ import annotations

import ctypes.util
import math
import os
import socket
import subprocess
import tempfile
import time as _time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from railmr_mj.apps.png_title import add_title
from railmr_mj.vocabulary import TIMELINE

__all__ = ["ViewerError", "RendererUnavailable", "Size", "parse_size", "viewer_binary",
           "renderer_problem", "open_viewer", "screenshot", "png_size", "RENDER_PACKAGES"]

RENDER_PACKAGES = "mesa-vulkan-drivers libvulkan1"  # Debian/Ubuntu: software Vulkan (lavapipe)
_ICD_DIRS = ("/usr/share/vulkan/icd.d", "/etc/vulkan/icd.d", "/usr/local/share/vulkan/icd.d")
_SETTLE_S = 3.0  # s after the time cursor moves: the viewer paints the new frame and plots
_START_TIMEOUT_S = 60.0  # s for the viewer to come up and finish loading a file


class ViewerError(RuntimeError):
    """The viewer could not show or render the recording (one-line message)."""


class RendererUnavailable(ViewerError):
    """No renderer on this machine (no Vulkan loader or driver, or the viewer binary is missing)."""


@dataclass(frozen=True)
class Size:
    """A window size in pixels."""

    width: int
    height: int

    def __str__(self) -> str:
        return f"{self.width}x{self.height}"


def parse_size(text: str) -> Size:
    """``"1600x1000"`` → Size(1600, 1000); ValueError (one line) for anything else."""
    parts = text.lower().split("x")
    try:
        w, h = (int(p) for p in parts)
    except ValueError:
        raise ValueError(f"size must be WIDTHxHEIGHT in pixels, e.g. 1600x1000, got {text!r}") from None
    if not (320 <= w <= 8192 and 240 <= h <= 8192):
        raise ValueError(f"size must be between 320x240 and 8192x8192 pixels, got {text!r}")
    return Size(w, h)


def viewer_binary() -> Path:
    """The Rerun viewer executable of the installed ``rerun_cli`` package.

    Not ``.venv/bin/rerun``: that is a Python wrapper starting the binary as a child, so its
    process id is not the viewer's and stopping it may leave the viewer running.
    """
    try:
        import rerun_cli
    except ImportError:
        raise RendererUnavailable("the Rerun viewer is not installed: pip install rerun-sdk") from None
    exe = Path(rerun_cli.__file__).parent / "rerun"
    if not exe.is_file():
        raise RendererUnavailable(f"no Rerun viewer binary at {exe}: reinstall rerun-sdk")
    return exe


def renderer_problem() -> str | None:
    """Why this machine cannot render headless (one line), or None if it can.

    The headless viewer renders through Vulkan (wgpu): it needs the Vulkan loader and at least
    one driver (an ICD manifest). Without a GPU, Mesa's lavapipe is a software driver.
    """
    try:
        viewer_binary()
    except RendererUnavailable as exc:
        return str(exc)
    if ctypes.util.find_library("vulkan") is None:
        return f"no Vulkan loader (libvulkan) for the headless viewer: apt-get install {RENDER_PACKAGES}"
    named = os.environ.get("VK_DRIVER_FILES") or os.environ.get("VK_ICD_FILENAMES")
    if not named and not any(Path(d).is_dir() and any(Path(d).glob("*.json")) for d in _ICD_DIRS):
        return f"no Vulkan driver for the headless viewer: apt-get install {RENDER_PACKAGES}"
    return None


def open_viewer(rrd: str | Path) -> int:
    """Open the windowed Rerun viewer on ``rrd``; returns the viewer's exit code when it closes."""
    rrd = _existing(rrd)
    return subprocess.call([str(viewer_binary()), str(rrd)])


def screenshot(rrd: str | Path, out: str | Path, *, time: float | None = None,
               size: Size = Size(1600, 1000), view: str | None = None) -> Path:
    """Render ``rrd`` headless and write the viewer's window (or one view) as a PNG ``out``.

    Parameters
    ----------
    rrd : str or Path
        A Rerun recording.
    out : str or Path
        The PNG to write (parent directories are created).
    time : float, optional
        Time cursor on ``sim_time``, s (default: the end of the recording).
    size : Size
        Window size in pixels.
    view : str, optional
        Name of one view (exact, or a case-insensitive part of exactly one view's name): it is
        maximised and only it is saved (a view in a closed tab, too), with its name on a title
        strip above it (Rerun saves a view without its title bar).
    """
    rrd, out = _existing(rrd), Path(out).resolve()
    if time is not None and not (math.isfinite(time) and time >= 0):
        raise ValueError(f"--time must be a finite time >= 0 s, got {time!r}")
    problem = renderer_problem()
    if problem is not None:
        raise RendererUnavailable(problem)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.unlink(missing_ok=True)
    with tempfile.TemporaryDirectory(prefix="railmr-view-") as runtime:  # mode 700
        port = _free_port()
        proc = _start_headless(rrd, size, port, runtime)
        try:
            client = _connect(proc, port, runtime)
            view_id, title = (None, None) if view is None else _maximize(client, view)
            # paused, so the frame does not move on while it is saved
            client.set_time(TIMELINE, duration=_end_time(client) if time is None else float(time),
                            play_state="paused")
            _time.sleep(_SETTLE_S)
            client.save_screenshot(str(out), view_id=view_id)
        finally:
            _stop(proc)
    if not out.is_file():
        raise ViewerError(f"the viewer wrote no screenshot to {out}")
    if title is not None:
        add_title(out, title)
    return out


# ---- the steps of screenshot() ---------------------------------------------------------------

def _existing(rrd: str | Path) -> Path:
    """The recording's absolute path (ValueError if it is missing or not a Rerun file)."""
    path = Path(rrd).resolve()
    if not path.is_file():
        raise ValueError(f"no recording at {rrd}")
    with open(path, "rb") as f:
        if f.read(3) != b"RRF":  # Rerun's file header; without it the viewer waits forever
            raise ValueError(f"{rrd} is not a Rerun recording (.rrd)")
    return path


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _start_headless(rrd: Path, size: Size, port: int, runtime: str) -> subprocess.Popen:
    env = dict(os.environ, XDG_RUNTIME_DIR=runtime)
    env.setdefault("WGPU_BACKEND", "vulkan")  # headless wgpu finds lavapipe only through Vulkan
    cmd = [str(viewer_binary()), "--headless", "--window-size", str(size), "--port", str(port),
           "--bind", "127.0.0.1", "--hide-welcome-screen", str(rrd)]
    with open(_log_path(runtime), "wb") as log:  # the child keeps its own descriptor
        return subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)


def _log_path(runtime: str) -> Path:
    return Path(runtime) / "viewer.log"


def _connect(proc: subprocess.Popen, port: int, runtime: str) -> Any:
    """A client of the started viewer, once the file is loaded (RendererUnavailable if it dies)."""
    from rerun.experimental import ViewerClient  # rerun's start-up only when rendering

    deadline = _time.monotonic() + _START_TIMEOUT_S
    client = None
    while _time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RendererUnavailable(f"the headless viewer exited ({proc.returncode}): {_last_line(runtime)}"
                                      f"; without a GPU driver: apt-get install {RENDER_PACKAGES}")
        try:
            client = client or ViewerClient.connect(f"rerun+http://127.0.0.1:{port}/proxy")
            state = client.get_state()
            if state.active_recording and not state.loading and state.views:
                return client
        except Exception:  # not listening yet (the client raises transport errors untyped)
            pass
        _time.sleep(0.5)
    raise ViewerError(f"the headless viewer did not load the recording within {_START_TIMEOUT_S:g} s")


def _last_line(runtime: str) -> str:
    """The viewer's last line of output (its reason for exiting)."""
    text = _log_path(runtime).read_text(errors="replace")
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    return lines[-1][:300] if lines else "no output"


def _end_time(client: Any) -> float:
    """The last time on ``sim_time`` of the active recording, s."""
    state = client.get_state()
    rec = next(r for r in state.recordings if r.store_id == state.active_recording)
    ends = [tl.end for tl in rec.timelines if tl.name == TIMELINE and tl.end is not None]
    if not ends:
        raise ViewerError(f"the recording has no {TIMELINE} timeline")
    return ends[0] * 1e-9  # the viewer reports durations in nanoseconds


def _maximize(client: Any, name: str) -> tuple[str, str]:
    """Maximise the view called ``name`` (exact, else a unique case-insensitive part): a view in
    a tab that is not open is not drawn, and only drawn views can be saved. Returns its id and
    its full name."""
    views = client.get_state().views
    exact = [v for v in views if v.name == name]
    found = exact or [v for v in views if name.lower() in v.name.lower()]
    if len(found) != 1:
        names = "; ".join(sorted(v.name for v in views))
        what = "no view" if not found else f"{len(found)} views"
        raise ValueError(f"{what} named {name!r}; the views: {names}")
    bp = client.get_blueprint()
    viewport = bp.blueprint.setdefault("/viewport", {}).setdefault("ViewportBlueprint", {})
    viewport["maximized"] = found[0].view_id
    client.set_blueprint(bp.blueprint, store_id=bp.store_id)
    return found[0].view_id, found[0].name


def _stop(proc: subprocess.Popen) -> None:
    """Stop the viewer this module started (by its own process id)."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def png_size(path: str | Path) -> Size:
    """Width and height of a PNG file (from its IHDR header)."""
    head = Path(path).read_bytes()[:24]
    if head[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError(f"{path} is not a PNG file")
    return Size(int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big"))
