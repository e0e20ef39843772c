//! Bindings of the time-domain engine: `railvib._core.TimeDomainSimulation`.
//! Thin: the Python side (`railvib.timedomain`) prepares every input.

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use super::extract;
use crate::error::RailvibError as CoreError;
use crate::timedomain::{ContactTable, History, SimOptions, Simulation, UniformProfile};
use crate::track_fe::{FeTrack, RailJointParams};
use crate::vehicle::{BumpStopParams, CarParams, VehicleModel, WheelModeParams};

/// A count passed from Python as an int: >= 0 and representable.
fn non_negative_count(name: &str, value: i64) -> PyResult<usize> {
    usize::try_from(value).map_err(|_| PyValueError::new_err(format!("{name} = {value}: must be an integer >= 0")))
}

/// One car of `cars` (per rail), made by `railvib.timedomain._per_rail_cars`;
/// the `wheel_mode_*` keys (one value per mode) only when it has wheel modes.
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
struct CarDict<'py> {
    centre_offset: f64,
    body_mass: f64,
    body_pitch_inertia: f64,
    bogie_frame_mass: f64,
    bogie_pitch_inertia: f64,
    wheelset_mass: f64,
    bogie_spacing: f64,
    axle_spacing: f64,
    primary_stiffness: f64,
    primary_damping: f64,
    secondary_stiffness: f64,
    secondary_damping: f64,
    bump_stop_clearance: f64,
    /// 0: no bump stop.
    bump_stop_stiffness: f64,
    #[pyo3(default)]
    wheel_mode_frequencies: Option<PyReadonlyArray1<'py, f64>>,
    #[pyo3(default)]
    wheel_mode_masses: Option<PyReadonlyArray1<'py, f64>>,
    #[pyo3(default)]
    wheel_mode_damping_ratios: Option<PyReadonlyArray1<'py, f64>>,
    #[pyo3(default)]
    wheel_mode_amplitudes: Option<PyReadonlyArray1<'py, f64>>,
}

impl CarDict<'_> {
    /// The wheel modes: none without `wheel_mode_frequencies`, else one per
    /// frequency, with the other three keys of the same length.
    fn wheel_modes(&self, what: &str) -> PyResult<Vec<WheelModeParams>> {
        let Some(f) = &self.wheel_mode_frequencies else { return Ok(Vec::new()) };
        let f = f.as_array();
        let per_mode = |a: &Option<PyReadonlyArray1<'_, f64>>, key: &str| -> PyResult<Vec<f64>> {
            let a = a.as_ref().ok_or_else(|| PyValueError::new_err(format!("{what}{key} is missing")))?.as_array();
            if a.len() != f.len() {
                return Err(PyValueError::new_err(format!("{what}{key}: {} values for {} wheel_mode_frequencies: must have the same length", a.len(), f.len())));
            }
            Ok(a.to_vec())
        };
        let m = per_mode(&self.wheel_mode_masses, "wheel_mode_masses")?;
        let z = per_mode(&self.wheel_mode_damping_ratios, "wheel_mode_damping_ratios")?;
        let a = per_mode(&self.wheel_mode_amplitudes, "wheel_mode_amplitudes")?;
        Ok((0..f.len())
            .map(|k| WheelModeParams { natural_frequency: f[k], modal_mass: m[k], damping_ratio: z[k], mode_shape_amplitude: a[k] })
            .collect())
    }
}

fn car_params(c: &Bound<'_, PyDict>, what: &str) -> PyResult<CarParams> {
    let car: CarDict = extract::from_dict(c, what)?;
    let bump_stop = (car.bump_stop_stiffness > 0.0).then_some(BumpStopParams { clearance: car.bump_stop_clearance, stiffness: car.bump_stop_stiffness });
    Ok(CarParams {
        centre_offset: car.centre_offset,
        body_mass: car.body_mass,
        body_pitch_inertia: car.body_pitch_inertia,
        bogie_frame_mass: car.bogie_frame_mass,
        bogie_pitch_inertia: car.bogie_pitch_inertia,
        wheelset_mass: car.wheelset_mass,
        bogie_spacing: car.bogie_spacing,
        axle_spacing: car.axle_spacing,
        primary_stiffness: car.primary_stiffness,
        primary_damping: car.primary_damping,
        secondary_stiffness: car.secondary_stiffness,
        secondary_damping: car.secondary_damping,
        bump_stop,
        wheel_modes: car.wheel_modes(what)?,
    })
}

/// The rail joint dict.
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
struct JointDict {
    position: f64,
    gap: f64,
    clamp_bending_stiffness: f64,
    clamp_mass_per_length: f64,
    clamp_length: f64,
    bolt_stiffness: f64,
}

/// The contact table dict (`railvib.timedomain.ContactTable._core`).
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
struct ContactTableDict<'py> {
    offsets: PyReadonlyArray1<'py, f64>,
    positions: PyReadonlyArray1<'py, f64>,
    c_h: PyReadonlyArray1<'py, f64>,
    rolling_radius: PyReadonlyArray1<'py, f64>,
    contact_angle: PyReadonlyArray1<'py, f64>,
}

/// A profile dict (`railvib.timedomain._profile_dict`).
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
struct ProfileDict<'py> {
    start: f64,
    spacing: f64,
    values: PyReadonlyArray1<'py, f64>,
}

fn profile_of(d: &Bound<'_, PyDict>, what: &str) -> PyResult<UniformProfile> {
    let p: ProfileDict = extract::from_dict(d, what)?;
    Ok(UniformProfile { start: p.start, spacing: p.spacing, values: p.values.as_array().to_vec() })
}

/// The options dict of `railvib.timedomain.simulate` (counts as ints).
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
struct OptionsDict<'py> {
    speed: f64,
    dt: f64,
    beta: f64,
    gamma: f64,
    damping_reference_frequency: f64,
    front_position: f64,
    contact_damping: PyReadonlyArray1<'py, f64>,
    lateral_offset: f64,
    newton_tolerance: f64,
    max_newton_iterations: i64,
    output_every: i64,
    rail_output_x: PyReadonlyArray1<'py, f64>,
    max_frequency: f64,
    min_steps_per_period: f64,
    constant_loads: bool,
    threads: i64,
}

fn sim_options(d: &Bound<'_, PyDict>) -> PyResult<SimOptions> {
    let o: OptionsDict = extract::from_dict(d, "")?;
    Ok(SimOptions {
        speed: o.speed,
        dt: o.dt,
        beta: o.beta,
        gamma: o.gamma,
        damping_reference_frequency: o.damping_reference_frequency,
        front_position: o.front_position,
        contact_damping: o.contact_damping.as_array().to_vec(),
        lateral_offset: o.lateral_offset,
        newton_tolerance: o.newton_tolerance,
        max_newton_iterations: extract::count("", "max_newton_iterations", o.max_newton_iterations, 1, u32::MAX as usize)?,
        output_every: extract::count("", "output_every", o.output_every, 1, 1 << 40)?,
        rail_output_x: o.rail_output_x.as_array().to_vec(),
        max_frequency: o.max_frequency,
        min_steps_per_period: o.min_steps_per_period,
        constant_loads: o.constant_loads,
        threads: extract::count("", "threads", o.threads, 0, 2)?,
    })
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
            let params = super::track_params(track)?;
            let joint = match joint {
                None => None,
                Some(j) => {
                    let j: JointDict = extract::from_dict(j, "joint.")?;
                    Some(RailJointParams {
                        position: j.position,
                        gap: j.gap,
                        clamp_bending_stiffness: j.clamp_bending_stiffness,
                        clamp_mass_per_length: j.clamp_mass_per_length,
                        clamp_length: j.clamp_length,
                        bolt_stiffness: j.bolt_stiffness,
                    })
                }
            };
            let mut car_params = Vec::new();
            for (i, c) in cars.iter().enumerate() {
                let c = c.cast::<PyDict>().map_err(|_| PyValueError::new_err(format!("cars[{i}]: must be a dict")))?;
                car_params.push(self::car_params(c, &format!("cars[{i}]."))?);
            }
            let t: ContactTableDict = extract::from_dict(contact_table, "contact_table.")?;
            let table = ContactTable {
                offsets: t.offsets.as_array().to_vec(),
                positions: t.positions.as_array().to_vec(),
                c_h: t.c_h.as_array().to_vec(),
                rolling_radius: t.rolling_radius.as_array().to_vec(),
                contact_angle: t.contact_angle.as_array().to_vec(),
            };
            let rail = profile_of(rail_profile, "profile.")?;
            let mut wheels = Vec::new();
            for w in wheel_profiles.iter() {
                let w = w.cast::<PyDict>().map_err(|_| PyValueError::new_err("wheel_profiles: must be dicts"))?;
                wheels.push(profile_of(w, "profile.")?);
            }
            let opt = sim_options(options)?;
            let inner = py.detach(move || -> Result<Simulation, CoreError> {
                let track = FeTrack::with_joint(params, joint)?;
                let vehicle = VehicleModel::new(&car_params)?;
                Simulation::new(track, vehicle, table, rail, wheels, opt)
            })?;
            Ok(TimeDomainSimulation { inner })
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
