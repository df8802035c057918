//! `read_kitti`, `read_mcap` and `read_clouds`: the replay's scan sources
//! (`lidarpose_std::replay::Source`) as Python iterators of `(scan, t_ns)`, one scan in
//! memory at a time.

use crate::errors;
use lidarpose_std::replay::Source;
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use std::path::PathBuf;

/// An iterator of `(scan, t_ns)`: `scan` an (N, 3) float32 array (invalid points kept, as
/// the file has them), `t_ns` the stamp. A scan that cannot be decoded raises
/// `lidarpose.IoError`; iterating on goes to the next one when the source can.
#[pyclass(unsendable, module = "lidarpose")]
pub struct ScanIter {
    source: Source,
}

#[pymethods]
impl ScanIter {
    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    fn __next__(&mut self, py: Python<'_>) -> PyResult<Option<(Py<PyArray2<f32>>, u64)>> {
        match self.source.next_scan() {
            None => Ok(None),
            Some(Err(e)) => Err(errors::io(py, e)),
            Some(Ok(frame)) => {
                let n = frame.points.len();
                let flat = PyArray1::from_vec(py, frame.points.into_flattened());
                let scan = flat.reshape([n, 3])?;
                Ok(Some((scan.unbind(), frame.t_ns)))
            }
        }
    }

    /// What the source is.
    #[getter]
    fn description(&self) -> String {
        self.source.description.clone()
    }
}

fn open(
    py: Python<'_>,
    path: &std::path::Path,
    topic: Option<&str>,
    period_ns: u64,
) -> PyResult<ScanIter> {
    Source::open(path, topic, period_ns)
        .map(|source| ScanIter { source })
        .map_err(|e| errors::io(py, e))
}

/// The scans of a KITTI-layout folder (`velodyne/NNNNNN.bin`, `times.txt`).
#[pyfunction]
pub fn read_kitti(py: Python<'_>, seq_dir: PathBuf) -> PyResult<ScanIter> {
    if !seq_dir.join("velodyne").is_dir() {
        return Err(errors::raise(
            py,
            "IoError",
            format!("{}: not a KITTI folder (no velodyne/)", seq_dir.display()),
            0,
            "Io",
        ));
    }
    open(py, &seq_dir, None, 0)
}

/// The scans of an MCAP recording (ROS 2 `PointCloud2` or `foxglove.PointCloud`), on
/// `topic` or the first cloud topic met.
#[pyfunction]
#[pyo3(signature = (path, topic = None))]
pub fn read_mcap(py: Python<'_>, path: PathBuf, topic: Option<String>) -> PyResult<ScanIter> {
    if !path.is_file() {
        return Err(errors::raise(
            py,
            "IoError",
            format!("{}: no such MCAP file", path.display()),
            0,
            "Io",
        ));
    }
    open(py, &path, topic.as_deref(), 0)
}

/// The `.pcd`, `.ply`, `.bin` and `.csv` files of `folder`, in name order, stamped from a
/// `times.txt` beside them (seconds) or else every `period_ns`.
#[pyfunction]
#[pyo3(signature = (folder, period_ns = 100_000_000))]
pub fn read_clouds(py: Python<'_>, folder: PathBuf, period_ns: u64) -> PyResult<ScanIter> {
    if !folder.is_dir() || folder.join("velodyne").is_dir() {
        return Err(errors::raise(
            py,
            "IoError",
            format!(
                "{}: not a folder of cloud files (a KITTI folder reads with read_kitti)",
                folder.display()
            ),
            0,
            "Io",
        ));
    }
    open(py, &folder, None, period_ns)
}
