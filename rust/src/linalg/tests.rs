//! Checks of the banded and twisted kernels against faer's sparse Cholesky
//! on FE track matrices (with a rail joint, whose dofs are appended at the
//! end, so that the natural ordering is not banded).

use super::banded::{rcm_order, Banded};
use super::twisted::TwistedStep;
use crate::fe::{to_sparse, Triplets};
use crate::track_fe::{FeTrack, TrackParams};
use faer::linalg::solvers::Solve;
use faer::sparse::SparseColMat;
use faer::{Mat, Side};

/// CSC matrix-vector product `y += A x` (compact CSC): the reference product.
pub(crate) fn spmv_add(a: &SparseColMat<usize, f64>, x: &[f64], y: &mut [f64]) {
    let sym = a.symbolic();
    let cp = sym.col_ptr();
    let ri = sym.row_idx();
    let val = a.val();
    for j in 0..x.len() {
        let xj = x[j];
        if xj == 0.0 {
            continue;
        }
        for p in cp[j]..cp[j + 1] {
            y[ri[p]] += val[p] * xj;
        }
    }
}

#[test]
fn banded_solve_and_product_agree_with_faer() {
    // A track with pad springs and a joint (dofs appended at the end, so the
    // natural ordering is not banded): RCM + band Cholesky = faer's sparse solve.
    let track = FeTrack::with_joint(TrackParams {
        rail_bending_stiffness: 3.3e6, rail_mass_per_length: 42.8, rail_loss_factor: 0.2,
        pad_stiffness: 3e8, pad_loss_factor: 0.1, pad_dashpot: 0.0, sleeper_mass: 70.0,
        support_stiffness: 7e7, support_loss_factor: 1.2, support_dashpot: 0.0,
        sleeper_spacing: 1.016, element_length: 0.254, length: 20.32, invert: None,
    }, Some(crate::track_fe::RailJointParams {
        position: 10.414, gap: 0.003, clamp_bending_stiffness: 4.6e5, clamp_mass_per_length: 30.0,
        clamp_length: 0.6, bolt_stiffness: 1e9,
    })).unwrap();
    let n = track.structure.n_dofs;
    let mut eff = track.structure.stiffness_triplets();
    eff.extend(track.structure.mass_triplets().iter().map(|&(i, j, v)| (i, j, 4e8 * v)));
    let perm = rcm_order(n, &eff);
    let mut b = Banded::assemble(n, &eff, &perm);
    assert!(b.bw < 12, "bandwidth {}", b.bw);
    let x: Vec<f64> = (0..n).map(|i| ((i * 7919) % 13) as f64 - 6.0).collect();
    // Product.
    let a = to_sparse(n, &eff).unwrap();
    let mut y_ref = vec![0.0; n];
    spmv_add(&a, &x, &mut y_ref);
    let xp: Vec<f64> = perm.iter().map(|&i| x[i]).collect();
    let mut yp = vec![0.0; n];
    b.mul_add(&xp, &mut yp);
    for (k, &i) in perm.iter().enumerate() {
        assert!((yp[k] - y_ref[i]).abs() <= 1e-9 * y_ref.iter().fold(0.0f64, |m, v| m.max(v.abs())));
    }
    // The fused per-step kernel (product + both sweeps) = mul_add2 + solve,
    // for this bandwidth, for bandwidth 3 (rigid pads) and for the general path.
    let check_fused = |eff: &Triplets<f64>, m: &Triplets<f64>, c: &Triplets<f64>, n: usize, force_general: bool| {
        let perm = rcm_order(n, eff);
        let mut e = Banded::assemble(n, eff, &perm);
        let mb = Banded::assemble_with_bandwidth(n, m, &perm, e.bw);
        let cb = Banded::assemble_with_bandwidth(n, c, &perm, e.bw);
        let mut fs = TwistedStep::new(n, e.bw, &mb.band, &cb.band, &e.band).unwrap();
        e.factorise().unwrap();
        let k = [4e8, 2e4, 4e4, 1.0, 1.0, 0.0];
        let u: Vec<f64> = (0..n).map(|i| 1e-4 * (((i * 31) % 17) as f64 - 8.0)).collect();
        let v: Vec<f64> = (0..n).map(|i| 1e-2 * (((i * 7) % 5) as f64 - 2.0)).collect();
        let a: Vec<f64> = (0..n).map(|i| ((i * 3) % 11) as f64 - 5.0).collect();
        let h1: Vec<f64> = (0..n).map(|i| k[0] * u[i] + k[2] * v[i] + k[3] * a[i]).collect();
        let h2: Vec<f64> = (0..n).map(|i| k[1] * u[i] + k[4] * v[i] + k[5] * a[i]).collect();
        let mut r = vec![0.0; n];
        Banded::mul_add2(&mb, &h1, &cb, &h2, &mut r);
        e.solve(&mut r);
        for fused in [false, true] {
            let mut out = vec![0.0; n];
            match (force_general, fused) {
                (true, _) => fs.run_general::<false>(k, &u, &v, &a, &mut out),
                (false, false) => fs.run::<false>(k, &u, &v, &a, &mut out),
                (false, true) => fs.run::<true>(k, &u, &v, &a, &mut out),
            }
            let scale = r.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            for (x, y) in out.iter().zip(&r) {
                assert!((x - y).abs() <= 1e-12 * scale, "bw {}: {x} vs {y}", e.bw);
            }
        }
        e.bw
    };
    let m_trip = track.structure.mass_triplets();
    let c_trip = track.structure.damping_triplets(crate::fe::DampingModel::Viscous { reference_angular_frequency: 400.0 });
    check_fused(&eff, &m_trip, &c_trip, n, false);
    check_fused(&eff, &m_trip, &c_trip, n, true);
    let plain = FeTrack::new(TrackParams {
        rail_bending_stiffness: 3.3e6, rail_mass_per_length: 42.8, rail_loss_factor: 0.2,
        pad_stiffness: f64::INFINITY, pad_loss_factor: 0.0, pad_dashpot: 0.0, sleeper_mass: 70.0,
        support_stiffness: 7e7, support_loss_factor: 1.2, support_dashpot: 0.0,
        sleeper_spacing: 1.016, element_length: 0.254, length: 20.32, invert: None,
    }).unwrap();
    let np_ = plain.structure.n_dofs;
    let mut eff_p = plain.structure.stiffness_triplets();
    let m_p = plain.structure.mass_triplets();
    eff_p.extend(m_p.iter().map(|&(i, j, v)| (i, j, 4e8 * v)));
    let c_p = plain.structure.damping_triplets(crate::fe::DampingModel::Viscous { reference_angular_frequency: 400.0 });
    assert_eq!(check_fused(&eff_p, &m_p, &c_p, np_, false), 3);
    // Solve.
    b.factorise().unwrap();
    let llt = a.sp_cholesky(Side::Lower).unwrap();
    let mut r = Mat::<f64>::zeros(n, 1);
    for i in 0..n { r[(i, 0)] = x[i]; }
    llt.solve_in_place(r.as_mut());
    let mut sp = xp.clone();
    b.solve(&mut sp);
    let scale = (0..n).fold(0.0f64, |m, i| m.max(r[(i, 0)].abs()));
    for (k, &i) in perm.iter().enumerate() {
        assert!((sp[k] - r[(i, 0)]).abs() <= 1e-10 * scale, "{} vs {}", sp[k], r[(i, 0)]);
    }
}
