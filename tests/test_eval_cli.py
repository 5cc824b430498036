"""`python -m vo eval`: table, metrics.json, trajectory.png; bad input gives exit 2 and one line."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vo.cli import main as cli_main
from vo.eval.plot import plot_trajectories, top_view_axes
from vo.trajectory import Trajectory, write_kitti, write_tum
from vo.transforms import make_pose

ROOT = Path(__file__).resolve().parents[1]


def drive(n=60, seed=0):
    """KITTI-like drive: camera y axis (down) is world y; forward along camera z."""
    rng = np.random.default_rng(seed)
    R = Rotation.from_euler("y", np.cumsum(rng.normal(0, 0.03, n))[:, None]).as_matrix()
    return Trajectory(0.1 * np.arange(n), make_pose(R, np.cumsum(R[:, :, 2], axis=0)))


def noisy_similar(traj, seed=1):
    rng = np.random.default_rng(seed)
    P = traj.poses.copy()
    P[:, :3, 3] = 0.2 * P[:, :3, 3] + rng.normal(0, 0.01, P[:, :3, 3].shape)
    return Trajectory(traj.timestamps, P)


def run(argv, capsys):
    rc = cli_main(argv)
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_eval_writes_table_json_and_png(tmp_path, capsys):
    gt = drive()
    write_kitti(tmp_path / "gt.txt", gt)
    write_tum(tmp_path / "est.txt", noisy_similar(gt))
    rc, out, err = run(["eval", str(tmp_path / "gt.txt"), str(tmp_path / "est.txt"), "--out",
                        str(tmp_path / "res")], capsys)
    assert rc == 0, err
    assert "ATE translation" in out and "RPE rotation" in out and "KITTI" in out
    m = json.loads((tmp_path / "res" / "metrics.json").read_text())
    assert m["n_matched"] == 60 and m["alignment"]["mode"] == "sim3"
    assert m["scale"] == pytest.approx(5.0, rel=0.01)
    assert m["ate"]["rmse"] < 0.1
    png = (tmp_path / "res" / "trajectory.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


def test_eval_defaults_to_the_estimate_folder_and_accepts_options(tmp_path, capsys):
    gt = drive()
    write_tum(tmp_path / "gt.txt", gt)
    write_tum(tmp_path / "est.txt", noisy_similar(gt))
    rc, out, err = run(["eval", str(tmp_path / "gt.txt"), str(tmp_path / "est.txt"), "--align", "scale",
                        "--delta", "2", "--delta-unit", "m", "--format", "tum", "--no-plot"], capsys)
    assert rc == 0, err
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["rpe"]["delta_unit"] == "m" and m["rpe"]["delta"] == 2.0
    assert m["alignment"]["mode"] == "scale"
    assert not (tmp_path / "trajectory.png").exists()


def test_kitti_gt_uses_times_txt_when_the_estimate_skipped_frames(tmp_path, capsys):
    gt = drive()
    write_kitti(tmp_path / "poses.txt", gt)
    (tmp_path / "times.txt").write_text("\n".join(f"{t:.6e}" for t in gt.timestamps) + "\n")
    write_tum(tmp_path / "est.txt", noisy_similar(gt).subset(np.arange(0, 60, 2)))
    rc, out, err = run(["eval", str(tmp_path / "poses.txt"), str(tmp_path / "est.txt"), "--no-plot"], capsys)
    assert rc == 0, err
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["association"] == "timestamp" and m["n_matched"] == 30


def _bad_cases(tmp):
    gt = drive()
    write_kitti(tmp / "gt_kitti.txt", gt)
    write_tum(tmp / "gt_tum.txt", gt)
    write_kitti(tmp / "short_kitti.txt", gt.subset(slice(0, 40)))
    write_tum(tmp / "late.txt", Trajectory(gt.timestamps + 1000.0, gt.poses))
    (tmp / "malformed.txt").write_text("0.0 1 2 3 0 0 0 1\n0.1 1 2 3 0 0\n")
    (tmp / "empty.txt").write_text("")
    return {
        "missing": (["gt_tum.txt", "nothere.txt"], "does not exist"),
        "malformed": (["gt_tum.txt", "malformed.txt"], "malformed.txt:2"),
        "empty": (["gt_tum.txt", "empty.txt"], "no poses"),
        "kitti length": (["gt_kitti.txt", "short_kitti.txt"], "40 poses"),
        "no association": (["gt_tum.txt", "late.txt"], "no timestamps associate"),
        "directory": (["gt_tum.txt", "."], "must be a file"),
    }


@pytest.mark.parametrize("case", ["missing", "malformed", "empty", "kitti length", "no association", "directory"])
def test_bad_inputs_exit_2_with_one_line(tmp_path, capsys, case):
    files, fragment = _bad_cases(tmp_path)[case]
    rc, out, err = run(["eval"] + [str(tmp_path / f) for f in files], capsys)
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and fragment in lines[0], err
    assert "Traceback" not in err


def test_real_process_bad_file_gives_one_line_and_exit_2(tmp_path):
    (tmp_path / "gt.txt").write_text("0 1 2 3 0 0 0 1\n1 1 2 3 0 0 0 1\n2 1 2 3 0 0 0 1\n")
    (tmp_path / "est.txt").write_text("garbage here\n")
    proc = subprocess.run([sys.executable, "-m", "vo", "eval", str(tmp_path / "gt.txt"), str(tmp_path / "est.txt")],
                          capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and "est.txt" in proc.stderr


def test_top_view_uses_x_z_for_kitti_like_and_x_y_for_upright_tum_like():
    gt = drive()
    assert top_view_axes(gt.positions, gt.rotations) == (0, 2)
    # TUM-like: world z up, camera looking horizontally (camera y = -world z)
    R_cam = np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]], dtype=float)  # columns: cam x, y, z in world
    rots = np.tile(R_cam, (5, 1, 1))
    pos = np.random.default_rng(0).normal(size=(5, 3)) * (1, 1, 10)  # tall z extent must not win
    assert top_view_axes(pos, rots) == (0, 1)
    # no consistent down axis: two largest extents
    assert top_view_axes(np.array([[0, 0, 0], [1, 10, 5.0]])) == (1, 2)


def test_plot_without_errors_and_without_gt(tmp_path):
    est = drive()
    p = plot_trajectories(None, est, tmp_path / "sub" / "t.png", title="only estimate")
    assert p.read_bytes()[:4] == b"\x89PNG"


def test_euroc_ground_truth_is_moved_to_cam0_with_T_BS(tmp_path, capsys):
    mav = tmp_path / "mav0"
    (mav / "state_groundtruth_estimate0").mkdir(parents=True)
    (mav / "cam0").mkdir()
    T_BS = make_pose(Rotation.from_euler("z", 90.0, degrees=True).as_matrix(), [-0.02, -0.06, 0.01])
    (mav / "cam0" / "sensor.yaml").write_text(
        "sensor_type: camera\nT_BS:\n  cols: 4\n  rows: 4\n  data: [" +
        ", ".join(f"{x:.17g}" + ("\n         " if k % 4 == 3 else "") for k, x in enumerate(T_BS.ravel())) + "]\n")
    body = drive(n=40)
    ns = (1403636579758555392 + 5_000_000 * np.arange(40)).tolist()
    q = Rotation.from_matrix(body.rotations).as_quat()  # xyzw
    rows = [f"{n},{p[0]:.17g},{p[1]:.17g},{p[2]:.17g},{w[3]:.17g},{w[0]:.17g},{w[1]:.17g},{w[2]:.17g},0,0,0"
            for n, p, w in zip(ns, body.positions, q)]
    gt_csv = mav / "state_groundtruth_estimate0" / "data.csv"
    gt_csv.write_text("#timestamp,p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m],q_RS_w [],q_RS_x [],q_RS_y [],q_RS_z []\n"
                      + "\n".join(rows) + "\n")
    cam = Trajectory(np.array(ns) * 1e-9, body.poses @ T_BS)  # the camera trajectory, exact
    write_tum(tmp_path / "est.txt", cam)
    rc, out, err = run(["eval", str(gt_csv), str(tmp_path / "est.txt"), "--align", "se3", "--no-plot"], capsys)
    assert rc == 0, err
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert "T_BS" in m["gt_note"] and m["n_matched"] == 40
    assert m["rpe"]["rot"]["max"] < 1e-6 and m["ate"]["max"] < 1e-6
    rc, out, err = run(["eval", str(gt_csv), str(tmp_path / "est.txt"), "--align", "se3", "--no-plot",
                        "--no-extrinsics"], capsys)
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["rpe"]["rot"]["max"] > 1.0  # body poses differ from the camera's by the 90 deg mounting


def test_a_run_folders_own_metrics_json_is_not_overwritten(tmp_path, capsys):
    gt = drive()
    write_tum(tmp_path / "gt.txt", gt)
    write_tum(tmp_path / "trajectory_tum.txt", noisy_similar(gt))
    (tmp_path / "metrics.json").write_text('{"fps": 12.0}\n')  # as `vo run` leaves it
    for _ in range(2):  # a second eval overwrites only its own files
        rc, out, err = run(["eval", str(tmp_path / "gt.txt"), str(tmp_path / "trajectory_tum.txt")], capsys)
        assert rc == 0, err
    assert json.loads((tmp_path / "metrics.json").read_text()) == {"fps": 12.0}
    assert json.loads((tmp_path / "metrics_eval.json").read_text())["n_matched"] == 60
    assert (tmp_path / "trajectory_eval.png").is_file() and not (tmp_path / "trajectory.png").exists()


def test_plot_has_time_series_and_error_against_distance_panels_that_show_centimetres():
    """A 0.05 m error on a ~60 m drive is invisible in the top view: the x/y/z-against-time and the
    error-against-distance panels (each on its own scale) show it."""
    from vo.eval.plot import estimate_label, trajectory_figure

    gt = drive()
    P = gt.poses.copy()
    P[:, 0, 3] += 0.05  # 5 cm sideways all along
    est = Trajectory(gt.timestamps, P)
    errors = np.linalg.norm(est.positions - gt.positions, axis=1)
    fig = trajectory_figure(gt, est, "t", errors=errors, est_label=estimate_label("sim3", 0.247))
    axes = fig.get_axes()
    assert len(axes) == 5  # top view, x, y, z against time, error against distance
    top, ax_x, err = axes[0], axes[1], axes[4]
    assert top.get_aspect() == 1.0
    labels = [ln.get_label() for ln in top.get_lines() if not ln.get_label().startswith("_")]
    assert labels[:2] == ["ground truth", "estimate (aligned: sim3, scale 0.247)"]
    assert "distance travelled" in err.get_xlabel()
    assert err.get_xlim()[1] == pytest.approx(gt.path_length())
    assert err.get_ylim()[0] == 0 and err.get_ylim()[1] < 0.1  # the 5 cm fill the panel
    assert "time" in axes[3].get_xlabel()
    fig.canvas.draw()  # apply the equal aspect
    lo, hi = ax_x.get_ylim()
    top_lo, top_hi = top.get_xlim()
    assert hi - lo < 0.2 * (top_hi - top_lo)  # x on its own scale, not the equal-axes box of the drive


def test_plot_without_ground_truth_says_the_unit_is_the_first_baseline():
    from vo.eval.plot import RELATIVE, trajectory_figure

    fig = trajectory_figure(None, drive(), "t", est_label="estimate", unit=RELATIVE)
    axes = fig.get_axes()
    assert len(axes) == 4  # no error panel without ground truth
    assert axes[0].get_xlabel().endswith("[units of the first baseline]")
    assert "aligned" not in " ".join(ln.get_label() for ln in axes[0].get_lines())
    assert "[m]" not in " ".join(a.get_ylabel() for a in axes)
