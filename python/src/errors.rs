//! The Python exceptions, defined in `lidarpose/_errors.py` (so that they carry `status` and
//! `status_name` as attributes and can be caught by the base class `lidarpose.Error`).

use pyo3::prelude::*;

/// An instance of `lidarpose._errors.<class>(message, status, status_name)` as a `PyErr`.
pub fn raise(py: Python<'_>, class: &str, message: String, status: u32, name: &str) -> PyErr {
    let made = py
        .import("lidarpose._errors")
        .and_then(|m| m.getattr(class))
        .and_then(|c| c.call1((message.clone(), status, name)));
    match made {
        Ok(instance) => PyErr::from_value(instance),
        // The package is broken (no _errors module): still a clear error.
        Err(e) => pyo3::exceptions::PyRuntimeError::new_err(format!("{message} ({e})")),
    }
}

/// A core status as `class`.
pub fn status(py: Python<'_>, class: &str, e: lidarpose_core::Error, context: &str) -> PyErr {
    raise(
        py,
        class,
        format!("{context}: {e}"),
        e.code(),
        &format!("{e:?}"),
    )
}

/// A file error as `lidarpose.IoError` (status 0: not a core status).
pub fn io(py: Python<'_>, e: impl std::fmt::Display) -> PyErr {
    raise(py, "IoError", e.to_string(), 0, "Io")
}
