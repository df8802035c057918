"""Type stubs of lidarpose (the extension module lidarpose._lidarpose and the errors)."""

from os import PathLike
from typing import Any, Iterator, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

_Path = Union[str, PathLike]

class Error(Exception):
    """The base class of every lidarpose error."""

    status: int
    status_name: str
    def __init__(self, message: str, status: int = 0, status_name: str = "") -> None: ...

class InitError(Error):
    """The engine could not be made: a bad model file or configuration."""

class StepError(Error):
    """A scan was refused; the engine is left as it was and takes the next scan."""

class IoError(Error):
    """A file could not be read or written."""

class Estimate:
    """One step's estimate."""

    rotation: npt.NDArray[np.float32]
    """R of eq. 1, (3, 3): from the previous scan's frame into this one's."""
    translation: npt.NDArray[np.float32]
    """T of eq. 1, (3,), metres."""
    pose: npt.NDArray[np.float64]
    """W_T_L(k), (4, 4): this scan's frame in the sequence's first, as in the C header."""
    health: dict[str, Any]
    """The health word: ``flags`` (the bits), each flag by name (``reset``, ``refined``,
    ``degenerate``, ``weak_axis``, ...), ``flag_names``, ``untrusted``, ``residual_m``,
    ``inlier_fraction``, ``min_eigenvalue``, ``weak_axes``, ``axis_sigma`` and the other
    figures of the C header's ``lidarpose_health``."""
    t_ns: int
    """The scan's stamp, ns."""
    times: dict[str, int]
    """The engine's own time per stage, ns: ``projection_ns``, ``align_ns``,
    ``inference_ns``, ``so3_ns``, ``refine_ns`` and their sum ``engine_ns``."""

class Engine:
    """The relative-pose engine of one sensor profile: the CNN-LSTM, the refinement and
    the integrity monitor."""

    def __init__(
        self,
        sensor: str = "flash",
        model: Optional[_Path] = None,
        refine: str = "default",
        back_end: str = "default",
        deskew: Optional[bool] = None,
    ) -> None:
        """``sensor``: ``flash`` (lunar flash LiDAR), ``vlp16`` (drone) or ``hdl32e``
        (also the long names ``flash-lunar``, ``vlp16-drone``); its shipped model unless
        ``model`` names an ONNX file; ``refine``: ``default`` or ``off``; ``back_end``: what
        the newer scan registers against, ``default`` (the profile's, ``pair``), ``pair``
        (the older scan), ``map`` (the local map of earlier scans) or ``both``; ``deskew``:
        deskew a spinning sensor's sweep first (``None``: the profile's, off). Raises
        ``InitError``, or ``ValueError`` for an unknown ``refine``/``back_end`` or
        ``deskew=True`` on the flash LiDAR, which has no sweep."""
    def step(
        self,
        scan: npt.ArrayLike,
        t_ns: int,
        prior: Optional[npt.ArrayLike] = None,
    ) -> Estimate:
        """One scan ((N, 3) points, metres; zero-copy when float32 and C-contiguous) at
        ``t_ns``, with an optional 3 × 3 rotation prior. The GIL is released while it runs.
        Raises ``StepError`` (the engine stays usable) or ``ValueError`` (not (N, 3))."""
    def reset(self) -> None:
        """Forgets the sequence."""
    @property
    def sensor(self) -> str: ...
    @property
    def model_sha256(self) -> str: ...

class ScanIter(Iterator[Tuple[npt.NDArray[np.float32], int]]):
    """``(scan, t_ns)`` pairs, one scan in memory at a time."""

    def __iter__(self) -> "ScanIter": ...
    def __next__(self) -> Tuple[npt.NDArray[np.float32], int]: ...
    @property
    def description(self) -> str: ...

def read_kitti(seq_dir: _Path) -> ScanIter:
    """The scans of a KITTI-layout folder (velodyne/*.bin, times.txt)."""

def read_mcap(path: _Path, topic: Optional[str] = None) -> ScanIter:
    """The scans of an MCAP file (ROS 2 PointCloud2 or foxglove.PointCloud)."""

def read_clouds(folder: _Path, period_ns: int = 100_000_000) -> ScanIter:
    """The .pcd/.ply/.bin/.csv files of a folder, in name order."""

def metrics(est_tum: _Path, gt_tum: _Path) -> dict[str, Any]:
    """The verification metrics of a TUM trajectory against its ground truth:
    ``t_error_pct``, ``e_t_m``, ``rpy_mae_deg`` (roll, pitch, yaw), ``e_t_se3_m``, ``rpe_1frame_m``,
    ``segments``."""

def write_tum(path: _Path, stamps_ns: list[int], poses: npt.ArrayLike) -> None:
    """Writes (K, 4, 4) poses stamped ``stamps_ns`` as a TUM trajectory (the library's
    writer: each number in its shortest exact form). Raises ``IoError``."""

def simulate(
    scenario: str = "lunar-descent",
    terrain_seed: int = 1,
    seed: int = 1,
    out: _Path = "out/sim",
    mcap: bool = True,
) -> dict[str, Any]:
    """One simulated sequence into ``out`` (KITTI folder, poses_tum.txt, MCAP)."""

def replay_in_rust(
    input: _Path, sensor: str = "flash", refine: str = "default"
) -> npt.NDArray[np.float64]:
    """The (K, 4, 4) poses of the engine over ``input`` with the loop in Rust: the
    reference a Python loop is checked against."""

def campaign_run(scenario: str, seed: int, i: int, models: Optional[_Path] = None) -> str:
    """Run ``i`` of campaign ``seed`` (every row), as its per-run JSON record."""

def campaign_write(
    scenario: str, seed: int, records: list[str], wall_s: float, workers: int, out: _Path
) -> list[dict[str, Any]]:
    """Merges per-run records (in run order) into ``campaign_<scenario>_<seed>.md/.json``
    under ``out``, as ``lidarpose-verify campaign`` writes them; returns the requirements."""

def campaign_local(
    scenario: str, runs: int, seed: int, out: _Path, models: Optional[_Path] = None
) -> None:
    """The single-machine campaign (``lidarpose-verify campaign``'s code) into ``out``."""
