//! Contact events on the exact propagator's solution: a rigorous test that a step holds
//! none, and the earliest crossing on the solution's own Taylor polynomial.
//!
//! Within one contact configuration the state obeys x' = A_c x + g_c exactly, so every
//! event function g(t) (a mesh's oriented deflection d, or d + B: [`super::contact`]) is a
//! known analytic function of time. Derived here:
//!
//! - **No event on a step, proved.** Over a step of length h the event function is
//!   bounded by its cubic Hermite interpolant through (g, g') at both ends, within
//!   h^4 / 384 max |g''''| (the interpolation remainder, e.g. Burden & Faires, Numerical
//!   Analysis, thm. 3.9). With z = x' (which obeys z' = A_c z) and the configuration's
//!   energy seminorm ||w||_H^2 = w_y^T K_c w_y + w_v^T w_v, g'''' = o b^T (A_c^2 z)_v, so
//!   |g''''| <= |b| ||A_c^2 z||_H <= |b| rho^2 ||z||_H, with rho >= ||A_c||_H (the
//!   propagator's Gershgorin bound), and ||z(t)||_H never grows inside a configuration
//!   (d/dt 1/2 ||z||_H^2 = -z_v^T C_c z_v <= 0, the Lyapunov identity of the propagator's
//!   work accounting). So ||z||_H at the configuration's entry bounds every later step: if
//!   the interpolant's extreme plus that margin stays inside the contact state, the step
//!   has no event, not even a grazing pair of crossings. [`hermite_extreme`].
//! - **Otherwise, the earliest crossing.** From the step's start the state's Taylor
//!   polynomial x(t0 + s sigma) = sum_k u_k s^k (sigma rho <= 1, remainder below 1e-15)
//!   gives each event function as a polynomial q(s) on [0, 1]. [`first_outside`] samples q,
//!   bounds |q''| by its coefficients (sum k (k - 1) |q_k|), and so proves each sub-interval
//!   free of a crossing or subdivides it; the first sign change is bisected to 1e-15 s.
//!   The event time is then on the solution itself (to the series' round-off), and the
//!   state at it is the same polynomial's value.

/// Sub-intervals of [0, 1] sampled per level of [`first_outside`].
const SAMPLES: usize = 16;

/// Event times are located to this (s).
pub const TIME_TOLERANCE_S: f64 = 1e-15;

/// The largest value over [0, 1] of the cubic Hermite interpolant through (q(0), q'(0))
/// and (q(1), q'(1)) of a step of length `h` (s), with `rate_a`, `rate_b` the derivatives
/// in 1/s (so that q' in the step's unit variable is h times them).
pub fn hermite_extreme(q_a: f64, rate_a: f64, q_b: f64, rate_b: f64, h: f64) -> f64 {
    let (d_a, d_b) = (h * rate_a, h * rate_b);
    // H(s) = c0 + c1 s + c2 s^2 + c3 s^3.
    let (c0, c1) = (q_a, d_a);
    let c2 = -3.0 * q_a - 2.0 * d_a + 3.0 * q_b - d_b;
    let c3 = 2.0 * q_a + d_a - 2.0 * q_b + d_b;
    let at = |s: f64| c0 + s * (c1 + s * (c2 + s * c3));
    let mut top = q_a.max(q_b);
    // Stationary points: c1 + 2 c2 s + 3 c3 s^2 = 0.
    let (a, b, c) = (3.0 * c3, 2.0 * c2, c1);
    let mut consider = |s: f64| {
        if s > 0.0 && s < 1.0 {
            top = top.max(at(s));
        }
    };
    if a.abs() <= 1e-14 * (b.abs() + c.abs()) {
        if b != 0.0 {
            consider(-c / b);
        }
    } else {
        let disc = b * b - 4.0 * a * c;
        if disc >= 0.0 {
            let root = disc.sqrt();
            // The stable pair of roots.
            let w = -0.5 * (b + b.signum() * root);
            if w != 0.0 {
                consider(w / a);
                consider(c / w);
            } else {
                consider(0.0);
            }
        }
    }
    top
}

/// The margin h^4 / 384 |b| rho^2 Z by which the event function may exceed its cubic
/// interpolant on a step (module doc): `b_norm` |b_m|, `rho` the configuration's norm
/// bound, `z_norm` ||x'||_H at the configuration's entry.
pub fn hermite_margin(h: f64, b_norm: f64, rho: f64, z_norm: f64) -> f64 {
    let h2 = h * h;
    h2 * h2 / 384.0 * b_norm * rho * rho * z_norm
}

/// Horner's rule for q(s) = sum_k q[k] s^k.
fn eval(q: &[f64], s: f64) -> f64 {
    q.iter().rev().fold(0.0, |acc, &c| acc * s + c)
}

/// The earliest s in (0, 1] at which q(s) > 0 (q = sum_k q[k] s^k, q(0) <= 0 counts as
/// inside), located to `resolution` in s: the end of the bracket at which q is already
/// positive. `None` when q is proved to stay <= 0 on [0, 1] up to that resolution (a
/// tangency closer than it is not an event).
pub fn first_outside(q: &[f64], resolution: f64) -> Option<f64> {
    // |q''| on [0, 1] <= sum k (k - 1) |q_k|.
    let curvature: f64 = q
        .iter()
        .enumerate()
        .skip(2)
        .map(|(k, c)| (k * (k - 1)) as f64 * c.abs())
        .sum();
    search(q, 0.0, 1.0, curvature, resolution)
}

/// [`first_outside`] on [lo, hi] (q(lo) <= 0 assumed).
fn search(q: &[f64], lo: f64, hi: f64, curvature: f64, resolution: f64) -> Option<f64> {
    let width = (hi - lo) / SAMPLES as f64;
    // Between two samples q exceeds their chord by at most curvature width^2 / 8.
    let margin = curvature * width * width / 8.0;
    let mut left = eval(q, lo).min(0.0);
    for j in 1..=SAMPLES {
        let (a, b) = (
            lo + (j - 1) as f64 * width,
            if j == SAMPLES { hi } else { lo + j as f64 * width },
        );
        let right = eval(q, b);
        if right > 0.0 {
            return Some(bisect(q, a, b, resolution));
        }
        if left.max(right) + margin > 0.0 && b - a > resolution {
            if let Some(s) = search(q, a, b, curvature, resolution) {
                return Some(s);
            }
        }
        left = right;
    }
    None
}

/// The crossing in [a, b] with q(a) <= 0 < q(b), to `resolution`: the end where q > 0.
fn bisect(q: &[f64], mut a: f64, mut b: f64, resolution: f64) -> f64 {
    while b - a > resolution {
        let mid = 0.5 * (a + b);
        if mid <= a || mid >= b {
            break;
        }
        if eval(q, mid) > 0.0 {
            b = mid;
        } else {
            a = mid;
        }
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hermite_extreme_of_a_cubic_is_its_maximum() {
        // q(s) = -1 + 6 s - 6 s^2 (max 0.5 at s = 0.5) over a step of length 2.
        let (h, q) = (2.0, |s: f64| -1.0 + 6.0 * s - 6.0 * s * s);
        let dq = |s: f64| (6.0 - 12.0 * s) / h;
        let top = hermite_extreme(q(0.0), dq(0.0), q(1.0), dq(1.0), h);
        assert!((top - 0.5).abs() < 1e-14, "{top}");
        // Monotone: the larger end.
        assert_eq!(hermite_extreme(-1.0, 0.5, 0.0, 0.5, 2.0), 0.0);
    }

    #[test]
    fn a_grazing_pair_is_found_and_a_near_miss_is_not() {
        // q(s) = -(s - 0.3)^2 + 1e-6: outside on (0.3 - 1e-3, 0.3 + 1e-3), inside at both ends.
        let graze = [-0.09 + 1e-6, 0.6, -1.0];
        let s = first_outside(&graze, 1e-15).expect("the pair of crossings");
        assert!((s - (0.3 - 1e-3)).abs() < 1e-12, "{s}");
        // The same parabola 1e-6 lower touches nothing.
        assert_eq!(first_outside(&[-0.09 - 1e-6, 0.6, -1.0], 1e-15), None);
        // A plain crossing of a degree-5 polynomial: q = s^5 - 0.5^5.
        let s = first_outside(&[-0.03125, 0.0, 0.0, 0.0, 0.0, 1.0], 1e-15).unwrap();
        assert!((s - 0.5).abs() < 1e-14);
    }
}
