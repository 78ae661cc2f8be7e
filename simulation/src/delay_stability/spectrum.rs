//! Where the delayed loop of two linear sides loses stability.
//!
//! The master side maps the message it receives to the one it sends, `G_m(s)`; so does the
//! slave, `G_s(s)`. With a delay `T1` from master to slave and `T2` back, the loop closes as
//! `y_m = G_m(s) e^{−sT2} G_s(s) e^{−sT1} y_m`, so its characteristic quasi-polynomial is
//! `det(sI − A_m) det(sI − A_s) det(I − L(s) e^{−sT})` with `L = G_m G_s` and `T = T1 + T2`:
//! only the round trip matters. A root crosses the imaginary axis at `s = iω` for the delay
//! `T` when `L(iω)` has an eigenvalue `λ` on the unit circle with `e^{iωT} = λ`, i.e.
//! `T = (arg λ mod 2π) / ω`. [`first_crossing`] scans `ω` for the eigenvalues of `L(iω)`
//! crossing the unit circle and returns the smallest such `T` with its `ω`: the critical
//! delay, provided the loop is stable at `T = 0` ([`zero_delay_loop`]).
//!
//! The sampled loop is the same with `z = e^{iθ}` for `s`, `z^{−d}` for the delay of `d`
//! periods (exact for delays that are whole periods, which is what the sampled loop's
//! channels deliver): `d = (arg λ mod 2π) / θ` ([`first_crossing_sampled`]), checked by the
//! spectral radius of the loop with `d` delay registers ([`sampled_radius`]).
//!
//! As `ω → ∞`, `L(iω) → D_m D_s`: the messages' direct dependence on the messages received
//! (the accelerations and forces, without filters). Its spectral radius is that of the
//! delayed difference operator of the neutral system; above 1 the loop has roots with
//! `Re s ≈ ln ρ / T > 0` for every positive delay ([`neutral_radius`]).
//!
//! [`pade_critical_delay`] checks the continuous result independently: each delayed signal
//! through a Padé approximant of `e^{−sT}` of order `n` makes the loop a finite-dimensional
//! linear system whose eigenvalues are computed as `T` grows.

use super::linear::StateSpace;
use nalgebra::{Complex, DMatrix};

type C64 = Complex<f64>;

/// `C (zI − A)⁻¹ B + D` at the complex point `z` (`s` or `z`).
pub fn transfer(m: &StateSpace, z: C64) -> Option<DMatrix<C64>> {
    let n = m.a.nrows();
    let a = m.a.map(|v| C64::new(v, 0.0));
    let zi_a = DMatrix::<C64>::identity(n, n) * z - a;
    let b = m.b.map(|v| C64::new(v, 0.0));
    let x = zi_a.lu().solve(&b)?;
    Some(m.c.map(|v| C64::new(v, 0.0)) * x + m.d.map(|v| C64::new(v, 0.0)))
}

/// Balances `m` in place by a diagonal similarity (powers of 2, so exactly): rows and columns
/// of comparable norm, which the QR iterations of the Schur form need when the loop mixes
/// friction modes of 1e3 1/s with observer modes of 1e-2 1/s (Parlett and Reinsch).
fn balance<T: nalgebra::ComplexField<RealField = f64>>(m: &mut DMatrix<T>) {
    let n = m.nrows();
    loop {
        let mut done = true;
        for i in 0..n {
            let (mut c, mut r) = (0.0, 0.0);
            for j in 0..n {
                if j != i {
                    c += m[(j, i)].clone().abs();
                    r += m[(i, j)].clone().abs();
                }
            }
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let (mut f, s) = (1.0, c + r);
            let (mut c2, r2) = (c, r);
            while c2 < r2 / 2.0 {
                c2 *= 4.0;
                f *= 2.0;
            }
            while c2 > r2 * 2.0 {
                c2 /= 4.0;
                f /= 2.0;
            }
            if (c * f + r / f) < 0.95 * s {
                done = false;
                for j in 0..n {
                    m[(i, j)] = m[(i, j)].clone() * T::from_real(1.0 / f);
                    m[(j, i)] = m[(j, i)].clone() * T::from_real(f);
                }
            }
        }
        if done {
            break;
        }
    }
}

/// Eigenvalues of a complex square matrix (complex Schur form of the balanced matrix); empty
/// if the iterations do not converge.
pub fn complex_eigenvalues(mut m: DMatrix<C64>) -> Vec<C64> {
    let n = m.nrows();
    balance(&mut m);
    match nalgebra::linalg::Schur::try_new(m, 1e-14, 1000 * n.max(1)) {
        Some(s) => {
            let (_, t) = s.unpack();
            (0..n).map(|i| t[(i, i)]).collect()
        }
        None => Vec::new(),
    }
}

/// Eigenvalues of a real square matrix: the real Schur form of the balanced matrix, or, when
/// its QR iterations stall, of the balanced matrix under a few fixed orthogonal similarities
/// (Householder reflections, which keep the eigenvalues and change the iterations' path);
/// then the same with the looser deflation threshold 1e-12. The thresholds are relative to
/// the neighbouring diagonal entries: far below the margins the stability decisions use
/// (machine epsilon, tried before, often stalls on the loops' mix of 1e3 and 1e-2 1/s
/// modes); all NaN if none converges.
pub fn eigenvalues(m: &DMatrix<f64>) -> Vec<C64> {
    let n = m.nrows();
    let mut b = m.clone();
    balance(&mut b);
    for eps in [1e-14, 1e-12] {
        for attempt in 0..4u32 {
            let a = if attempt == 0 {
                b.clone()
            } else {
                // v_i = sin(i · attempt + 1): a fixed direction, not aligned with the axes.
                let v = nalgebra::DVector::<f64>::from_fn(n, |i, _| {
                    ((i as f64 + 1.0) * f64::from(attempt) + 1.0).sin()
                });
                let h =
                    DMatrix::<f64>::identity(n, n) - &v * v.transpose() * (2.0 / v.norm_squared());
                &h * &b * &h
            };
            if let Some(s) = nalgebra::linalg::Schur::try_new(a, eps, 1000 * n.max(1)) {
                return s.complex_eigenvalues().iter().copied().collect();
            }
        }
    }
    vec![C64::new(f64::NAN, f64::NAN); n]
}

/// The spectral radius of a real square matrix.
pub fn spectral_radius(m: &DMatrix<f64>) -> f64 {
    eigenvalues(m).iter().map(|l| l.norm()).fold(0.0, nan_max)
}

/// The larger of two values, NaN if either is: an eigenvalue that did not converge must not
/// pass for a stable one.
fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// The largest real part of the eigenvalues of a real square matrix.
pub fn max_real(m: &DMatrix<f64>) -> f64 {
    eigenvalues(m)
        .iter()
        .map(|l| l.re)
        .fold(f64::NEG_INFINITY, nan_max)
}

/// The loop at zero delay: `x' = A x` (or `S_{k+1} = A S_k`) for `x = [x_m, x_s]`, the
/// messages solved from `y_m = C_m x_m + D_m y_s`, `y_s = C_s x_s + D_s y_m`.
pub fn zero_delay_loop(m: &StateSpace, s: &StateSpace) -> Option<DMatrix<f64>> {
    let (nm, ns, k) = (m.a.nrows(), s.a.nrows(), m.c.nrows());
    // [I, −D_m; −D_s, I] [y_m; y_s] = [C_m, 0; 0, C_s] x.
    let mut lhs = DMatrix::<f64>::identity(2 * k, 2 * k);
    lhs.view_mut((0, k), (k, k)).copy_from(&(-&m.d));
    lhs.view_mut((k, 0), (k, k)).copy_from(&(-&s.d));
    let mut rhs = DMatrix::<f64>::zeros(2 * k, nm + ns);
    rhs.view_mut((0, 0), (k, nm)).copy_from(&m.c);
    rhs.view_mut((k, nm), (k, ns)).copy_from(&s.c);
    let y = lhs.lu().solve(&rhs)?;
    let mut a = DMatrix::<f64>::zeros(nm + ns, nm + ns);
    a.view_mut((0, 0), (nm, nm)).copy_from(&m.a);
    a.view_mut((nm, nm), (ns, ns)).copy_from(&s.a);
    // The master receives y_s, the slave y_m.
    let mut top = a.rows_mut(0, nm);
    top += &m.b * y.rows(k, k);
    let mut bottom = a.rows_mut(nm, ns);
    bottom += &s.b * y.rows(0, k);
    Some(a)
}

/// The spectral radius of `D_m D_s`, the delayed loop's direct message feedthrough.
pub fn neutral_radius(m: &StateSpace, s: &StateSpace) -> f64 {
    let l = &m.d * &s.d;
    spectral_radius(&l)
}

/// Where a root of the delayed loop crosses: the round-trip delay and the frequency.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crossing {
    /// Round-trip delay (s continuous, periods sampled) at which a root reaches the stability
    /// boundary.
    pub delay: f64,
    /// Its frequency (rad/s continuous, rad per period sampled).
    pub frequency: f64,
    /// The eigenvalue of `L` on the unit circle there.
    pub eigenvalue: C64,
}

/// The loop gain `L = G_m G_s` at `z`.
fn loop_gain(m: &StateSpace, s: &StateSpace, z: C64) -> Option<DMatrix<C64>> {
    Some(transfer(m, z)? * transfer(s, z)?)
}

/// The number of eigenvalues of `L(point(x))` outside the unit circle.
fn outside(m: &StateSpace, s: &StateSpace, z: C64) -> usize {
    match loop_gain(m, s, z) {
        Some(l) => complex_eigenvalues(l)
            .iter()
            .filter(|l| l.norm() > 1.0)
            .count(),
        None => usize::MAX,
    }
}

/// Scans `x` over `grid` (frequency `ω` with `z = iω`, or angle `θ` with `z = e^{iθ}`) for
/// eigenvalues of `L` crossing the unit circle, locates each crossing by bisection and
/// returns the one with the smallest delay `(arg λ mod 2π) / x`.
fn scan(
    m: &StateSpace,
    s: &StateSpace,
    grid: &[f64],
    point: impl Fn(f64) -> C64,
) -> Option<Crossing> {
    let mut best: Option<Crossing> = None;
    let mut prev = (grid[0], outside(m, s, point(grid[0])));
    for &x in &grid[1..] {
        let n = outside(m, s, point(x));
        if n != prev.1 {
            let (mut lo, mut hi) = (prev.0, x);
            let n_lo = prev.1;
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if outside(m, s, point(mid)) == n_lo {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let at = 0.5 * (lo + hi);
            if let Some(l) = loop_gain(m, s, point(at)) {
                let lambda = complex_eigenvalues(l)
                    .into_iter()
                    .min_by(|a, b| (a.norm() - 1.0).abs().total_cmp(&(b.norm() - 1.0).abs()))?;
                let delay = lambda.arg().rem_euclid(std::f64::consts::TAU) / at;
                if best.is_none_or(|b| delay < b.delay) {
                    best = Some(Crossing {
                        delay,
                        frequency: at,
                        eigenvalue: lambda,
                    });
                }
            }
        }
        prev = (x, n);
    }
    best
}

/// `count` points log-spaced from `lo` to `hi`.
pub fn log_grid(lo: f64, hi: f64, count: usize) -> Vec<f64> {
    let (a, b) = (lo.ln(), hi.ln());
    (0..count)
        .map(|i| (a + (b - a) * i as f64 / (count - 1) as f64).exp())
        .collect()
}

/// The continuous loop's first crossing over `ω ∈ [lo, hi]` rad/s (module docs); `None` if no
/// eigenvalue of `L(iω)` crosses the unit circle there (the loop then keeps its zero-delay
/// stability for every delay, or loses it only beyond the scanned band).
pub fn first_crossing(m: &StateSpace, s: &StateSpace, lo: f64, hi: f64) -> Option<Crossing> {
    scan(m, s, &log_grid(lo, hi, 20_000), |w| C64::new(0.0, w))
}

/// The sampled loop's first crossing (delay in periods, frequency in rad per period),
/// scanning `θ ∈ (0, π]`.
pub fn first_crossing_sampled(m: &StateSpace, s: &StateSpace) -> Option<Crossing> {
    let mut grid = log_grid(1e-6, std::f64::consts::PI, 20_000);
    grid.dedup();
    scan(m, s, &grid, |theta| C64::from_polar(1.0, theta))
}

/// The sampled loop with a round trip of `d` periods (all on the master → slave direction:
/// only the round trip matters), as one matrix on `[S_m, S_s, y_m(k−1), …, y_m(k−d)]`.
pub fn sampled_loop(m: &StateSpace, s: &StateSpace, d: usize) -> Option<DMatrix<f64>> {
    if d == 0 {
        return zero_delay_loop(m, s);
    }
    let (nm, ns, k) = (m.a.nrows(), s.a.nrows(), m.c.nrows());
    // The sampled messages do not depend on the message received (D = 0 up to round-off):
    // the sides read the arm realised by the previous command.
    let dim = nm + ns + k * d;
    let mut a = DMatrix::<f64>::zeros(dim, dim);
    // Master: S_m' = A_m S_m + B_m (C_s S_s + D_s y_m(k−d)).
    a.view_mut((0, 0), (nm, nm)).copy_from(&m.a);
    a.view_mut((0, nm), (nm, ns)).copy_from(&(&m.b * &s.c));
    let last = nm + ns + k * (d - 1);
    a.view_mut((0, last), (nm, k)).copy_from(&(&m.b * &s.d));
    // Slave: S_s' = A_s S_s + B_s y_m(k−d).
    a.view_mut((nm, nm), (ns, ns)).copy_from(&s.a);
    a.view_mut((nm, last), (ns, k)).copy_from(&s.b);
    // The register: y_m(k) = C_m S_m + D_m (C_s S_s + D_s y_m(k−d)) enters first, the others
    // shift.
    a.view_mut((nm + ns, 0), (k, nm)).copy_from(&m.c);
    a.view_mut((nm + ns, nm), (k, ns)).copy_from(&(&m.d * &s.c));
    let mut through = a.view_mut((nm + ns, last), (k, k));
    through += &m.d * &s.d;
    for j in 1..d {
        let (r, c) = (nm + ns + k * j, nm + ns + k * (j - 1));
        a.view_mut((r, c), (k, k)).fill_with_identity();
    }
    Some(a)
}

/// The spectral radius of [`sampled_loop`] with `d` delay periods.
pub fn sampled_radius(m: &StateSpace, s: &StateSpace, d: usize) -> f64 {
    sampled_loop(m, s, d).map_or(f64::INFINITY, |a| spectral_radius(&a))
}

/// The root of `g` nearest `z0`, by Newton's method with a central-difference derivative:
/// `None` if it does not converge to `1e-13` in 60 steps.
pub fn root_near(g: impl Fn(C64) -> Option<C64>, z0: C64) -> Option<C64> {
    let mut z = z0;
    let eps = 1e-7 * z0.norm().max(1e-3);
    for _ in 0..60 {
        let gz = g(z)?;
        let dg = (g(z + eps)? - g(z - eps)?) / (2.0 * eps);
        let step = gz / dg;
        z -= step;
        if !(z.re.is_finite() && z.im.is_finite()) {
            return None;
        }
        if step.norm() < 1e-13 * z.norm().max(1.0) {
            return Some(z);
        }
    }
    None
}

/// The sampled loop's characteristic root nearest `z0` for a round trip of `d` periods:
/// a root of `det(I − L(z) z^{−d})`. Following the crossing root ([`first_crossing_sampled`])
/// to the whole delays on either side of the crossing shows it inside the unit circle below
/// and outside above, without the register form's `8d`-dimensional eigenproblem.
pub fn sampled_root(m: &StateSpace, s: &StateSpace, d: usize, z0: C64) -> Option<C64> {
    root_near(
        |z| {
            let l = loop_gain(m, s, z)? * z.powi(-(d as i32));
            let k = l.nrows();
            Some((DMatrix::<C64>::identity(k, k) - l).determinant())
        },
        z0,
    )
}

/// The continuous loop's characteristic root nearest `s0` for a round trip of `t` seconds:
/// a root of `det(I − L(s) e^{−st})`.
pub fn continuous_root(m: &StateSpace, s: &StateSpace, t: f64, s0: C64) -> Option<C64> {
    root_near(
        |z| {
            let l = loop_gain(m, s, z)? * (-z * t).exp();
            let k = l.nrows();
            Some((DMatrix::<C64>::identity(k, k) - l).determinant())
        },
        s0,
    )
}

/// The `[n/n]` Padé approximant of `e^{−p}` as a state-space system in `p`
/// (controllable canonical form): `(A, B, C, D)` with `D = (−1)^n`.
fn pade(n: usize) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, f64) {
    // e^{−p} ≈ Σ c_k (−p)^k / Σ c_k p^k, c_k = (2n−k)! n! / ((2n)! k! (n−k)!).
    let fact = |k: usize| (1..=k).map(|v| v as f64).product::<f64>();
    let c: Vec<f64> = (0..=n)
        .map(|k| fact(2 * n - k) * fact(n) / (fact(2 * n) * fact(k) * fact(n - k)))
        .collect();
    let lead = c[n];
    // Denominator monic: p^n + a_{n−1} p^{n−1} + … + a_0, a_k = c_k / c_n.
    let den: Vec<f64> = c.iter().map(|v| v / lead).collect();
    // Numerator with the same scaling: b_k = c_k (−1)^k / c_n.
    let num: Vec<f64> = c
        .iter()
        .enumerate()
        .map(|(k, v)| v * if k % 2 == 0 { 1.0 } else { -1.0 } / lead)
        .collect();
    let d = num[n];
    let mut a = DMatrix::<f64>::zeros(n, n);
    for i in 0..n - 1 {
        a[(i, i + 1)] = 1.0;
    }
    for k in 0..n {
        a[(n - 1, k)] = -den[k];
    }
    let mut b = DMatrix::<f64>::zeros(n, 1);
    b[(n - 1, 0)] = 1.0;
    // Strictly proper part: (num − d den) / den.
    let cm = DMatrix::<f64>::from_fn(1, n, |_, k| num[k] - d * den[k]);
    (a, b, cm, d)
}

/// The loop with the master → slave messages through an order-`n` Padé approximant of
/// `e^{−sT}` (one per signal), as one matrix.
pub fn pade_loop(m: &StateSpace, s: &StateSpace, n: usize, t: f64) -> Option<DMatrix<f64>> {
    let (ap, bp, cp, dp) = pade(n);
    // p = sT: ξ' = (Ap ξ + Bp u) / T.
    let (nm, ns, k) = (m.a.nrows(), s.a.nrows(), m.c.nrows());
    let np = n * k;
    let dim = nm + ns + np;
    // Block-diagonal Padé over the k channels.
    let mut a_p = DMatrix::<f64>::zeros(np, np);
    let mut b_p = DMatrix::<f64>::zeros(np, k);
    let mut c_p = DMatrix::<f64>::zeros(k, np);
    for j in 0..k {
        a_p.view_mut((j * n, j * n), (n, n)).copy_from(&(&ap / t));
        b_p.view_mut((j * n, j), (n, 1)).copy_from(&(&bp / t));
        c_p.view_mut((j, j * n), (1, n)).copy_from(&cp);
    }
    // y_m = C_m x_m + D_m y_s, y_s = C_s x_s + D_s w_s, w_s = C_p ξ + d_p y_m:
    // (I − d_p D_m D_s) y_m = C_m x_m + D_m C_s x_s + D_m D_s C_p ξ.
    let eye = DMatrix::<f64>::identity(k, k);
    let lhs = &eye - &m.d * &s.d * dp;
    let mut rhs = DMatrix::<f64>::zeros(k, dim);
    rhs.view_mut((0, 0), (k, nm)).copy_from(&m.c);
    rhs.view_mut((0, nm), (k, ns)).copy_from(&(&m.d * &s.c));
    rhs.view_mut((0, nm + ns), (k, np))
        .copy_from(&(&m.d * &s.d * &c_p));
    let ym = lhs.lu().solve(&rhs)?;
    // w_s = C_p ξ + d_p y_m; y_s = C_s x_s + D_s w_s.
    let mut ws = &ym * dp;
    let mut ws_xi = ws.view_mut((0, nm + ns), (k, np));
    ws_xi += &c_p;
    let mut ys = &s.d * &ws;
    let mut ys_s = ys.view_mut((0, nm), (k, ns));
    ys_s += &s.c;
    let mut a = DMatrix::<f64>::zeros(dim, dim);
    a.view_mut((0, 0), (nm, nm)).copy_from(&m.a);
    a.view_mut((nm, nm), (ns, ns)).copy_from(&s.a);
    a.view_mut((nm + ns, nm + ns), (np, np)).copy_from(&a_p);
    let mut r = a.rows_mut(0, nm);
    r += &m.b * &ys;
    let mut r = a.rows_mut(nm, ns);
    r += &s.b * &ws;
    let mut r = a.rows_mut(nm + ns, np);
    r += &b_p * &ym;
    Some(a)
}

/// The smallest round-trip delay at which the order-`n` Padé loop has an eigenvalue with a
/// positive real part, searched from `t_guess / 20` upward in steps of 5 % and bisected to
/// `1e-6` relative; `None` if stable up to `20 t_guess`.
pub fn pade_critical_delay(m: &StateSpace, s: &StateSpace, n: usize, t_guess: f64) -> Option<f64> {
    // An eigenvalue that did not converge (NaN) counts as unstable.
    let unstable = |t: f64| {
        pade_loop(m, s, n, t).is_none_or(|a| {
            let r = max_real(&a);
            r > 0.0 || r.is_nan()
        })
    };
    let mut lo = t_guess / 20.0;
    if unstable(lo) {
        return Some(0.0);
    }
    let mut hi = lo;
    while !unstable(hi) {
        lo = hi;
        hi *= 1.05;
        if hi > 20.0 * t_guess {
            return None;
        }
    }
    while (hi - lo) > 1e-6 * hi {
        let mid = 0.5 * (lo + hi);
        if unstable(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

#[cfg(test)]
mod tests;
