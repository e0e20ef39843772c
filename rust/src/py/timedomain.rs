//! Bindings of the time-domain engine: `railvib._core.TimeDomainSimulation`.
//! Thin: the Python side (`railvib.timedomain`) prepares every input.

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::error::RailvibError as CoreError;
use crate::timedomain::{ContactTable, History, SimOptions, Simulation, UniformProfile};
use crate::track_fe::{FeTrack, RailJointParams};
use crate::vehicle::{BumpStopParams, CarParams, VehicleModel, WheelModeParams};

fn f64_of(d: &Bound<'_, PyDict>, what: &str, key: &str) -> PyResult<f64> {
    match d.get_item(key)? {
        Some(v) => v
            .extract::<f64>()
            .map_err(|_| PyValueError::new_err(format!("{what}{key} = {v}: must be a real number"))),
        None => Err(PyValueError::new_err(format!("{what}{key} is missing"))),
    }
}

/// A whole number in `[lo, hi]` (passed as a float in the options dict).
fn count_of(d: &Bound<'_, PyDict>, what: &str, key: &str, lo: usize, hi: usize) -> PyResult<usize> {
    let v = f64_of(d, what, key)?;
    if !(v.is_finite() && v.fract() == 0.0 && v >= lo as f64 && v <= hi as f64) {
        return Err(PyValueError::new_err(format!("{what}{key} = {v}: must be a whole number in [{lo}, {hi}]")));
    }
    Ok(v as usize)
}

/// A count passed from Python as an int: >= 0 and representable.
fn non_negative_count(name: &str, value: i64) -> PyResult<usize> {
    usize::try_from(value).map_err(|_| PyValueError::new_err(format!("{name} = {value}: must be an integer >= 0")))
}

fn vec_of(d: &Bound<'_, PyDict>, what: &str, key: &str) -> PyResult<Vec<f64>> {
    match d.get_item(key)? {
        Some(v) => {
            let arr: PyReadonlyArray1<'_, f64> = v.extract().map_err(|_| {
                PyValueError::new_err(format!("{what}{key}: must be a 1-D float64 numpy array"))
            })?;
            Ok(arr.as_array().to_vec())
        }
        None => Err(PyValueError::new_err(format!("{what}{key} is missing"))),
    }
}

fn profile_of(d: &Bound<'_, PyDict>) -> PyResult<UniformProfile> {
    Ok(UniformProfile {
        start: f64_of(d, "profile.", "start")?,
        spacing: f64_of(d, "profile.", "spacing")?,
        values: vec_of(d, "profile.", "values")?,
    })
}

/// Build the simulation from the dicts prepared by `railvib.timedomain.simulate`.
#[allow(clippy::too_many_arguments)]
fn build(
    py: Python<'_>,
    track: &Bound<'_, PyDict>,
    cars: &Bound<'_, PyList>,
    contact_table: &Bound<'_, PyDict>,
    rail_profile: &Bound<'_, PyDict>,
    wheel_profiles: &Bound<'_, PyList>,
    options: &Bound<'_, PyDict>,
    joint: Option<&Bound<'_, PyDict>>,
) -> PyResult<TimeDomainSimulation> {
    let params = super::track_params(track)?;
    let joint = match joint {
        None => None,
        Some(j) => Some(RailJointParams {
            position: f64_of(j, "joint.", "position")?,
            gap: f64_of(j, "joint.", "gap")?,
            clamp_bending_stiffness: f64_of(j, "joint.", "clamp_bending_stiffness")?,
            clamp_mass_per_length: f64_of(j, "joint.", "clamp_mass_per_length")?,
            clamp_length: f64_of(j, "joint.", "clamp_length")?,
            bolt_stiffness: f64_of(j, "joint.", "bolt_stiffness")?,
        }),
    };
    let mut car_params = Vec::new();
    for (i, c) in cars.iter().enumerate() {
        let c = c.cast::<PyDict>().map_err(|_| PyValueError::new_err(format!("cars[{i}]: must be a dict")))?;
        let what = format!("cars[{i}].");
        let clearance = f64_of(c, &what, "bump_stop_clearance")?;
        let bs_k = f64_of(c, &what, "bump_stop_stiffness")?;
        let wheel_modes = if c.get_item("wheel_mode_frequencies")?.is_some() {
            let f = vec_of(c, &what, "wheel_mode_frequencies")?;
            let m = vec_of(c, &what, "wheel_mode_masses")?;
            let z = vec_of(c, &what, "wheel_mode_damping_ratios")?;
            let a = vec_of(c, &what, "wheel_mode_amplitudes")?;
            if m.len() != f.len() || z.len() != f.len() || a.len() != f.len() {
                return Err(PyValueError::new_err(format!("{what}wheel_mode_*: must have the same length")));
            }
            (0..f.len())
                .map(|k| WheelModeParams { natural_frequency: f[k], modal_mass: m[k], damping_ratio: z[k], mode_shape_amplitude: a[k] })
                .collect()
        } else {
            Vec::new()
        };
        car_params.push(CarParams {
            centre_offset: f64_of(c, &what, "centre_offset")?,
            body_mass: f64_of(c, &what, "body_mass")?,
            body_pitch_inertia: f64_of(c, &what, "body_pitch_inertia")?,
            bogie_frame_mass: f64_of(c, &what, "bogie_frame_mass")?,
            bogie_pitch_inertia: f64_of(c, &what, "bogie_pitch_inertia")?,
            wheelset_mass: f64_of(c, &what, "wheelset_mass")?,
            bogie_spacing: f64_of(c, &what, "bogie_spacing")?,
            axle_spacing: f64_of(c, &what, "axle_spacing")?,
            primary_stiffness: f64_of(c, &what, "primary_stiffness")?,
            primary_damping: f64_of(c, &what, "primary_damping")?,
            secondary_stiffness: f64_of(c, &what, "secondary_stiffness")?,
            secondary_damping: f64_of(c, &what, "secondary_damping")?,
            bump_stop: if bs_k > 0.0 { Some(BumpStopParams { clearance, stiffness: bs_k }) } else { None },
            wheel_modes,
        });
    }
    let table = ContactTable {
        offsets: vec_of(contact_table, "contact_table.", "offsets")?,
        positions: vec_of(contact_table, "contact_table.", "positions")?,
        c_h: vec_of(contact_table, "contact_table.", "c_h")?,
        rolling_radius: vec_of(contact_table, "contact_table.", "rolling_radius")?,
        contact_angle: vec_of(contact_table, "contact_table.", "contact_angle")?,
    };
    let rail = profile_of(rail_profile)?;
    let mut wheels = Vec::new();
    for w in wheel_profiles.iter() {
        let w = w.cast::<PyDict>().map_err(|_| PyValueError::new_err("wheel_profiles: must be dicts"))?;
        wheels.push(profile_of(w)?);
    }
    let opt = SimOptions {
        speed: f64_of(options, "", "speed")?,
        dt: f64_of(options, "", "dt")?,
        beta: f64_of(options, "", "beta")?,
        gamma: f64_of(options, "", "gamma")?,
        damping_reference_frequency: f64_of(options, "", "damping_reference_frequency")?,
        front_position: f64_of(options, "", "front_position")?,
        contact_damping: vec_of(options, "", "contact_damping")?,
        lateral_offset: f64_of(options, "", "lateral_offset")?,
        newton_tolerance: f64_of(options, "", "newton_tolerance")?,
        max_newton_iterations: count_of(options, "", "max_newton_iterations", 1, u32::MAX as usize)?,
        output_every: count_of(options, "", "output_every", 1, 1 << 40)?,
        rail_output_x: vec_of(options, "", "rail_output_x")?,
        max_frequency: f64_of(options, "", "max_frequency")?,
        min_steps_per_period: f64_of(options, "", "min_steps_per_period")?,
        constant_loads: f64_of(options, "", "constant_loads")? != 0.0,
        threads: count_of(options, "", "threads", 0, 2)?,
    };
    let inner = py.detach(move || -> Result<Simulation, CoreError> {
        let track = FeTrack::with_joint(params, joint)?;
        let vehicle = VehicleModel::new(&car_params)?;
        Simulation::new(track, vehicle, table, rail, wheels, opt)
    })?;
    Ok(TimeDomainSimulation { inner })
}

/// A time-domain pass-by: built in static equilibrium, advanced in chunks.
#[pyclass(module = "railvib._core")]
pub struct TimeDomainSimulation {
    inner: Simulation,
}

#[pymethods]
impl TimeDomainSimulation {
    #[new]
    #[pyo3(signature = (track, cars, contact_table, rail_profile, wheel_profiles, options, joint=None))]
    fn new(
        py: Python<'_>,
        track: &Bound<'_, PyDict>,
        cars: &Bound<'_, PyList>,
        contact_table: &Bound<'_, PyDict>,
        rail_profile: &Bound<'_, PyDict>,
        wheel_profiles: &Bound<'_, PyList>,
        options: &Bound<'_, PyDict>,
        joint: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        super::guarded("TimeDomainSimulation", || {
            build(py, track, cars, contact_table, rail_profile, wheel_profiles, options, joint)
        })
    }

    /// Reserve room for `n_records` more records (call once with the run's
    /// total so that the histories are never re-laid out).
    fn reserve(&mut self, n_records: i64) -> PyResult<()> {
        let n = non_negative_count("n_records", n_records)?;
        super::guarded("TimeDomainSimulation.reserve", || Ok(self.inner.reserve_records(n)?))
    }

    /// Advance `n_steps` time steps with the GIL released.
    fn advance(&mut self, py: Python<'_>, n_steps: i64) -> PyResult<()> {
        let n = non_negative_count("n_steps", n_steps)?;
        let sim = &mut self.inner;
        super::guarded("TimeDomainSimulation.advance", || Ok(py.detach(move || sim.advance(n))?))
    }

    #[getter]
    fn step(&self) -> usize {
        self.inner.step
    }

    #[getter]
    fn n_dofs(&self) -> (usize, usize) {
        (self.inner.track.structure.n_dofs, self.inner.vehicle.n_dofs)
    }

    /// Recorded histories and layout as a dict of numpy arrays, histories
    /// `(n_channels, n_records)`.  The histories are moved out (no copy): a
    /// second call returns them empty.
    fn results<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        super::guarded("TimeDomainSimulation.results", || self.results_dict(py))
    }
}

impl TimeDomainSimulation {
    fn results_dict<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = &mut self.inner;
        let r = &mut s.records;
        let n = r.n_records;
        let d = PyDict::new(py);
        let put2 = |key: &str, h: &mut History| -> PyResult<()> {
            let rows = h.n_channels;
            let arr = PyArray1::from_vec(py, h.take()).reshape([rows, n])?;
            d.set_item(key, arr)
        };
        put2("contact_force", &mut r.contact_force)?;
        put2("penetration", &mut r.penetration)?;
        put2("sleeper_force", &mut r.sleeper_force)?;
        put2("rail_displacement", &mut r.rail_displacement)?;
        put2("rail_velocity", &mut r.rail_velocity)?;
        put2("vehicle_acceleration", &mut r.vehicle_acceleration)?;
        put2("vehicle_displacement", &mut r.vehicle_displacement)?;
        put2("bump_stop_force", &mut r.bump_stop_force)?;
        d.set_item("time", PyArray1::from_vec(py, std::mem::take(&mut r.time)))?;
        d.set_item("newton_iterations", PyArray1::from_vec(py, std::mem::take(&mut r.newton_iterations)))?;
        r.n_records = 0;
        let s = &self.inner;
        d.set_item("static_wheel_loads", PyArray1::from_vec(py, s.static_wheel_loads.clone()))?;
        let sleeper_x: Vec<f64> = s.track.sleeper_node.iter().map(|&k| s.track.node_x[k]).collect();
        d.set_item("sleeper_positions", PyArray1::from_vec(py, sleeper_x))?;
        let wheel0: Vec<f64> = (0..s.n_wheels()).map(|i| s.wheel_position(i, 0.0)).collect();
        d.set_item("wheel_start", PyArray1::from_vec(py, wheel0))?;
        d.set_item("vehicle_mass", PyArray1::from_vec(py, s.vehicle.mass.as_slice().to_vec()))?;
        d.set_item("wheel_dof", s.vehicle.wheel_dof.clone())?;
        d.set_item("track_length", s.track.length())?;
        d.set_item("n_track_dofs", s.track.structure.n_dofs)?;
        Ok(d)
    }
}
