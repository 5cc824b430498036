"""`python -m vo batch` and `python -m vo compare`: plans, executors, failures, resume, report.

Three tiny rendered drives (30 frames at 310x94) x two settings; every batch run is a real `vo run`
process, so the numbers must equal those of `vo run` called directly. The Ray test runs inside a
loopback-only network namespace (unshare --net, as root), as every use of Ray on these machines must.
"""
import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from tests.conftest import cli_error_line
from vo.cli import main

ROOT = Path(__file__).resolve().parents[1]
SCALES = ("gt", "triangulation")
NAMES = ("d1", "d2", "d3")


def _env(**extra):
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.update(extra)
    return env


def _batch(*argv, **kw):
    return subprocess.run([sys.executable, "-m", "vo", "batch", *map(str, argv)], cwd=ROOT, env=_env(),
                          capture_output=True, text=True, timeout=300, **kw)


@pytest.fixture(scope="module")
def seqs(tmp_path_factory) -> dict:
    from vo.synthetic import render_sequence

    root = tmp_path_factory.mktemp("batch-seqs")
    return {n: render_sequence(root / n, "drive", frames=30, seed=i + 1, width=310, height=94)
            for i, n in enumerate(NAMES)}


@pytest.fixture(scope="module")
def serial(seqs, tmp_path_factory) -> dict:
    """metrics.json of `vo run SEQ --scale S` run one after the other (in this process)."""
    root = tmp_path_factory.mktemp("serial")
    out = {}
    for n, p in seqs.items():
        for s in SCALES:
            d = root / n / s
            assert main(["run", str(p), "--out", str(d), "--seed", "0", "-q", "--no-rerun", "--scale", s]) == 0
            out[n, s] = json.loads((d / "metrics.json").read_text())
    return out


@pytest.fixture(scope="module")
def local_batch(seqs, tmp_path_factory):
    """3 sequences + one that does not exist, x 2 settings, --workers 2."""
    out = tmp_path_factory.mktemp("local") / "b"
    proc = _batch("--sequences", *seqs.values(), seqs["d1"].parent / "missing", "--set", "scale=gt,triangulation",
                  "--out", out, "--workers", "2")
    return proc, out


def _rows(out: Path) -> list[dict]:
    return json.loads((out / "summary.json").read_text())


def _same_as_serial(rows, serial):
    ok = [r for r in rows if r["status"] == "ok"]
    assert len(ok) == len(serial)
    for r in ok:
        m = serial[r["sequence"], r["scale"]]
        assert r["ate_sim3_m"] == m["evaluation"]["ate"]["rmse"]
        assert r["rpe_trans_m"] == m["evaluation"]["rpe"]["trans"]["rmse"]
        assert r["failed_frames"] == m["counts"]["failed"] and r["frames"] == m["frames"] == 30
        assert r["ate_se3_m"] is not None and r["ate_se3_m"] >= r["ate_sim3_m"] - 1e-12
        if r["scale"] == "gt":  # metric scale: SE(3) and Sim(3) alignments nearly agree
            assert r["ate_se3_m"] == pytest.approx(r["ate_sim3_m"], rel=0.05)


def test_workers_2_give_the_numbers_of_serial_vo_run(local_batch, serial):
    proc, out = local_batch
    rows = _rows(out)
    _same_as_serial(rows, serial)
    for r in rows:
        if r["status"] == "ok":  # the outputs of `vo run`, in DIR/<sequence>/<setting-id>/
            d = out / r["run_dir"]
            assert d.parent.name == r["sequence"] and d.name == f"scale-{r['scale']}_seed0"
            for f in ("metrics.json", "trajectory_tum.txt", "trajectory_kitti.txt", "trajectory.png", "run.log"):
                assert (d / f).is_file(), f
    with open(out / "summary.csv", newline="") as f:
        header = next(csv.reader(f))
    for col in ("sequence", "seed", "scale", "status", "ate_sim3_m", "fps", "error", "ate_se3_m", "rpe_trans_m",
                "kitti_t_err_pct", "failed_frames"):
        assert col in header
    md = (out / "summary.md").read_text()
    assert "scale-gt" in md and "mean / median / worst" in md
    assert (out / "summary.png").stat().st_size > 1000
    by_setting = list(csv.DictReader(open(out / "summary_by_setting.csv")))
    assert {b["setting"] for b in by_setting} == {"scale-gt", "scale-triangulation"}


def test_an_unreadable_sequence_is_a_failed_run_and_the_others_finish(local_batch):
    proc, out = local_batch
    assert proc.returncode == 1, proc.stderr
    rows = _rows(out)
    failed = [r for r in rows if r["status"] == "failed"]
    assert len(rows) == 8 and len(failed) == 2
    assert {r["sequence"] for r in failed} == {"missing"}
    assert all("no such folder" in r["error"] and r["ate_sim3_m"] is None for r in failed)
    assert all(r["error"] == "" for r in rows if r["status"] == "ok")
    assert "Traceback" not in proc.stderr and "failed missing/scale-gt_seed0" in proc.stderr


def test_resume_reruns_nothing_when_every_run_is_complete(local_batch, seqs, tmp_path):
    _, src = local_batch
    out = tmp_path / "b"
    shutil.copytree(src, out)
    metrics = sorted(out.glob("d*/*/metrics.json"))
    before = {p: p.stat().st_mtime_ns for p in metrics}
    proc = _batch("--sequences", *seqs.values(), "--set", "scale=gt,triangulation", "--out", out, "--resume")
    assert proc.returncode == 0, proc.stderr
    assert {p: p.stat().st_mtime_ns for p in metrics} == before
    info = json.loads((out / "batch.json").read_text())
    assert info["ran"] == 0 and info["skipped"] == 6
    assert [r["status"] for r in _rows(out)] == ["ok"] * 6
    # without --resume the folder is not silently reused
    proc = _batch("--sequences", *seqs.values(), "--out", out)
    assert proc.returncode == 2 and "--resume" in proc.stderr


def _ray_namespace_ok():
    try:
        import ray  # noqa: F401
    except ImportError:
        return "ray is not installed (pip install '.[cluster]')"
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return "unshare / ip not found: Ray tests run only in a loopback-only network namespace"
    r = subprocess.run(["unshare", "--net", "sh", "-c", "ip link set lo up"], capture_output=True)
    if r.returncode != 0:
        return f"unshare --net is not permitted here ({r.stderr.decode().strip()[:80]})"
    return None


def test_ray_local_mode_gives_the_same_numbers(seqs, serial, tmp_path):
    why = _ray_namespace_ok()
    if why:
        pytest.skip(why)
    out = tmp_path / "ray"
    home = tmp_path / "home"
    home.mkdir()
    script = textwrap.dedent(f"""
        import sys, ray
        ray.init(num_cpus=2, _node_ip_address="127.0.0.1", include_dashboard=False, log_to_driver=False)
        from vo.cli import main
        sys.exit(main(["batch", "--sequences", *{[str(p) for p in seqs.values()]!r}, "--set",
                       "scale=gt,triangulation", "--out", {str(out)!r}, "--ray", "auto"]))
    """)
    proc = subprocess.run(["unshare", "--net", "sh", "-c", 'ip link set lo up && exec "$0" -c "$1"',
                           sys.executable, script], cwd=ROOT, capture_output=True, text=True, timeout=300,
                          env=_env(HOME=str(home), RAY_USAGE_STATS_ENABLED="0"))
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "ray executor" in proc.stderr
    _same_as_serial(_rows(out), serial)


def _wait_for_pid(record: Path, proc, limit=60.0) -> int:
    t0 = time.time()
    while time.time() - t0 < limit and proc.poll() is None:
        try:
            rec = json.loads(record.read_text())
            if rec.get("status") == "running":
                return rec["pid"]
        except (OSError, ValueError):
            pass
        time.sleep(0.02)
    raise AssertionError(f"no running record at {record}")


def test_a_killed_worker_process_is_reported_failed_and_the_others_go_on(seqs, tmp_path):
    out = tmp_path / "k"
    proc = subprocess.Popen([sys.executable, "-m", "vo", "batch", "--sequences", seqs["d1"], seqs["d2"], "--out",
                             out, "--workers", "1", "-q"], cwd=ROOT, env=_env(), stderr=subprocess.PIPE, text=True)
    pid = _wait_for_pid(out / "d1" / "default_seed0" / "batch_run.json", proc)
    os.kill(pid, signal.SIGKILL)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1, err
    rows = {r["sequence"]: r for r in _rows(out)}
    assert rows["d1"]["status"] == "failed" and "SIGKILL" in rows["d1"]["error"]
    assert rows["d2"]["status"] == "ok" and rows["d2"]["ate_sim3_m"] > 0


def test_ctrl_c_stops_cleanly_keeping_finished_runs_and_resume_finishes(seqs, tmp_path):
    out = tmp_path / "c"
    argv = [sys.executable, "-m", "vo", "batch", "--sequences", seqs["d1"], seqs["d2"], seqs["d3"], "--out", out,
            "--workers", "1", "-q"]
    # SIGINT at its default in the child: a shell's background job (CI, `cmd &`) starts with it ignored
    proc = subprocess.Popen(argv, cwd=ROOT, env=_env(), stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    pid = _wait_for_pid(out / "d2" / "default_seed0" / "batch_run.json", proc)
    proc.send_signal(signal.SIGINT)  # as Ctrl-C: to the batch, which stops its running `vo run`
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    rows = _rows(out)
    assert [(r["sequence"], r["status"]) for r in rows] == [("d1", "ok")]
    info = json.loads((out / "batch.json").read_text())
    assert info["interrupted"] and info["not_done"] == 2
    proc = _batch(*map(str, argv[4:-1]), "--resume")
    assert proc.returncode == 0, proc.stderr
    assert json.loads((out / "batch.json").read_text())["ran"] == 2
    assert [r["status"] for r in _rows(out)] == ["ok"] * 3


# ------------------------------------------------------------------------------------------- plan and CLI
_bad = cli_error_line


@pytest.mark.parametrize("setting, words", [
    ("thresh=1,2", ["--thresh", "threshold"]),
    ("frontend=sift", ["frontend=sift", "klt"]),
    ("threshold=abc", ["threshold=abc", "float"]),
    ("seed=1,2", ["--seeds"]),
    ("out=x", ["folder"]),
    ("align-tracks=maybe", ["on or off"]),
    ("scale", ["KEY=V1,V2"]),
])
def test_a_bad_set_key_or_value_is_one_line_and_exit_2(capsys, tmp_path, setting, words):
    line = _bad(capsys, ["batch", "--sequences", str(tmp_path), "--set", setting, "--out", str(tmp_path / "o")])
    for w in words:
        assert w in line
    assert not (tmp_path / "o").exists()


def test_seeds_and_set_parsing():
    from vo.batch import parse_seeds, parse_set

    assert parse_seeds("0-3") == [0, 1, 2, 3]
    assert parse_seeds("0-2,7,1") == [0, 1, 2, 7]
    assert parse_seeds(5) == [5] and parse_seeds([2, 4]) == [2, 4]
    assert parse_set(["frontend=klt,orb", "--threshold=0.5,1"]) == {"frontend": ["klt", "orb"],
                                                                     "threshold": ["0.5", "1"]}


def test_a_plan_file_and_the_dry_run_give_the_cross_product(tmp_path, capsys):
    for n in ("00", "01", "02"):
        (tmp_path / "kitti" / n).mkdir(parents=True)
    plan = tmp_path / "plan.toml"
    plan.write_text(textwrap.dedent("""
        sequences = ["kitti/0[01]", "elsewhere/seq"]
        seeds = "0-1"
        [set]
        frontend = ["klt", "orb"]
        threshold = [0.5, 2]
        align-tracks = false
    """))
    assert main(["batch", str(plan), "--out", str(tmp_path / "o"), "--dry-run"]) == 0
    cmds = capsys.readouterr().out.strip().splitlines()
    assert len(cmds) == 3 * 2 * 2 * 2
    assert f"{tmp_path}/kitti/00 --out {tmp_path}/o/00/frontend-klt_threshold-0.5_align-tracks-off_seed0 " \
           f"--seed 0 -q --no-rerun --frontend klt --threshold 0.5" in cmds[0]
    assert all(c.endswith("--no-align-tracks") for c in cmds)  # off: the flag that is on by default
    assert sum("/elsewhere/seq --out" in c for c in cmds) == 8  # kept: its runs will fail and say why
    # --set on the command line overrides the plan's key
    assert main(["batch", str(plan), "--out", str(tmp_path / "o"), "--dry-run", "--set", "frontend=orb",
                 "--seeds", "3"]) == 0
    assert len(capsys.readouterr().out.strip().splitlines()) == 3 * 2


def test_same_folder_names_get_their_parents_prefixed():
    from vo.batch import sequence_names

    assert sequence_names(["/a/kitti/00", "/a/other/00", "/b/01"]) == ["kitti_00", "other_00", "01"]


def test_ray_without_ray_installed_is_one_line(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    line = _bad(capsys, ["batch", "--sequences", str(tmp_path), "--out", str(tmp_path / "o"), "--ray", "auto"])
    assert "cluster" in line


# ------------------------------------------------------------------------------------------- compare
def test_compare_puts_batches_and_runs_side_by_side(local_batch, serial, tmp_path, capsys):
    _, out = local_batch
    run_dir = tmp_path / "one"
    shutil.copytree(out / "d1" / "scale-gt_seed0", run_dir)
    (run_dir / "batch_run.json").unlink()  # a plain `vo run` folder
    assert main(["compare", str(out), str(run_dir), "--out", str(tmp_path / "cmp")]) == 0
    text = capsys.readouterr().out
    assert "b:scale-gt" in text and "b:scale-triangulation" in text and "| one " in text
    ate = serial["d1", "gt"]["evaluation"]["ate"]["rmse"]
    assert f"{ate:.4g}" in text
    assert (tmp_path / "cmp" / "compare.md").is_file() and (tmp_path / "cmp" / "compare.png").is_file()
    rows = list(csv.DictReader(open(tmp_path / "cmp" / "compare.csv")))
    assert len(rows) == 9 and {r["group"] for r in rows} == {"b:scale-gt", "b:scale-triangulation", "one"}


def test_compare_of_a_folder_without_results_is_exit_2(tmp_path, capsys):
    line = _bad(capsys, ["compare", str(tmp_path)])
    assert "metrics.json" in line
