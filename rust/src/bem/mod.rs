//! 2.5D boundary-element ground solver (`railvib.ground.bem25d`): the
//! boundary integral equations of the thesis ch. 2.2.2 for a cross-section
//! invariant along the track, solved per (frequency, track wavenumber).
//!
//! Conventions: SI units, time dependence exp(+i omega t), hysteretic damping
//! as complex Lame constants (1 + i eta); x along the track (the wavenumber
//! direction), (y, z) the cross-section, z positive DOWNWARDS.  A field with
//! track wavenumber k_x varies as exp(-i k_x x), i.e. the transform is
//! `U(k_x) = int u(x) exp(+i k_x x) dx` (as `LayeredHalfspace.receptance_25d`).

pub mod bessel;
pub mod green;
pub mod quad;
pub mod solver;
#[cfg(test)]
mod tests;
