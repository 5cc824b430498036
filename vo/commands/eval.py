"""`python -m vo eval GT EST`: trajectory errors (ATE, RPE, KITTI segments, scale drift) with a plot."""
from __future__ import annotations

HELP = "compare an estimated trajectory with ground truth (ATE, RPE, KITTI metric, scale drift)"

DESCRIPTION = """\
Compare an estimated trajectory EST with ground truth GT.

Formats: TUM (timestamp tx ty tz qx qy qz qw), KITTI (12 numbers per line, no timestamps)
and EuRoC csv (ground truth; ns stamps, quaternion w first); --format auto tells them apart
from the first data line. Timestamped files are associated by nearest timestamp (--max-dt);
KITTI files are paired by index (equal lengths needed) unless a times.txt is found for a
KITTI ground truth (next to it, or sequences/NN/times.txt for poses/NN.txt).
A EuRoC ground truth (body poses) is moved to the camera with T_BS from
mav0/cam0/sensor.yaml when that file is found (--no-extrinsics to skip).

Alignment (--align): sim3 (Umeyama with scale, the default; right for monocular VO),
se3, scale (scale only), origin (first pose onto first pose), none.
Prints a table and writes metrics.json and trajectory.png to --out (default: EST's folder).
A metrics.json there that `vo eval` did not write (e.g. the one of `vo run`) is never
overwritten: the outputs are then named metrics_eval.json and trajectory_eval.png.
"""

FORMATS = ("auto", "tum", "kitti", "euroc")


def add_arguments(parser):
    parser.add_argument("gt", metavar="GT", help="ground-truth trajectory file")
    parser.add_argument("est", metavar="EST", help="estimated trajectory file")
    parser.add_argument("--align", default="sim3", choices=("sim3", "se3", "scale", "origin", "none"),
                        help="alignment of EST onto GT (default: sim3)")
    parser.add_argument("--format", default="auto", choices=FORMATS, dest="fmt",
                        help="format of both files (default: auto)")
    parser.add_argument("--gt-format", default=None, choices=FORMATS,
                        help="format of GT when it differs from --format")
    parser.add_argument("--delta", type=float, default=1.0, help="RPE delta (default: 1)")
    parser.add_argument("--delta-unit", default="frames", choices=("frames", "m"),
                        help="unit of --delta (default: frames)")
    parser.add_argument("--all-pairs", action="store_true",
                        help="RPE over all pairs delta apart (default: consecutive pairs, as evo)")
    parser.add_argument("--pairs-from", default="est", choices=("est", "gt"),
                        help="trajectory whose frames/path choose the RPE pairs (default: est, as evo)")
    parser.add_argument("--max-dt", type=float, default=0.02,
                        help="largest timestamp difference for association, seconds (default: 0.02)")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="folder for metrics.json and trajectory.png (default: EST's folder)")
    parser.add_argument("--no-plot", action="store_true", help="do not write trajectory.png")
    parser.add_argument("--no-extrinsics", action="store_true",
                        help="use a EuRoC ground truth as body poses (do not apply cam0's T_BS)")


def _euroc_T_BS(gt_path):
    """(T_BS 4x4, path) from mav0/cam0/sensor.yaml for mav0/<gt folder>/data.csv, or (None, None)."""
    import re
    from pathlib import Path

    import numpy as np

    from vo.errors import DatasetError

    yaml = Path(gt_path).resolve().parent.parent / "cam0" / "sensor.yaml"
    if not yaml.is_file():
        return None, None
    text = yaml.read_text(errors="replace")
    m = re.search(r"T_BS:.*?data:\s*\[([^\]]*)\]", text, re.S)
    try:
        T = np.array([float(x) for x in m.group(1).replace("\n", " ").split(",") if x.strip()]).reshape(4, 4)
    except (AttributeError, ValueError):
        raise DatasetError(f"{yaml}: no readable T_BS (4x4 'data: [...]') in the camera's sensor.yaml") from None
    return T, yaml


WRITTEN_BY = "vo eval"


def _output_paths(out_dir):
    """(metrics json, plot png) in ``out_dir``; never overwrites a metrics.json that vo eval did not write."""
    import json

    json_path = out_dir / "metrics.json"
    if json_path.exists():
        try:
            ours = json.loads(json_path.read_text()).get("written_by") == WRITTEN_BY
        except (OSError, ValueError, AttributeError):
            ours = False
        if not ours:
            return out_dir / "metrics_eval.json", out_dir / "trajectory_eval.png"
    return json_path, out_dir / "trajectory.png"


def _kitti_times_for(gt_path, n):
    """times.txt belonging to a KITTI pose file (next to it, or sequences/NN/times.txt), if it fits."""
    import numpy as np
    from pathlib import Path

    p = Path(gt_path).resolve()
    candidates = [p.parent / "times.txt"]
    if p.parent.name == "poses":
        candidates.append(p.parent.parent / "sequences" / p.stem / "times.txt")
    for c in candidates:
        if c.is_file():
            try:
                t = np.loadtxt(c, ndmin=1, dtype=np.float64)
            except ValueError:
                continue
            if t.ndim == 1 and t.shape[0] == n and np.all(np.isfinite(t)):
                return t, c
    return None, None


def _fmt(x, width=10):
    if x is None:
        return "-".rjust(width)
    return f"{x:{width}.4g}"


def format_table(m: dict, gt_desc: str, est_desc: str) -> str:
    """Human-readable summary of an :func:`vo.eval.metrics.evaluate` dict."""
    lines = [f"GT  {gt_desc}", f"EST {est_desc}",
             f"matched {m['n_matched']} poses ({m['association']}); alignment {m['alignment']['mode']}, "
             f"scale {m['scale']:.6g}; GT path {m['gt_path_length']:.4g} m, "
             f"aligned EST path {m['est_path_length']:.4g} m"]
    if m["alignment"].get("note"):
        lines.append(f"  note: {m['alignment']['note']}")
    lines.append("")
    keys = ("rmse", "mean", "median", "max", "std", "min")
    lines.append(f"{'metric':<30}" + "".join(k.rjust(10) for k in keys))
    rp = m["rpe"]
    unit = "frames" if rp["delta_unit"] == "frames" else "m"
    rows = [("ATE translation [m]", m["ate"]), ("ATE rotation [deg]", m["ate_rot_deg"]),
            (f"RPE translation [m] (d={rp['delta']:g} {unit})", rp["trans"]),
            (f"RPE rotation [deg] (d={rp['delta']:g} {unit})", rp["rot"])]
    for name, st in rows:
        lines.append(f"{name:<30}" + "".join(_fmt(st[k]) for k in keys))
    lines.append(f"{'':<30}RPE over {rp['n_pairs']} pairs ({'all' if rp['all_pairs'] else 'consecutive'}, "
                 f"chosen on the {'estimate' if rp['pairs_from'] == 'est' else 'ground truth'})"
                 + ("" if rp["n_pairs"] else ": delta is longer than the trajectory"))
    lines.append("")
    kd = m.get("kitti_devkit")
    if kd is not None:
        if kd["t_err_pct"] is None:
            lines.append(f"KITTI (devkit 100..800 m): n/a ({kd.get('na')})")
        else:
            lines.append(f"KITTI (devkit 100..800 m): t_err {kd['t_err_pct']:.4g} %, r_err "
                         f"{kd['r_err_deg_per_100m']:.4g} deg/100 m over {kd['n_segments']} segments")
    k = m["kitti"]
    if k.get("lengths") == "scaled_to_path" or kd is None:
        label = "KITTI short segments (scaled to the path)" if k.get("lengths") == "scaled_to_path" else "KITTI segments"
        if k["t_err_pct"] is None:
            lines.append(f"{label}: no figure")
        else:
            lines.append(f"{label}: t_err {k['t_err_pct']:.4g} %, r_err {k['r_err_deg_per_100m']:.4g} deg/100 m "
                         f"over {k['n_segments']} segments")
        lines.append(f"  note: {k['note']}")
    sd = m["scale_drift"]
    if sd["ratio_last_to_first"] is not None:
        lines.append(f"scale drift: est/GT distance first quarter {sd['first_quarter']:.4g}, last quarter "
                     f"{sd['last_quarter']:.4g}, last/first {sd['ratio_last_to_first']:.4g}")
        if sd.get("sim3_ratio_last_to_first") is not None:
            lines.append(f"             Sim(3) scale per quarter: first {sd['sim3_first_quarter']:.4g}, last "
                         f"{sd['sim3_last_quarter']:.4g}, last/first {sd['sim3_ratio_last_to_first']:.4g}")
    else:
        lines.append(f"scale drift: {sd['note']}")
    return "\n".join(lines)


def main(args) -> int:
    import json
    import math
    from pathlib import Path

    from vo.errors import DatasetError, VOError
    from vo.eval.metrics import evaluate_detailed
    from vo.trajectory import Trajectory, detect_format, read_trajectory

    gt_path, est_path = Path(args.gt), Path(args.est)
    for p, what in ((gt_path, "ground-truth"), (est_path, "estimated")):
        if not p.exists():
            raise DatasetError(f"{p}: {what} trajectory file does not exist")
        if not p.is_file():
            raise DatasetError(f"{p}: {what} trajectory must be a file")
    if not (math.isfinite(args.max_dt) and args.max_dt >= 0):
        raise VOError(f"--max-dt must be a non-negative number of seconds, got {args.max_dt}")
    if not (math.isfinite(args.delta) and args.delta > 0):
        raise VOError(f"--delta must be positive, got {args.delta}")
    if args.delta_unit == "frames" and not float(args.delta).is_integer():
        raise VOError(f"--delta must be a whole number of frames, got {args.delta}")

    gt_fmt = args.gt_format or args.fmt
    est_fmt = args.fmt
    gt_fmt = detect_format(gt_path) if gt_fmt == "auto" else gt_fmt
    est_fmt = detect_format(est_path) if est_fmt == "auto" else est_fmt
    gt = read_trajectory(gt_path, gt_fmt)
    est = read_trajectory(est_path, est_fmt)
    gt_note = ""
    if gt_fmt == "euroc" and not args.no_extrinsics:
        T_BS, yaml = _euroc_T_BS(gt_path)
        if T_BS is not None:
            gt = Trajectory(gt.timestamps, gt.poses @ T_BS)  # T_world_cam = T_world_body @ T_body_cam
            gt_note = f", moved to the camera with T_BS from {yaml}"

    match = "timestamp"  # both files carry timestamps: they must associate
    if "kitti" in (gt_fmt, est_fmt):
        match = "index"
        if gt_fmt == "kitti" and est_fmt != "kitti" and len(gt) != len(est):
            times, times_path = _kitti_times_for(gt_path, len(gt))
            if times is not None:
                gt = Trajectory(times, gt.poses)
                gt_note = f", timestamps from {times_path}"
                match = "timestamp"
        if match == "index" and len(gt) != len(est):
            raise VOError(f"{est_path}: {len(est)} poses but ground truth {gt_path} has {len(gt)}; KITTI files "
                          f"have no timestamps, so both must have one pose per frame")

    delta = int(args.delta) if args.delta_unit == "frames" else float(args.delta)
    res = evaluate_detailed(gt, est, args.align, delta=delta, delta_unit=args.delta_unit, max_dt=args.max_dt,
                            match=match, rpe_all_pairs=args.all_pairs, rpe_pairs_from=args.pairs_from)
    m = res.metrics
    m["gt_file"] = str(gt_path)
    m["est_file"] = str(est_path)
    m["gt_format"] = gt_fmt
    m["est_format"] = est_fmt
    m["gt_note"] = gt_note.lstrip(", ")

    out_dir = Path(args.out) if args.out else est_path.resolve().parent
    m["written_by"] = WRITTEN_BY
    json_path, png_path = _output_paths(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(m, indent=2) + "\n")
    except OSError as exc:
        raise VOError(f"{out_dir}: cannot write metrics.json ({exc})") from None

    print(format_table(m, f"{gt_path} ({gt_fmt}, {len(gt)} poses{gt_note})", f"{est_path} ({est_fmt}, {len(est)} poses)"))
    written = [str(json_path)]
    if not args.no_plot:
        from vo.eval.plot import estimate_label, plot_trajectories

        title = (f"{est_path.name} vs {gt_path.name}: ATE RMSE {m['ate']['rmse']:.3g} m "
                 f"({args.align}, scale {m['scale']:.3g})")
        png = plot_trajectories(res.gt, res.est_aligned, png_path, title=title, errors=m["ate_errors"],
                                est_label=estimate_label(args.align, m["scale"]))
        written.append(str(png))
    print("wrote " + ", ".join(written))
    return 0
