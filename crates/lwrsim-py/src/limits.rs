//! The core's size limits and checked sample count, for Python: one rule for the
//! scenario checks, the reference sampler and the loop.

use lwrsim_core::limits;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::to_py;

/// sample_count(duration, ts, columns=1): samples at 0, ts, ..., floor(duration/ts) ts,
/// refused (LimitError) when samples × columns exceeds LIMITS["max_log_values"].
#[pyfunction]
#[pyo3(signature = (duration, ts, columns=1))]
fn sample_count(duration: f64, ts: f64, columns: usize) -> PyResult<usize> {
    limits::sample_count(duration, ts, columns).map_err(|e| to_py(e.into()))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    let d = PyDict::new(py);
    d.set_item("max_log_values", limits::MAX_LOG_VALUES)?;
    d.set_item("max_substeps", limits::MAX_SUBSTEPS)?;
    d.set_item("max_delay_samples", limits::MAX_DELAY_SAMPLES)?;
    d.set_item("min_dpi", limits::MIN_DPI)?;
    d.set_item("max_dpi", limits::MAX_DPI)?;
    d.set_item("max_figure_pixels", limits::MAX_FIGURE_PIXELS)?;
    m.add("LIMITS", d)?;
    m.add_function(wrap_pyfunction!(sample_count, m)?)?;
    Ok(())
}
