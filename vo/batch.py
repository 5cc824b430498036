"""`python -m vo batch`: sequences x settings x seeds, each run exactly as `python -m vo run`.

A batch is a plan (sequences, ``--set KEY=V1,V2`` settings, seeds) expanded into its cross product of
runs. Every run is its own process running the public command line, ``python -m vo run SEQ --out
DIR/<sequence>/<setting-id> --seed S -q --no-rerun ...`` (so a batch has the same code path and the same
outputs as one run by hand, and its memory is per worker, flat in the number of runs); the batch reads
the run's metrics.json back. Nothing here imports the VO loop.

Executors: local worker threads each driving one `vo run` process at a time (``--workers N``, default:
the cores), or one Ray task per run (``--ray local|auto|ADDRESS``; the optional extra ``cluster``).

Per run, in its folder: run.log (the run's console output), batch_run.json (status, error, the
arguments, the row of the summary; "running" with the pid while it runs), and the outputs of `vo run`.
In DIR: plan.json, batch.json (executor, timings, counts), summary.csv / .json / .md (one row per run),
summary_by_setting.csv (mean / median / worst over sequences and seeds) and summary.png (box plots).
"""
from __future__ import annotations

import argparse
import csv
import hashlib
import itertools
import json
import math
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path

from vo.console import is_terminal
from vo.errors import VOError

RECORD = "batch_run.json"
LOG = "run.log"
PLAN = "plan.json"
INFO = "batch.json"

# `vo run` options the batch sets itself (they cannot be --set keys)
RESERVED = {
    "out": "the batch chooses each run's folder (DIR/<sequence>/<setting-id>)",
    "seed": "use --seeds",
    "quiet": "batch runs are always quiet",
    "q": "batch runs are always quiet",
    "no-rerun": "recordings are off in a batch; use vo batch --rerun to keep them",
    "help": "not a setting",
}
ON, OFF = ("on", "true", "yes", "1"), ("off", "false", "no", "0")

METRIC_COLUMNS = ("ate_sim3_m", "ate_se3_m", "rpe_trans_m", "rpe_rot_deg", "kitti_t_err_pct",
                  "kitti_r_err_deg_per_100m", "failed_frames", "frames", "fps", "wall_s")
# smaller is better for all of these but fps (worst = min) and frames
HIGHER_IS_BETTER = {"fps", "frames"}


# ------------------------------------------------------------------------------------------- the plan
class _Parser(argparse.ArgumentParser):
    """`vo run`'s parser, raising VOError instead of printing usage and exiting."""

    def error(self, message):
        raise VOError(message)

    def exit(self, status=0, message=None):
        raise VOError((message or "").strip() or f"exit {status}")


def run_parser() -> _Parser:
    from vo.commands import run as run_command

    p = _Parser(prog="vo run", add_help=False)
    run_command.add_arguments(p)
    return p


def run_options(parser=None) -> dict[str, argparse.Action]:
    """`vo run`'s long options by name without dashes (``frontend``, ``align-tracks``, ...)."""
    parser = parser or run_parser()
    out = {}
    for action in parser._actions:
        for opt in action.option_strings:
            if opt.startswith("--"):
                out[opt[2:]] = action
    return out


def _is_flag(action) -> bool:
    return action.nargs == 0  # store_true / store_false / store_const


def parse_seeds(text) -> list[int]:
    """``"0-3"`` -> [0, 1, 2, 3]; ``"0,2,5"``, ``"0-3,7"``, an int or a list of ints."""
    if isinstance(text, int) and not isinstance(text, bool):
        return [text]
    if isinstance(text, (list, tuple)):
        parts = [str(v) for v in text]
    else:
        parts = [s.strip() for s in str(text).split(",")]
    seeds = []
    for part in parts:
        m = re.fullmatch(r"\s*(-?\d+)\s*(?:-\s*(-?\d+)\s*)?", part)
        if not m:
            raise VOError(f"--seeds {text}: expected seeds like 0-3, 0,2,5 or 0-3,7")
        a = int(m.group(1))
        b = int(m.group(2)) if m.group(2) is not None else a
        if b < a:
            raise VOError(f"--seeds {text}: range {part} is empty")
        seeds += [s for s in range(a, b + 1) if s not in seeds]
    if not seeds:
        raise VOError(f"--seeds {text}: no seeds")
    return seeds


def _value_str(v) -> str:
    if isinstance(v, bool):
        return "on" if v else "off"
    return str(v)


def parse_set(items) -> dict[str, list[str]]:
    """``["frontend=klt,orb", "threshold=0.5,1"]`` -> {"frontend": ["klt", "orb"], "threshold": ["0.5", "1"]}."""
    out: dict[str, list[str]] = {}
    for item in items or ():
        key, sep, vals = item.partition("=")
        key = key.strip().lstrip("-")
        if not sep or not key:
            raise VOError(f"--set {item}: expected KEY=V1,V2,... (a `vo run` option without its dashes)")
        values = [v.strip() for v in vals.split(",")]
        if not vals.strip() or any(not v for v in values):
            raise VOError(f"--set {item}: empty value")
        out[key] = values
    return out


def check_settings(settings: dict[str, list[str]]) -> dict[str, list[str]]:
    """Validate keys and values against `vo run`'s parser; the settings with keys as `vo run` spells them."""
    parser = run_parser()
    options = run_options(parser)
    checked = {}
    for key, values in settings.items():
        name = key.replace("_", "-")
        if name in RESERVED:
            raise VOError(f"--set {key}: {RESERVED[name]}")
        if name not in options:
            names = sorted(k for k in options if k not in RESERVED)
            raise VOError(f"--set {key}: `vo run` has no option --{name} (its options: {', '.join(names)})")
        if len(set(values)) != len(values):
            raise VOError(f"--set {key}: a value is given twice")
        for v in values:
            try:
                parser.parse_args(["seq", *_option_args(name, v, options[name])])
            except VOError as exc:
                raise VOError(f"--set {key}={v}: {exc}") from None
        checked[name] = list(values)
    return checked


def _option_args(name: str, value: str, action) -> list[str]:
    """The `vo run` arguments for one key=value (flags: on -> --flag, off -> nothing, or --no-flag for a
    flag that is on by default)."""
    if _is_flag(action):
        v = value.lower()
        if v in ON:
            return [f"--{name}"]
        if v in OFF:
            return [f"--no-{name}"] if f"--no-{name}" in action.option_strings else []
        raise VOError(f"--{name} is a flag: its values are on or off, got {value!r}")
    return [f"--{name}", value]


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9.+-]+", "_", text).strip("_") or "_"


def sequence_names(paths: list[str]) -> list[str]:
    """Folder names of the sequences, unique: parents are prefixed where two names are the same."""
    parts = [[p for p in Path(os.path.abspath(s)).parts if p not in ("/", "")] for s in paths]
    depth = [1] * len(paths)
    while True:
        names = ["_".join(_slug(x) for x in pp[-d:]) if pp else "_" for pp, d in zip(parts, depth)]
        dup = {n for n in names if names.count(n) > 1}
        if not dup:
            return names
        grown = False
        for i, n in enumerate(names):
            if n in dup and depth[i] < len(parts[i]):
                depth[i] += 1
                grown = True
        if not grown:  # the same path twice
            raise VOError(f"sequence {paths[names.index(next(iter(dup)))]} is given twice")


@dataclass
class Run:
    """One run of the plan."""

    index: int
    sequence: str  # unique folder name
    path: str  # as given
    setting: dict  # key -> value (strings), in plan order
    setting_id: str  # e.g. "frontend-klt_scale-gt" ("default" without --set)
    seed: int
    out: Path  # DIR/<sequence>/<setting-id>_seed<S>
    args: list[str]  # `vo run` arguments (after "run")

    @property
    def run_id(self) -> str:
        return f"{self.sequence}/{self.out.name}"

    @property
    def identity(self) -> list[str]:
        """The arguments that make the run what it is (no --out): --resume matches on them."""
        a = list(self.args)
        i = a.index("--out")
        del a[i:i + 2]
        return a


@dataclass
class Plan:
    sequences: list[str]
    settings: dict[str, list[str]] = field(default_factory=dict)
    seeds: list[int] = field(default_factory=lambda: [0])
    rerun: bool = False  # keep recording.rrd

    def runs(self, out: Path) -> list[Run]:
        options = run_options()
        names = sequence_names(self.sequences)
        keys = list(self.settings)
        combos = list(itertools.product(*(self.settings[k] for k in keys)))
        ids = [("_".join(f"{_slug(k)}-{_slug(v)}" for k, v in zip(keys, c)) or "default") for c in combos]
        if len(set(ids)) != len(ids):  # values that differ only in characters a folder name cannot hold
            ids = [f"{i}-{hashlib.sha1(repr(c).encode()).hexdigest()[:6]}" for i, c in zip(ids, combos)]
        runs = []
        for path, name in zip(self.sequences, names):
            for combo, sid in zip(combos, ids):
                for seed in self.seeds:
                    d = Path(out) / name / f"{sid}_seed{seed}"
                    args = ["run", os.path.abspath(path), "--out", os.path.abspath(d), "--seed", str(seed), "-q"]
                    if not self.rerun:
                        args.append("--no-rerun")
                    for k, v in zip(keys, combo):
                        args += _option_args(k, v, options[k])
                    runs.append(Run(len(runs), name, path, dict(zip(keys, combo)), sid, seed, d, args))
        return runs

    def to_json(self) -> dict:
        return {"sequences": self.sequences, "set": self.settings, "seeds": self.seeds, "rerun": self.rerun}


def load_plan_file(path) -> dict:
    """A TOML plan: ``sequences = [...]`` (relative to the file; glob patterns expanded), ``seeds = "0-3"``,
    ``[set]`` with ``key = [v1, v2]`` or ``key = "v1,v2"``, and optionally ``workers``, ``ray``, ``timeout``,
    ``rerun``, ``out``."""
    import glob

    try:
        import tomllib
    except ImportError:  # Python 3.10
        import tomli as tomllib
    p = Path(path)
    try:
        with open(p, "rb") as f:
            data = tomllib.load(f)
    except OSError as exc:
        raise VOError(f"{p}: cannot read the plan ({exc.strerror or exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise VOError(f"{p}: not a valid TOML plan ({exc})") from None
    known = {"sequences", "set", "seeds", "workers", "ray", "timeout", "rerun", "out"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise VOError(f"{p}: unknown key(s) {', '.join(unknown)} (a plan has {', '.join(sorted(known))})")
    seqs = data.get("sequences", [])
    if isinstance(seqs, str):
        seqs = [seqs]
    if not isinstance(seqs, list) or not all(isinstance(s, str) for s in seqs):
        raise VOError(f"{p}: sequences must be a list of paths")
    expanded = []
    for s in seqs:
        s = os.path.expanduser(s)
        full = s if os.path.isabs(s) else str(p.parent / s)
        matches = sorted(glob.glob(full)) if glob.has_magic(full) else []
        expanded += matches or [full]  # a path that does not exist stays: its runs fail and say why
    settings = {}
    table = data.get("set", {})
    if not isinstance(table, dict):
        raise VOError(f"{p}: [set] must be a table of key = [values]")
    for k, v in table.items():
        if isinstance(v, list):
            vals = [_value_str(x) for x in v]
        elif isinstance(v, str):
            vals = [x.strip() for x in v.split(",")]
        else:
            vals = [_value_str(v)]
        if not vals or any(x == "" for x in vals):
            raise VOError(f"{p}: set.{k}: empty value")
        settings[k] = vals
    out = {"sequences": expanded, "set": settings}
    for k in ("seeds", "workers", "ray", "timeout", "rerun", "out"):
        if k in data:
            out[k] = data[k]
    if "out" in out:
        out["out"] = str(p.parent / os.path.expanduser(str(out["out"])))
    return out


# ------------------------------------------------------------------------------------------- one run
def metrics_row(m: dict) -> dict:
    """The summary's metric columns from a `vo run` metrics.json (None where not defined)."""
    ev = m.get("evaluation") or {}
    rpe = ev.get("rpe") or {}
    kitti = ev.get("kitti") or {}

    def num(x):
        return float(x) if isinstance(x, (int, float)) and math.isfinite(x) else None

    return {
        "ate_sim3_m": num((ev.get("ate") or {}).get("rmse")),
        "rpe_trans_m": num((rpe.get("trans") or {}).get("rmse")),
        "rpe_rot_deg": num((rpe.get("rot") or {}).get("rmse")),
        "kitti_t_err_pct": num(kitti.get("t_err_pct")),
        "kitti_r_err_deg_per_100m": num(kitti.get("r_err_deg_per_100m")),
        "failed_frames": (m.get("counts") or {}).get("failed"),
        "frames": m.get("frames"),
        "fps": num(m.get("fps")),
        "note": m.get("evaluation_note") or "",
    }


def ate_se3(seq_path, m: dict, run_dir: Path, intrinsics=None):
    """ATE (rmse, m) of the run's trajectory after an SE(3) alignment (no scale), or None where undefined.

    The same association as `vo run`'s Sim(3) figure: frames by index, those with finite ground truth.
    """
    import numpy as np

    import vo.io
    from vo.eval.metrics import evaluate
    from vo.trajectory import Trajectory, read_kitti, read_tum

    if not m.get("evaluation"):
        return None
    seq = vo.io.open_sequence(Path(seq_path), intrinsics=intrinsics)
    if seq.gt_poses is None:
        return None
    cfg = m.get("config") or {}
    start, stride, n = int(cfg.get("start") or 0), int(cfg.get("stride") or 1), int(m["frames"])
    gt = np.asarray(seq.gt_poses, dtype=np.float64)[start::stride][:n]
    est = read_kitti(run_dir / "trajectory_kitti.txt")  # exact (round-trip) numbers
    ts = read_tum(run_dir / "trajectory_tum.txt").timestamps
    if len(gt) != n or len(est) != n or len(ts) != n:
        return None
    ok = np.isfinite(gt.reshape(n, -1)).all(axis=1)
    if ok.sum() < 3:
        return None
    r = evaluate(Trajectory(ts[ok], gt[ok]), Trajectory(ts[ok], est.poses[ok]), align="se3", match="index")
    return float(r["ate"]["rmse"])


def _child_env() -> dict:
    """The environment of a `vo run` process: this batch's `vo` first on the path, one BLAS thread."""
    import vo

    env = dict(os.environ)
    root = str(Path(vo.__file__).resolve().parents[1])
    if "site-packages" not in root and "dist-packages" not in root:
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env.setdefault(k, "1")  # parallel runs, not parallel BLAS inside each (its matrices are small)
    return env


def _error_from_log(text: str, rc: int) -> str:
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("error: ")]
    if rc < 0:
        try:
            name = signal.Signals(-rc).name
        except ValueError:
            name = f"signal {-rc}"
        return f"the run's process was killed ({name})"
    if errors:
        return errors[-1][len("error: "):]
    if rc == 130:
        return "interrupted"
    return lines[-1] if lines else f"exit code {rc}"


def _write_json(path: Path, obj) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as f:
        json.dump(obj, f, indent=1)
    os.replace(tmp, path)


def execute(args: list[str], path: str, intrinsics=None, timeout=None, register=None, stopping=None,
            collect_files: bool = False) -> dict:
    """Run ``python -m vo <args>`` (a `vo run`) to the end and describe the result.

    ``register(proc or None)`` is told of the process (the local executor interrupts it on Ctrl-C);
    ``stopping()`` says whether the batch is being interrupted (a run that then exits 130 is
    "interrupted", not failed). With ``collect_files`` (Ray) the files of the run's folder come back in
    the result (``files``: name -> bytes) so that the driver has them without a shared file system; when
    the folder cannot be made on this machine the run goes to a temporary folder.
    """
    import tempfile

    args = list(args)
    i = args.index("--out")
    out = Path(args[i + 1])
    tmp = None
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError:
        if not collect_files:
            raise
        tmp = tempfile.TemporaryDirectory(prefix="vo-batch-")
        out = Path(tmp.name)
        args[i + 1] = str(out)
    for name in ("metrics.json", RECORD):  # a rerun never leaves the previous run's results looking new
        (out / name).unlink(missing_ok=True)
    host = socket.gethostname()
    t0 = time.perf_counter()
    with open(out / LOG, "wb") as log:
        proc = subprocess.Popen([sys.executable, "-m", "vo", *args], stdout=log, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, env=_child_env(), start_new_session=True)
        try:
            if register:
                register(proc)
            _write_json(out / RECORD, {"status": "running", "pid": proc.pid, "host": host,
                                       "started": time.strftime("%Y-%m-%dT%H:%M:%S")})
            timed_out = False
            try:
                rc = proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                timed_out = True
                rc = _stop(proc)
            except KeyboardInterrupt:  # Ray's cancel, or Ctrl-C in a Ray task
                _stop(proc)
                return {"status": "interrupted", "rc": 130, "error": "interrupted", "host": host,
                        "wall_s": time.perf_counter() - t0}
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
            if register:
                register(None)
    wall = time.perf_counter() - t0
    text = (out / LOG).read_text(errors="replace")
    metrics = None
    try:
        metrics = json.loads((out / "metrics.json").read_text())
    except (OSError, ValueError):
        pass
    res = {"rc": rc, "host": host, "wall_s": wall, "error": ""}
    if timed_out:
        res.update(status="failed", error=f"timed out after {timeout:g} s (--timeout)")
    elif rc != 0 and stopping is not None and stopping():  # stopped by the batch's Ctrl-C (maybe mid-import)
        res.update(status="interrupted", error="interrupted")
    elif rc != 0:
        res.update(status="failed", error=_error_from_log(text, rc))
    elif metrics is None:
        res.update(status="failed", error="the run ended without writing metrics.json")
    elif metrics.get("interrupted"):
        res.update(status="failed", error="the run was interrupted")
    else:
        res["status"] = "ok"
    row = metrics_row(metrics) if metrics is not None else {}
    row["ate_se3_m"] = None
    if res["status"] == "ok":
        try:
            row["ate_se3_m"] = ate_se3(path, metrics, out, intrinsics)
        except Exception as exc:  # the se3 figure is extra: never fail a run for it
            row["note"] = (row.get("note", "") + f"; ate_se3: {exc}").lstrip("; ")
    res["row"] = row
    if collect_files:
        files = {}
        for f in out.iterdir():
            if f.is_file() and f.name != RECORD and f.stat().st_size <= 64 * 2 ** 20:
                files[f.name] = f.read_bytes()
        res["files"] = files
    if tmp is not None:
        tmp.cleanup()
    return res


def _stop(proc, grace: float = 20.0) -> int:
    """SIGINT (a `vo run` stops cleanly keeping its frames), then SIGKILL after ``grace`` seconds."""
    try:
        proc.send_signal(signal.SIGINT)
        return proc.wait(timeout=grace)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.wait()
    except KeyboardInterrupt:
        proc.kill()
        return proc.wait()


# ------------------------------------------------------------------------------------------- executors
class LocalExecutor:
    """N worker threads, each driving one `vo run` process at a time."""

    name = "local"

    def __init__(self, workers: int, timeout=None):
        self.workers = workers
        self.timeout = timeout
        self._pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="vo-batch")
        self._procs: dict[int, subprocess.Popen] = {}
        self._lock = threading.Lock()
        self._stopping = threading.Event()
        self.start_s = 0.0

    def _register(self, key):
        def reg(proc):
            with self._lock:
                if proc is None:
                    self._procs.pop(key, None)
                else:
                    self._procs[key] = proc
                    if self._stopping.is_set():  # started just as Ctrl-C came
                        proc.send_signal(signal.SIGINT)
        return reg

    def submit(self, run: Run) -> Future:
        intr = run.setting.get("intrinsics")
        return self._pool.submit(self._go, run, intr)

    def _go(self, run, intr):
        if self._stopping.is_set():
            return {"status": "interrupted", "error": "interrupted", "rc": None, "row": {}}
        return execute(run.args, run.path, intr, self.timeout, register=self._register(run.index),
                       stopping=self._stopping.is_set)

    def running(self) -> int:
        with self._lock:
            return len(self._procs)

    def interrupt(self) -> None:
        self._stopping.set()
        with self._lock:
            for p in self._procs.values():
                if p.poll() is None:
                    p.send_signal(signal.SIGINT)

    def kill(self) -> None:
        with self._lock:
            for p in self._procs.values():
                if p.poll() is None:
                    p.kill()

    def shutdown(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


def _ray_run(args, path, intr, timeout):
    """The body of one Ray task (module level: pickled by reference, so the workers need `vo` installed)."""
    return execute(args, path, intr, timeout, collect_files=True)


class RayExecutor:
    """One Ray task per run (``num_cpus`` each, no retries: a run whose worker dies is reported failed)."""

    name = "ray"

    def __init__(self, address: str, workers=None, timeout=None, cpus_per_run: float = 1.0, node_ip=None):
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        try:
            import ray
        except ImportError:
            raise VOError("--ray needs Ray: pip install 'ransac-vo[cluster]' (or pip install ray)") from None
        self.ray = ray
        self.timeout = timeout
        t0 = time.perf_counter()
        self._started = False
        if not ray.is_initialized():
            kw = {"log_to_driver": False, "configure_logging": True, "logging_level": "warning"}
            if node_ip:
                kw["_node_ip_address"] = node_ip
            try:
                if address == "local":
                    kw.setdefault("_node_ip_address", "127.0.0.1")
                    ray.init(num_cpus=workers or _cores(), include_dashboard=False, **kw)
                else:
                    ray.init(address=address, **kw)
            except Exception as exc:
                raise VOError(f"--ray {address}: cannot connect ({str(exc).strip().splitlines()[0]})") from None
            self._started = True
        self.start_s = time.perf_counter() - t0
        self._task = ray.remote(num_cpus=cpus_per_run, max_retries=0)(_ray_run)
        self._refs = {}
        try:
            cpus = float(ray.cluster_resources().get("CPU", 1))
        except Exception:
            cpus = 1.0
        self.workers = max(1, int(cpus // cpus_per_run))

    def submit(self, run: Run) -> Future:
        ref = self._task.remote(run.args, os.path.abspath(run.path), run.setting.get("intrinsics"), self.timeout)
        fut = ref.future()
        self._refs[fut] = ref
        fut.add_done_callback(lambda f: self._refs.pop(f, None))
        return fut

    def running(self) -> int:
        return min(len(self._refs), self.workers)

    def interrupt(self) -> None:
        for ref in list(self._refs.values()):
            try:
                self.ray.cancel(ref)
            except Exception:
                pass

    def kill(self) -> None:
        for ref in list(self._refs.values()):
            try:
                self.ray.cancel(ref, force=True)
            except Exception:
                pass

    def shutdown(self) -> None:
        if self._started:
            self.ray.shutdown()


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


# ------------------------------------------------------------------------------------------- progress
class Progress:
    """A bar over runs on stderr: done / failed / running and ETA; plain lines when stderr is no terminal."""

    def __init__(self, total: int, enabled: bool = True, stream=None):
        self.stream = stream or sys.stderr
        self.total, self.enabled = total, enabled and total > 0
        self.tty = is_terminal(self.stream)
        self.t0 = time.perf_counter()
        self.done = self.failed = self.running = 0
        self._drawn = False

    def _line(self) -> str:
        n = self.done + self.failed
        el = time.perf_counter() - self.t0
        eta = "--"
        if n > 0 and n < self.total:
            eta = _dur(el / n * (self.total - n))
        elif n >= self.total:
            eta = "0s"
        width = 24
        frac = n / self.total
        bar = ("=" * int(frac * width) + (">" if n < self.total else "")).ljust(width)[:width]
        return (f"[{bar}] {n}/{self.total} runs  ok {self.done}  failed {self.failed}  running {self.running}  "
                f"elapsed {_dur(el)}  ETA {eta}")

    def draw(self, running: int | None = None) -> None:
        if running is not None:
            self.running = running
        if self.enabled and self.tty:
            self.stream.write("\r" + self._line() + "\033[K")
            self.stream.flush()
            self._drawn = True

    def finished(self, ok: bool, message: str) -> None:
        if ok:
            self.done += 1
        else:
            self.failed += 1
        if not self.enabled:
            return
        if self.tty:
            if not ok:
                self.stream.write("\r\033[K" + message + "\n")
            self.draw()
        else:
            n = self.done + self.failed
            self.stream.write(f"[{n}/{self.total}] {message}   ({self._line().split('] ', 1)[1]})\n")
            self.stream.flush()

    def note(self, message: str) -> None:
        if self.enabled:
            self.stream.write(("\r\033[K" if self._drawn else "") + message + "\n")
            self.stream.flush()
            if self._drawn:
                self.draw()

    def close(self) -> None:
        if self.enabled and self._drawn:
            self.stream.write("\n")
            self.stream.flush()


def _n(k: int, word: str) -> str:
    return f"{k} {word}" + ("" if k == 1 else "s")


def _dur(s: float) -> str:
    s = int(round(s))
    if s < 60:
        return f"{s}s"
    if s < 3600:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s // 3600}h{(s % 3600) // 60:02d}m"


# ------------------------------------------------------------------------------------------- the batch
def _row(run: Run, res: dict, out: Path) -> dict:
    r = res.get("row") or {}
    row = {"sequence": run.sequence, **run.setting, "seed": run.seed, "status": res["status"]}
    for c in METRIC_COLUMNS:
        row[c] = r.get(c)
    if res.get("wall_s") is not None:
        row["wall_s"] = round(float(res["wall_s"]), 3)
    row.update(setting=run.setting_id, run_dir=os.path.relpath(run.out, out), path=run.path,
               error=res.get("error") or "", note=r.get("note", ""))
    return row


def complete_record(run: Run) -> dict | None:
    """The run's batch_run.json when the run finished ok with the same arguments and metrics.json is there."""
    try:
        rec = json.loads((run.out / RECORD).read_text())
    except (OSError, ValueError):
        return None
    if rec.get("status") == "ok" and rec.get("args") == run.identity and (run.out / "metrics.json").is_file():
        return rec
    return None


def _save_files(run: Run, files: dict) -> None:
    """Files that came back from a Ray worker, written where the driver expects them (if not there already)."""
    run.out.mkdir(parents=True, exist_ok=True)
    for name, data in files.items():
        p = run.out / name
        try:
            if p.is_file() and p.stat().st_size == len(data) and p.read_bytes() == data:
                continue  # a shared file system (or this machine): the worker wrote it here
        except OSError:
            pass
        p.write_bytes(data)


def run_batch(plan: Plan, out, *, workers=None, ray=None, resume=False, timeout=None, progress=True,
              cpus_per_run: float = 1.0, node_ip=None, stream=None) -> int:
    """Run the plan into ``out``; 0 when every run is ok, 1 when any failed, 130 when interrupted."""
    out = Path(out)
    stream = stream or sys.stderr
    runs = plan.runs(out)
    if not runs:
        raise VOError("the plan has no runs (no sequences)")
    if (out / PLAN).exists() and not resume:
        raise VOError(f"--out {out}: holds a batch already ({PLAN}); add --resume to continue it or choose "
                      "another folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".vo-batch-write-test"
        probe.write_text("ok")
        probe.unlink()
    except OSError as exc:
        raise VOError(f"--out {out}: cannot write there ({exc.strerror or exc})") from None
    rows: dict[int, dict] = {}
    todo = []
    for r in runs:
        rec = complete_record(r) if resume else None
        if rec is not None:
            rows[r.index] = _row(r, rec, out)
        else:
            todo.append(r)
    skipped = len(runs) - len(todo)
    t0 = time.perf_counter()
    if ray:
        ex = RayExecutor(ray, workers, timeout, cpus_per_run, node_ip)
    else:
        try:
            import ransac  # noqa: F401  (drops stale numba caches once, before the runs start loading them)
        except Exception:
            pass
        ex = LocalExecutor(workers or _cores(), timeout)
    try:  # written once the executor is there: a batch that could not start leaves no plan behind
        _write_json(out / PLAN, {**plan.to_json(), "runs": [
            {"run_dir": os.path.relpath(r.out, out), "command": ["python", "-m", "vo", *r.args]} for r in runs]})
    except OSError as exc:
        ex.shutdown()
        raise VOError(f"--out {out}: cannot write there ({exc.strerror or exc})") from None
    n_set = len(runs) // (len(plan.sequences) * len(plan.seeds))
    print(f"vo batch: {len(runs)} runs ({_n(len(plan.sequences), 'sequence')} x {_n(n_set, 'setting')} x "
          f"{_n(len(plan.seeds), 'seed')})"
          + (f", {skipped} complete already (--resume)" if skipped else "")
          + f"; {ex.name} executor, {ex.workers} at a time" + (f" (started in {ex.start_s:.1f} s)" if ray else ""),
          file=stream, flush=True)
    bar = Progress(len(todo), progress, stream)
    interrupted = False
    pending: dict[Future, Run] = {}
    try:
        try:
            for r in todo:
                pending[ex.submit(r)] = r
            bar.draw(ex.running())
            while pending:
                done, _ = wait(list(pending), timeout=0.25, return_when=FIRST_COMPLETED)
                for f in done:
                    r = pending.pop(f)
                    _finish(r, _result(f), out, rows, bar)
                bar.draw(ex.running())
        except KeyboardInterrupt:
            interrupted = True
            bar.note("interrupted: stopping the running runs (Ctrl-C again to kill them) ...")
            ex.interrupt()
            try:
                deadline = time.time() + 60
                while pending and time.time() < deadline:
                    done, _ = wait(list(pending), timeout=0.25, return_when=FIRST_COMPLETED)
                    for f in done:  # runs that finished before the interrupt reached them are kept
                        _finish(pending.pop(f), _result(f), out, rows, bar)
            except KeyboardInterrupt:
                ex.kill()
    finally:
        bar.close()
        try:
            ex.shutdown()
        except KeyboardInterrupt:
            ex.kill()
        ordered = [rows[r.index] for r in runs if r.index in rows]
        wall = time.perf_counter() - t0
        write_summary(out, ordered, list(plan.settings))
        n_ok = sum(r["status"] == "ok" for r in ordered)
        n_failed = sum(r["status"] == "failed" for r in ordered)
        try:
            _write_json(out / INFO, {"executor": ex.name, "workers": ex.workers, "executor_start_s": ex.start_s,
                                     "wall_s": wall, "runs": len(runs), "ran": len(ordered) - skipped,
                                     "skipped": skipped, "ok": n_ok, "failed": n_failed,
                                     "not_done": len(runs) - len(ordered), "interrupted": interrupted})
        except OSError:
            pass
    print(f"vo batch: {n_ok} ok, {n_failed} failed"
          + (f" ({skipped} complete from before, not rerun)" if skipped else "")
          + (f", {len(runs) - len(ordered)} not done (interrupted; --resume finishes them)" if interrupted else "")
          + f" in {_dur(wall)}; summary in {out / 'summary.md'}", file=stream, flush=True)
    if interrupted:
        return 130
    return 1 if n_failed else 0


def _finish(r: Run, res: dict, out: Path, rows: dict, bar: Progress) -> None:
    """Record one finished run: its files (from a Ray worker), its batch_run.json, its row, the bar."""
    if res["status"] == "interrupted":  # not a result: --resume runs it again
        try:
            if r.out.is_dir():
                _write_json(r.out / RECORD, {"status": "interrupted", "args": r.identity})
        except OSError:
            pass
        return
    if res.get("files"):
        try:
            _save_files(r, res.pop("files"))
        except OSError as exc:
            res.update(status="failed", error=f"cannot write the run's files here ({exc.strerror or exc})")
    rows[r.index] = row = _row(r, res, out)
    try:
        r.out.mkdir(parents=True, exist_ok=True)
        _write_json(r.out / RECORD, {
            "status": res["status"], "error": res.get("error") or "", "rc": res.get("rc"),
            "host": res.get("host"), "wall_s": res.get("wall_s"), "args": r.identity,
            "row": {k: row.get(k) for k in (*METRIC_COLUMNS, "note")},
            "finished": time.strftime("%Y-%m-%dT%H:%M:%S")})
    except OSError:
        pass
    ok = res["status"] == "ok"
    ate = row.get("ate_sim3_m")
    msg = (f"ok {r.run_id}" + (f"  ATE {ate:.4g} m" if ate is not None else "")
           if ok else f"failed {r.run_id}: {row['error']}")
    bar.finished(ok, msg + f"  ({row.get('wall_s') or 0:.1f} s)")


def _result(f: Future) -> dict:
    """A finished future's result; an exception (a worker that died, a task error) is a failed run."""
    try:
        return f.result()
    except BaseException as exc:  # noqa: BLE001 -- Ray's errors, KeyboardInterrupt in a thread, ...
        if type(exc).__name__ in ("TaskCancelledError", "CancelledError"):
            return {"status": "interrupted", "error": "interrupted"}
        lines = [ln for ln in str(exc).strip().splitlines() if ln.strip()]
        what = type(exc).__name__
        if what in ("WorkerCrashedError", "ActorDiedError", "NodeDiedError", "RaySystemError",
                    "OutOfMemoryError", "LocalRayletDiedError"):
            msg = f"the worker died ({what}: {lines[0] if lines else ''})"
        else:
            msg = f"{what}: {lines[-1] if lines else ''}"
        return {"status": "failed", "error": msg, "row": {}}


# ------------------------------------------------------------------------------------------- the report
def _fmt(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def md_table(headers: list[str], rows: list[list]) -> str:
    cells = [[_fmt(c).replace("|", "\\|") for c in r] for r in rows]
    w = [max([len(h)] + [len(r[i]) for r in cells]) for i, h in enumerate(headers)]
    line = lambda r: "| " + " | ".join(c.ljust(w[i]) for i, c in enumerate(r)) + " |"  # noqa: E731
    return "\n".join([line(headers), "|" + "|".join("-" * (x + 2) for x in w) + "|"] + [line(r) for r in cells])


def aggregate(rows: list[dict], group_key: str = "setting") -> list[dict]:
    """Per group (setting): runs, ok, failed and mean / median / worst of each metric over the ok runs."""
    import statistics

    groups: dict[str, list[dict]] = {}
    for r in rows:
        groups.setdefault(r[group_key], []).append(r)
    out = []
    for g, rs in groups.items():
        ok = [r for r in rs if r["status"] == "ok"]
        a = {group_key: g, "runs": len(rs), "ok": len(ok), "failed": len(rs) - len(ok)}
        for c in ("ate_sim3_m", "ate_se3_m", "rpe_trans_m", "rpe_rot_deg", "kitti_t_err_pct",
                  "kitti_r_err_deg_per_100m", "failed_frames", "fps"):
            vals = [float(r[c]) for r in ok if r.get(c) is not None]
            worst = (min if c in HIGHER_IS_BETTER else max)
            a[f"{c}_mean"] = statistics.fmean(vals) if vals else None
            a[f"{c}_median"] = statistics.median(vals) if vals else None
            a[f"{c}_worst"] = worst(vals) if vals else None
        out.append(a)
    return out


def summary_columns(keys: list[str]) -> list[str]:
    return ["sequence", *keys, "seed", "status", *METRIC_COLUMNS, "setting", "run_dir", "path", "error", "note"]


def write_summary(out: Path, rows: list[dict], keys: list[str], plot: bool = True) -> None:
    cols = summary_columns(keys)
    with open(out / "summary.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: "" if r.get(k) is None else r.get(k) for k in cols})
    _write_json(out / "summary.json", [{k: r.get(k) for k in cols} for r in rows])
    agg = aggregate(rows)
    if agg:
        with open(out / "summary_by_setting.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(agg[0]))
            w.writeheader()
            for a in agg:
                w.writerow({k: "" if v is None else v for k, v in a.items()})
    png = None
    if plot and rows:
        png = box_plot(rows, out / "summary.png", group="setting")
    (out / "summary.md").write_text(report_md(rows, keys, agg, png, title=f"vo batch: {out}"))


def report_md(rows, keys, agg, png, title: str, group: str = "setting") -> str:
    n_ok = sum(r["status"] == "ok" for r in rows)
    parts = [f"# {title}", "", f"{len(rows)} runs: {n_ok} ok, {len(rows) - n_ok} failed.", ""]
    parts += [f"## Per {group} (over sequences and seeds; mean / median / worst of the ok runs)", ""]
    hdr = [group, "runs", "ok", "failed", "ATE sim3 m (mean/median/worst)", "ATE se3 m (mean/median/worst)",
           "RPE m (mean)", "RPE deg (mean)", "KITTI t_err % (mean)", "KITTI r_err deg/100m (mean)",
           "failed frames (mean/worst)", "fps (mean)"]

    def mmw(a, c):
        v = [a[f"{c}_mean"], a[f"{c}_median"], a[f"{c}_worst"]]
        return "" if v[0] is None else " / ".join(_fmt(x) for x in v)

    parts.append(md_table(hdr, [[a[group], a["runs"], a["ok"], a["failed"], mmw(a, "ate_sim3_m"),
                                 mmw(a, "ate_se3_m"), a["rpe_trans_m_mean"], a["rpe_rot_deg_mean"],
                                 a["kitti_t_err_pct_mean"], a["kitti_r_err_deg_per_100m_mean"],
                                 "" if a["failed_frames_mean"] is None
                                 else f"{_fmt(a['failed_frames_mean'])} / {_fmt(a['failed_frames_worst'])}",
                                 a["fps_mean"]] for a in agg]))
    parts += ["", "## Runs", ""]
    cols = ["sequence", *keys, "seed", "status", "ate_sim3_m", "ate_se3_m", "rpe_trans_m", "rpe_rot_deg",
            "kitti_t_err_pct", "kitti_r_err_deg_per_100m", "failed_frames", "frames", "fps", "wall_s"]
    if group != "setting":
        cols.insert(1, group)
    parts.append(md_table(cols, [[r.get(c) for c in cols] for r in rows]))
    failed = [r for r in rows if r["status"] != "ok"]
    if failed:
        parts += ["", "## Failed runs", ""]
        parts += [f"- `{r['run_dir']}`: {r['error']}" for r in failed]
    notes = [r for r in rows if r["status"] == "ok" and r.get("note")]
    if notes:
        parts += ["", "## Notes", ""] + [f"- `{r['run_dir']}`: {r['note']}" for r in notes]
    if png:
        parts += ["", f"![ATE per {group} per sequence]({Path(png).name})"]
    return "\n".join(parts) + "\n"


def box_plot(rows, path: Path, group: str = "setting", metric: str = "ate_sim3_m"):
    """Box plots of ``metric`` per ``group`` (over seeds), one panel per sequence; the path, or None."""
    seqs = list(dict.fromkeys(r["sequence"] for r in rows))
    groups = list(dict.fromkeys(r[group] for r in rows))
    if not any(r.get(metric) is not None for r in rows):
        return None
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except Exception:
        return None
    ncol = min(len(seqs), 4)
    nrow = math.ceil(len(seqs) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(max(4.0, 0.7 * len(groups) + 2.0) * ncol, 4.2 * nrow),
                             squeeze=False)
    for ax, s in zip(axes.ravel(), seqs):
        data, failed = [], []
        for g in groups:
            rs = [r for r in rows if r["sequence"] == s and r[group] == g]
            data.append([float(r[metric]) for r in rs if r["status"] == "ok" and r.get(metric) is not None])
            failed.append(sum(r["status"] != "ok" for r in rs))
        pos = [i + 1 for i, d in enumerate(data) if d]
        if pos:
            ax.boxplot([d for d in data if d], positions=pos, widths=0.6)
            for x, d in zip(pos, [d for d in data if d]):  # the runs themselves (few seeds: few points)
                ax.plot([x] * len(d), d, "o", ms=3, alpha=0.6, color="tab:blue")
        for i, n in enumerate(failed):
            if n:
                ax.annotate(f"{n} failed", (i + 1, 0), xycoords=("data", "axes fraction"), xytext=(0, 3),
                            textcoords="offset points", ha="center", fontsize=7, color="tab:red")
        ax.set_xticks(range(1, len(groups) + 1))
        ax.set_xticklabels(groups, rotation=30, ha="right", fontsize=7)
        ax.set_xlim(0.4, len(groups) + 0.6)
        ax.set_title(s, fontsize=9)
        ax.set_ylabel(metric.replace("_", " "))
        ax.grid(axis="y", alpha=0.3)
    for ax in axes.ravel()[len(seqs):]:
        ax.axis("off")
    fig.tight_layout()
    try:
        fig.savefig(path, dpi=110)
    except OSError:
        return None
    finally:
        plt.close(fig)
    return path
