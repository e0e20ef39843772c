//! Checks of the simulation: static equilibrium, rejected inputs, the mean load.

use super::*;
use crate::track_fe::FeTrack;
use crate::vehicle::VehicleModel;
use crate::track_fe::TrackParams;
use crate::vehicle::CarParams;

/// The thesis track with its loss factors, `length` long.
fn track(length: f64) -> FeTrack {
    FeTrack::new(TrackParams { rail_loss_factor: 0.2, support_loss_factor: 1.2, length, ..crate::track_fe::tests::params() }).unwrap()
}

/// The test car (for the timings).
#[cfg(feature = "timing")]
pub(super) fn car_params() -> CarParams {
    car()
}

/// The test options at `speed` (for the timings).
#[cfg(feature = "timing")]
pub(super) fn options_for(speed: f64) -> SimOptions {
    options(speed)
}

fn car() -> CarParams {
    crate::vehicle::tests::car(-8.0)
}

fn table() -> ContactTable {
    ContactTable {
        offsets: vec![0.0],
        positions: vec![0.0],
        c_h: vec![1.0e11],
        rolling_radius: vec![0.35],
        contact_angle: vec![0.0],
    }
}

fn options(speed: f64) -> SimOptions {
    SimOptions {
        speed,
        dt: 2e-4,
        beta: 0.25,
        gamma: 0.5,
        damping_reference_frequency: 63.0,
        front_position: 20.0,
        contact_damping: vec![0.0; 4],
        lateral_offset: 0.0,
        newton_tolerance: 1e-10,
        max_newton_iterations: 50,
        output_every: 1,
        rail_output_x: vec![15.0],
        max_frequency: 250.0,
        min_steps_per_period: 10.0,
        constant_loads: false,
        threads: 1,
    }
}

#[test]
fn contact_table_lookup_is_bilinear() {
    let t = ContactTable {
        offsets: vec![-0.01, 0.01],
        positions: vec![0.0, 10.0],
        c_h: vec![1.0, 2.0, 3.0, 4.0],
        rolling_radius: vec![0.35; 4],
        contact_angle: vec![0.0; 4],
    };
    t.validate().unwrap();
    let c = t.lookup(5.0, 0.0).c_h;
    assert!((c - 2.5).abs() < 1e-12, "{c}");
    assert!((t.lookup(-3.0, -1.0).c_h - 1.0).abs() < 1e-12);
    assert!((t.lookup(10.0, 0.005).c_h - 3.75).abs() < 1e-12);
}

#[test]
fn resting_train_stays_in_static_equilibrium() {
    let v = VehicleModel::new(&[car()]).unwrap();
    let mut sim = Simulation::new(track(30.48), v, table(), UniformProfile::default(), vec![], options(0.0)).unwrap();
    sim.advance(200).unwrap();
    let n_w = 4;
    let cf = &sim.records.contact_force;
    let last: Vec<f64> = (0..n_w).map(|w| cf.channel(w)[cf.len - 1]).collect();
    for (f, f0) in last.iter().zip(&sim.static_wheel_loads) {
        assert!((f - f0).abs() < 1e-6 * f0, "{f} vs {f0}");
    }
    let n_s = sim.track.sleeper_dof.len();
    let sf = &sim.records.sleeper_force;
    let total: f64 = (0..n_s).map(|s| sf.channel(s)[sf.len - 1]).sum();
    let weight = sim.vehicle.total_mass * crate::vehicle::GRAVITY;
    assert!((total - weight).abs() < 1e-6 * weight, "{total} vs {weight}");
}

#[test]
fn coarse_dt_and_wheel_off_the_rail_are_rejected() {
    let v = VehicleModel::new(&[car()]).unwrap();
    let mut o = options(10.0);
    o.dt = 1e-2;
    let err = Simulation::new(track(30.48), v.clone(), table(), UniformProfile::default(), vec![], o).err().unwrap();
    assert!(err.to_string().starts_with("dt = "), "{err}");
    let mut o = options(10.0);
    o.front_position = 5.0;
    let err = Simulation::new(track(30.48), v, table(), UniformProfile::default(), vec![], o).err().unwrap();
    assert!(err.to_string().contains("wheel position"), "{err}");
}

#[test]
fn moving_train_on_smooth_track_keeps_its_mean_load() {
    let v = VehicleModel::new(&[car()]).unwrap();
    let mut sim = Simulation::new(track(40.64), v, table(), UniformProfile::default(), vec![], options(10.0)).unwrap();
    sim.advance(4000).unwrap();
    let n = sim.records.n_records;
    let f0 = sim.static_wheel_loads[0];
    let mean: f64 = sim.records.contact_force.channel(0)[n / 2..n].iter().sum::<f64>() / (n - n / 2) as f64;
    assert!((mean - f0).abs() < 0.01 * f0, "{mean} vs {f0}");
}
