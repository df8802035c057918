"""Trajectory metrics on relative-pose sequences, as the paper defines them: T_error (end-point
drift over ground-truth path length, %), e^T (position RMSE, m) and roll/pitch/yaw errors.
The Rust verification crate is the reference implementation; this is for model selection."""
import numpy as np


def orthonormalize(r):
    u, _, vt = np.linalg.svd(r)
    d = np.sign(np.linalg.det(u @ vt))
    return u @ np.diag([1.0, 1.0, d]) @ vt


def relative(v):
    """eq. 3 vector (R column-major, t) -> 4x4 [R|t] with R made proper."""
    m = np.eye(4)
    m[:3, :3] = orthonormalize(np.asarray(v[:9], dtype=np.float64).reshape(3, 3).T)
    m[:3, 3] = v[9:12]
    return m


def eq3(m):
    """4x4 [R|t] -> eq. 3 vector (R column-major, t): the inverse of `relative`."""
    return np.r_[m[:3, :3].T.reshape(-1), m[:3, 3]]


def strided(rel, n):
    """The relative poses of the pairs (a, a + n), a = 0, n, 2n, ..., from those of
    consecutive pairs: rel(a + n - 1) ... rel(a) (eq. 1)."""
    out = []
    for a in range(0, len(rel) - n + 1, n):
        m = np.eye(4)
        for v in rel[a:a + n]:
            m = relative(v) @ m
        out.append(eq3(m))
    return np.asarray(out, dtype=np.float32).reshape(-1, 12)


def accumulate(rel):
    """W_T_L(k+1) = W_T_L(k) · inverse([R|t]) (eq. 1, W = L(0))."""
    poses = [np.eye(4)]
    for v in rel:
        poses.append(poses[-1] @ np.linalg.inv(relative(v)))
    return np.array(poses)


def rpy(r):
    return np.array([np.arctan2(r[2, 1], r[2, 2]), np.arctan2(-r[2, 0], np.hypot(r[2, 1], r[2, 2])), np.arctan2(r[1, 0], r[0, 0])])


def trajectory_errors(pred_m, gt_m):
    """pred_m, gt_m: [N, 12] relative poses in metres."""
    p, g = accumulate(pred_m), accumulate(gt_m)
    path = np.sum(np.linalg.norm(np.diff(g[:, :3, 3], axis=0), axis=1))
    drift = np.linalg.norm(p[-1, :3, 3] - g[-1, :3, 3])
    rmse = np.sqrt(np.mean(np.sum((p[:, :3, 3] - g[:, :3, 3]) ** 2, axis=1)))
    ang = np.array([np.degrees(rpy(relative(a)[:3, :3]) - rpy(relative(b)[:3, :3])) for a, b in zip(pred_m, gt_m)])
    ang = (ang + 180.0) % 360.0 - 180.0
    return {
        "t_error_pct": 100.0 * drift / max(path, 1e-9),
        "e_t_m": float(rmse),
        "path_m": float(path),
        "rpy_mae_deg": np.abs(ang).mean(axis=0).tolist(),
        "rpy_std_deg": ang.std(axis=0).tolist(),
    }
