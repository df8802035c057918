"""Replays a KITTI-layout folder through lidarpose and plots the trajectory.

    python python/examples/replay_kitti.py SEQ_DIR [--sensor flash|vlp16|hdl32e] [--simulate]

With --simulate, a lunar descent is simulated into SEQ_DIR first (when it is not there yet).
Where SEQ_DIR has ground truth (poses_tum.txt), the verification metrics are printed.
Writes SEQ_DIR/estimate_tum.txt and SEQ_DIR/trajectory.png.
"""

import argparse
import pathlib

import numpy as np

import lidarpose


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("seq_dir", type=pathlib.Path)
    p.add_argument("--sensor", default="flash")
    p.add_argument("--simulate", action="store_true", help="simulate a lunar descent there first")
    a = p.parse_args()
    if a.simulate and not (a.seq_dir / "velodyne").is_dir():
        print(lidarpose.simulate(scenario="lunar-descent", terrain_seed=1, seed=1, out=str(a.seq_dir)))
    eng = lidarpose.Engine(sensor=a.sensor)
    stamps, poses, untrusted = [], [], 0
    for scan, t_ns in lidarpose.read_kitti(a.seq_dir):
        try:
            est = eng.step(scan, t_ns)
        except lidarpose.StepError as e:
            print(f"scan at {t_ns} ns refused: {e} ({e.status_name})")
            continue
        untrusted += est.health["untrusted"]
        stamps.append(t_ns)
        poses.append(est.pose)
    est_tum = a.seq_dir / "estimate_tum.txt"
    lidarpose.write_tum(str(est_tum), stamps, poses)
    print(f"{len(poses)} estimates ({untrusted} untrusted), written to {est_tum}")
    gt_tum = a.seq_dir / "poses_tum.txt"
    if gt_tum.is_file():
        m = lidarpose.metrics(str(est_tum), str(gt_tum))
        print(f"T_error {m['t_error_pct']:.3f} %, e^T {m['e_t_m']:.3f} m, roll/pitch/yaw MAE "
              + " / ".join(f"{v:.4f}" for v in m["rpy_mae_deg"]) + " deg")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xyz = np.array([m[:3, 3] for m in poses])
    fig, ax = plt.subplots(figsize=(6, 5))
    ax.plot(xyz[:, 0], xyz[:, 1], label="lidarpose")
    if gt_tum.is_file():
        gt = np.loadtxt(gt_tum)
        # The estimate starts at the identity: ground truth in its first pose's frame would
        # need its rotation; here both are drawn from their own origins.
        ax.plot(gt[:, 1] - gt[0, 1], gt[:, 2] - gt[0, 2], "--", label="ground truth (shifted)")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend()
    png = a.seq_dir / "trajectory.png"
    fig.savefig(png, dpi=120)
    print(f"wrote {png}")


if __name__ == "__main__":
    main()
