//! Counter-based random numbers and the parameter distributions.
//!
//! A draw is a pure function of `(seed, run, parameter)` ([`teleop_sim::random`], shared
//! with the network channel), so any run can be computed on its own, on any thread or
//! machine, in any order. Uniforms are the top 53 bits over 2⁵³, in `[0, 1)`; normals use
//! Box–Muller with the first uniform moved to `(0, 1]`.

pub use teleop_sim::random::uniforms;

/// A standard normal from two uniforms (Box–Muller).
pub fn standard_normal(u1: f64, u2: f64) -> f64 {
    let r = (-2.0 * (1.0 - u1).ln()).sqrt();
    r * (2.0 * std::f64::consts::PI * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniforms_are_uniform_and_normals_standard() {
        // 20,000 draws: the mean of U(0,1) is 1/2 ± 3·sqrt(1/12/n) = ±0.0061, its variance
        // 1/12 ± 0.002; the normal's mean 0 ± 3/sqrt(n) = ±0.021 and variance 1 ± 0.03.
        let n = 20_000;
        let (mut su, mut su2, mut sn, mut sn2) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..n {
            let (a, b) = uniforms(42, i, 3);
            assert!((0.0..1.0).contains(&a) && (0.0..1.0).contains(&b));
            su += a;
            su2 += a * a;
            let z = standard_normal(a, b);
            sn += z;
            sn2 += z * z;
        }
        let n = n as f64;
        let mu = su / n;
        assert!((mu - 0.5).abs() < 0.0061, "{mu}");
        assert!((su2 / n - mu * mu - 1.0 / 12.0).abs() < 0.002);
        assert!((sn / n).abs() < 0.021);
        assert!((sn2 / n - 1.0).abs() < 0.03);
        // Different parameters and seeds give different streams.
        assert_ne!(uniforms(42, 0, 0), uniforms(42, 0, 1));
        assert_ne!(uniforms(42, 0, 0), uniforms(43, 0, 0));
    }
}
