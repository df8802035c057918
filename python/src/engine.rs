//! `lidarpose.Engine` and `lidarpose.Estimate`.
//!
//! The shipped flight models are inside the extension module (`include_bytes!`), so the
//! wheel carries them and `Engine(sensor=...)` needs no file.

use crate::errors;
use lidarpose_core::health::{self, Health};
use lidarpose_core::profile::Sensor;
use lidarpose_core::refine::{BackEnd, RefineConfig};
use nalgebra::{Matrix3, Rotation3};
use numpy::ndarray::Array2;
use numpy::{
    PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods, ToPyArray,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

/// The lunar flash profile's flight model (models/flight.onnx).
static FLIGHT: &[u8] = include_bytes!("../../models/flight.onnx");
/// The VLP-16 and HDL-32E profiles' flight model (models/flight_drone.onnx).
static FLIGHT_DRONE: &[u8] = include_bytes!("../../models/flight_drone.onnx");

/// The profile named `name`: the core's names (`flash-lunar`, `vlp16-drone`, `hdl32e`) or
/// the short ones (`flash`, `vlp16`, `drone`).
pub fn sensor_named(name: &str) -> PyResult<Sensor> {
    let short = match name {
        "flash" => Some(Sensor::FlashLunar),
        "vlp16" | "drone" => Some(Sensor::Vlp16Drone),
        _ => None,
    };
    short.or_else(|| Sensor::from_name(name)).ok_or_else(|| {
        PyValueError::new_err(format!(
            "sensor {name:?} is none of flash, vlp16, drone, flash-lunar, vlp16-drone, hdl32e"
        ))
    })
}

/// The shipped model bytes of `sensor`.
pub fn shipped_model(sensor: Sensor) -> &'static [u8] {
    match sensor.model_file() {
        "flight.onnx" => FLIGHT,
        _ => FLIGHT_DRONE,
    }
}

/// The refinement a user picks: `refine` (`default` or `off`), the back end (`default`,
/// `pair`, `map` or `both`) and the deskew (`None` for the profile's).
#[derive(Copy, Clone)]
pub struct RefineChoice<'a> {
    /// `default` or `off`.
    pub refine: &'a str,
    /// `default` (the profile's), `pair`, `map` or `both`.
    pub back_end: &'a str,
    /// Deskew a spinning sensor's sweep; `None` for the profile's.
    pub deskew: Option<bool>,
}

/// The profile's refinement, as shipped.
pub const SHIPPED: RefineChoice<'static> = RefineChoice {
    refine: "default",
    back_end: "default",
    deskew: None,
};

/// The engine configuration of `sensor` with the refinement `choice`.
pub fn config(sensor: Sensor, choice: RefineChoice<'_>) -> PyResult<lidarpose_core::EngineConfig> {
    let mut cfg = sensor.engine_config();
    match choice.refine {
        "default" => {}
        "off" => cfg.refine = RefineConfig::off(cfg.refine.sensor),
        other => {
            return Err(PyValueError::new_err(format!(
                "refine {other:?} is neither \"default\" nor \"off\""
            )))
        }
    }
    cfg.refine.back_end = match choice.back_end {
        "default" => cfg.refine.back_end,
        name => BackEnd::from_name(name).ok_or_else(|| {
            PyValueError::new_err(format!(
                "back_end {name:?} is none of \"default\", \"pair\", \"map\", \"both\""
            ))
        })?,
    };
    cfg.refine.deskew = choice.deskew.unwrap_or(cfg.refine.deskew);
    if cfg.refine.deskew && !cfg.refine.sensor.wraps() {
        return Err(PyValueError::new_err(format!(
            "deskew=True deskews a spinning sensor's sweep; sensor {:?} has none",
            sensor.name()
        )));
    }
    Ok(cfg)
}

/// An engine made from a model file or `sensor`'s shipped model, the GIL released.
pub fn make_engine(
    py: Python<'_>,
    sensor: Sensor,
    model: Option<&PathBuf>,
    choice: RefineChoice<'_>,
) -> PyResult<lidarpose_core::Engine> {
    let mut cfg = config(sensor, choice)?;
    let made = py.detach(|| match model {
        // The projection of the modality the file declares (depth, or the flash LiDAR's
        // range, slope and elevation images).
        Some(path) => sensor.engine_config_for(path).and_then(|declared| {
            cfg.projection = declared.projection;
            lidarpose_core::Engine::from_path(path, cfg)
        }),
        None => lidarpose_core::Engine::new(shipped_model(sensor), cfg),
    });
    made.map_err(|e| {
        errors::raise(
            py,
            "InitError",
            e.to_string(),
            e.code.code(),
            &format!("{:?}", e.code),
        )
    })
}

/// The relative-pose engine of one sensor: the CNN-LSTM of the paper, then the refinement
/// and the integrity monitor, as the C library runs them.
#[pyclass(unsendable, module = "lidarpose")]
pub struct Engine {
    inner: lidarpose_core::Engine,
    sensor: Sensor,
}

#[pymethods]
impl Engine {
    /// `Engine(sensor="flash", model=None, refine="default", back_end="default",
    /// deskew=None)`: `back_end` is what the newer scan registers against (`pair`, the
    /// older scan; `map`, the local map of earlier scans; `both`), `deskew` whether a
    /// spinning sensor's sweep is deskewed first (`None`: the profile's).
    #[new]
    #[pyo3(signature = (sensor = "flash", model = None, refine = "default", back_end = "default", deskew = None))]
    fn new(
        py: Python<'_>,
        sensor: &str,
        model: Option<PathBuf>,
        refine: &str,
        back_end: &str,
        deskew: Option<bool>,
    ) -> PyResult<Self> {
        let sensor = sensor_named(sensor)?;
        let choice = RefineChoice {
            refine,
            back_end,
            deskew,
        };
        Ok(Engine {
            inner: make_engine(py, sensor, model.as_ref(), choice)?,
            sensor,
        })
    }

    /// One scan: `scan` an (N, 3) array of points in the sensor frame (metres), `t_ns` its
    /// stamp, `prior` an optional 3 × 3 rotation (eq. 1's R, from the IMU). Zero-copy for
    /// a C-contiguous float32 array; anything else is converted once. The GIL is released
    /// while the engine runs. A refused scan raises `lidarpose.StepError` and leaves the
    /// engine as it was.
    #[pyo3(signature = (scan, t_ns, prior = None))]
    fn step(
        &mut self,
        py: Python<'_>,
        scan: &Bound<'_, PyAny>,
        t_ns: u64,
        prior: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Estimate> {
        let array = points_array(py, scan)?;
        let prior = prior.map(|p| rotation_from(py, p)).transpose()?;
        let flat = array
            .as_slice()
            .map_err(|e| PyValueError::new_err(format!("scan: {e}")))?;
        let points: &[[f32; 3]] = bytemuck::try_cast_slice(flat)
            .map_err(|e| PyValueError::new_err(format!("scan: {e}")))?;
        let engine = &mut self.inner;
        let result = py.detach(|| engine.step_with_prior(points, t_ns, prior.as_ref()));
        match result {
            Ok(est) => Estimate::new(py, &est, t_ns),
            Err(e) => Err(errors::status(py, "StepError", e, "scan refused")),
        }
    }

    /// Forgets the sequence: the next scan starts a new one.
    fn reset(&mut self) {
        self.inner.reset();
    }

    /// The sensor profile's name.
    #[getter]
    fn sensor(&self) -> &'static str {
        self.sensor.name()
    }

    /// The SHA-256 of the model, hex.
    #[getter]
    fn model_sha256(&self) -> String {
        self.inner
            .model_digest()
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect()
    }
}

/// `obj` as a C-contiguous float32 (N, 3) array: itself when it already is one, else
/// `numpy.ascontiguousarray(obj, dtype=float32)`.
fn points_array<'py>(
    py: Python<'py>,
    obj: &Bound<'py, PyAny>,
) -> PyResult<PyReadonlyArray2<'py, f32>> {
    let array = match obj.cast::<PyArray2<f32>>() {
        Ok(a) if a.is_c_contiguous() => a.clone(),
        _ => py
            .import("numpy")?
            .call_method1("ascontiguousarray", (obj, "float32"))?
            .cast_into::<PyArray2<f32>>()
            .map_err(|_| PyValueError::new_err("scan: an (N, 3) array of points is needed"))?,
    };
    if array.shape().get(1) != Some(&3) {
        return Err(PyValueError::new_err(format!(
            "scan: an (N, 3) array of points is needed, not shape {:?}",
            array.shape()
        )));
    }
    Ok(array.readonly())
}

/// A 3 × 3 array-like as a rotation (orthonormal to 1e-4, det +1, as the C API's E).
fn rotation_from(py: Python<'_>, obj: &Bound<'_, PyAny>) -> PyResult<Rotation3<f32>> {
    let a = py
        .import("numpy")?
        .call_method1("ascontiguousarray", (obj, "float32"))?
        .cast_into::<PyArray2<f32>>()
        .map_err(|_| PyValueError::new_err("prior: a 3 × 3 rotation matrix is needed"))?;
    let ro = a.readonly();
    let v = ro.as_slice()?;
    if v.len() != 9 || a.shape() != [3, 3] {
        return Err(PyValueError::new_err(
            "prior: a 3 × 3 rotation matrix is needed",
        ));
    }
    let m = Matrix3::from_row_slice(v);
    let orthonormal = (m.transpose() * m - Matrix3::identity()).abs().max() <= 1e-4;
    if !(orthonormal && m.determinant() > 0.0) {
        return Err(PyValueError::new_err(
            "prior: not a rotation (orthonormal to 1e-4, determinant +1)",
        ));
    }
    Ok(Rotation3::from_matrix_unchecked(m))
}

/// One estimate, as numpy arrays and a dict.
#[pyclass(frozen, module = "lidarpose")]
pub struct Estimate {
    /// R of eq. 1, (3, 3) float32: from the previous scan's frame into this one's.
    #[pyo3(get)]
    rotation: Py<PyArray2<f32>>,
    /// T of eq. 1, (3,) float32, metres.
    #[pyo3(get)]
    translation: Py<PyArray1<f32>>,
    /// W_T_L(k), (4, 4) float64: this scan's frame in the sequence's first (as the C header).
    #[pyo3(get)]
    pose: Py<PyArray2<f64>>,
    /// The health word: the flags by name, the residual, the inliers and the other figures.
    #[pyo3(get)]
    health: Py<PyDict>,
    /// The stamp, ns.
    #[pyo3(get)]
    t_ns: u64,
    /// The engine's own time per stage, ns (`projection_ns`, `align_ns`, `inference_ns`,
    /// `so3_ns`, `refine_ns`, and their sum `engine_ns`): what the call cost inside Rust.
    #[pyo3(get)]
    times: Py<PyDict>,
}

impl Estimate {
    fn new(py: Python<'_>, e: &lidarpose_core::Estimate, t_ns: u64) -> PyResult<Estimate> {
        let r = e.relative.rotation.matrix();
        let rotation = Array2::from_shape_fn((3, 3), |(i, j)| r[(i, j)]).to_pyarray(py);
        let translation = PyArray1::from_slice(py, e.relative.translation.as_slice());
        let h = e.pose.to_homogeneous();
        let pose = Array2::from_shape_fn((4, 4), |(i, j)| h[(i, j)]).to_pyarray(py);
        let st = &e.times;
        let times = PyDict::new(py);
        times.set_item("projection_ns", st.projection_ns)?;
        times.set_item("align_ns", st.align_ns)?;
        times.set_item("inference_ns", st.inference_ns)?;
        times.set_item("so3_ns", st.so3_ns)?;
        times.set_item("refine_ns", st.refine_ns)?;
        let engine_ns = st.projection_ns + st.align_ns + st.inference_ns + st.so3_ns + st.refine_ns;
        times.set_item("engine_ns", engine_ns)?;
        Ok(Estimate {
            times: times.unbind(),
            rotation: rotation.unbind(),
            translation: translation.unbind(),
            pose: pose.unbind(),
            health: health_dict(py, &e.health)?.unbind(),
            t_ns,
        })
    }
}

#[pymethods]
impl Estimate {
    fn __repr__(&self, py: Python<'_>) -> String {
        let flags = self
            .health
            .bind(py)
            .get_item("flag_names")
            .ok()
            .flatten()
            .map_or_else(String::new, |f| f.to_string());
        format!("Estimate(t_ns={}, flags={flags})", self.t_ns)
    }
}

/// The health flags by name (the C header's `LIDARPOSE_HEALTH_*`, lower case).
const FLAGS: [(u32, &str); 14] = [
    (health::HEALTH_RESET, "reset"),
    (health::HEALTH_FRAME_GAP, "frame_gap"),
    (health::HEALTH_ROTATION_RESIDUAL, "rotation_residual"),
    (health::HEALTH_FEW_POINTS, "few_points"),
    (health::HEALTH_SCALE_STEP, "scale_step"),
    (health::HEALTH_ARENA_OFF, "arena_off"),
    (health::HEALTH_REFINED, "refined"),
    (health::HEALTH_DEGENERATE, "degenerate"),
    (health::HEALTH_NETWORK_DISAGREES, "network_disagrees"),
    (health::HEALTH_PRIOR_DISAGREES, "prior_disagrees"),
    (health::HEALTH_REFINE_FAILED, "refine_failed"),
    (health::HEALTH_FRAME_EARLY, "frame_early"),
    (health::HEALTH_PRIOR_OVERRULED, "prior_overruled"),
    (health::HEALTH_WEAK_AXIS, "weak_axis"),
];

/// The axes of `refine_weak_axes`, by name.
const AXES: [&str; 6] = ["rx", "ry", "rz", "tx", "ty", "tz"];

fn health_dict<'py>(py: Python<'py>, h: &Health) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("flags", h.flags)?;
    let names: Vec<&str> = FLAGS
        .iter()
        .filter(|(bit, _)| h.flags & bit != 0)
        .map(|(_, n)| *n)
        .collect();
    for (bit, name) in FLAGS {
        d.set_item(name, h.flags & bit != 0)?;
    }
    d.set_item("flag_names", names)?;
    d.set_item("untrusted", h.flags & health::HEALTH_UNTRUSTED != 0)?;
    d.set_item("points_in", h.points_in)?;
    d.set_item("points_used", h.points_used)?;
    d.set_item("points_dropped", h.points_dropped)?;
    d.set_item("orthonormality_residual", h.orthonormality_residual)?;
    d.set_item("pair_scale", h.pair_scale)?;
    d.set_item("dt_ns", h.dt_ns)?;
    d.set_item("frames", h.frames)?;
    d.set_item("arena_high_water", h.arena_high_water)?;
    d.set_item("refine_status", h.refine_status)?;
    d.set_item("residual_m", h.refine_residual_m)?;
    d.set_item("inlier_fraction", h.refine_inlier_fraction)?;
    d.set_item("min_eigenvalue", h.refine_min_eigenvalue)?;
    d.set_item("correction_deg", h.refine_correction_deg)?;
    d.set_item("correction_m", h.refine_correction_m)?;
    let weak: Vec<&str> = AXES
        .iter()
        .enumerate()
        .filter(|(i, _)| h.refine_weak_axes & (1 << i) != 0)
        .map(|(_, n)| *n)
        .collect();
    d.set_item("weak_axes", weak)?;
    d.set_item("weak_direction", h.refine_weak_direction.to_vec())?;
    d.set_item("axis_information", h.refine_axis_information.to_vec())?;
    d.set_item("axis_sigma", h.refine_axis_sigma.to_vec())?;
    Ok(d)
}
