"""The runner behind `vo run`: a sequence through the VO loop into its outputs, written as the run goes.

:func:`run_sequence` slices the sequence, builds the loop (:func:`vo.pipeline.make_vo`: the window backend
or the frame-to-frame loop), feeds it the frames (the next image loads on a thread while one is processed)
and hands every frame, once its pose is final, to the sinks (:mod:`vo.sinks`): trajectory files (TUM,
KITTI), per-frame metrics, the Rerun recording; at the end metrics.json (with the evaluation against
ground truth) and trajectory.png. Ctrl-C, a full disk and the end of input keep every frame done. The
command layer (:mod:`vo.commands.run`) only parses arguments.
"""
from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np


def prepare_output(out, sequence_name: str) -> Path:
    """The output folder (created); VOError when it cannot be created or written."""
    from vo.errors import VOError

    path = Path(out) if out is not None else Path("runs") / sequence_name
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / ".vo-write-test"
        with open(probe, "w") as f:
            f.write("ok")
        probe.unlink()
    except OSError as exc:
        raise VOError(f"--out {path}: cannot write there ({exc.strerror or exc})") from None
    return path


def slice_sequence(seq, start: int = 0, max_frames: int | None = None, stride: int = 1):
    """Frames start, start + stride, ... of ``seq``, at most ``max_frames`` of them (a new Sequence: images,
    timestamps, ground truth and depth alike); VOError when nothing is left.

    Arrays are sliced, not copied (views): a video's timestamps, filled in as its frames are decoded
    (vo.io.video), show through.
    """
    from vo.errors import VOError

    n = len(seq)
    if n == 0:
        raise VOError(f"{seq.root}: the sequence has no images")
    if start >= n:
        raise VOError(f"--start {start}: the sequence has only {n} frames")
    stop = n if max_frames is None else min(n, start + (max_frames - 1) * stride + 1)
    if start == 0 and stop == n and stride == 1:
        return seq
    sl = slice(start, stop, stride)
    return replace(
        seq, image_paths=list(seq.image_paths[sl]), timestamps=np.asarray(seq.timestamps)[sl],
        gt_poses=None if seq.gt_poses is None else np.asarray(seq.gt_poses)[sl],
        depth_paths=None if seq.depth_paths is None else list(seq.depth_paths[sl]),
        meta={**seq.meta, "selection": {"start": start, "stop": stop, "stride": stride}})


def _png_size(path) -> tuple[int, int] | None:
    """(width, height) from a PNG header (24 bytes), or None when the file is not a readable PNG."""
    try:
        with open(path, "rb") as f:
            head = f.read(24)
    except OSError:
        return None
    if len(head) < 24 or head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        return None
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def check_image_sizes(seq) -> None:
    """VOError naming the first PNG frame whose header size differs from the sequence's image size.

    Only headers are read (fast for long sequences); files that are not readable PNGs are left to the
    run, where they become degraded frames. A video's frames (vo.io.video.VideoFrame, not files) come from
    one stream: nothing to read ahead; each decoded frame's size is checked as it is loaded.
    """
    from vo.errors import VOError

    want = tuple(int(v) for v in seq.image_size)
    for p in seq.image_paths:
        if isinstance(p, (str, os.PathLike)) and str(p).lower().endswith(".png"):
            size = _png_size(p)
            if size is not None and size != want:
                raise VOError(f"{p}: image is {size[0]}x{size[1]} but the sequence's images are "
                              f"{want[0]}x{want[1]} (all frames must have one size)")


class _Progress:
    """Progress on stderr: a one-line bar redrawn in place (at most 10 times a second) on a terminal; when
    stderr is not a TTY (logs, CI), a plain line at every ~10% instead of carriage returns."""

    def __init__(self, total: int, enabled: bool, stream=None):
        from vo.console import is_terminal

        self.stream = stream if stream is not None else sys.stderr
        self.total, self.enabled = total, enabled and total > 0
        self.tty = is_terminal(self.stream)
        self.t0 = time.perf_counter()
        self._last = 0.0
        self._next_decile = 1  # non-TTY: next 10% step to report
        self._notes = 0  # lines written by note()

    def update(self, done: int, failed: int, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        fps = done / max(now - self.t0, 1e-9)
        if not self.tty:
            decile = (10 * done) // self.total
            if decile < self._next_decile:
                return
            self._next_decile = decile + 1
            self.stream.write(f"{done}/{self.total} frames ({100 * done // self.total}%) {fps:.1f} fps  "
                              f"failed {failed}\n")
            self.stream.flush()
            return
        if not force and now - self._last < 0.1 and done < self.total:
            return
        self._last = now
        frac = done / self.total
        width = 30
        bar = "=" * int(frac * width)
        bar = (bar + ">").ljust(width)[:width] if done < self.total else bar.ljust(width, "=")
        self.stream.write(f"\r[{bar}] {done}/{self.total} {fps:5.1f} fps  failed {failed}  ")
        self.stream.flush()

    max_notes = 20  # failed frames reported on the console (all of them are in metrics.json)

    def note(self, message: str) -> None:
        """A line above the bar (e.g. a failed frame); after ``max_notes`` of them, one line saying so."""
        if not self.enabled:
            return
        self._notes += 1
        if self._notes > self.max_notes + 1:
            return
        if self._notes == self.max_notes + 1:
            message = "further failed frames are listed in metrics.json (failures)"
        self.stream.write(("\r\033[K" if self.tty else "") + message + "\n")
        self.stream.flush()
        self._last = 0.0  # redraw the bar at the next update

    def close(self) -> None:
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()


@dataclass
class RunSummary:
    """What a run did and wrote; ``metrics`` is the content of metrics.json."""

    sequence: str
    out: Path
    metrics: dict
    paths: dict = field(default_factory=dict)
    interrupted: bool = False

    def table(self) -> str:
        m = self.metrics
        c = m["counts"]
        rows = [
            ("sequence", f"{m['sequence']} ({m['layout']}, {m['frames']} frames)"),
        ]
        inp = m.get("input", {})
        if inp.get("first"):
            every = f", every {inp['stride']}" if inp.get("stride", 1) > 1 else ""
            rows.append(("input", f"{inp['first']} .. {inp['last']} ({inp['count']} frames{every})"))
        rows += [
            ("frames", f"{m['frames']}  tracked {c['tracked']}  failed {c['failed']}  low parallax "
                       f"{c['low_parallax']}  pure rotation {c['pure_rotation']}  keyframes {c['keyframes']}"),
            ("speed", _speed_text(m)),
            ("scale", m["scale_mode"]),
        ]
        ev = m.get("evaluation")
        if ev:
            rows.append(("ATE", f"{ev['ate']['rmse']:.4g} m rmse (align {ev['alignment']['mode']}, scale "
                                f"{ev['alignment']['scale']:.4g})"))
            rpe = ev.get("rpe", {})
            tr, ro = rpe.get("trans", {}), rpe.get("rot", {})
            if tr and ro:
                rows.append(("RPE", f"{tr.get('rmse', float('nan')):.4g} m, {ro.get('rmse', float('nan')):.4g} deg "
                                    f"rmse per frame"))
            k = ev.get("kitti_devkit")
            if k is not None:  # only the devkit's 100..800 m segments: no per-100-m rate from a few metres
                if k.get("t_err_pct") is not None:
                    rows.append(("KITTI", f"t_err {k['t_err_pct']:.3g} %  r_err {k['r_err_deg_per_100m']:.3g} "
                                          f"deg/100m ({k['n_segments']} devkit segments of 100..800 m)"))
                else:
                    rows.append(("KITTI", f"n/a ({k.get('na') or 'no 100 m segment'})"))
        else:
            rows.append(("ATE", m.get("evaluation_note", "no ground truth")))
        if self.interrupted:
            rows.append(("status", f"interrupted after {m['frames']} frames"))
        for name, p in self.paths.items():
            rows.append((name, str(p)))
        w = max(len(r[0]) for r in rows)
        return "\n".join(f"{k.ljust(w)}  {v}" for k, v in rows)


def process_age_s() -> float:
    """Seconds since this process started (Linux /proc; 0.0 where that cannot be read): the interpreter's
    start and imports before a command's main() belong to its wall time."""
    try:
        with open("/proc/self/stat") as f:
            start_ticks = float(f.read().rsplit(")", 1)[1].split()[19])
        with open("/proc/uptime") as f:
            uptime = float(f.read().split()[0])
        return max(0.0, uptime - start_ticks / os.sysconf("SC_CLK_TCK"))
    except (OSError, ValueError, IndexError):
        return 0.0


def _speed_text(m: dict) -> str:
    """"processing X fps; wall Y s (start-up Z s)": the VO loop's rate, and the whole command's time."""
    text = f"processing {m['fps']:.1f} fps ({m['frames']} frames in {m['elapsed_s']:.2f} s)"
    if m.get("wall_s") is not None:
        text += f"; wall {m['wall_s']:.2f} s"
        if m.get("startup_s") is not None:
            text += f" (start-up {m['startup_s']:.2f} s)"
    return text


def _loader(seq, want_depth: bool):
    from vo.errors import InputEnded

    def load(i):
        try:
            img = seq.load_image(i)
        except InputEnded:  # no frames after this one (a truncated video): the run stops here
            raise
        except Exception as exc:  # DatasetError, or anything cv2 throws at a broken file
            return None, None, str(exc)
        depth = None
        if want_depth:
            try:
                depth = seq.load_depth(i)
            except Exception:
                depth = None
        return img, depth, None
    return load


def run_sequence(seq, cfg, out: Path, *, start: int = 0, max_frames: int | None = None, rerun: bool = True,
                 progress: bool = False, frontend=None, write_plot: bool = True, stride: int = 1,
                 estimator=None, t_command: float | None = None) -> RunSummary:
    """Run the VO loop over ``seq`` writing all outputs to ``out``; Ctrl-C ends the run cleanly.

    ``frontend`` and ``estimator`` (see :func:`vo.pipeline.make_vo`) may replace the configured ones
    (tests inject faulty front ends; benchmarks other two-view estimators, without monkeypatching). An input that ends
    early (a truncated video) stops the run there: the outputs hold the frames done, then VOError.

    ``t_command`` (``time.perf_counter()`` when the command began; default: this call) starts the wall clock:
    metrics.json gets ``wall_s`` (up to the plot written and the recording closed), ``startup_s`` (opening
    the input and the recording, and ``warmup_s`` of numba warm-up, whose second part (what the frames up to
    the first pose do not use) runs once the first pose is written) and ``elapsed_s`` / ``fps`` (the frame
    loop alone, without that part).
    """
    t0_wall = time.perf_counter() if t_command is None else float(t_command)
    from concurrent.futures import ThreadPoolExecutor

    from vo.errors import InputEnded, VOError
    from vo.pipeline import make_vo
    from vo.sinks import FinalFrame, MetricsSink, RecordingSink, TrajectorySink

    seq = slice_sequence(seq, start, max_frames, stride)
    n = len(seq)
    gt = None if seq.gt_poses is None else np.asarray(seq.gt_poses, dtype=np.float64)
    has_gt = gt is not None and bool(np.isfinite(gt.reshape(n, -1)).all(axis=1).any())
    if cfg.scale == "gt" and not has_gt:
        raise VOError(f"--scale gt: sequence {seq.root} has no ground-truth poses")
    if cfg.scale == "depth" and not (seq.depth_paths and any(p is not None for p in seq.depth_paths)):
        raise VOError(f"--scale depth: sequence {seq.root} has no depth images")
    # the first image must be readable and the others of its size: otherwise the input is bad
    first_img = seq.load_image(0)
    check_image_sizes(seq)
    out = Path(out)
    paths = {"trajectory_tum": out / "trajectory_tum.txt", "trajectory_kitti": out / "trajectory_kitti.txt",
             "metrics": out / "metrics.json"}
    if write_plot:
        paths["plot"] = out / "trajectory.png"
    T0 = None
    if has_gt and np.all(np.isfinite(gt[0])):
        T0 = gt[0]
    vo = make_vo(seq.K, seq.image_size, seq.dist, cfg, T_world_first=T0, frontend=frontend, estimator=estimator)
    traj = TrajectorySink(paths["trajectory_tum"], paths["trajectory_kitti"])
    rec = None
    if rerun:
        from vo.viz import RecordingLogger

        paths["recording"] = out / "recording.rrd"
        metric = cfg.scale in ("gt", "depth")
        try:
            rec = RecordingSink(RecordingLogger(paths["recording"], K=seq.K, image_size=seq.image_size,
                                                sequence_name=seq.name, gt_poses=gt if has_gt else None,
                                                alignment="se3" if metric else "sim3"), cfg, metric=metric)
        except OSError as exc:
            traj.close()
            raise VOError(str(exc)) from None
    timestamps = np.asarray(seq.timestamps, dtype=np.float64)
    load = _loader(seq, cfg.scale == "depth")
    interrupted = False
    write_error = None  # OSError that stopped the run (outputs not writable any more)
    input_end = None  # InputEnded that stopped the run (a truncated video)
    import cv2

    cv_threads_before = cv2.getNumThreads()
    if cfg.cv_threads is not None:
        cv2.setNumThreads(int(cfg.cv_threads))
    # numba kernels compile (or load from cache) outside the timed loop; what the frames up to the first pose
    # do not use (the rotation fit, the five-point fallback, the ground plane, the window solve) only once it is
    # written
    warmup_s, warm_rest = _warm_up(cfg, progress)
    bar = _Progress(n, progress)
    stats = MetricsSink(bar)
    sinks = [traj, stats] + ([rec] if rec is not None else [])
    t_start = time.perf_counter()
    startup_s = t_start - t0_wall
    held = {}  # frame index -> (image, i, flow origins) of provisional frames (see VisualOdometry.take_released)
    tap = _MatchTap(vo) if rec is not None else None

    def emit(r, img, i, flow_from=None):
        """One final frame into every sink."""
        if rec is not None:
            _check_free_space(out)  # the recording's writer would block on a full disk, not fail
        src = seq.image_paths[i]
        f = FinalFrame(r, img, start + stride * i, timestamps[i], gt[i] if has_gt else None, flow_from,
                       src if isinstance(src, Path) else None)
        for sink in sinks:
            sink.frame(f)

    pool = ThreadPoolExecutor(max_workers=1)
    try:
        nxt = None
        for i in range(n):
            if i == 0:
                img, depth, err = first_img, (load(0)[1] if cfg.scale == "depth" else None), None
            else:
                img, depth, err = nxt.result()
            nxt = pool.submit(load, i + 1) if i + 1 < n else None
            g = gt[i] if has_gt else None
            r = vo.process(start + stride * i, timestamps[i], img, gt_pose=g, depth=depth, error=err)
            ref = tap.origins(r) if tap is not None else None
            if rec is not None and hasattr(vo, "window_keyframes"):
                rec.window(start + stride * i, timestamps[i], vo.window_keyframes())
                rec.live(start + stride * i, timestamps[i], r.T_world_cam)
            held_now = r.provisional
            if held_now:
                held[r.index] = (img, i, ref)
            for rr in vo.take_released():  # held frames whose poses are final now, oldest first
                emit(rr, *held.pop(rr.index))
            if not held_now:
                emit(r, img, i, ref)
            if warm_rest is not None and traj.poses:  # the rest of the warm-up once the first pose is
                # written (none of the frames before needed it), outside the loop's time
                dt = warm_rest()
                warm_rest = None
                warmup_s += dt
                startup_s += dt
                t_start += dt
            bar.update(i + 1, stats.failed)
    except KeyboardInterrupt:
        interrupted = True
    except InputEnded as exc:
        input_end = exc
    except OSError as exc:  # an output could not be written (disk full, device gone): stop, keep the rest
        write_error = exc
    finally:
        try:  # frames still held (the first pair never came, or an interrupt) keep their poses
            if write_error is None:
                for rr in vo.take_released(final=True):
                    emit(rr, *held.pop(rr.index))
        except OSError as exc:
            write_error = exc
        except Exception as exc:  # never lose what was written because of this
            print(f"warning: could not write held frames: {exc}", file=sys.stderr)
        if warm_rest is not None:  # no pose was written: nothing needs the rest compiled now
            warm_rest.cancel()
        pool.shutdown(wait=True, cancel_futures=True)
        elapsed = time.perf_counter() - t_start
        cv2.setNumThreads(cv_threads_before)
        bar.close()
        try:
            traj.close()
        except OSError as exc:
            write_error = write_error or exc
    poses = traj.poses
    done = len(poses)
    metrics = _metrics(seq, cfg, start, max_frames, stats.per, stats.failures, done, elapsed, interrupted)
    metrics["startup_s"] = startup_s
    metrics["warmup_s"] = warmup_s
    if hasattr(vo, "backend_stats"):
        metrics["backend"] = vo.backend_stats()
    ev = None
    if done >= 3 and has_gt:
        ev = _evaluate(seq, gt[:done], np.array(poses), timestamps[:done], metrics)
    elif has_gt:
        metrics["evaluation_note"] = f"only {done} frames: too few to evaluate"
    else:
        metrics["evaluation_note"] = "no ground truth in this sequence"
    if write_error is not None:
        metrics["write_error"] = _why(write_error)
    if input_end is not None:
        metrics["input_ended"] = str(input_end)
    if rec is not None:
        try:
            try:
                if ev is not None and write_error is None:
                    ok = np.flatnonzero(np.isfinite(gt[:done].reshape(done, -1)).all(axis=1))
                    rec.series("ate_m", start + stride * ok, ev.metrics["ate_errors"], timestamps[:done][ok])
            finally:
                rec.close()
        except OSError as exc:
            write_error = write_error or exc
    try:
        if write_plot and done >= 1 and write_error is None:
            _plot(seq, cfg, ev, np.array(poses), timestamps[:done], paths["plot"])
        metrics["wall_s"] = time.perf_counter() - t0_wall  # all but writing metrics.json and the table
        with open(paths["metrics"], "w") as f:
            json.dump(metrics, f, indent=1)
    except OSError as exc:
        write_error = write_error or exc
    if write_error is not None:
        raise VOError(f"{out}: writing the outputs failed after {done} frames ({_why(write_error)}); "
                      "what was written before is kept")
    if input_end is not None and input_end.truncated:
        raise VOError(f"{input_end}; the outputs in {out} hold the {done} frames before it")
    return RunSummary(seq.name, out, metrics, paths, interrupted)


MIN_FREE_MIB = 16  # a run with a recording stops cleanly when its output disk has less free space


def _check_free_space(out: Path) -> None:
    """OSError(ENOSPC) when ``out``'s file system has less than MIN_FREE_MIB free."""
    import errno
    import shutil

    try:
        free = shutil.disk_usage(out).free
    except OSError:
        return  # cannot tell: the writes themselves will report
    if free < MIN_FREE_MIB * 2 ** 20:
        raise OSError(errno.ENOSPC, f"{os.strerror(errno.ENOSPC)}: less than {MIN_FREE_MIB} MiB free", str(out))


def _why(exc: OSError) -> str:
    """The reason of an OSError in a few words."""
    return str(exc.strerror or exc) if not exc.filename else f"{exc.strerror or exc}: {exc.filename}"


#: seconds `vo run` spends compiling on an empty cache on 2 cores (CPU seconds; the wall clock is that or more), by
#: backend: before its first pose (ransac's kernels for a moving camera, the pose on the map, the track alignment:
#: vo.pipeline.warm_up(cfg, "first"), 30.6 s with the window backend, 26.1 s without) and after it, before the next
#: frame (the pure-rotation fit and the five-point fallback, the ground plane and, with the window backend, the
#: window solve: warm_up(cfg, "rest"), 14.6 s / 8.2 s); measured in one process on an empty cache, helper off
#: (RANSAC_PARALLEL_COMPILE=0); only quoted in the notice
VO_COLD_COMPILE_S = {"window": 30, "none": 26}
VO_COLD_AFTER_FIRST_S = {"window": 15, "none": 8}


def _warm_up(cfg, progress: bool):
    """(seconds, rest): :func:`vo.pipeline.warm_up` of what the frames up to the first pose use (stage
    "first"), and ``rest``, a callable that compiles (or loads) the rest (stage "rest": the pure-rotation
    fit, the five-point fallback, the ground plane, the window solve) and returns its seconds
    (``rest.cancel()`` instead: not needed); the loop calls it once its first pose is written (the frames up
    to it need none of them; a kernel that a frame before needs compiles where it runs). One line on stderr
    when a numba kernel of ransac or vo has to compile (an empty cache: numba reports compilations, which
    happen on cache misses only; nothing on a warm start). Printed with --quiet too: it is neither the
    progress bar nor the summary."""
    from ransac._numba_cache import announce_compiles
    from vo.pipeline import resolve_backend as rb
    from vo.pipeline import warm_up

    backend = "window" if rb(cfg) == "window" else "none"

    def notice():
        print(f"compiling numba kernels (first run after an install or a source change, "
              f"~{VO_COLD_COMPILE_S[backend]} s before the first pose and ~{VO_COLD_AFTER_FIRST_S[backend]} s after "
              "it; cached afterwards) ...", file=sys.stderr, flush=True)

    listener = announce_compiles(notice, ("ransac", "vo"))

    registered = [listener is not None]

    def _unregister():
        if registered[0]:
            registered[0] = False
            from numba.core import event

            event.unregister("numba:compile", listener)

    try:
        seconds = warm_up(cfg, "first")
    except BaseException:
        _unregister()
        raise

    def rest() -> float:
        t0 = time.perf_counter()
        try:
            warm_up(cfg, "rest")
        finally:
            _unregister()
        return time.perf_counter() - t0

    rest.cancel = _unregister
    return seconds, rest


def resolve_backend(cfg) -> str:
    from vo.pipeline import resolve_backend as rb

    return rb(cfg)


def _metrics(seq, cfg, start, max_frames, per, failures, done, elapsed, interrupted) -> dict:
    st = per["status"]
    counts = {
        "tracked": sum(s in ("first", "ok", "pure_rotation", "low_parallax") for s in st),
        "ok": st.count("ok"), "failed": st.count("failed"), "low_parallax": st.count("low_parallax"),
        "pure_rotation": st.count("pure_rotation"), "keyframes": int(sum(per["keyframe"])),
    }
    return {
        "sequence": seq.name, "root": str(seq.root), "layout": seq.layout, "frames": done,
        "image_size": list(seq.image_size), "interrupted": interrupted,
        "scale_mode": cfg.scale,
        "config": {"frontend": cfg.frontend, "solver": cfg.solver, "scale": cfg.scale, "estimator": cfg.estimator,
                   "threshold_px": cfg.threshold, "confidence": cfg.confidence,
                   "max_iterations": cfg.max_iterations, "refine": cfg.refine, "min_parallax_px": cfg.min_parallax_px,
                   "seed": cfg.seed, "start": start, "max_frames": max_frames,
                   "stride": seq.meta.get("selection", {}).get("stride", 1),
                   "frontend_options": dict(cfg.frontend_options), "backend": resolve_backend(cfg)},
        "input": _input_info(seq, done),
        "fps": done / elapsed if elapsed > 0 else 0.0, "elapsed_s": elapsed,
        "counts": counts, "failures": failures, "per_frame": per,
    }


class _MatchTap:
    """The keyframe pixels of each frame's matches, for the recording's flow arrows: wraps the front end's
    ``track`` and hands out ``Matches.ref`` when the result's keypoints are that call's ``Matches.cur``."""

    def __init__(self, vo):
        self.last = None
        fe = getattr(vo, "frontend", None)
        if fe is not None and callable(getattr(fe, "track", None)):
            track = fe.track

            def tapped(image):
                self.last = track(image)
                return self.last
            fe.track = tapped

    def origins(self, r):
        m, self.last = self.last, None
        if m is None or r.keypoints is None or r.keypoints is not getattr(m, "cur", None):
            return None
        return np.asarray(m.ref).copy()


def _input_info(seq, done: int) -> dict:
    """The first and last file (video frame) the run used and how many, the order and the reader's warnings."""
    def name(p):
        return getattr(p, "name", str(p))

    info = {"first": name(seq.image_paths[0]) if done else None,
            "last": name(seq.image_paths[done - 1]) if done else None, "count": done,
            "stride": seq.meta.get("selection", {}).get("stride", 1)}
    for key in ("order", "video", "timestamps", "intrinsics_source"):
        if key in seq.meta:
            info[key] = seq.meta[key]
    if seq.meta.get("warnings"):
        info["warnings"] = list(seq.meta["warnings"])
    return info


def _evaluate(seq, gt, poses, timestamps, metrics):
    from vo.errors import VOError
    from vo.eval.metrics import evaluate_detailed
    from vo.trajectory import Trajectory

    ok = np.isfinite(gt.reshape(len(gt), -1)).all(axis=1)
    if ok.sum() < 3:
        metrics["evaluation_note"] = "fewer than 3 frames with ground truth"
        return None
    try:
        ev = evaluate_detailed(Trajectory(timestamps[ok], gt[ok]), Trajectory(timestamps[ok], poses[ok]),
                               align="sim3", match="index")
    except VOError as exc:  # e.g. a static estimate: Sim(3) undefined
        metrics["evaluation_note"] = f"evaluation failed: {exc}"
        return None
    metrics["alignment"] = "sim3"
    metrics["evaluation"] = ev.metrics
    return ev


def _plot(seq, cfg, ev, poses, timestamps, path):
    from vo.eval.plot import METRIC, RELATIVE, estimate_label, plot_trajectories
    from vo.trajectory import Trajectory

    title = f"{seq.name}: {cfg.frontend}, scale {cfg.scale}"
    try:
        if ev is not None:
            al = ev.metrics["alignment"]
            plot_trajectories(ev.gt, ev.est_aligned, path,
                              title=title + f", ATE RMSE {ev.metrics['ate']['rmse']:.3g} m",
                              errors=ev.metrics["ate_errors"], est_label=estimate_label(al["mode"], al["scale"]))
        else:
            # no ground truth aligns it: metric only where the scale mode measures metres
            unit = METRIC if cfg.scale in ("gt", "depth") else RELATIVE
            plot_trajectories(None, Trajectory(timestamps, poses), path, title=title + " (no ground truth)",
                              est_label="estimate", unit=unit)
    except Exception as exc:  # a plot must never lose the run's other outputs
        print(f"warning: could not write {path}: {exc}", file=sys.stderr)
