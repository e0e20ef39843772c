//! Linear algebra of the time-domain engine, on plain `f64` slices:
//!
//! - [`banded`]: symmetric banded matrices under a reverse Cuthill-McKee
//!   ordering and their Cholesky factorisation;
//! - [`twisted`]: the two-sided ("twisted") Cholesky factorisation of such a
//!   matrix and the fused per-step solve `A^-1 (M h_m + C h_c)`;
//! - [`dense`]: small dense systems (LU with partial pivoting; the factor of
//!   `I + D A` for D >= 0 diagonal and A symmetric positive definite).

pub mod banded;
pub mod dense;
pub mod twisted;

#[cfg(test)]
pub(crate) mod tests;
