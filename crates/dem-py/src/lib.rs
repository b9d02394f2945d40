//! Thin PyO3 binding of the gravelbed DEM engine and of the surrogate evaluator
//! (crates/surrogate): type conversions and error mapping only. One file per bound crate:
//! `simulation.rs` the engine (`Simulation`, the time-step helpers), `evaluator.rs` the surrogate
//! (`folded_forward`, `check_inputs`, `DomainIndex`); `host.rs` a probe of the machine for the
//! benchmarks' records (`core_round_trip_ns`); this file the module, its exception classes and the
//! engine's error mapping.
use gravelbed_dem as dem;
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

mod evaluator;
mod host;
mod simulation;

create_exception!(
    gravelbed._dem,
    EngineError,
    PyRuntimeError,
    "Base class of engine failures (checkpoint errors and blow-ups)."
);
create_exception!(
    gravelbed._dem,
    BlowUpError,
    EngineError,
    "The simulation became unphysical; the message names the particle id, the step and the likely cause."
);
create_exception!(
    gravelbed._dem,
    ConfigError,
    PyValueError,
    "Invalid configuration or input (field and allowed range in the message), or a time step above the safe limit."
);

pub(crate) fn to_py(e: dem::DemError) -> PyErr {
    let msg = e.to_string();
    match e {
        dem::DemError::InvalidConfig { .. } | dem::DemError::TimeStepTooLarge { .. } => {
            ConfigError::new_err(msg)
        }
        dem::DemError::BlowUp { .. } => BlowUpError::new_err(msg),
        dem::DemError::Checkpoint(_) => EngineError::new_err(msg),
    }
}

#[pymodule]
fn _dem(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("ENGINE_VERSION", dem::VERSION)?;
    m.add("EngineError", py.get_type::<EngineError>())?;
    m.add("BlowUpError", py.get_type::<BlowUpError>())?;
    m.add("ConfigError", py.get_type::<ConfigError>())?;
    m.add_class::<simulation::Simulation>()?;
    m.add_function(wrap_pyfunction!(simulation::rayleigh_time, m)?)?;
    m.add_function(wrap_pyfunction!(simulation::max_time_step, m)?)?;
    m.add_function(wrap_pyfunction!(evaluator::folded_forward, m)?)?;
    m.add_function(wrap_pyfunction!(evaluator::folded_forward_kernel, m)?)?;
    m.add_function(wrap_pyfunction!(evaluator::check_inputs, m)?)?;
    m.add_function(wrap_pyfunction!(evaluator::checked_forward, m)?)?;
    m.add_class::<evaluator::DomainIndex>()?;
    m.add_function(wrap_pyfunction!(host::core_round_trip_ns, m)?)?;
    Ok(())
}
