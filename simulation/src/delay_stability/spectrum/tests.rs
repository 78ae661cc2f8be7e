use super::*;
use nalgebra::DMatrix;

fn m(rows: usize, cols: usize, v: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(rows, cols, v)
}

/// Master `x' = −a x + w, y = x` (`G_m = 1/(s + a)`); slave a static gain `y = −k w` (with
/// a decoupled fast state, `−100`, so that every matrix has a size).
fn first_order(a: f64, k: f64) -> (StateSpace, StateSpace) {
    (
        StateSpace {
            a: m(1, 1, &[-a]),
            b: m(1, 1, &[1.0]),
            c: m(1, 1, &[1.0]),
            d: m(1, 1, &[0.0]),
        },
        StateSpace {
            a: m(1, 1, &[-100.0]),
            b: m(1, 1, &[0.0]),
            c: m(1, 1, &[0.0]),
            d: m(1, 1, &[-k]),
        },
    )
}

#[test]
fn the_scalar_delay_equation_crosses_where_the_closed_form_says() {
    // x' = −a x − k x(t − T): s + a + k e^{−sT} = 0 on s = iω gives k cos ωT = −a,
    // k sin ωT = ω, so ω = sqrt(k² − a²) and T = arccos(−a/k) / ω.
    let (a, k) = (2.0, 5.0);
    let (gm, gs) = first_order(a, k);
    let omega = (k * k - a * a).sqrt();
    let t = (-a / k).acos() / omega;
    let zero = zero_delay_loop(&gm, &gs).unwrap();
    // At T = 0: x' = −(a + k) x.
    assert!((max_real(&zero) + a + k).abs() < 1e-12);
    let c = first_crossing(&gm, &gs, 1e-2, 1e3).unwrap();
    // Bisection to 60 halvings of a grid cell: round-off only.
    assert!((c.frequency - omega).abs() < 1e-9 * omega, "{c:?}");
    assert!((c.delay - t).abs() < 1e-9 * t, "{c:?} vs {t}");
    assert!((c.eigenvalue.norm() - 1.0).abs() < 1e-9);
    // The root on the axis at T, left of it for a shorter delay, right for a longer one.
    let s0 = C64::new(0.0, omega);
    let on = continuous_root(&gm, &gs, t, s0).unwrap();
    assert!(on.re.abs() < 1e-9 && (on.im - omega).abs() < 1e-9, "{on}");
    assert!(continuous_root(&gm, &gs, 0.9 * t, s0).unwrap().re < 0.0);
    assert!(continuous_root(&gm, &gs, 1.1 * t, s0).unwrap().re > 0.0);
    // Padé of growing order converges to T from either side; order 6 is within 1e-6
    // (the [n/n] approximant's phase error at ωT ≈ 2 is O((ωT)^{2n+1} / (2n)!²)).
    let mut errors = Vec::new();
    for n in [1, 2, 3, 6] {
        let tp = pade_critical_delay(&gm, &gs, n, t).unwrap();
        errors.push((tp - t).abs() / t);
    }
    assert!(errors[0] > errors[1] && errors[1] > errors[2], "{errors:?}");
    assert!(errors[3] < 1e-5, "{errors:?}");
    // k < a: |L(iω)| = k / |iω + a| < 1 everywhere, no crossing: stable for every delay.
    let (gm, gs) = first_order(3.0, 2.0);
    assert!(first_crossing(&gm, &gs, 1e-3, 1e4).is_none());
}

#[test]
fn the_sampled_crossing_and_the_delay_registers_agree() {
    // x_{k+1} = a x_k + w_k, y = x; slave y = −g w: L(z) = −g / (z − a). |L| = 1 on the unit
    // circle where |e^{iθ} − a| = g: cos θ = (1 + a² − g²) / (2a); the delay there is
    // d = arg(−g / (e^{iθ} − a)) / θ (mod 2π).
    let (a, g) = (0.5, 0.8);
    let (gm, gs) = (
        StateSpace {
            a: m(1, 1, &[a]),
            b: m(1, 1, &[1.0]),
            c: m(1, 1, &[1.0]),
            d: m(1, 1, &[0.0]),
        },
        StateSpace {
            a: m(1, 1, &[0.0]),
            b: m(1, 1, &[0.0]),
            c: m(1, 1, &[0.0]),
            d: m(1, 1, &[-g]),
        },
    );
    let theta = ((1.0 + a * a - g * g) / (2.0 * a)).acos();
    let z = C64::from_polar(1.0, theta);
    let lambda = C64::new(-g, 0.0) / (z - a);
    let d = lambda.arg().rem_euclid(std::f64::consts::TAU) / theta;
    let c = first_crossing_sampled(&gm, &gs).unwrap();
    assert!((c.frequency - theta).abs() < 1e-9, "{c:?} vs θ {theta}");
    assert!((c.delay - d).abs() < 1e-9 * d, "{c:?} vs {d}");
    // The register form: x_{k+1} = a x_k − g x_{k−d}. Stable at the last whole delay below
    // the crossing, unstable at the first above it.
    let below = d.ceil() as usize - 1;
    assert!(sampled_radius(&gm, &gs, below) < 1.0);
    assert!(sampled_radius(&gm, &gs, below + 1) > 1.0);
    // The crossing root followed to those delays: inside, then outside the unit circle.
    let z0 = C64::from_polar(1.0, theta);
    assert!(sampled_root(&gm, &gs, below, z0).unwrap().norm() < 1.0);
    assert!(sampled_root(&gm, &gs, below + 1, z0).unwrap().norm() > 1.0);
    // d = 0: x_{k+1} = (a − g) x_k.
    assert!((sampled_radius(&gm, &gs, 0) - (a - g).abs()).abs() < 1e-12);
    // d = 1: z² − a z + g = 0, |z|² = g.
    assert!((sampled_radius(&gm, &gs, 1) - g.sqrt()).abs() < 1e-12);
}

#[test]
fn a_neutral_radius_above_one_is_unstable_for_every_delay() {
    // Master y = x + 0.5 w with x' = −x; slave y = −3 w: the loop's feedthrough has radius 1.5.
    // y_m(t) = −1.5 y_m(t − T) + …: roots at Re s = ln 1.5 / T > 0 for every T.
    let gm = StateSpace {
        a: m(1, 1, &[-1.0]),
        b: m(1, 1, &[1.0]),
        c: m(1, 1, &[1.0]),
        d: m(1, 1, &[0.5]),
    };
    let gs = StateSpace {
        a: m(1, 1, &[-1.0]),
        b: m(1, 1, &[0.0]),
        c: m(1, 1, &[0.0]),
        d: m(1, 1, &[-3.0]),
    };
    assert!((neutral_radius(&gm, &gs) - 1.5).abs() < 1e-15);
    for n in [2, 4, 6] {
        assert_eq!(
            pade_critical_delay(&gm, &gs, n, 0.1),
            Some(0.0),
            "order {n}"
        );
    }
    // With the slave's gain −1.5 the radius is 0.75: the loop is stable for small delays.
    let gs = StateSpace {
        d: m(1, 1, &[-1.5]),
        ..gs
    };
    assert!((neutral_radius(&gm, &gs) - 0.75).abs() < 1e-15);
    assert!(max_real(&pade_loop(&gm, &gs, 4, 1e-3).unwrap()) < 0.0);
}

#[test]
fn the_pade_approximant_has_unit_gain_and_the_exponential_phase() {
    // |P(iω)| = 1 exactly for every order; the phase matches −ω to O(ω^{2n+1}) near 0.
    for n in [1, 3, 5] {
        let (a, b, c, d) = pade(n);
        let sys = StateSpace {
            a,
            b,
            c,
            d: m(1, 1, &[d]),
        };
        for w in [0.1, 0.5, 1.0, 3.0] {
            let g = transfer(&sys, C64::new(0.0, w)).unwrap()[(0, 0)];
            assert!((g.norm() - 1.0).abs() < 1e-12, "n {n} ω {w}: {g}");
        }
        let g = transfer(&sys, C64::new(0.0, 0.1)).unwrap()[(0, 0)];
        assert!((g.arg() + 0.1).abs() < 1e-4, "n {n}: {}", g.arg());
    }
}
