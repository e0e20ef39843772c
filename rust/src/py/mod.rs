//! Python bindings (`railvib._core`). Thin: convert arguments, release the GIL
//! around the numerical work, map errors to Python exceptions.

use numpy::{Complex64, PyArray2, PyReadonlyArray1};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyMemoryError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The info dict of a binding: `py_dict!(py, "name" => value, ...)` is a
/// `PyDict` with those items in that order (`?` on a failed insert).
macro_rules! py_dict {
    ($py:expr, $($key:literal => $value:expr),+ $(,)?) => {{
        let dict = pyo3::types::PyDict::new($py);
        $(dict.set_item($key, $value)?;)+
        dict
    }};
}

mod extract;
pub mod timedomain;
#[cfg(feature = "bem")] mod bem;
#[cfg(feature = "bem")] mod febe;
#[cfg(feature = "bem")] mod febe_matrix;
mod fe25d;
mod coupling;

use crate::error::{PythonKind, RailvibError as CoreError};
use crate::fe::DampingModel;
use crate::track_fe::{FeTrack, InvertParams, TrackParams};

create_exception!(
    railvib,
    RailvibError,
    PyException,
    "Base class of railvib's numerical failures (bad input raises ValueError)."
);
create_exception!(
    railvib,
    SingularMatrixError,
    RailvibError,
    "A system matrix could not be factorised (singular, or not positive definite)."
);
create_exception!(
    railvib,
    ConvergenceError,
    RailvibError,
    "An iteration (Newton contact solution, root search) did not converge."
);

impl From<CoreError> for PyErr {
    fn from(err: CoreError) -> PyErr {
        let msg = err.to_string();
        match err.python_kind() {
            PythonKind::ValueError => PyValueError::new_err(msg),
            PythonKind::SingularMatrixError => SingularMatrixError::new_err(msg),
            PythonKind::ConvergenceError => ConvergenceError::new_err(msg),
            PythonKind::RuntimeError => PyRuntimeError::new_err(msg),
            PythonKind::MemoryError => PyMemoryError::new_err(msg),
        }
    }
}

/// Run a binding's body so that a panic (a bug: every input is checked and
/// every failure is an error) reaches Python as a `RuntimeError` naming the
/// function, not as pyo3's `PanicException` (a `BaseException` that ordinary
/// `except Exception` handlers miss).  pyo3 0.27 turns a panic that unwinds
/// out of a binding into `PanicException`; `Python::detach` re-raises a panic
/// of its closure after retaking the GIL, so it is caught here too.
pub(crate) fn guarded<T>(function: &str, body: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(body)).unwrap_or_else(|payload| {
        let what = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".to_string());
        Err(PyRuntimeError::new_err(format!(
            "internal error in railvib._core.{function}: {what} (a bug: please report it with the inputs that caused it)"
        )))
    })
}

/// The dict made by `railvib.track._fe_params` (the `invert_*` keys only
/// with an invert, see [`InvertDict`]).
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
struct TrackDict {
    rail_bending_stiffness: f64,
    rail_mass_per_length: f64,
    rail_loss_factor: f64,
    pad_stiffness: f64,
    pad_loss_factor: f64,
    pad_dashpot: f64,
    sleeper_mass: f64,
    support_stiffness: f64,
    support_loss_factor: f64,
    support_dashpot: f64,
    sleeper_spacing: f64,
    element_length: f64,
    length: f64,
}

/// The `invert_*` keys of the track dict.
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
struct InvertDict {
    invert_bending_stiffness: f64,
    invert_mass_per_length: f64,
    invert_foundation_stiffness: f64,
    invert_loss_factor: f64,
    invert_foundation_loss_factor: f64,
}

/// Build the Rust track parameters from the dict made by `railvib.track._fe_params`.
pub(crate) fn track_params(d: &Bound<'_, PyDict>) -> PyResult<TrackParams> {
    const WHAT: &str = "track parameter ";
    let t: TrackDict = extract::from_dict(d, WHAT)?;
    let invert = match d.contains("invert_bending_stiffness")? {
        false => None,
        true => {
            let i: InvertDict = extract::from_dict(d, WHAT)?;
            Some(InvertParams {
                bending_stiffness: i.invert_bending_stiffness,
                mass_per_length: i.invert_mass_per_length,
                foundation_stiffness: i.invert_foundation_stiffness,
                loss_factor: i.invert_loss_factor,
                foundation_loss_factor: i.invert_foundation_loss_factor,
            })
        }
    };
    Ok(TrackParams {
        rail_bending_stiffness: t.rail_bending_stiffness,
        rail_mass_per_length: t.rail_mass_per_length,
        rail_loss_factor: t.rail_loss_factor,
        pad_stiffness: t.pad_stiffness,
        pad_loss_factor: t.pad_loss_factor,
        pad_dashpot: t.pad_dashpot,
        sleeper_mass: t.sleeper_mass,
        support_stiffness: t.support_stiffness,
        support_loss_factor: t.support_loss_factor,
        support_dashpot: t.support_dashpot,
        sleeper_spacing: t.sleeper_spacing,
        element_length: t.element_length,
        length: t.length,
        invert,
    })
}

fn damping_model(damping: &str, reference_frequency: Option<f64>) -> PyResult<DampingModel> {
    match damping {
        "hysteretic" => Ok(DampingModel::Hysteretic),
        "viscous" => {
            let f = reference_frequency.ok_or_else(|| {
                PyValueError::new_err("reference_frequency is required for damping='viscous'")
            })?;
            if !(f.is_finite() && f > 0.0) {
                return Err(PyValueError::new_err(format!(
                    "reference_frequency = {f}: must be finite and > 0 Hz"
                )));
            }
            Ok(DampingModel::Viscous { reference_angular_frequency: 2.0 * std::f64::consts::PI * f })
        }
        other => Err(PyValueError::new_err(format!(
            "damping = '{other}': must be 'hysteretic' or 'viscous'"
        ))),
    }
}

/// Receptance of the FE track (m/N), shape (n_f, n_response): unit vertical force
/// at `force_x`, rail displacement at each `response_x` (m along the rail).
#[pyfunction]
#[pyo3(signature = (params, frequencies, force_x, response_x, damping="hysteretic", reference_frequency=None))]
fn fe_track_receptance<'py>(
    py: Python<'py>,
    params: &Bound<'py, PyDict>,
    frequencies: PyReadonlyArray1<'py, f64>,
    force_x: f64,
    response_x: PyReadonlyArray1<'py, f64>,
    damping: &str,
    reference_frequency: Option<f64>,
) -> PyResult<Bound<'py, PyArray2<Complex64>>> {
    guarded("fe_track_receptance", || {
        let params = track_params(params)?;
        let model = damping_model(damping, reference_frequency)?;
        let omegas: Vec<f64> =
            frequencies.as_slice()?.iter().map(|f| 2.0 * std::f64::consts::PI * f).collect();
        let response_x: Vec<f64> = response_x.as_slice()?.to_vec();
        let rows = py.detach(move || -> Result<Vec<Vec<Complex64>>, CoreError> {
            let track = FeTrack::new(params)?;
            let load = track.rail_point(force_x)?;
            let responses = response_x
                .iter()
                .map(|&x| track.rail_point(x))
                .collect::<Result<Vec<_>, _>>()?;
            track.structure.harmonic_response(&omegas, &load, &responses, model)
        })?;
        PyArray2::from_vec2(py, &rows).map_err(|e| PyValueError::new_err(e.to_string()))
    })
}

/// Layout of the FE track: (rail node x, sleeper x), m.
#[pyfunction]
fn fe_track_layout(params: &Bound<'_, PyDict>) -> PyResult<(Vec<f64>, Vec<f64>)> {
    guarded("fe_track_layout", || {
        let track = FeTrack::new(track_params(params)?)?;
        let sleeper_x = track.sleeper_node.iter().map(|&n| track.node_x[n]).collect();
        Ok((track.node_x.clone(), sleeper_x))
    })
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    // Only the crate's own per-call pools run in parallel (see crate::parallel):
    // faer's high-level routines would otherwise start rayon's global pool,
    // which a forked child process cannot use.
    faer::set_global_parallelism(faer::Par::Seq);
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("GRAVITY", crate::vehicle::GRAVITY)?;
    m.add("RailvibError", py.get_type::<RailvibError>())?;
    m.add("SingularMatrixError", py.get_type::<SingularMatrixError>())?;
    m.add("ConvergenceError", py.get_type::<ConvergenceError>())?;
    m.add_function(wrap_pyfunction!(fe_track_receptance, m)?)?;
    m.add_function(wrap_pyfunction!(fe_track_layout, m)?)?;
    m.add_class::<timedomain::TimeDomainSimulation>()?;
    #[cfg(feature = "bem")] bem::register(m)?;
    #[cfg(feature = "bem")] febe::register(m)?;
    #[cfg(feature = "bem")] febe_matrix::register(m)?;
    fe25d::register(m)?;
    coupling::register(m)?;
    Ok(())
}
