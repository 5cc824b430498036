"""`python -m vo batch`: many sequences x settings x seeds, in parallel, with a summary report."""
from __future__ import annotations

HELP = "run `vo run` over sequences x settings x seeds in parallel (local processes or a Ray cluster), with a report"

DESCRIPTION = """\
Run the cross product of sequences x settings x seeds, each run exactly as `python -m vo run` (its own
process, same outputs, in DIR/<sequence>/<setting-id>_seed<S>/), and summarise them.

  python -m vo batch --sequences SEQ [SEQ ...] [--set KEY=V1,V2,... ...] [--seeds 0-3] --out DIR
  python -m vo batch PLAN.toml --out DIR

Each --set KEY is a `vo run` option without its dashes: frontend=klt,orb  threshold=0.5,1,2
scale=gt,triangulation  solver=5pt,8pt  max-frames=200  align-tracks=on,off (flags take on/off).
A plan file holds the same (paths relative to it, glob patterns expanded):

  sequences = ["kitti/sequences/0[0-9]", "kitti/sequences/10"]
  seeds = "0-2"
  [set]
  frontend = ["klt", "orb"]
  scale = ["triangulation", "gt"]

Executors: --workers N local processes (default: the number of cores; no Ray needed), or --ray
local|auto|ADDRESS: one Ray task per run (pip install 'ransac-vo[cluster]'; every worker node needs the
project installed and the sequences at the same paths; outputs come back to DIR).
A run that fails (a sequence that cannot be read, a worker that dies, --timeout) is reported failed with
its error and the others go on; the exit code is 1 when any run failed. --resume skips runs whose outputs
are complete (same arguments, finished ok). Ctrl-C stops cleanly keeping every finished run (exit 130).

Outputs in DIR: summary.csv / summary.json / summary.md (one row per run: sequence, seed, one column per
--set key, status, ate_sim3_m, ate_se3_m, rpe_trans_m, rpe_rot_deg, kitti_t_err_pct,
kitti_r_err_deg_per_100m, failed_frames, frames, fps, wall_s, error), summary_by_setting.csv (mean /
median / worst over sequences and seeds), summary.png (ATE box plots per setting per sequence),
plan.json and batch.json. Compare batches with `python -m vo compare DIR_A DIR_B`.
"""


def add_arguments(parser):
    parser.add_argument("plan", nargs="?", default=None, metavar="PLAN.toml",
                        help="a plan file (sequences, seeds, [set]); --sequences / --set / --seeds override it")
    parser.add_argument("--sequences", nargs="+", default=None, metavar="SEQ",
                        help="sequence folders or video files (as for `vo run`)")
    parser.add_argument("--set", action="append", default=None, metavar="KEY=V1,V2,...", dest="settings",
                        help="a `vo run` option without dashes and the values to sweep (repeatable)")
    parser.add_argument("--seeds", default=None, metavar="SEEDS", help="seeds: 0-3, 0,2,5 or 0-3,7 (default: 0)")
    parser.add_argument("--out", default=None, metavar="DIR", help="output folder (required here or in the plan)")
    ex = parser.add_mutually_exclusive_group()
    ex.add_argument("--workers", type=int, default=None, metavar="N",
                    help="local processes at a time (default: the number of cores)")
    ex.add_argument("--ray", default=None, metavar="local|auto|ADDRESS",
                    help="run on Ray: local (start a Ray instance on this machine), auto (the cluster this "
                         "machine belongs to, `ray start`), or a cluster address (HOST:6379, ray://HOST:10001)")
    parser.add_argument("--ray-cpus", type=int, default=None, metavar="N",
                        help="with --ray local: CPUs of the local Ray instance (default: the cores)")
    parser.add_argument("--cpus-per-run", type=float, default=1.0, metavar="C",
                        help="with --ray: CPUs each run's task declares (default: 1)")
    parser.add_argument("--node-ip-address", default=None, metavar="IP",
                        help="with --ray: this machine's address for Ray (default for --ray local: 127.0.0.1)")
    parser.add_argument("--resume", action="store_true",
                        help="continue a batch in DIR: skip runs whose outputs are complete")
    parser.add_argument("--timeout", type=float, default=None, metavar="S",
                        help="stop a run after S seconds and report it failed (default: no limit)")
    parser.add_argument("--rerun", action="store_true", help="keep each run's recording.rrd (off by default)")
    parser.add_argument("--dry-run", action="store_true", help="print the runs' commands and exit")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar")


def main(args) -> int:
    from vo.batch import Plan, check_settings, load_plan_file, parse_seeds, parse_set, run_batch
    from vo.errors import VOError

    base = load_plan_file(args.plan) if args.plan else {"sequences": [], "set": {}}
    sequences = args.sequences if args.sequences is not None else base["sequences"]
    if not sequences:
        raise VOError("no sequences: give --sequences SEQ ... or a plan file with sequences = [...]")
    settings = dict(base["set"])
    settings.update(parse_set(args.settings))
    settings = check_settings(settings)
    seeds = parse_seeds(args.seeds if args.seeds is not None else base.get("seeds", 0))
    out = args.out or base.get("out")
    if not out:
        raise VOError("--out DIR is required (or out = \"DIR\" in the plan)")
    workers = args.workers if args.workers is not None else (None if args.ray else base.get("workers"))
    ray = args.ray if args.ray is not None else (None if args.workers is not None else base.get("ray"))
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise VOError(f"--workers must be at least 1, got {workers}")
    timeout = args.timeout if args.timeout is not None else base.get("timeout")
    if timeout is not None and not (isinstance(timeout, (int, float)) and timeout > 0):
        raise VOError(f"--timeout must be a positive number of seconds, got {timeout}")
    if not args.cpus_per_run > 0:
        raise VOError(f"--cpus-per-run must be positive, got {args.cpus_per_run}")
    plan = Plan(list(sequences), settings, seeds, rerun=bool(args.rerun or base.get("rerun", False)))
    if args.dry_run:
        import shlex
        import sys

        for r in plan.runs(out):
            print(shlex.join([sys.executable, "-m", "vo", *r.args]))
        return 0
    return run_batch(plan, out, workers=args.ray_cpus if ray else workers, ray=ray, resume=args.resume,
                     timeout=timeout, progress=not args.quiet, cpus_per_run=args.cpus_per_run,
                     node_ip=args.node_ip_address)
