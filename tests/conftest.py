"""Shared pytest fixtures and settings."""
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data"

# numba compiles on first call: no per-example deadline; a bounded number of examples keeps the suite fast
settings.register_profile("project", deadline=None, max_examples=60,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("project")


def shared_data(name: str) -> Path:
    """Path of ``../shared/data/<name>``; skips the test with a reason when it is absent."""
    path = SHARED_DATA / name
    if not path.is_dir():
        pytest.skip(f"shared data {path} is not present (only on the project's machines)")
    return path


def load_script(name: str):
    """The module ``scripts/<name>.py``, loaded from its file (scripts/ is no package); environment variables
    it sets at import (thread counts) do not stay in the test process."""
    import importlib.util
    import os

    spec = importlib.util.spec_from_file_location(f"{name}_under_test", ROOT / "scripts" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    env = dict(os.environ)
    try:
        spec.loader.exec_module(mod)
    finally:
        os.environ.clear()
        os.environ.update(env)
    return mod


def cli_error_line(capsys, argv) -> str:
    """Run ``python -m vo ARGV`` in-process; assert it failed the way bad input must (exit 2, exactly one
    ``error:`` line on stderr, no traceback) and return that line."""
    from vo.cli import main

    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err
    return lines[0]
