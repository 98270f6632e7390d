//! The run's grid figures drawn by lwrsim-plot: the description lwrsim.viz.grids
//! makes (dicts of strings, numbers and numpy arrays) read into
//! `lwrsim_plot::Grid`s, then drawn side by side (rayon) with the GIL released,
//! each PNG written to its path.

use lwrsim_plot::{Dash, Dots, Grid, Line, Panel, Rule, Stroke};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rayon::prelude::*;

use crate::real::Vec1;

fn field_error(what: &str, key: &str, e: impl Into<PyErr>) -> PyErr {
    PyValueError::new_err(format!("{what}.{key}: {}", e.into()))
}

fn item<'py, T: FromPyObjectOwned<'py>>(d: &Bound<'py, PyDict>, key: &str, what: &str) -> PyResult<T> {
    let v = d.get_item(key)?.ok_or_else(|| PyValueError::new_err(format!("{what}: no {key:?}")))?;
    v.extract::<T>().map_err(|e| field_error(what, key, e))
}

fn optional<'py, T: FromPyObjectOwned<'py>>(d: &Bound<'py, PyDict>, key: &str, what: &str) -> PyResult<Option<T>> {
    match d.get_item(key)? {
        Some(v) if !v.is_none() => v.extract::<T>().map(Some).map_err(|e| field_error(what, key, e)),
        _ => Ok(None),
    }
}

/// The x and y arrays of a line or of dots (real numbers, as many of each).
fn xy(d: &Bound<'_, PyDict>, what: &str) -> PyResult<(Vec<f64>, Vec<f64>)> {
    let (x, y): (Vec1, Vec1) = (item(d, "x", what)?, item(d, "y", what)?);
    let (x, y) = (x.as_array().to_vec(), y.as_array().to_vec());
    if x.len() != y.len() {
        return Err(PyValueError::new_err(format!("{what}: {} x values for {} y values", x.len(), y.len())));
    }
    Ok((x, y))
}

fn dicts<'py>(d: &Bound<'py, PyDict>, key: &str, what: &str) -> PyResult<Vec<Bound<'py, PyDict>>> {
    match d.get_item(key)? {
        None => Ok(vec![]),
        Some(v) => {
            let list = v.cast::<PyList>().map_err(|e| field_error(what, key, e))?;
            list.iter().map(|x| x.cast_into::<PyDict>().map_err(|e| field_error(what, key, e))).collect()
        }
    }
}

fn stroke(d: &Bound<'_, PyDict>, what: &str) -> PyResult<Stroke> {
    let dash: String = item(d, "dash", what)?;
    let dash = match dash.as_str() {
        "-" => Dash::Solid,
        "--" => Dash::Dashed,
        ":" => Dash::Dotted,
        other => return Err(PyValueError::new_err(format!("{what}.dash: {other:?}, expected \"-\", \"--\" or \":\""))),
    };
    Ok(Stroke { color: item(d, "color", what)?, alpha: item(d, "alpha", what)?, width: item(d, "width", what)?, dash })
}

fn rules(d: &Bound<'_, PyDict>, key: &str, what: &str) -> PyResult<Vec<Rule>> {
    dicts(d, key, what)?
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let what = format!("{what}.{key}[{i}]");
            Ok(Rule { at: item(r, "at", &what)?, stroke: stroke(r, &what)?, label: optional(r, "label", &what)? })
        })
        .collect()
}

fn panel(d: &Bound<'_, PyDict>, what: &str) -> PyResult<Panel> {
    let lines = dicts(d, "lines", what)?
        .iter()
        .enumerate()
        .map(|(i, l)| {
            let what = format!("{what}.lines[{i}]");
            let (x, y) = xy(l, &what)?;
            Ok(Line { x, y, stroke: stroke(l, &what)?, label: optional(l, "label", &what)? })
        })
        .collect::<PyResult<_>>()?;
    let dots = dicts(d, "dots", what)?
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let what = format!("{what}.dots[{i}]");
            let (x, y) = xy(p, &what)?;
            Ok(Dots {
                x,
                y,
                color: item(p, "color", &what)?,
                radius: item(p, "radius", &what)?,
                label: optional(p, "label", &what)?,
            })
        })
        .collect::<PyResult<_>>()?;
    Ok(Panel {
        lines,
        dots,
        hlines: rules(d, "hlines", what)?,
        vlines: rules(d, "vlines", what)?,
        ylabel: item(d, "ylabel", what)?,
        legend: optional(d, "legend", what)?.unwrap_or(false),
    })
}

fn grid(d: &Bound<'_, PyDict>, what: &str) -> PyResult<Grid> {
    let panels = dicts(d, "panels", what)?
        .iter()
        .enumerate()
        .map(|(i, p)| panel(p, &format!("{what}.panels[{i}]")))
        .collect::<PyResult<_>>()?;
    Ok(Grid {
        width: item(d, "width", what)?,
        height: item(d, "height", what)?,
        point: item(d, "point", what)?,
        rows: item(d, "rows", what)?,
        cols: item(d, "cols", what)?,
        title: item(d, "title", what)?,
        column_titles: item(d, "column_titles", what)?,
        xlabel: item(d, "xlabel", what)?,
        x_range: item(d, "x_range", what)?,
        footer: optional(d, "footer", what)?.unwrap_or_default(),
        panels,
    })
}

/// Draws each (path, grid) of `jobs` (lwrsim.viz.grids' description) into a PNG
/// file at its path, side by side, with the TrueType font at `font` as the
/// sans-serif: each figure's panel boxes in pixels (x0, y0, x1, y1).
#[pyfunction]
fn draw_grids(py: Python<'_>, jobs: Vec<(String, Bound<'_, PyDict>)>, font: String) -> PyResult<Vec<Vec<[i32; 4]>>> {
    let grids: Vec<(String, Grid)> =
        jobs.iter().map(|(path, d)| Ok((path.clone(), grid(d, path)?))).collect::<PyResult<_>>()?;
    py.detach(move || -> PyResult<Vec<Vec<[i32; 4]>>> {
        let ttf = std::fs::read(&font).map_err(|e| PyOSError::new_err(format!("the figures' font {font}: {e}")))?;
        let fonts = lwrsim_plot::fonts(ttf);
        grids
            .par_iter()
            .map(|(path, g)| {
                let drawn = lwrsim_plot::png(g, &fonts).map_err(|e| PyValueError::new_err(format!("{path}: {e}")))?;
                std::fs::write(path, &drawn.png).map_err(|e| PyOSError::new_err(format!("{path}: {e}")))?;
                Ok(drawn.boxes)
            })
            .collect()
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(draw_grids, m)?)?;
    Ok(())
}
