//! Running-surface profiles (rail and wheel roughness, joint dips) sampled on
//! a uniform grid.

/// A profile sampled on a uniform grid, linearly interpolated; zero outside.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct UniformProfile {
    pub start: f64,
    pub spacing: f64,
    pub values: Vec<f64>,
}

impl UniformProfile {
    pub fn value(&self, x: f64) -> f64 {
        if self.values.len() < 2 {
            return 0.0;
        }
        let u = (x - self.start) / self.spacing;
        if !(u >= 0.0) || u > (self.values.len() - 1) as f64 {
            return 0.0;
        }
        let i = (u.floor() as usize).min(self.values.len() - 2);
        let t = u - i as f64;
        self.values[i] * (1.0 - t) + self.values[i + 1] * t
    }

    /// Periodic lookup (wheel): the samples cover one period `spacing * len`.
    pub fn periodic_value(&self, s: f64) -> f64 {
        let n = self.values.len();
        if n == 0 {
            return 0.0;
        }
        let period = self.spacing * n as f64;
        let u = (s.rem_euclid(period)) / self.spacing;
        let i = (u.floor() as usize).min(n - 1);
        let t = u - i as f64;
        self.values[i] * (1.0 - t) + self.values[(i + 1) % n] * t
    }
}
