//! railvib numerical core.
//!
//! The physics modules below are plain Rust (no pyo3); the Python bindings live
//! in [`py`] behind the `python` feature, which maturin enables.
//!
//! Conventions shared with the Python package: SI units; harmonic time
//! dependence `exp(+i omega t)`; hysteretic damping as a complex stiffness
//! `k (1 + i eta)`; vertical displacements positive downwards on the track
//! (the direction of the wheel loads).

pub mod error;
pub mod fe;
pub mod linalg;
pub mod memory;
pub mod parallel;
pub mod timedomain;
pub mod track_fe;
pub mod vehicle;
#[cfg(feature = "bem")] pub mod bem;
#[cfg(feature = "bem")] pub mod febe;
pub mod fe25d;
pub mod coupling;
pub mod elementary;

#[cfg(feature = "python")]
pub mod py;
