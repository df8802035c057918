//! `lidarpose._lidarpose`: the extension module of the Python package (issue #20). The
//! package's `__init__.py` re-exports it with the error classes; the API is in
//! `python/lidarpose/__init__.pyi`.
//!
//! * `engine`: `Engine` (one sensor profile's shipped model and settings, or a model file)
//!   and its `Estimate`; `step` releases the GIL.
//! * `readers`: `read_kitti`, `read_mcap`, `read_clouds`, iterators of `(scan, t_ns)`.
//! * `tools`: `metrics` (the verification crate's), `simulate` (the simulator's one
//!   sequence), and the campaign's per-run and merge functions that the Ray driver
//!   (`lidarpose/campaign.py`) calls.

mod engine;
mod errors;
mod readers;
mod tools;

use lidarpose_core::engine::arena::FrameArena;
use pyo3::prelude::*;

/// The engine's frame arena, as the C library installs it: each engine's frames are served
/// from its own reserve (no system allocation in the frame path, `HEALTH_ARENA_OFF` clear);
/// everything else, the interpreter's objects included, passes through to the system.
#[global_allocator]
static ALLOCATOR: FrameArena<std::alloc::System> = FrameArena::new(std::alloc::System);

#[pymodule]
fn _lidarpose(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<engine::Engine>()?;
    m.add_class::<engine::Estimate>()?;
    m.add_class::<readers::ScanIter>()?;
    m.add_function(wrap_pyfunction!(readers::read_kitti, m)?)?;
    m.add_function(wrap_pyfunction!(readers::read_mcap, m)?)?;
    m.add_function(wrap_pyfunction!(readers::read_clouds, m)?)?;
    m.add_function(wrap_pyfunction!(tools::metrics, m)?)?;
    m.add_function(wrap_pyfunction!(tools::write_tum, m)?)?;
    m.add_function(wrap_pyfunction!(tools::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(tools::replay_in_rust, m)?)?;
    m.add_function(wrap_pyfunction!(tools::campaign_run, m)?)?;
    m.add_function(wrap_pyfunction!(tools::campaign_write, m)?)?;
    m.add_function(wrap_pyfunction!(tools::campaign_local, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
