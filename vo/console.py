"""Console helpers shared by the commands' progress bars."""
from __future__ import annotations


def is_terminal(stream) -> bool:
    """True when ``stream`` is an interactive terminal (a bar may redraw in place); False for files, pipes
    and closed or odd streams."""
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False
