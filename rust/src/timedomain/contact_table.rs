//! The contact table: Hertz constant, rolling radius and contact angle
//! against lateral wheel/rail offset and position along the track.

use crate::error::{require_positive, RailvibError, Result};

/// Contact parameters against lateral wheel/rail offset and (optionally)
/// position along the track, looked up bilinearly (clamped at the table ends).
#[derive(Clone, Debug, PartialEq)]
pub struct ContactTable {
    /// Lateral offsets, m, increasing (>= 1 value).
    pub offsets: Vec<f64>,
    /// Positions along the track, m, increasing (>= 1 value).
    pub positions: Vec<f64>,
    /// Hertz constant C_H, N/m^1.5, `[i_position * n_offsets + i_offset]`.
    pub c_h: Vec<f64>,
    /// Rolling radius, m, same layout.
    pub rolling_radius: Vec<f64>,
    /// Contact angle, rad, same layout.
    pub contact_angle: Vec<f64>,
}

/// Result of a contact table lookup.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactParams {
    pub c_h: f64,
    pub rolling_radius: f64,
    pub contact_angle: f64,
}

fn bracket(grid: &[f64], x: f64) -> (usize, f64) {
    let n = grid.len();
    if n == 1 || x <= grid[0] {
        return (0, 0.0);
    }
    if x >= grid[n - 1] {
        return (n - 2, 1.0);
    }
    // Binary search: grid[i] <= x < grid[i + 1].
    let (mut lo, mut hi) = (0usize, n - 1);
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        if grid[mid] <= x {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (lo, (x - grid[lo]) / (grid[lo + 1] - grid[lo]))
}

impl ContactTable {
    pub fn validate(&self) -> Result<()> {
        let (ny, nx) = (self.offsets.len(), self.positions.len());
        if ny == 0 || nx == 0 {
            return Err(RailvibError::invalid("contact_table", "empty", "needs >= 1 offset and >= 1 position"));
        }
        for (name, g) in [("contact_table.offsets", &self.offsets), ("contact_table.positions", &self.positions)] {
            if g.iter().any(|v| !v.is_finite()) || g.windows(2).any(|w| w[1] <= w[0]) {
                return Err(RailvibError::invalid(name, format!("{g:?}"), "must be finite and strictly increasing"));
            }
        }
        for (name, v) in [
            ("contact_table.c_h", &self.c_h),
            ("contact_table.rolling_radius", &self.rolling_radius),
            ("contact_table.contact_angle", &self.contact_angle),
        ] {
            if v.len() != nx * ny {
                return Err(RailvibError::invalid(name, v.len(), &format!("must have n_positions * n_offsets = {} values", nx * ny)));
            }
        }
        for &c in &self.c_h {
            require_positive("contact_table.c_h", c)?;
        }
        for &r in &self.rolling_radius {
            require_positive("contact_table.rolling_radius", r)?;
        }
        for &a in &self.contact_angle {
            if !(a.is_finite() && a.abs() < 1.4) {
                return Err(RailvibError::invalid("contact_table.contact_angle", a, "must be finite, |angle| < 1.4 rad"));
            }
        }
        Ok(())
    }

    /// Bilinear lookup at lateral offset `y` and position `x` (allocation-free).
    pub fn lookup(&self, x: f64, y: f64) -> ContactParams {
        let ny = self.offsets.len();
        let (ix, tx) = bracket(&self.positions, x);
        let (iy, ty) = bracket(&self.offsets, y);
        let ix1 = (ix + 1).min(self.positions.len() - 1);
        let iy1 = (iy + 1).min(ny - 1);
        let interp = |v: &[f64]| {
            let a = v[ix * ny + iy] * (1.0 - ty) + v[ix * ny + iy1] * ty;
            let b = v[ix1 * ny + iy] * (1.0 - ty) + v[ix1 * ny + iy1] * ty;
            a * (1.0 - tx) + b * tx
        };
        ContactParams {
            c_h: interp(&self.c_h),
            rolling_radius: interp(&self.rolling_radius),
            contact_angle: interp(&self.contact_angle),
        }
    }
}
