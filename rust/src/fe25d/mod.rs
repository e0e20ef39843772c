//! 2.5D finite elements of a cross-section (y, z) that is uniform along the
//! track x (waveguide finite elements; the FE part of WANDS, thesis 2.2.1
//! and app. D.2).
//!
//! Conventions: time `exp(+i omega t)`, field along the track `exp(-i k x)`
//! (a wave with real k > 0 travels towards +x), transform pair
//! `U(k) = int u(x) exp(+i k x) dx`, `u(x) = 1/(2 pi) int U(k) exp(-i k x) dk`.
//! With `d/dx -> -i k` the dynamic stiffness per unit length is
//!
//!   S(omega, k) = K0 + i k K1 + k^2 K2 (+ k^4 K4 of beams) - omega^2 M,
//!
//! with `K1 = int (B1^T D B0 - B0^T D B1)` antisymmetric (derived in
//! [`element`]); `S(omega, -k) = S(omega, k)^T`.  z is downward, as in the
//! BE ground.

pub mod element;
pub mod model;

#[cfg(test)]
mod tests;
