//! The `sensors=` argument of `simulate`: a dict → the core's SensorConfig
//! (docs/sensors.md). Keys: encoder_step (rad or m per count, per joint),
//! velocity (one of `NAMES["velocity"]`), velocity_fc (Hz, for one that filters),
//! torque_noise, torque_bias (N·m, per joint), torque_fc (Hz), seed (int).
//! Missing keys: exact encoders and velocity, no torque noise, bias or filter.

use lwrsim_core::names::Named;
use lwrsim_core::sensors::{SensorConfig, VelocityEstimate, VelocityKind};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

const KEYS: [&str; 7] = ["encoder_step", "velocity", "velocity_fc", "torque_noise", "torque_bias", "torque_fc", "seed"];

pub(crate) fn config_from_dict(d: &Bound<'_, PyDict>) -> PyResult<SensorConfig> {
    for (k, _) in d.iter() {
        let k: String = k.extract()?;
        if !KEYS.contains(&k.as_str()) {
            return Err(PyValueError::new_err(format!(
                "sensors: unknown key {k:?} (expected one of: {})",
                KEYS.join(", ")
            )));
        }
    }
    let get = |k: &str| -> PyResult<Option<Bound<'_, PyAny>>> { Ok(d.get_item(k)?.filter(|v| !v.is_none())) };
    let mut cfg = SensorConfig::exact(0);
    cfg.encoder_step = get("encoder_step")?.map(|v| v.extract::<Vec<f64>>()).transpose()?;
    let fc = get("velocity_fc")?.map(|v| v.extract::<f64>()).transpose()?;
    let kind: Option<String> = get("velocity")?.map(|v| v.extract()).transpose()?;
    cfg.velocity = match kind {
        None => VelocityEstimate::Exact,
        Some(name) => VelocityKind::from_name(&name)
            .and_then(|k| k.with_cutoff(fc))
            .map_err(|m| PyValueError::new_err(format!("sensors: {m}")))?,
    };
    cfg.torque_noise = get("torque_noise")?.map(|v| v.extract()).transpose()?.unwrap_or_default();
    cfg.torque_bias = get("torque_bias")?.map(|v| v.extract()).transpose()?.unwrap_or_default();
    cfg.torque_fc = get("torque_fc")?.map(|v| v.extract()).transpose()?;
    cfg.seed = get("seed")?.map(|v| v.extract()).transpose()?.unwrap_or(0);
    Ok(cfg)
}
