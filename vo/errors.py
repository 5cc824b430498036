"""Errors that the CLI reports as one line and exit code 2 (never a traceback)."""


class VOError(Exception):
    """A problem with the user's input or environment; the message names the file and the problem."""


class DatasetError(VOError):
    """A sequence folder that cannot be read: unknown layout, bad calibration, unreadable image, ..."""


class InputEnded(DatasetError):
    """The input stopped giving frames before its announced end (a truncated or damaged video).

    ``vo run`` stops at that frame keeping what was done, then reports this (exit 2) when ``truncated``;
    ``truncated`` is False when the shortfall is within the container's rounding of its frame count
    (the run then ends normally).
    """

    def __init__(self, message: str, truncated: bool = True):
        super().__init__(message)
        self.truncated = truncated
