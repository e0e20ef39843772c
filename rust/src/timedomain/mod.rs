//! Time-domain train/track interaction (thesis ch. 2.1 and 3.2).
//!
//! A vertical-plane train ([`crate::vehicle`]) runs at constant speed over the
//! FE track ([`crate::track_fe`]); each wheel touches the rail through a
//! nonlinear Hertz spring with penetration-dependent (Hunt-Crossley) damping
//!
//! ```text
//!   F = C_H' delta^1.5 (1 + alpha d delta/dt)   for delta > 0 (and the bracket > 0),
//!   F = 0                                       otherwise (loss of contact),
//! ```
//!
//! `C_H' = C_H cos(gamma)^2.5` the vertical Hertz constant for a contact angle
//! gamma.  The approach (penetration) of wheel i is
//!
//! ```text
//!   delta_i = z_i - w_rail(x_i) - r_rail(x_i) - r_wheel_i(s_i)
//! ```
//!
//! with z_i the wheel's downward displacement (z = 0: the wheel touches the
//! undeformed, smooth rail), w_rail the rail displacement at the wheel
//! (Hermite shape functions of the element under the wheel), r_rail the rail
//! profile (roughness plus joint dip) and r_wheel the wheel profile at the
//! rolled arc length s_i = (x_i - x_i(0)) R_roll / R_roll (one turn per
//! circumference), both positive downwards (a dip of the running surface, as in
//! `railvib.roughness`): a dip lowers the approach.
//!
//! Integration: Newmark (default average acceleration beta = 1/4, gamma = 1/2)
//! for the track and the vehicle.  The effective track matrix
//! `K + M/(beta dt^2) + gamma C/(beta dt)` is constant: it is factorised once
//! with faer's sparse Cholesky and, once, solved for unit loads on every rail
//! dof (the columns of its inverse, `Z`, kept only where they are not
//! negligible: the inverse of this mass-dominated matrix decays within a few
//! metres).  The same matrix is also assembled as a band matrix under a
//! reverse Cuthill-McKee ordering ([`crate::linalg::banded::Banded`]) and factorised two-sidedly
//! ([`crate::linalg::twisted::TwistedStep`]), which is what a step uses: faer's general
//! sparse solve has a setup cost per call several times the arithmetic of these
//! small banded systems.  A step then costs one banded product (M and C on the
//! Newmark history), one banded solve for the "free" track response (no
//! contact force this step), a
//! small dense product for the vehicle, and the contact solution:
//! `u = u_free + Z N(x) F`, `z = z_free - V^-1 B^T lambda`, so the unknown
//! forces (contacts and bump stops) satisfy a small nonlinear system solved by
//! Newton's method with the exact Jacobian `I + diag(f') (W + H)`, with
//! `H_ij = N_i^T Z N_j` the contact-point flexibilities of the effective track
//! and `W` those of the effective vehicle.  The displacements are then updated
//! with the stored columns.  The solution is thus the exact Newmark solution of
//! the coupled nonlinear system (to the Newton tolerance).
//!
//! The start is static equilibrium under gravity (solved exactly: the wheel
//! loads of independent two-bogie cars are statically determinate), with zero
//! velocities and accelerations.  The rail's own weight is not applied (the
//!
//! Layout: [`contact_table`] and [`profile`] (the inputs looked up per wheel
//! and step), [`kinematics`] (the time-only part of a step), [`lookahead`]
//! (the ring through which a second thread computes it ahead), [`records`]
//! (the recorded time histories), [`setup`] (the steps of
//! [`Simulation::new`]) and [`simulation`] (the state and the stepping loop).

pub mod contact_table;
mod kinematics;
mod lookahead;
pub mod profile;
pub mod records;
mod setup;
pub mod simulation;

pub use contact_table::{ContactParams, ContactTable};
pub use profile::UniformProfile;
pub use records::{History, Records};
pub use simulation::{SimOptions, Simulation};

#[cfg(test)]
mod tests;
#[cfg(all(test, feature = "timing"))]
mod timing;
