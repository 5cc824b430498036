"""`python -m vo compare DIR ...`: batches or runs side by side (tables and box plots, as evo_res)."""
from __future__ import annotations

HELP = "put existing batches or runs side by side: per-group statistics, per-sequence table, box plots"

DESCRIPTION = """\
Compare existing results, as evo's evo_res does. Each DIR is a `vo batch` folder (summary.json), a
`vo run` output folder (metrics.json) or a folder holding run folders. Results are grouped by DIR (and by
setting inside a batch of several settings). Prints, in Markdown: per group runs / ok / failed and the
mean / median / worst of ATE (sim3, se3), RPE, KITTI t_err, failed frames and fps over sequences and
seeds; per sequence the median of --metric over seeds for each group, the best in bold.
With --out: compare.md, compare.csv (one row per run with its group) and compare.png (box plots of
--metric per group, one panel per sequence).
"""


def add_arguments(parser):
    parser.add_argument("dirs", nargs="+", metavar="DIR", help="batch folders, run folders or folders of runs")
    parser.add_argument("--metric", default="ate_sim3_m",
                        help="metric of the per-sequence table and the box plots (default: ate_sim3_m; also "
                             "ate_se3_m, rpe_trans_m, rpe_rot_deg, kitti_t_err_pct, kitti_r_err_deg_per_100m, "
                             "failed_frames, fps, ...)")
    parser.add_argument("--out", default=None, metavar="DIR", help="write compare.md / .csv / .png there")


def main(args) -> int:
    from vo.compare import compare

    return compare(args.dirs, out=args.out, metric=args.metric)
