"""``rerun rrd verify`` on a recording (the Rerun CLI's own consistency check of the file)."""
from __future__ import annotations

import subprocess
import sys


def run_rrd_verify(path, *, check_footers: bool = True, timeout: float = 300.0) -> tuple[bool | None, str]:
    """Run ``rerun rrd verify`` (via ``python -m rerun``) on ``path``: (ok, output).

    ok is None when the Rerun CLI cannot be run at all (the output says why).
    """
    cmd = [sys.executable, "-m", "rerun", "rrd", "verify",
           f"--check-footers={'true' if check_footers else 'false'}", str(path)]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return None, f"could not run {' '.join(cmd[1:4])} ({exc})"
    out = (proc.stdout + proc.stderr).strip()
    # drop the CLI's first-run analytics banner, keep the verdict lines
    keep = [ln for ln in out.splitlines()
            if any(k in ln.lower() for k in ("verif", "error", "footer", "fail", "manifest"))]
    return proc.returncode == 0, "; ".join(keep) if keep else out[-500:]


def rrd_verify(r):
    """The ``rrd verify`` check of a :class:`vo.review.context.Review` (skipped unless ``r.verify``); an
    interrupted recording lacks the footer, so then the data itself is verified."""
    from vo.review.report import Check

    if not r.verify:
        return
    ok, out = run_rrd_verify(r.path, check_footers=True)
    if ok is False and not r.rep.footer:
        ok, out2 = run_rrd_verify(r.path, check_footers=False)
        out = f"{out} | without footer check: {out2}"
    r.rep.verify_ok, r.rep.verify_output = ok, out
    yield Check("rrd verify", ok, "rerun rrd verify: " + (out or "no output"))
