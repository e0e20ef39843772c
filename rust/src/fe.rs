//! Finite-element assembly of beam-and-spring structures.
//!
//! A [`Structure`] is a set of degrees of freedom joined by Euler-Bernoulli beam
//! elements (Hermite cubics: transverse displacement and rotation at each end),
//! springs (between two dofs or from a dof to rigid ground) and point masses.
//! The same assembly serves the frequency-domain track receptance and the
//! time-domain Newmark stepping, so the track is written once.
//!
//! Damping: every beam and spring carries a loss factor (hysteretic damping,
//! complex stiffness `k (1 + i eta)`, frequency domain only) and springs may carry
//! a viscous dashpot `c`.  [`DampingModel::Viscous`] turns loss factors into
//! equivalent dashpots `c = eta k / omega_ref` (stiffness-proportional for the
//! beams), which is what a time-domain integration can use.

use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::{SparseColMat, Triplet};
use faer::linalg::solvers::Solve;
use faer::Mat;
use num_complex::Complex64;
use rayon::prelude::*;

use crate::error::{require_non_negative, require_positive, RailvibError, Result};

/// An Euler-Bernoulli beam element between two nodes.
#[derive(Clone, Debug, PartialEq)]
pub struct Beam {
    /// Global dofs `[w_a, theta_a, w_b, theta_b]`.
    pub dofs: [usize; 4],
    /// Element length, m.
    pub length: f64,
    /// Bending stiffness E I, N m^2.
    pub bending_stiffness: f64,
    /// Mass per unit length, kg/m.
    pub mass_per_length: f64,
    /// Loss factor (hysteretic).
    pub loss_factor: f64,
}

/// A spring (with optional dashpot) between two dofs, or from a dof to ground.
#[derive(Clone, Debug, PartialEq)]
pub struct Spring {
    pub dof_a: usize,
    /// `None`: the other end is fixed (rigid ground).
    pub dof_b: Option<usize>,
    /// Stiffness, N/m.
    pub stiffness: f64,
    /// Loss factor (hysteretic).
    pub loss_factor: f64,
    /// Viscous damping coefficient, N s/m.
    pub dashpot: f64,
}

/// How damping enters the dynamic stiffness.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DampingModel {
    /// Complex stiffness `k (1 + i eta)` plus any explicit dashpots.
    Hysteretic,
    /// Loss factors converted to dashpots `eta k / omega_ref` (plus explicit dashpots).
    Viscous { reference_angular_frequency: f64 },
}

/// Element stiffness matrix of a Hermite-cubic EB beam, dofs (w1, th1, w2, th2).
pub fn beam_stiffness_matrix(length: f64, bending_stiffness: f64) -> [[f64; 4]; 4] {
    let l = length;
    let c = bending_stiffness / (l * l * l);
    [
        [12.0 * c, 6.0 * l * c, -12.0 * c, 6.0 * l * c],
        [6.0 * l * c, 4.0 * l * l * c, -6.0 * l * c, 2.0 * l * l * c],
        [-12.0 * c, -6.0 * l * c, 12.0 * c, -6.0 * l * c],
        [6.0 * l * c, 2.0 * l * l * c, -6.0 * l * c, 4.0 * l * l * c],
    ]
}

/// Consistent mass matrix of a Hermite-cubic EB beam, dofs (w1, th1, w2, th2).
pub fn beam_mass_matrix(length: f64, mass_per_length: f64) -> [[f64; 4]; 4] {
    let l = length;
    let c = mass_per_length * l / 420.0;
    [
        [156.0 * c, 22.0 * l * c, 54.0 * c, -13.0 * l * c],
        [22.0 * l * c, 4.0 * l * l * c, 13.0 * l * c, -3.0 * l * l * c],
        [54.0 * c, 13.0 * l * c, 156.0 * c, -22.0 * l * c],
        [-13.0 * l * c, -3.0 * l * l * c, -22.0 * l * c, 4.0 * l * l * c],
    ]
}

/// Hermite shape functions of transverse displacement at local coordinate
/// `xi = s / length` in [0, 1]: `w(s) = N . [w1, th1, w2, th2]`.
pub fn hermite_shape(xi: f64, length: f64) -> [f64; 4] {
    let x2 = xi * xi;
    let x3 = x2 * xi;
    [
        1.0 - 3.0 * x2 + 2.0 * x3,
        length * (xi - 2.0 * x2 + x3),
        3.0 * x2 - 2.0 * x3,
        length * (x3 - x2),
    ]
}

/// A linear structure of beams, springs and point masses.
#[derive(Clone, Debug, Default)]
pub struct Structure {
    pub n_dofs: usize,
    pub beams: Vec<Beam>,
    pub springs: Vec<Spring>,
    /// `(dof, mass in kg)`.
    pub masses: Vec<(usize, f64)>,
}

/// A sparse matrix as triplets `(row, col, value)`; duplicates are summed.
pub type Triplets<T> = Vec<(usize, usize, T)>;

impl Structure {
    pub fn new(n_dofs: usize) -> Self {
        Structure { n_dofs, ..Default::default() }
    }

    fn check_dof(&self, what: &str, dof: usize) -> Result<()> {
        if dof < self.n_dofs {
            Ok(())
        } else {
            Err(RailvibError::invalid(what, dof, &format!("dof index must be < {}", self.n_dofs)))
        }
    }

    pub fn add_beam(&mut self, beam: Beam) -> Result<()> {
        require_positive("beam length", beam.length)?;
        require_positive("bending_stiffness", beam.bending_stiffness)?;
        require_positive("mass_per_length", beam.mass_per_length)?;
        require_non_negative("rail loss_factor", beam.loss_factor)?;
        for d in beam.dofs {
            self.check_dof("beam dof", d)?;
        }
        self.beams.push(beam);
        Ok(())
    }

    pub fn add_spring(&mut self, spring: Spring) -> Result<()> {
        require_positive("spring stiffness", spring.stiffness)?;
        require_non_negative("spring loss_factor", spring.loss_factor)?;
        require_non_negative("spring dashpot", spring.dashpot)?;
        self.check_dof("spring dof", spring.dof_a)?;
        if let Some(b) = spring.dof_b {
            self.check_dof("spring dof", b)?;
        }
        self.springs.push(spring);
        Ok(())
    }

    pub fn add_mass(&mut self, dof: usize, mass: f64) -> Result<()> {
        require_positive("mass", mass)?;
        self.check_dof("mass dof", dof)?;
        self.masses.push((dof, mass));
        Ok(())
    }

    /// Stiffness triplets, each term scaled by `scale(loss_factor)`; e.g. the
    /// real stiffness with `|_| 1.0`, the hysteretic part with `|eta| eta`.
    fn stiffness_scaled<T, F>(&self, scale: F, out: &mut Triplets<T>)
    where
        T: Copy + std::ops::Mul<f64, Output = T> + std::ops::Neg<Output = T>,
        F: Fn(f64) -> T,
    {
        for beam in &self.beams {
            let k = beam_stiffness_matrix(beam.length, beam.bending_stiffness);
            let s = scale(beam.loss_factor);
            for (i, &di) in beam.dofs.iter().enumerate() {
                for (j, &dj) in beam.dofs.iter().enumerate() {
                    out.push((di, dj, s * k[i][j]));
                }
            }
        }
        for spring in &self.springs {
            let s = scale(spring.loss_factor);
            push_spring(out, spring.dof_a, spring.dof_b, s * spring.stiffness);
        }
    }

    /// Real stiffness matrix K (no damping), triplets.
    pub fn stiffness_triplets(&self) -> Triplets<f64> {
        let mut out = Vec::new();
        self.stiffness_scaled(|_| 1.0, &mut out);
        out
    }

    /// Mass matrix M (consistent for beams, lumped point masses), triplets.
    pub fn mass_triplets(&self) -> Triplets<f64> {
        let mut out = Vec::new();
        for beam in &self.beams {
            let m = beam_mass_matrix(beam.length, beam.mass_per_length);
            for (i, &di) in beam.dofs.iter().enumerate() {
                for (j, &dj) in beam.dofs.iter().enumerate() {
                    out.push((di, dj, m[i][j]));
                }
            }
        }
        for &(d, m) in &self.masses {
            out.push((d, d, m));
        }
        out
    }

    /// Viscous damping matrix C under `model` (explicit dashpots, plus
    /// `eta K / omega_ref` for the viscous model), triplets.
    pub fn damping_triplets(&self, model: DampingModel) -> Triplets<f64> {
        let mut out = Vec::new();
        for spring in &self.springs {
            if spring.dashpot > 0.0 {
                push_spring(&mut out, spring.dof_a, spring.dof_b, spring.dashpot);
            }
        }
        if let DampingModel::Viscous { reference_angular_frequency } = model {
            self.stiffness_scaled(|eta| eta / reference_angular_frequency, &mut out);
        }
        out
    }

    /// Dynamic stiffness D(omega) = K_h - omega^2 M + i omega C, triplets, where
    /// K_h = sum k (1 + i eta) for the hysteretic model and K for the viscous one.
    /// The sparsity pattern does not depend on omega (zeros are kept).
    pub fn dynamic_stiffness_triplets(&self, omega: f64, model: DampingModel) -> Triplets<Complex64> {
        let mut out: Triplets<Complex64> = Vec::new();
        match model {
            DampingModel::Hysteretic => {
                self.stiffness_scaled(|eta| Complex64::new(1.0, eta), &mut out)
            }
            DampingModel::Viscous { .. } => {
                self.stiffness_scaled(|_| Complex64::new(1.0, 0.0), &mut out)
            }
        }
        for (i, j, m) in self.mass_triplets() {
            out.push((i, j, Complex64::new(-omega * omega * m, 0.0)));
        }
        // Always include the damping pattern (even if zero) so that the pattern
        // is the same for every frequency and damping model.
        for (i, j, c) in self.damping_triplets(model) {
            out.push((i, j, Complex64::new(0.0, omega * c)));
        }
        out
    }

    /// Harmonic response: for each angular frequency, the displacement
    /// `r_j^T D(omega)^{-1} l` for every response vector `r_j`, with the load
    /// vector `l` (both as sparse `(dof, weight)` lists, e.g. Hermite shape
    /// functions of a point on a beam).  Returns `[n_omega][n_response]`.
    ///
    /// Frequencies are spread over a pool of the call's own ([`crate::parallel`]); each solve is sequential.
    pub fn harmonic_response(
        &self,
        angular_frequencies: &[f64],
        load: &[(usize, f64)],
        responses: &[Vec<(usize, f64)>],
        model: DampingModel,
    ) -> Result<Vec<Vec<Complex64>>> {
        for &w in angular_frequencies {
            if !(w.is_finite() && w >= 0.0) {
                return Err(RailvibError::invalid("angular frequency", w, "must be finite and >= 0"));
            }
        }
        for &(d, _) in load.iter().chain(responses.iter().flatten()) {
            self.check_dof("load/response dof", d)?;
        }
        if let DampingModel::Viscous { reference_angular_frequency } = model {
            require_positive("reference angular frequency", reference_angular_frequency)?;
        }
        let n = self.n_dofs;
        // Symbolic factorisation once: the pattern is the same at every frequency.
        let pattern = to_sparse(n, &self.dynamic_stiffness_triplets(1.0, model))?;
        let symbolic = SymbolicLu::try_new(pattern.symbolic())
            .map_err(|e| RailvibError::Singular(format!("symbolic LU failed: {e:?}")))?;
        crate::parallel::install(|| {
            angular_frequencies
                .par_iter()
                .map(|&omega| {
                    let d = to_sparse(n, &self.dynamic_stiffness_triplets(omega, model))?;
                    let lu = Lu::try_new_with_symbolic(symbolic.clone(), d.as_ref()).map_err(|e| {
                        RailvibError::Singular(format!(
                            "dynamic stiffness at {:.6} Hz could not be factorised: {e:?}",
                            omega / (2.0 * std::f64::consts::PI)
                        ))
                    })?;
                    let mut rhs = Mat::<Complex64>::zeros(n, 1);
                    for &(dof, weight) in load {
                        rhs[(dof, 0)] += Complex64::new(weight, 0.0);
                    }
                    lu.solve_in_place(rhs.as_mut());
                    let out: Vec<Complex64> = responses
                        .iter()
                        .map(|r| r.iter().map(|&(dof, wgt)| rhs[(dof, 0)] * wgt).sum())
                        .collect();
                    if out.iter().any(|z| !(z.re.is_finite() && z.im.is_finite())) {
                        return Err(RailvibError::Singular(format!(
                            "non-finite response at {:.6} Hz (singular dynamic stiffness, e.g. an undamped resonance)",
                            omega / (2.0 * std::f64::consts::PI)
                        )));
                    }
                    Ok(out)
                })
                .collect()
        })?
    }
}

fn push_spring<T>(out: &mut Triplets<T>, a: usize, b: Option<usize>, k: T)
where
    T: Copy + std::ops::Neg<Output = T>,
{
    out.push((a, a, k));
    if let Some(b) = b {
        out.push((b, b, k));
        out.push((a, b, -k));
        out.push((b, a, -k));
    }
}

/// Assemble triplets into a compressed sparse column matrix (duplicates summed).
pub fn to_sparse<T>(n: usize, triplets: &Triplets<T>) -> Result<SparseColMat<usize, T>>
where
    T: faer::traits::ComplexField + Copy,
{
    let entries: Vec<Triplet<usize, usize, T>> =
        triplets.iter().map(|&(row, col, val)| Triplet::new(row, col, val)).collect();
    SparseColMat::try_new_from_triplets(n, n, &entries)
        .map_err(|e| RailvibError::Singular(format!("sparse assembly failed: {e:?}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cantilever(n_el: usize, length: f64, ei: f64) -> Structure {
        // Node i has dofs (2i, 2i+1); node 0 clamped by very stiff springs.
        let mut s = Structure::new(2 * (n_el + 1));
        let le = length / n_el as f64;
        for e in 0..n_el {
            s.add_beam(Beam {
                dofs: [2 * e, 2 * e + 1, 2 * e + 2, 2 * e + 3],
                length: le,
                bending_stiffness: ei,
                mass_per_length: 1.0,
                loss_factor: 0.0,
            })
            .unwrap();
        }
        for d in [0, 1] {
            s.add_spring(Spring { dof_a: d, dof_b: None, stiffness: 1e15, loss_factor: 0.0, dashpot: 0.0 })
                .unwrap();
        }
        s
    }

    #[test]
    fn cantilever_tip_deflection_is_exact() {
        // Hermite cubics are exact for a point-loaded beam: P L^3 / (3 E I).
        let (l, ei) = (2.0, 3.0e6);
        let s = cantilever(4, l, ei);
        let tip = vec![(8usize, 1.0)];
        let r = s.harmonic_response(&[0.0], &tip, &[tip.clone()], DampingModel::Hysteretic).unwrap();
        let exact = l.powi(3) / (3.0 * ei);
        assert!((r[0][0].re - exact).abs() / exact < 1e-8, "{} vs {}", r[0][0].re, exact);
    }

    #[test]
    fn single_mass_spring_receptance() {
        let mut s = Structure::new(1);
        s.add_mass(0, 10.0).unwrap();
        s.add_spring(Spring { dof_a: 0, dof_b: None, stiffness: 4.0e4, loss_factor: 0.1, dashpot: 3.0 }).unwrap();
        let w = [5.0, 63.0, 200.0];
        let load = vec![(0usize, 1.0)];
        let r = s.harmonic_response(&w, &load, &[load.clone()], DampingModel::Hysteretic).unwrap();
        for (i, &om) in w.iter().enumerate() {
            let exact = 1.0 / Complex64::new(4.0e4 - om * om * 10.0, 0.1 * 4.0e4 + om * 3.0);
            assert!((r[i][0] - exact).norm() / exact.norm() < 1e-12);
        }
        // Viscous model: eta k / omega_ref.
        let model = DampingModel::Viscous { reference_angular_frequency: 50.0 };
        let r = s.harmonic_response(&w, &load, &[load.clone()], model).unwrap();
        for (i, &om) in w.iter().enumerate() {
            let c = 3.0 + 0.1 * 4.0e4 / 50.0;
            let exact = 1.0 / Complex64::new(4.0e4 - om * om * 10.0, om * c);
            assert!((r[i][0] - exact).norm() / exact.norm() < 1e-12);
        }
    }

    #[test]
    fn simply_supported_beam_first_mode() {
        // Consistent-mass beam, 8 elements: first natural frequency within 0.1% of
        // (pi/L)^2 sqrt(EI/m); found as the sign change of Re(receptance).
        let (l, ei, m, n_el) = (1.0f64, 1.0e4, 2.0, 8usize);
        let mut s = Structure::new(2 * (n_el + 1));
        for e in 0..n_el {
            s.add_beam(Beam { dofs: [2 * e, 2 * e + 1, 2 * e + 2, 2 * e + 3], length: l / n_el as f64,
                              bending_stiffness: ei, mass_per_length: m, loss_factor: 0.0 }).unwrap();
        }
        for d in [0, 2 * n_el] {
            s.add_spring(Spring { dof_a: d, dof_b: None, stiffness: 1e14, loss_factor: 0.0, dashpot: 0.0 }).unwrap();
        }
        let w1 = (std::f64::consts::PI / l).powi(2) * (ei / m).sqrt();
        let mid = vec![(n_el, 1.0)];
        let r = s.harmonic_response(&[0.999 * w1, 1.001 * w1], &mid, &[mid.clone()], DampingModel::Hysteretic).unwrap();
        assert!(r[0][0].re > 0.0 && r[1][0].re < 0.0, "{:?}", r);
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        let mut s = Structure::new(2);
        assert!(s.add_mass(5, 1.0).is_err());
        assert!(s.add_mass(0, -1.0).is_err());
        assert!(s.add_spring(Spring { dof_a: 0, dof_b: None, stiffness: f64::NAN, loss_factor: 0.0, dashpot: 0.0 }).is_err());
        s.add_mass(0, 1.0).unwrap();
        let r = s.harmonic_response(&[f64::NAN], &[(0, 1.0)], &[vec![(0, 1.0)]], DampingModel::Hysteretic);
        assert!(r.is_err());
    }

    #[test]
    fn hermite_shape_partition_and_ends() {
        let n0 = hermite_shape(0.0, 0.5);
        let n1 = hermite_shape(1.0, 0.5);
        assert_eq!(n0, [1.0, 0.0, 0.0, 0.0]);
        assert!((n1[2] - 1.0).abs() < 1e-15 && n1[0].abs() < 1e-15);
        let nm = hermite_shape(0.3, 0.5);
        assert!((nm[0] + nm[2] - 1.0).abs() < 1e-14); // rigid translation
    }
}
