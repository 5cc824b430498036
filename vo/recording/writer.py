"""The recording file's writer: bounded flushes and loggers closed at interpreter exit.

On a full disk the SDK's flush can block forever (seen with rerun-sdk 0.46, its own timeout
notwithstanding), so :func:`flush_file` waits in a daemon thread and gives up after the limit; such a
stream is kept in ``_STUCK`` and never finalised (:func:`writer_stuck`).
"""
from __future__ import annotations

import atexit
import threading
import weakref

_STUCK: list = []  # recording streams whose file writer hangs (full disk); never finalised
_OPEN = weakref.WeakSet()  # loggers not closed yet
_ATEXIT_REGISTERED = False


def writer_stuck() -> bool:
    """True when a recording's file writer hung (full disk): the process must then end with ``os._exit``,
    as the SDK's exit hook and the stream's finaliser would wait for that writer forever."""
    return bool(_STUCK)


def _close_open_loggers() -> None:
    # runs before rerun's own shutdown hook (registered later, atexit is LIFO), so loggers that were
    # never closed still send their buffered frames and get a footer
    for logger in list(_OPEN):
        try:
            logger.close()
        except Exception:
            pass


def register_exit_hook() -> None:
    """Close every open logger at interpreter exit (registered once, before rerun is first used)."""
    global _ATEXIT_REGISTERED
    if not _ATEXIT_REGISTERED:
        atexit.register(_close_open_loggers)
        _ATEXIT_REGISTERED = True


def opened(logger) -> None:
    _OPEN.add(logger)


def closed(logger) -> None:
    _OPEN.discard(logger)


def flush_file(rr, rec, timeout_s: float) -> str | None:
    """Wait for ``rec``'s file writer at most ``timeout_s``; None, or why it failed (a hung writer is then
    taken off rerun's exit hook and kept in ``_STUCK``)."""
    err = []

    def flush():
        try:
            rec.flush(timeout_sec=timeout_s)
        except Exception as exc:  # rerun raises RuntimeError (writer thread gone) or on its timeout
            err.append(exc)

    th = threading.Thread(target=flush, name="rerun-flush", daemon=True)
    th.start()
    th.join(timeout_s)
    if th.is_alive():
        err.append(f"no progress for {timeout_s:g} s; disk full?")
    if not err:
        return None
    if th.is_alive():  # rerun's exit hook and the stream's finaliser would wait for the stuck writer
        rr.unregister_shutdown()
        _STUCK.append(rec)  # kept alive: see writer_stuck()
    return str(err[0])


class RecordingFile:
    """The stream ``rec`` writing to ``path``; ``broken`` says why it can no longer be written (or None)."""

    def __init__(self, rr, rec, path):
        self._rr, self.rec, self.path = rr, rec, path
        self.broken = None

    def open(self, default_blueprint) -> None:
        """Start writing the file (OSError when ``path`` cannot be written)."""
        try:
            self.rec.save(self.path, default_blueprint=default_blueprint)
        except Exception as exc:  # rerun raises its own error types for unwritable paths
            raise OSError(f"{self.path}: cannot write the recording ({exc})") from None

    def flush(self, timeout_s: float) -> None:
        """Push everything to the file (:func:`flush_file`); OSError when that fails, now or before."""
        if self.broken is not None:
            raise OSError(f"{self.path}: writing the recording failed earlier ({self.broken})")
        why = flush_file(self._rr, self.rec, timeout_s)
        if why is not None:
            self.broken = why
            raise OSError(f"{self.path}: writing the recording failed ({why})")

    def close(self, send, release, timeout_s: float) -> None:
        """``send()`` the rest, ``release()`` what it waited on, then flush and close the file (neither when
        broken: a stuck writer would block them)."""
        try:
            send()
        finally:
            release()
            try:
                if self.broken is None:
                    self.flush(timeout_s)
            finally:
                if self.broken is None:
                    self.rec.disconnect()
