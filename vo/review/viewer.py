"""A screenshot of a recording's last frame with the headless Rerun viewer (needs a Vulkan driver)."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from vo.errors import VOError


class ScreenshotUnavailable(VOError):
    """The headless Rerun viewer cannot render on this machine (no Vulkan driver, no render context)."""


_NO_RENDER_HINT = ("without a GPU the viewer needs a software Vulkan driver: Debian's mesa-vulkan-drivers "
                   "(lavapipe), `apt-get install mesa-vulkan-drivers`")


def vulkan_drivers() -> list[str]:
    """Vulkan driver manifests the loader would find (``VK_ICD_FILENAMES`` / ``VK_DRIVER_FILES``, else the
    standard ``icd.d`` folders)."""
    env = os.environ.get("VK_DRIVER_FILES") or os.environ.get("VK_ICD_FILENAMES")
    if env:
        return [f for f in env.split(os.pathsep) if Path(f).is_file()]
    dirs = ["/etc/vulkan/icd.d", "/usr/local/share/vulkan/icd.d", "/usr/share/vulkan/icd.d",
            str(Path.home() / ".local/share/vulkan/icd.d")]
    return sorted(str(f) for d in dirs if Path(d).is_dir() for f in Path(d).glob("*.json"))


def screenshot_unavailable() -> str | None:
    """Why the headless viewer cannot render here (one line), or None when it may."""
    if not vulkan_drivers():
        return f"--screenshot: no Vulkan driver on this machine for the headless Rerun viewer; {_NO_RENDER_HINT}"
    return None


def _free_local_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sk:
        sk.bind(("127.0.0.1", 0))
        return sk.getsockname()[1]


def screenshot(rrd: Path, png: Path, size: str = "1280x800", timeout: float = 120.0) -> tuple[bool, str, list[str]]:
    """Render ``rrd`` with the headless Rerun viewer at its last frame into ``png``.

    Returns (ok, message, view_reports): the viewer's own warnings/errors per view (what failed
    to visualize), which a reviewer would see as error badges. Raises :class:`ScreenshotUnavailable` when
    the viewer cannot render here (no Vulkan driver, or it exits without a render context).
    """
    import tempfile
    import time

    why = screenshot_unavailable()
    if why is not None:
        raise ScreenshotUnavailable(why)
    env = dict(os.environ)
    lvp = Path("/usr/share/vulkan/icd.d/lvp_icd.x86_64.json")
    if lvp.is_file() and "VK_ICD_FILENAMES" not in env and not Path("/dev/dri").exists():
        env["VK_ICD_FILENAMES"] = str(lvp)  # no GPU: Mesa's software Vulkan (lavapipe)
    env.setdefault("XDG_RUNTIME_DIR", "/tmp")
    png = Path(png).resolve()
    png.parent.mkdir(parents=True, exist_ok=True)
    port = _free_local_port()
    cmd = [sys.executable, "-m", "rerun", "--headless", "--bind", "127.0.0.1", "--port", str(port),
           "--hide-welcome-screen", "--window-size", size]
    log = tempfile.TemporaryFile(mode="w+")  # the viewer logs a lot: a pipe could fill and block it
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=log, text=True, env=env)
    try:
        from rerun.experimental import ViewerClient

        deadline = time.monotonic() + timeout
        client = None
        while client is None:
            if proc.poll() is not None:
                log.seek(0)
                text = log.read()
                err = [ln.strip() for ln in text.splitlines() if "panicked" in ln or "rror" in ln]
                if "render context" in text or "adapter" in text.lower():
                    raise ScreenshotUnavailable(f"--screenshot: the headless Rerun viewer cannot render here "
                                                f"({'; '.join(err[:1]) or 'no render context'}); {_NO_RENDER_HINT}")
                return False, f"headless viewer exited ({proc.returncode}): {'; '.join(err[:3])}", []
            try:
                client = ViewerClient.connect(f"rerun+http://127.0.0.1:{port}/proxy")
                client.get_state()
            except Exception:
                client = None
                if time.monotonic() > deadline:
                    return False, "headless viewer did not start", []
                time.sleep(0.5)
        client.open(str(Path(rrd).resolve()))
        while client.get_state().loading and time.monotonic() < deadline:
            time.sleep(0.5)
        state = client.get_state()
        last = None
        for rec in state.recordings:
            for tl in rec.timelines:
                if tl.name == "frame" and tl.end is not None:
                    last = tl.end
        if last is not None:
            client.set_time("frame", sequence=int(last), play_state="paused")
        time.sleep(8.0)  # let the start-up notifications fade and the views settle
        client.save_screenshot(str(png))
        reports = [f"{v.name}: {r.severity}: {r.summary}" for v in client.get_state().views for r in v.reports]
        return png.is_file(), f"screenshot of frame {last} written to {png}", reports
    except ScreenshotUnavailable:
        raise
    except Exception as exc:
        return False, f"headless viewer failed ({exc})", []
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=10)
        log.close()


def screenshot_lines(rrd, png, size: str = "1280x800") -> tuple[bool, list[str]]:
    """:func:`screenshot`, as (ok, lines to print): ok is False when the viewer failed or a view reports an
    error (a reviewer would see an error badge instead of the data)."""
    ok, msg, reports = screenshot(Path(rrd), Path(png), size)
    lines = [msg] + [f"viewer report: {r}" for r in reports]
    ok = ok and not any(": error: " in r for r in reports)
    lines.append(f"viewer: {'no view reports an error' if ok else 'FAILED'}")
    return ok, lines
