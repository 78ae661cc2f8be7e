//! Counter-based random numbers: a draw is a pure function of its key, so any draw can be
//! computed on its own, in any order, on any thread or machine.
//!
//! SplitMix64 (Steele, Lea & Flood 2014) of a key that mixes three counters `(seed, a, b)`:
//! the sweeps use `(seed, run, parameter)`, the network channel `(seed, packet, stream)`.
//! Uniforms are the top 53 bits over 2⁵³, in `[0, 1)`.

/// SplitMix64's output function of a 64-bit state.
pub fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Two independent uniforms in `[0, 1)` for the key `(seed, a, b)`.
pub fn uniforms(seed: u64, a: u64, b: u64) -> (f64, f64) {
    let key = splitmix64(seed ^ splitmix64(a ^ splitmix64(b.wrapping_add(0x5EED))));
    let x = splitmix64(key);
    let y = splitmix64(key ^ 0xD1B5_4A32_D192_ED03);
    let u = |x: u64| (x >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
    (u(x), u(y))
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
    fn uniforms_are_uniform_and_keyed() {
        // 20,000 draws: the mean of U(0,1) is 1/2 ± 3·sqrt(1/12/n) = ±0.0061, its variance
        // 1/12 ± 0.002.
        let n = 20_000;
        let (mut su, mut su2) = (0.0, 0.0);
        for i in 0..n {
            let (a, b) = uniforms(42, i, 3);
            assert!((0.0..1.0).contains(&a) && (0.0..1.0).contains(&b));
            su += a;
            su2 += a * a;
        }
        let n = n as f64;
        let mu = su / n;
        assert!((mu - 0.5).abs() < 0.0061, "{mu}");
        assert!((su2 / n - mu * mu - 1.0 / 12.0).abs() < 0.002);
        assert_ne!(uniforms(42, 0, 0), uniforms(42, 0, 1));
        assert_ne!(uniforms(42, 0, 0), uniforms(43, 0, 0));
    }
}
