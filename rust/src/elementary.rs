//! Elementary functions written without branches, so that a loop over a
//! slice of arguments vectorises (the coupling kernel needs a logarithm, an
//! arctangent and two complex exponentials per receiver, sleeper and coarse
//! frequency interval: some 4e8 of each for a map of 1600 receivers).
//!
//! Each function is accurate to a few units in the last place on the domain
//! it states; the caller checks that domain (the `*_domain` predicates) and
//! evaluates the rest with the library functions.
//!
//! ```text
//! ln x     = e ln 2 + 2 atanh s,   x = 2^e m,  m in [1/sqrt 2, sqrt 2),  s = (m - 1) / (m + 1),
//!            2 atanh s = 2 s sum_{n=0}^{9} s^(2n) / (2n + 1)      (|s| <= 0.1716: next term < 2.3e-17)
//! atan a   = 4 atan a'',  a' = a / (1 + sqrt(1 + a^2)) applied twice (a in [0, 1], a'' <= tan(pi/16)),
//!            atan a'' = a'' sum_{n=0}^{10} (-1)^n a''^(2n) / (2n + 1)   (next term < 1.6e-17)
//! exp z    = (exp(z / 8))^8,  exp(z / 8) by its Taylor polynomial of degree 15
//!            (|z| <= 4: |z / 8| <= 1/2, next term < 2.3e-17; the squarings multiply
//!             the rounding error by at most 8)
//! ```

/// ln 2 split so that `e * LN2_HI` is exact for |e| < 2^11 (fdlibm's constants).
const LN2_HI: f64 = 6.931_471_803_691_238_164_90e-01;
const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10;

/// 1 / (2n + 1), n = 0..=10.
const INV_ODD: [f64; 11] = [
    1.0, 1.0 / 3.0, 1.0 / 5.0, 1.0 / 7.0, 1.0 / 9.0, 1.0 / 11.0, 1.0 / 13.0, 1.0 / 15.0, 1.0 / 17.0,
    1.0 / 19.0, 1.0 / 21.0,
];

/// 1 / k!, k = 0..=15.
const INV_FACTORIAL: [f64; 16] = [
    1.0, 1.0, 1.0 / 2.0, 1.0 / 6.0, 1.0 / 24.0, 1.0 / 120.0, 1.0 / 720.0, 1.0 / 5040.0, 1.0 / 40320.0,
    1.0 / 362_880.0, 1.0 / 3_628_800.0, 1.0 / 39_916_800.0, 1.0 / 479_001_600.0, 1.0 / 6_227_020_800.0,
    1.0 / 87_178_291_200.0, 1.0 / 1_307_674_368_000.0,
];

/// Whether [`ln`] holds at x: a positive normal finite number.
#[inline(always)]
pub fn ln_domain(x: f64) -> bool {
    x >= f64::MIN_POSITIVE && x <= f64::MAX
}

/// Natural logarithm of a positive normal finite x (module doc).
#[inline(always)]
pub fn ln(x: f64) -> f64 {
    let bits = x.to_bits();
    // the biased exponent as a float: 2^52 + n has the integer n in its mantissa
    let biased = f64::from_bits(0x4330_0000_0000_0000 | (bits >> 52)) - 4_503_599_627_370_496.0;
    let m1 = f64::from_bits((bits & 0x000F_FFFF_FFFF_FFFF) | 0x3FF0_0000_0000_0000); // [1, 2)
    let above = m1 > std::f64::consts::SQRT_2;
    let m = if above { 0.5 * m1 } else { m1 };
    let e = biased - 1023.0 + if above { 1.0 } else { 0.0 };
    let s = (m - 1.0) / (m + 1.0);
    let z = s * s;
    let mut p = INV_ODD[9];
    for c in INV_ODD[..9].iter().rev() {
        p = p * z + c;
    }
    e * LN2_HI + (e * LN2_LO + 2.0 * s * p)
}

/// Whether [`atan2`] holds at (y, x): both finite, not both zero.
#[inline(always)]
pub fn atan2_domain(y: f64, x: f64) -> bool {
    let (ax, ay) = (x.abs(), y.abs());
    ax <= f64::MAX && ay <= f64::MAX && ax.max(ay) >= f64::MIN_POSITIVE
}

/// The angle of (x, y) in [-pi, pi] (the principal branch: the sign of y
/// decides at y = +-0, as the library atan2), for (y, x) in [`atan2_domain`].
#[inline(always)]
pub fn atan2(y: f64, x: f64) -> f64 {
    use std::f64::consts::{FRAC_PI_2, PI};
    let (ax, ay) = (x.abs(), y.abs());
    let steep = ay > ax;
    let a = if steep { ax / ay } else { ay / ax }; // [0, 1]
    let a = a / (1.0 + (1.0 + a * a).sqrt());
    let a = a / (1.0 + (1.0 + a * a).sqrt());
    let z = a * a;
    let mut p = INV_ODD[10];
    for c in INV_ODD[..10].iter().rev() {
        p = c - p * z;
    }
    let r = 4.0 * a * p;
    let r = if steep { FRAC_PI_2 - r } else { r };
    let r = if x.is_sign_negative() { PI - r } else { r };
    r.copysign(y)
}

/// Whether [`exp`] holds at z = re + i im: |z| <= 4.
#[inline(always)]
pub fn exp_domain(re: f64, im: f64) -> bool {
    re * re + im * im <= 16.0
}

/// exp(re + i im) as (real, imaginary), for |z| <= 4 (module doc).
#[inline(always)]
pub fn exp(re: f64, im: f64) -> (f64, f64) {
    let (wr, wi) = (0.125 * re, 0.125 * im);
    let (mut pr, mut pi) = (INV_FACTORIAL[15], 0.0);
    for c in INV_FACTORIAL[..15].iter().rev() {
        let t = pr * wr - pi * wi + c;
        pi = pr * wi + pi * wr;
        pr = t;
    }
    for _ in 0..3 {
        let t = pr * pr - pi * pi;
        pi = 2.0 * pr * pi;
        pr = t;
    }
    (pr, pi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_complex::Complex64;

    /// A deterministic spread of arguments (no random-number dependency).
    fn samples(n: usize) -> impl Iterator<Item = f64> {
        (0..n).map(move |j| ((j as f64 + 0.5) * 0.618_033_988_749_895).fract())
    }

    #[test]
    fn logarithm_matches_the_library_to_a_few_ulp() {
        let mut worst: f64 = 0.0;
        for (j, u) in samples(20_000).enumerate() {
            // x from 1e-300 to 1e300, and clustered near 1 where ln x is small
            let x = if j % 2 == 0 { 10f64.powf(600.0 * u - 300.0) } else { 1.0 + (u - 0.5) * 1e-3 };
            let want = x.ln();
            let err = (ln(x) - want).abs() / want.abs().max(f64::MIN_POSITIVE);
            worst = worst.max(err);
        }
        assert!(worst < 4.0 * f64::EPSILON, "worst relative error {worst:e}");
        for x in [1.0, 2.0, 0.5, std::f64::consts::SQRT_2, f64::MIN_POSITIVE, f64::MAX] {
            assert!((ln(x) - x.ln()).abs() <= 4.0 * f64::EPSILON * x.ln().abs(), "{x}");
        }
        assert!(!ln_domain(0.0) && !ln_domain(-1.0) && !ln_domain(f64::INFINITY) && !ln_domain(f64::NAN));
        assert!(!ln_domain(1e-310) && ln_domain(1e-300));
    }

    #[test]
    fn arctangent_matches_the_library_in_all_four_quadrants() {
        let mut worst: f64 = 0.0;
        for (j, u) in samples(40_000).enumerate() {
            let angle = (2.0 * u - 1.0) * std::f64::consts::PI;
            let radius = 10f64.powi((j % 40) as i32 * 15 - 300);
            let (y, x) = (radius * angle.sin(), radius * angle.cos());
            let err = (atan2(y, x) - y.atan2(x)).abs();
            worst = worst.max(err);
        }
        assert!(worst < 4.0 * f64::EPSILON, "worst absolute error {worst:e} rad");
        for (y, x) in [(0.0, 1.0), (-0.0, 1.0), (0.0, -1.0), (-0.0, -1.0), (1.0, 0.0), (-1.0, 0.0), (1.0, 1.0),
                       (-2.0, -2.0), (1e-300, -1.0), (3.0, -1e-300)] {
            let (got, want) = (atan2(y, x), y.atan2(x));
            assert!((got - want).abs() <= 2.0 * f64::EPSILON && got.is_sign_negative() == want.is_sign_negative(),
                    "({y}, {x}): {got} against {want}");
            if y == 0.0 || x == 0.0 {
                assert_eq!(got, want, "on an axis: ({y}, {x})");
            }
        }
        assert!(!atan2_domain(0.0, 0.0) && !atan2_domain(1.0, f64::NAN) && !atan2_domain(f64::INFINITY, 1.0));
    }

    #[test]
    fn exponential_matches_the_library_within_its_disc() {
        let mut worst: f64 = 0.0;
        for (j, u) in samples(20_000).enumerate() {
            let angle = 2.0 * std::f64::consts::PI * u;
            let radius = 4.0 * ((j % 97) as f64 / 96.0);
            let z = Complex64::from_polar(radius, angle);
            let (re, im) = exp(z.re, z.im);
            let want = z.exp();
            worst = worst.max((Complex64::new(re, im) - want).norm() / want.norm());
        }
        assert!(worst < 16.0 * f64::EPSILON, "worst relative error {worst:e}");
        assert_eq!(exp(0.0, 0.0), (1.0, 0.0));
        assert!(exp_domain(4.0, 0.0) && !exp_domain(3.0, 3.0) && !exp_domain(f64::NAN, 0.0));
    }
}
