//! `metrics`, `simulate` and `replay_in_rust`: the verification crate's metrics, the
//! simulator's one sequence, and a replay that never leaves Rust (for the bit-identity
//! check of the Python loop).

use crate::engine::{make_engine, sensor_named, RefineChoice, SHIPPED};
use crate::errors;
use lidarpose_std::replay::Source;
use lidarpose_std::sim::scenario::{default_sensor, flight, terrain_in};
use lidarpose_std::sim::sequence::{run_sequence, SequenceOutputs};
use lidarpose_std::sim::Scenario;
use lidarpose_verify::accuracy::PoseTrack;
use numpy::ndarray::Array3;
use numpy::{PyArray3, PyArrayMethods, PyUntypedArrayMethods, ToPyArray};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::path::{Path, PathBuf};

/// The scenario named `name` (`lunar-descent`, `drone-mockup`).
fn scenario_named(name: &str) -> PyResult<Scenario> {
    name.parse()
        .map_err(|e| PyValueError::new_err(format!("scenario: {e}")))
}

/// `value` (JSON-serializable) as a Python object, through the json module.
pub fn to_python<'py>(
    py: Python<'py>,
    value: &impl serde::Serialize,
) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value)
        .map_err(|e| PyValueError::new_err(format!("not representable: {e}")))?;
    py.import("json")?.call_method1("loads", (text,))
}

fn track(py: Python<'_>, path: &Path) -> PyResult<PoseTrack> {
    let poses = lidarpose_std::io::read_tum(path).map_err(|e| errors::io(py, e))?;
    let mut t = PoseTrack::default();
    for (stamp, pose) in poses {
        t.push(stamp, pose);
    }
    Ok(t)
}

/// The accuracy metrics of the TUM trajectory `est_tum` against `gt_tum`, as the
/// verification crate computes them (T_error, e^T, roll/pitch/yaw, evo's APE and RPE, the
/// KITTI segment errors), after evo's association by stamp.
#[pyfunction]
pub fn metrics<'py>(
    py: Python<'py>,
    est_tum: PathBuf,
    gt_tum: PathBuf,
) -> PyResult<Bound<'py, PyAny>> {
    let (est, gt) = (track(py, &est_tum)?, track(py, &gt_tum)?);
    let m = lidarpose_verify::metrics::metrics(&est, &gt).ok_or_else(|| {
        PyValueError::new_err("fewer than three poses associate by stamp (within 10 ms)")
    })?;
    to_python(py, &m)
}

/// One simulated sequence into `out` (the KITTI folder, `poses_tum.txt` and, with `mcap`,
/// the MCAP recording), as `lidarpose simulate` writes it. Returns the summary.
#[pyfunction]
#[pyo3(signature = (scenario = "lunar-descent", terrain_seed = 1, seed = 1, out = PathBuf::from("out/sim"), mcap = true))]
pub fn simulate<'py>(
    py: Python<'py>,
    scenario: &str,
    terrain_seed: u64,
    seed: u64,
    out: PathBuf,
    mcap: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let sc = scenario_named(scenario)?;
    let summary = py.detach(|| {
        let terrain = terrain_in(sc, terrain_seed, false)
            .ok_or_else(|| "terrain generation failed".to_string())?;
        let trajectory = flight(sc, seed, &terrain);
        let outputs = SequenceOutputs {
            kitti: true,
            tum: true,
            mcap,
            tensors: None,
            align: None,
        };
        run_sequence(
            &terrain,
            default_sensor(sc),
            &trajectory,
            seed,
            &out,
            &outputs,
            |_, _| {},
        )
        .map_err(|e| e.to_string())
    });
    match summary {
        Ok(s) => to_python(py, &s),
        Err(e) => Err(errors::raise(py, "IoError", e, 0, "Io")),
    }
}

/// The accumulated poses W_T_L(k), (K, 4, 4) float64, of `sensor`'s engine over the scans of
/// `input` (a KITTI folder, an MCAP file or a folder of clouds), the loop in Rust from the
/// file to the pose: the reference the Python loop is checked against. Refused scans are
/// skipped, as the replay does.
#[pyfunction]
#[pyo3(signature = (input, sensor = "flash", refine = "default"))]
pub fn replay_in_rust<'py>(
    py: Python<'py>,
    input: PathBuf,
    sensor: &str,
    refine: &str,
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    let sensor = sensor_named(sensor)?;
    let mut engine = make_engine(py, sensor, None, RefineChoice { refine, ..SHIPPED })?;
    let mut source =
        Source::open(&input, None, sensor.frame_period_ns()).map_err(|e| errors::io(py, e))?;
    let poses = py.detach(|| {
        let mut poses = Vec::new();
        while let Some(frame) = source.next_scan() {
            let Ok(frame) = frame else {
                continue;
            };
            if let Ok(e) = engine.step(&frame.points, frame.t_ns) {
                poses.push(e.pose.to_homogeneous());
            }
        }
        poses
    });
    let a = Array3::from_shape_fn((poses.len(), 4, 4), |(k, i, j)| {
        poses.get(k).map_or(f64::NAN, |p| p[(i, j)])
    });
    Ok(a.to_pyarray(py))
}

/// One run of a campaign, `lidarpose-verify campaign`'s run `i` of `seed` with every row,
/// as its per-run JSON record (the Ray campaign's task). `models`: the models folder
/// (default: `$LIDARPOSE_MODELS`, else the repository's models/).
#[pyfunction]
#[pyo3(signature = (scenario, seed, i, models = None))]
pub fn campaign_run(
    py: Python<'_>,
    scenario: &str,
    seed: u64,
    i: u64,
    models: Option<PathBuf>,
) -> PyResult<String> {
    let sc = scenario_named(scenario)?;
    let models = models.unwrap_or_else(lidarpose_verify::shipped::models_dir);
    let rows = lidarpose_verify::run::shipped_rows(sc);
    let spec = lidarpose_verify::campaign::campaign_descent(sc, seed, i);
    let run = py.detach(|| {
        lidarpose_verify::campaign::run_all(&models, sc, &rows, &[spec], &|| {})
            .map_err(|e| e.to_string())
    });
    let run = run.map_err(|e| errors::raise(py, "Error", e, 0, "Campaign"))?;
    let record = run
        .first()
        .map(lidarpose_verify::campaign::record)
        .ok_or_else(|| {
            errors::raise(py, "Error", "the run gave no record".into(), 0, "Campaign")
        })?;
    serde_json::to_string(&record).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// The campaign of `records` (per-run JSON, in run order), written under `out` exactly as
/// `lidarpose-verify campaign` writes it (`campaign_<scenario>_<seed>.md` and `.json`).
/// Returns the summary's requirements as a list of dicts.
#[pyfunction]
pub fn campaign_write<'py>(
    py: Python<'py>,
    scenario: &str,
    seed: u64,
    records: Vec<String>,
    wall_s: f64,
    workers: usize,
    out: PathBuf,
) -> PyResult<Bound<'py, PyAny>> {
    let sc = scenario_named(scenario)?;
    let parsed: Result<Vec<lidarpose_verify::campaign::RunRecord>, _> =
        records.iter().map(|r| serde_json::from_str(r)).collect();
    let parsed = parsed.map_err(|e| PyValueError::new_err(format!("a run record: {e}")))?;
    let labels: Vec<&'static str> = lidarpose_verify::run::shipped_rows(sc)
        .iter()
        .map(|r| r.label)
        .collect();
    let report =
        lidarpose_verify::report::campaign_report(sc, seed, parsed, &labels, wall_s, workers);
    lidarpose_verify::report::write_campaign(&report, &out).map_err(|e| errors::io(py, e))?;
    to_python(py, &report.requirements)
}

/// The single-machine campaign, `lidarpose-verify campaign`'s own code (every run on this
/// process's thread pool), written under `out` as that command writes it: the reference
/// the Ray campaign is checked against.
#[pyfunction]
#[pyo3(signature = (scenario, runs, seed, out, models = None))]
pub fn campaign_local(
    py: Python<'_>,
    scenario: &str,
    runs: u64,
    seed: u64,
    out: PathBuf,
    models: Option<PathBuf>,
) -> PyResult<()> {
    let sc = scenario_named(scenario)?;
    let models = models.unwrap_or_else(lidarpose_verify::shipped::models_dir);
    let rows = lidarpose_verify::run::shipped_rows(sc);
    let written = py.detach(|| {
        let c = lidarpose_verify::report::campaign(&models, sc, &rows, seed, runs, &|| {})
            .map_err(|e| e.to_string())?;
        lidarpose_verify::report::write_campaign(&c, &out).map_err(|e| e.to_string())
    });
    written
        .map(|_| ())
        .map_err(|e| errors::raise(py, "Error", e, 0, "Campaign"))
}

/// Writes the poses `poses` ((K, 4, 4), W_T_L) stamped `stamps_ns` as a TUM trajectory
/// (the library's own writer, `lidarpose_std::io::TumWriter`: each number in its shortest
/// exact form), for [`metrics`] and evo.
#[pyfunction]
pub fn write_tum(
    py: Python<'_>,
    path: PathBuf,
    stamps_ns: Vec<u64>,
    poses: &Bound<'_, PyAny>,
) -> PyResult<()> {
    let bad = || PyValueError::new_err("poses: a (K, 4, 4) array of poses is needed");
    let array = py
        .import("numpy")?
        .call_method1("ascontiguousarray", (poses, "float64"))?
        .cast_into::<numpy::PyArray3<f64>>()
        .map_err(|_| bad())?;
    let ro = array.readonly();
    let flat = ro.as_slice().map_err(|_| bad())?;
    if array.shape().get(1..) != Some(&[4, 4][..])
        || array.shape().first() != Some(&stamps_ns.len())
    {
        return Err(PyValueError::new_err(format!(
            "poses of shape {:?} for {} stamps: (K, 4, 4) with K the stamps is needed",
            array.shape(),
            stamps_ns.len()
        )));
    }
    let mut tum = lidarpose_std::io::TumWriter::create(&path).map_err(|e| errors::io(py, e))?;
    for (t, m) in stamps_ns.iter().zip(flat.chunks_exact(16)) {
        let m = nalgebra::Matrix4::from_row_slice(m);
        let r = nalgebra::Rotation3::from_matrix_unchecked(m.fixed_view::<3, 3>(0, 0).into_owned());
        let pose = nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
            nalgebra::UnitQuaternion::from_rotation_matrix(&r),
        );
        tum.push(*t as f64 * 1e-9, &pose)
            .map_err(|e| errors::io(py, e))?;
    }
    tum.finish().map_err(|e| errors::io(py, e))
}
