//! Timings of the step components and of whole steps (behind the `timing`
//! feature): `cargo test --release --features timing -- --ignored --nocapture steps_per_second`.

use super::*;
use crate::fe::to_sparse;
use crate::linalg::banded::{rcm_order, Banded};
use crate::linalg::tests::spmv_add;
use crate::track_fe::FeTrack;
use crate::vehicle::VehicleModel;
use faer::linalg::solvers::Solve;
use faer::{Mat, Side};
use crate::track_fe::TrackParams;

/// The thesis track: 153 sleepers, rigid pads.
fn thesis_track() -> FeTrack {
    FeTrack::new(TrackParams {
        rail_bending_stiffness: 2.06e11 * 1.602e-5, rail_mass_per_length: 42.8, rail_loss_factor: 0.2,
        pad_stiffness: f64::INFINITY, pad_loss_factor: 0.0, pad_dashpot: 0.0, sleeper_mass: 70.0,
        support_stiffness: 7e7, support_loss_factor: 1.2, support_dashpot: 0.0,
        sleeper_spacing: 1.016, element_length: 0.508, length: 152.0 * 1.016, invert: None,
    }).unwrap()
}

#[test]
#[ignore]
fn time_components() {
    let track = thesis_track();
    let n = track.structure.n_dofs;
    let k = track.structure.stiffness_triplets();
    let m = track.structure.mass_triplets();
    let mut eff = k.clone();
    eff.extend(m.iter().map(|&(i, j, v)| (i, j, 1e8 * v)));
    let llt = to_sparse(n, &eff).unwrap().sp_cholesky(Side::Lower).unwrap();
    let ms = to_sparse(n, &m).unwrap();
    let mut rhs = Mat::<f64>::zeros(n, 1);
    let x = vec![1.0; n];
    let t = std::time::Instant::now();
    for _ in 0..10000 {
        for i in 0..n { rhs[(i, 0)] = 1.0; }
        llt.solve_in_place(rhs.as_mut());
    }
    eprintln!("solve: {:.2} us", t.elapsed().as_secs_f64() * 100.0);
    let mut y = vec![0.0; n];
    let t = std::time::Instant::now();
    for _ in 0..10000 {
        y.iter_mut().for_each(|v| *v = 0.0);
        spmv_add(&ms, &x, &mut y);
    }
    eprintln!("spmv: {:.2} us", t.elapsed().as_secs_f64() * 100.0);
    let perm = rcm_order(n, &eff);
    let mut b = Banded::assemble(n, &eff, &perm);
    b.factorise().unwrap();
    let mut w = vec![1.0; n];
    let t = std::time::Instant::now();
    for _ in 0..10000 {
        w.iter_mut().for_each(|v| *v = 1.0);
        b.solve(&mut w);
    }
    eprintln!("banded solve: {:.2} us (bw {})", t.elapsed().as_secs_f64() * 100.0, b.bw);
    let mb = Banded::assemble(n, &m, &perm);
    let t = std::time::Instant::now();
    for _ in 0..10000 {
        y.iter_mut().for_each(|v| *v = 0.0);
        mb.mul_add(&x, &mut y);
    }
    eprintln!("banded mul: {:.2} us", t.elapsed().as_secs_f64() * 100.0);
}

/// Per-step time of the thesis-size case (3 cars, 153 sleepers, rough rail):
/// `cargo test --release -- --ignored steps_per_second --nocapture`.
#[test]
#[ignore]
fn steps_per_second() {
    let track = thesis_track();
    let cars: Vec<crate::vehicle::CarParams> = (0..3).map(|c| {
        let mut p = super::tests::car_params();
        p.centre_offset = -8.0 - 16.0 * c as f64;
        p
    }).collect();
    let v = VehicleModel::new(&cars).unwrap();
    let n_w = v.n_wheels();
    let values: Vec<f64> = (0..40000).map(|i| 1e-5 * ((i as f64 * 0.37).sin() + 0.3 * (i as f64 * 2.1).sin())).collect();
    let profile = UniformProfile { start: 0.0, spacing: 0.005, values };
    let mut o = super::tests::options_for(13.9);
    o.dt = 1e-4;
    o.front_position = 58.0;
    o.contact_damping = vec![0.0; n_w];
    o.newton_tolerance = 1e-8;
    if let Ok(e) = std::env::var("RAILVIB_OUTPUT_EVERY") { o.output_every = e.parse().unwrap(); }
    if let Ok(e) = std::env::var("RAILVIB_THREADS") { o.threads = e.parse().unwrap(); }
    let table = ContactTable { offsets: vec![0.0], positions: vec![0.0], c_h: vec![1.0e11], rolling_radius: vec![0.35], contact_angle: vec![0.0] };
    let mut sim = Simulation::new(track, v, table, profile, vec![], o).unwrap();
    let n = 30000;
    let t = std::time::Instant::now();
    sim.advance(n).unwrap();
    eprintln!("{:.2} us per step (n {}, bw {}, z entries {})", t.elapsed().as_secs_f64() * 1e6 / n as f64, sim.track.structure.n_dofs, sim.free_step.bandwidth(), sim.kin.z_cols.len());
}
