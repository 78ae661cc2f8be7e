//! Counter-based random numbers and the parameter distributions.
//!
//! A draw is a pure function of `(seed, run, parameter)`: SplitMix64 (Steele, Lea & Flood
//! 2014) of a key that mixes the three, so any run can be computed on its own, on any thread
//! or machine, in any order. Uniforms are the top 53 bits over 2⁵³, in `[0, 1)`; normals use
//! Box–Muller with the first uniform moved to `(0, 1]`.

/// SplitMix64's output function of a 64-bit state.
pub fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Two independent uniforms in `[0, 1)` for `(seed, run, parameter)`.
pub fn uniforms(seed: u64, run: u64, parameter: u64) -> (f64, f64) {
    let key = splitmix64(seed ^ splitmix64(run ^ splitmix64(parameter.wrapping_add(0x5EED))));
    let a = splitmix64(key);
    let b = splitmix64(key ^ 0xD1B5_4A32_D192_ED03);
    let u = |x: u64| (x >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
    (u(a), u(b))
}

/// A standard normal from two uniforms (Box–Muller).
pub fn standard_normal(u1: f64, u2: f64) -> f64 {
    let r = (-2.0 * (1.0 - u1).ln()).sqrt();
    r * (2.0 * std::f64::consts::PI * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix_matches_the_reference_sequence() {
        // Reference: the first outputs of SplitMix64 seeded with 1234567 (state advanced by the
        // golden gamma before each output), from the published C implementation's algorithm.
        let mut s: u64 = 1234567;
        let mut next = || {
            let out = splitmix64(s);
            s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
            out
        };
        assert_eq!(next(), 6457827717110365317);
        assert_eq!(next(), 3203168211198807973);
        assert_eq!(next(), 9817491932198370423);
    }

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
