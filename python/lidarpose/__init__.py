"""lidarpose: LiDAR relative pose estimation for planetary landers.

    import lidarpose
    eng = lidarpose.Engine(sensor="flash")
    for scan, t_ns in lidarpose.read_kitti("seq_dir"):
        est = eng.step(scan, t_ns)
        est.rotation, est.translation, est.pose, est.health

The engine, the readers, the metrics and the simulator are the Rust library's own
(``lidarpose._lidarpose``); the types are in ``__init__.pyi``.
"""

from ._errors import Error, InitError, IoError, StepError
from ._lidarpose import (
    Engine,
    Estimate,
    ScanIter,
    __version__,
    campaign_local,
    campaign_run,
    campaign_write,
    metrics,
    read_clouds,
    read_kitti,
    read_mcap,
    replay_in_rust,
    simulate,
    write_tum,
)

__all__ = [
    "Engine",
    "Error",
    "Estimate",
    "InitError",
    "IoError",
    "ScanIter",
    "StepError",
    "campaign_local",
    "campaign_run",
    "campaign_write",
    "metrics",
    "read_clouds",
    "read_kitti",
    "read_mcap",
    "replay_in_rust",
    "simulate",
    "write_tum",
]
