//! Explicit adaptive Runge-Kutta integration of the modal equations with the `ode_solvers`
//! crate (Dormand & Prince: Dopri5, order 5(4); Dop853, order 8(5,3); Hairer, Norsett &
//! Wanner, "Solving ODEs I", 1993), on the first-order form x = [y; v]:
//!
//!   y' = v,   v' = f - C_d v - Lambda y - B diag(k_m - k_m,mean) B^T y - B diag(c_m) B^T v.
//!
//! Run in segments: each segment ends at the next stiffness jump or sample time, so the
//! right-hand side is smooth inside every segment (adaptive steppers otherwise crawl
//! through the jumps of a rectangular-wave stiffness), and memory stays flat on long runs
//! (the crate stores every accepted step of a segment, and a segment is short).

use ode_solvers::dop_shared::{IntegrationError, OutputType, System};
use ode_solvers::{DVector, Dop853, Dopri5};

use super::generalized_alpha::{Drive, State, Stats, next_event};
use super::system::ModalSystem;

/// Which Dormand-Prince pair.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum Method {
    Dopri5,
    Dop853,
}

/// The right-hand side within one segment (local time tau = t - t0): the mesh stiffness
/// is constant there, the force is evaluated at t0 + tau.
struct Segment<'a> {
    sys: &'a ModalSystem,
    drive: &'a dyn Drive,
    t0: f64,
    dk: Vec<f64>,
}

impl System<f64, DVector<f64>> for Segment<'_> {
    fn system(&self, tau: f64, x: &DVector<f64>, dx: &mut DVector<f64>) {
        let sys = self.sys;
        let n = sys.n_modes();
        let (y, v) = (&x.as_slice()[..n], &x.as_slice()[n..]);
        let out = dx.as_mut_slice();
        out[..n].copy_from_slice(v);
        let acc = &mut out[n..];
        self.drive.force(self.t0 + tau, acc);
        for i in 0..n {
            acc[i] -= sys.damping[i] * v[i] + sys.omega2[i] * y[i];
        }
        for (m, column) in sys.b_columns.iter().enumerate() {
            let dy: f64 = column.iter().zip(y).map(|(b, y)| b * y).sum();
            let dv: f64 = column.iter().zip(v).map(|(b, v)| b * v).sum();
            let s = self.dk[m] * dy + sys.mesh_damping[m] * dv;
            if s != 0.0 {
                acc.iter_mut().zip(column).for_each(|(a, b)| *a -= b * s);
            }
        }
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExplicitError {
    #[error("the explicit integrator stopped at t = {t_s:.6} s: {reason}")]
    Failed { t_s: f64, reason: String },
}

/// Integrates segment by segment, splitting at stiffness jumps.
pub struct Segmented<'a> {
    sys: &'a ModalSystem,
    method: Method,
    rtol: f64,
    atol: f64,
    pub stats: Stats,
    k: Vec<f64>,
    omega_max: f64,
}

impl<'a> Segmented<'a> {
    /// `rtol` relative tolerance; the absolute tolerance is `rtol` times `scale`, the size
    /// of the state to be resolved (e.g. the static deflection in modal coordinates).
    pub fn new(sys: &'a ModalSystem, method: Method, rtol: f64, scale: f64) -> Self {
        let omega_max = sys.omega2.iter().fold(0.0f64, |a, w2| a.max(w2.sqrt()));
        let atol = rtol * scale.max(f64::MIN_POSITIVE);
        Self {
            sys,
            method,
            rtol,
            atol,
            stats: Stats::default(),
            k: vec![0.0; sys.n_meshes()],
            omega_max,
        }
    }

    /// Advances `s` to `until` (times within `eps` are the same instant), one smooth
    /// segment at a time.
    pub fn advance_to(&mut self, drive: &dyn Drive, s: &mut State, until: f64, eps: f64) -> Result<(), ExplicitError> {
        let n = self.sys.n_modes();
        while s.t + eps < until {
            let (t1, lands, _) = next_event(drive, s.t, until, eps);
            if lands && t1 < until {
                self.stats.landing_steps += 1;
            }
            drive.mesh_stiffness(0.5 * (s.t + t1), &mut self.k);
            let dk: Vec<f64> = self.k.iter().zip(&self.sys.mesh_mean).map(|(k, m)| k - m).collect();
            let segment = Segment {
                sys: self.sys,
                drive,
                t0: s.t,
                dk,
            };
            let x0 = DVector::from_iterator(2 * n, s.y.iter().chain(&s.v).copied());
            if (t1 - s.t) * self.omega_max < 1e-4 {
                // A sliver between a jump and a sample: a second-order Taylor step is exact
                // to (w h)^3 < 1e-12, where the adaptive solver would not start.
                let h = t1 - s.t;
                let mut dx = DVector::zeros(2 * n);
                segment.system(0.0, &x0, &mut dx);
                for i in 0..n {
                    s.y[i] += h * s.v[i] + 0.5 * h * h * dx[n + i];
                    s.v[i] += h * dx[n + i];
                }
                s.t = t1;
                self.stats.steps += 1;
                self.stats.force_evaluations += 1;
                continue;
            }
            // Local time from 0: the right-hand side is autonomous in the stiffness, and
            // ode_solvers' end-of-interval test is then free of large absolute times.
            let (x1, accepted, evaluations) =
                self.solve(segment, 0.0, t1 - s.t, x0)
                    .map_err(|e| ExplicitError::Failed {
                        t_s: s.t,
                        reason: format!("{e:?}"),
                    })?;
            self.stats.steps += accepted;
            self.stats.force_evaluations += evaluations;
            s.y.copy_from_slice(&x1.as_slice()[..n]);
            s.v.copy_from_slice(&x1.as_slice()[n..]);
            s.t = t1;
        }
        Ok(())
    }

    fn solve(
        &self,
        segment: Segment<'_>,
        t0: f64,
        t1: f64,
        x0: DVector<f64>,
    ) -> Result<(DVector<f64>, usize, usize), IntegrationError> {
        macro_rules! run {
            ($solver:expr) => {{
                let mut solver = $solver;
                let stats = solver.integrate()?;
                let last = solver
                    .y_out()
                    .last()
                    .cloned()
                    .unwrap_or_else(|| DVector::zeros(0));
                (last, stats.accepted_steps as usize, stats.num_eval as usize)
            }};
        }
        // The crate's defaults (Hairer's), but stiffness detection off: the modal system is
        // not stiff for an explicit method at these tolerances, and the detector's estimate
        // is fooled by time-dependent forcing (it flags a 1-DOF oscillator).
        let (h_max, n_max, never) = (t1 - t0, 100_000, u32::MAX);
        let (rtol, atol) = (self.rtol, self.atol);
        Ok(match self.method {
            Method::Dopri5 => run!(Dopri5::from_param(
                segment,
                t0,
                t1,
                t1 - t0,
                x0,
                rtol,
                atol,
                0.9,
                0.04,
                0.2,
                10.0,
                h_max,
                0.0,
                n_max,
                never,
                OutputType::Sparse
            )),
            Method::Dop853 => run!(Dop853::from_param(
                segment,
                t0,
                t1,
                t1 - t0,
                x0,
                rtol,
                atol,
                0.9,
                0.0,
                0.333,
                6.0,
                h_max,
                0.0,
                n_max,
                never,
                OutputType::Sparse
            )),
        })
    }
}
