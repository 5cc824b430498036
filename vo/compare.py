"""`python -m vo compare DIR ...`: existing runs and batches side by side (as evo's ``evo_res``).

Each DIR is a batch folder (its summary.json), a `vo run` output folder (its metrics.json) or a folder
holding run folders (every metrics.json below it). Results are grouped by DIR, and by setting within a
batch of several settings; the report has per group the mean / median / worst over sequences and seeds,
and per sequence the median of one metric (default ATE sim3) for each group, the best marked.
"""
from __future__ import annotations

import csv
import json
import os
import statistics
import sys
from pathlib import Path

from vo.batch import (HIGHER_IS_BETTER, METRIC_COLUMNS, RECORD, _fmt, aggregate, box_plot, md_table, metrics_row,
                      sequence_names)
from vo.errors import VOError


def _run_row(metrics_path: Path, root: Path) -> dict:
    try:
        m = json.loads(metrics_path.read_text())
    except (OSError, ValueError) as exc:
        raise VOError(f"{metrics_path}: not a readable metrics.json ({exc})") from None
    if not isinstance(m, dict) or "frames" not in m:
        raise VOError(f"{metrics_path}: not the metrics.json of a `vo run`")
    row = metrics_row(m)
    row["ate_se3_m"] = None
    status, error = ("failed", "the run was interrupted") if m.get("interrupted") else ("ok", "")
    try:
        rec = json.loads((metrics_path.parent / RECORD).read_text())  # written by `vo batch`
        row.update({k: v for k, v in (rec.get("row") or {}).items() if k in METRIC_COLUMNS})
        status, error = rec.get("status", status), rec.get("error", error)
    except (OSError, ValueError):
        pass
    cfg = m.get("config") or {}
    rel = os.path.relpath(metrics_path.parent, root)
    return {"sequence": m.get("sequence") or metrics_path.parent.name, "seed": cfg.get("seed"), "status": status,
            **row, "setting": "", "run_dir": str(metrics_path.parent), "error": error,
            "config": f"{cfg.get('frontend')} {cfg.get('solver')} scale={cfg.get('scale')} "
                      f"thr={cfg.get('threshold_px')}", "_rel": rel}


def load_results(path) -> list[dict]:
    """The rows of one DIR (a batch, a run, or a folder of runs)."""
    p = Path(path)
    if not p.exists():
        raise VOError(f"{p}: no such folder")
    if p.is_file():
        p = p.parent if p.name in ("metrics.json", "summary.json") else p
    if (p / "summary.json").is_file():
        try:
            rows = json.loads((p / "summary.json").read_text())
        except (OSError, ValueError) as exc:
            raise VOError(f"{p / 'summary.json'}: not readable ({exc})") from None
        if not isinstance(rows, list):
            raise VOError(f"{p / 'summary.json'}: not the summary of a `vo batch`")
        for r in rows:
            r["run_dir"] = str(p / r.get("run_dir", ""))
        return rows
    if (p / "metrics.json").is_file():
        return [_run_row(p / "metrics.json", p)]
    found = sorted(p.rglob("metrics.json"))
    if not found:
        raise VOError(f"{p}: holds no summary.json (vo batch) nor metrics.json (vo run)")
    rows = [_run_row(f, p) for f in found]
    return rows


def compare(paths, out=None, metric: str = "ate_sim3_m", stream=None) -> int:
    stream = stream or sys.stdout
    if metric not in METRIC_COLUMNS:
        raise VOError(f"--metric: expected one of {', '.join(METRIC_COLUMNS)}, got {metric!r}")
    labels = sequence_names([str(p) for p in paths])
    rows = []
    for path, label in zip(paths, labels):
        rs = load_results(path)
        settings = {r.get("setting", "") for r in rs}
        for r in rs:
            s = r.get("setting", "")
            r["group"] = f"{label}:{s}" if len(settings) > 1 and s else label
            r["source"] = str(path)
        rows += rs
    groups = list(dict.fromkeys(r["group"] for r in rows))
    seqs = list(dict.fromkeys(r["sequence"] for r in rows))
    agg = aggregate(rows, group_key="group")
    lines = [f"# vo compare: {', '.join(str(p) for p in paths)}", ""]
    lines += ["## Per group (over sequences and seeds; mean / median / worst of the ok runs)", ""]

    def mmw(a, c):
        v = [a[f"{c}_mean"], a[f"{c}_median"], a[f"{c}_worst"]]
        return "" if v[0] is None else " / ".join(_fmt(x) for x in v)

    hdr = ["group", "runs", "ok", "failed", "sequences", "ATE sim3 m", "ATE se3 m", "RPE m (mean)",
           "KITTI t_err % (mean)", "failed frames (mean)", "fps (mean)"]
    nseq = {g: len({r["sequence"] for r in rows if r["group"] == g}) for g in groups}
    lines.append(md_table(hdr, [[a["group"], a["runs"], a["ok"], a["failed"], nseq[a["group"]],
                                 mmw(a, "ate_sim3_m"), mmw(a, "ate_se3_m"), a["rpe_trans_m_mean"],
                                 a["kitti_t_err_pct_mean"], a["failed_frames_mean"], a["fps_mean"]] for a in agg]))
    # per sequence: median of the metric over seeds, best of each row marked
    better = max if metric in HIGHER_IS_BETTER else min
    table, wins = [], dict.fromkeys(groups, 0)
    for s in seqs:
        cells = []
        for g in groups:
            rs = [r for r in rows if r["sequence"] == s and r["group"] == g]
            vals = [float(r[metric]) for r in rs if r["status"] == "ok" and r.get(metric) is not None]
            nf = sum(r["status"] != "ok" for r in rs)
            cells.append((statistics.median(vals) if vals else None, nf, len(rs)))
        have = [c[0] for c in cells if c[0] is not None]
        best = better(have) if len(have) > 1 else None
        row = [s]
        for g, (v, nf, n) in zip(groups, cells):
            txt = "" if n == 0 else ("failed" if v is None else _fmt(v))
            if v is not None and v == best:
                txt, wins[g] = f"**{txt}**", wins[g] + 1
            if nf and v is not None:
                txt += f" ({nf} failed)"
            row.append(txt)
        table.append(row)
    lines += ["", f"## {metric} per sequence (median over seeds; best in bold)", ""]
    lines.append(md_table(["sequence", *groups], table + [["best on", *(wins[g] for g in groups)]]))
    failed = [r for r in rows if r["status"] != "ok"]
    if failed:
        lines += ["", "## Failed runs", ""] + [f"- {r['group']} `{r['run_dir']}`: {r.get('error', '')}" for r in failed]
    text = "\n".join(lines) + "\n"
    if out is not None:
        d = Path(out)
        try:
            d.mkdir(parents=True, exist_ok=True)
            cols = ["group", "sequence", "seed", "status", *METRIC_COLUMNS, "run_dir", "error"]
            with open(d / "compare.csv", "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
                w.writeheader()
                for r in rows:
                    w.writerow({k: "" if r.get(k) is None else r.get(k) for k in cols})
            png = box_plot(rows, d / "compare.png", group="group", metric=metric)
            md = text + (f"\n![{metric} per group per sequence](compare.png)\n" if png else "")
            (d / "compare.md").write_text(md)
        except OSError as exc:
            raise VOError(f"--out {d}: cannot write there ({exc.strerror or exc})") from None
    stream.write(text)
    if out is not None:
        stream.write(f"\nwrote {Path(out) / 'compare.md'}, compare.csv" + (", compare.png" if png else "") + "\n")
    return 0
