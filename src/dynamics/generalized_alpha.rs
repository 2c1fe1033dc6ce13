//! Implicit fixed-step integration of the modal equations ([`super::system`]):
//! the generalized-alpha method (Chung & Hulbert 1993, J. Appl. Mech. 60: eqs. 7-9 and
//! 25-26 for alpha_m, alpha_f, beta, gamma from rho_inf), with Newmark's average
//! acceleration rule (beta = 1/4, gamma = 1/2, alpha_m = alpha_f = 0) as a special case.
//!
//! Each step solves S a = r with S = (1 - a_m) I + (1 - a_f)(gamma h C + beta h^2 K),
//! which is diagonal plus B diag(w) B^T: by the Woodbury identity
//! S^-1 r = D^-1 r - D^-1 B (I + W G)^-1 W B^T D^-1 r, G = B^T D^-1 B (m x m, kept while
//! h is), so a step costs O(n m + m^3) for n modes and m meshes.
//!
//! Jumps: a rectangular-wave stiffness switches inside a step, which makes a fixed-step
//! method first order. Steps are cut to land on every switching instant; the stiffness
//! is constant within each step, and after a jump the acceleration is recomputed from
//! equilibrium with the new stiffness, so the method keeps its order (our derivation of
//! the standard event-landing idea).

use super::system::ModalSystem;

/// Method parameters (values, not code).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Parameters {
    pub alpha_m: f64,
    pub alpha_f: f64,
    pub beta: f64,
    pub gamma: f64,
}

impl Parameters {
    /// Newmark average acceleration (trapezoidal rule): unconditionally stable, no
    /// numerical damping, energy-conserving for linear systems.
    pub fn newmark() -> Self {
        Self {
            alpha_m: 0.0,
            alpha_f: 0.0,
            beta: 0.25,
            gamma: 0.5,
        }
    }

    /// Generalized-alpha with spectral radius `rho_inf` in [0, 1] at infinite frequency
    /// (Chung & Hulbert 1993, eq. 25).
    pub fn generalized_alpha(rho_inf: f64) -> Self {
        let r = rho_inf.clamp(0.0, 1.0);
        let alpha_m = (2.0 * r - 1.0) / (r + 1.0);
        let alpha_f = r / (r + 1.0);
        let gamma = 0.5 - alpha_m + alpha_f;
        let beta = 0.25 * (1.0 - alpha_m + alpha_f).powi(2);
        Self {
            alpha_m,
            alpha_f,
            beta,
            gamma,
        }
    }
}

/// What drives the system: mesh stiffness laws and the modal force.
pub trait Drive {
    /// Absolute mesh stiffnesses k_m at time t (N/m).
    fn mesh_stiffness(&self, t: f64, out: &mut [f64]);
    /// The first time in (t, until] at which some mesh stiffness jumps.
    fn next_jump(&self, t: f64, until: f64) -> Option<f64>;
    /// Mesh m's stiffness k_m(t) (N/m) and its rate dk_m/dt (N/(m s)) where k_m is
    /// differentiable (zero between the jumps of a piecewise-constant law).
    fn mesh_stiffness_and_rate(&self, m: usize, t: f64) -> (f64, f64);
    /// Whether mesh m's stiffness varies continuously in time (ramped rectangular wave,
    /// Fourier series); otherwise it is piecewise constant and changes only at jumps.
    fn varies_continuously(&self, m: usize) -> bool;
    /// The first time in (t, until] at which the rate of some continuously varying mesh
    /// stiffness jumps (the ends of the ramps of a ramped rectangular wave).
    fn next_kink(&self, t: f64, until: f64) -> Option<f64>;
    /// Modal force f(t) (mesh excitation included), into `out`.
    fn force(&self, t: f64, out: &mut [f64]);
    /// Mesh m's static transmission error e_m(t) (m) and its rate (m/s); its force
    /// k_m e_m b_m is part of [`Drive::force`]. Default: none.
    fn transmission_error(&self, _m: usize, _t: f64) -> (f64, f64) {
        (0.0, 0.0)
    }
}

/// State of the modal system.
#[derive(Debug, Clone)]
pub struct State {
    pub t: f64,
    pub y: Vec<f64>,
    pub v: Vec<f64>,
    pub a: Vec<f64>,
}

/// Work done on the vibration since t = 0 (J per unit modal mass, i.e. J for
/// mass-normalised modes): by the forces, by the dampers, and by the changes of the mesh
/// stiffness (1/2 dk delta^2 at each jump; for a continuously varying stiffness also the
/// integral of 1/2 sum_m k_m' delta_m^2). With Newmark's rule ([`Stepper`]) the discrete
/// balance E(t) - E(0) = input - dissipated + parametric holds to round-off (our
/// derivation: with y and v advanced by the trapezoidal rule, dE = h v_mid . (f_mid - C
/// v_mid)); the Dormand-Prince engine integrates it with the state
/// ([`super::explicit`]), the exact propagator has it in closed form
/// ([`super::propagator`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct Work {
    pub input_j: f64,
    pub dissipated_j: f64,
    pub parametric_j: f64,
}

/// Integrator statistics.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct Stats {
    pub steps: usize,
    /// Steps shortened to land on a stiffness jump.
    pub landing_steps: usize,
    pub force_evaluations: usize,
    /// Rebuilds of the m x m capacitance G (once per distinct step size).
    pub capacitance_builds: usize,
    /// Exact propagator: contact configurations built.
    pub configurations: usize,
    /// Exact propagator: sample-step matrices exp(A_c h) cached.
    pub step_matrices: usize,
    /// Exact propagator: times the configuration cache was full and emptied.
    pub cache_flushes: usize,
    /// Exact propagator: modes reachable from the start state and the force (integrated).
    pub reachable_modes: usize,
    /// Exact propagator with contact: steps not proved free of events (searched on the
    /// Taylor polynomial), and the contact events found.
    pub event_searches: usize,
    pub contact_events: usize,
}

/// Workspace and method for one integration.
pub struct Stepper<'a> {
    sys: &'a ModalSystem,
    p: Parameters,
    h: f64,
    g_h: f64,
    g: Vec<f64>,
    d: Vec<f64>,
    pub stats: Stats,
    pub energy: Work,
    k_step: Vec<f64>,
    k_end: Vec<f64>,
    defl_start: Vec<f64>,
    f_now: Vec<f64>,
    f_next: Vec<f64>,
    work: Vec<f64>,
    defl: Vec<f64>,
    defl_y: Vec<f64>,
    v_star: Vec<f64>,
    y_star: Vec<f64>,
    dk: Vec<f64>,
    mesh_w: Vec<f64>,
    ones: Vec<f64>,
    capacitance: Vec<f64>,
    solution: Vec<f64>,
    correction: Vec<f64>,
    jumped: bool,
    /// Whether `k_end` holds the stiffness the state is in equilibrium with (set by
    /// [`Stepper::initial`] and by every step).
    k_end_known: bool,
}

impl<'a> Stepper<'a> {
    pub fn new(sys: &'a ModalSystem, p: Parameters, h: f64) -> Self {
        let (n, m) = (sys.n_modes(), sys.n_meshes());
        Self {
            sys,
            p,
            h,
            g_h: f64::NAN,
            g: vec![0.0; m * m],
            d: vec![0.0; n],
            stats: Stats::default(),
            energy: Work::default(),
            k_step: vec![0.0; m],
            k_end: vec![0.0; m],
            defl_start: vec![0.0; m],
            f_now: vec![0.0; n],
            f_next: vec![0.0; n],
            work: vec![0.0; n],
            defl: vec![0.0; m],
            defl_y: vec![0.0; m],
            v_star: vec![0.0; n],
            y_star: vec![0.0; n],
            dk: vec![0.0; m],
            mesh_w: vec![0.0; m],
            ones: vec![1.0; m],
            capacitance: vec![0.0; m * m],
            solution: vec![0.0; n],
            correction: vec![0.0; n],
            jumped: true,
            k_end_known: false,
        }
    }

    /// The mesh stiffnesses (N/m) the last step ended with (`None` before the first): at
    /// a jump, those before it.
    pub fn stiffness(&self) -> Option<&[f64]> {
        (self.stats.steps > 0).then_some(&self.k_end[..])
    }

    /// The state at rest (or displaced) at `t0`, with the acceleration from equilibrium.
    pub fn initial(&mut self, drive: &dyn Drive, t0: f64, y: Vec<f64>, v: Vec<f64>) -> State {
        let mut state = State {
            t: t0,
            a: vec![0.0; y.len()],
            y,
            v,
        };
        drive.mesh_stiffness(t0, &mut self.k_step);
        // The start state holds the stiffness at t0 (what a sample there reports).
        self.k_end.copy_from_slice(&self.k_step);
        self.k_end_known = true;
        self.equilibrium_acceleration(drive, &mut state);
        state
    }

    /// a = f - C v - K y at the state's time, with the stiffness in `k_step`.
    fn equilibrium_acceleration(&mut self, drive: &dyn Drive, s: &mut State) {
        drive.force(s.t, &mut self.f_now);
        self.stats.force_evaluations += 1;
        let sys = self.sys;
        let mut acc = self.f_now.clone();
        for (i, a) in acc.iter_mut().enumerate() {
            *a -= sys.damping[i] * s.v[i] + sys.omega2[i] * s.y[i];
        }
        let dk: Vec<f64> = self
            .k_step
            .iter()
            .zip(&sys.mesh_mean)
            .map(|(k, mean)| -(k - mean))
            .collect();
        sys.mesh_deflections(&s.y, &mut self.defl);
        sys.add_mesh_term(&dk, &self.defl.clone(), &mut acc);
        let cm: Vec<f64> = sys.mesh_damping.iter().map(|c| -c).collect();
        sys.mesh_deflections(&s.v, &mut self.defl);
        sys.add_mesh_term(&cm, &self.defl.clone(), &mut acc);
        s.a = acc;
    }

    /// Advances `s` by one step of at most `h`, landing on a stiffness jump if one comes
    /// first; returns the step taken.
    pub fn step(&mut self, drive: &dyn Drive, s: &mut State, t_end: f64) -> f64 {
        let target = (s.t + self.h).min(t_end);
        let (t1, lands, at_start) = next_event(drive, s.t, target, 1e-9 * self.h);
        // A jump right at the start: the stiffness changes at the start of this step.
        self.jumped |= at_start;
        let h = t1 - s.t;
        // The stiffness just inside both ends of the step: right after t_n, right before
        // t_n+1 (equal within a constant-stiffness interval; a jump sits at an end).
        let inside = 1e-7 * h;
        drive.mesh_stiffness(s.t + inside, &mut self.k_step);
        // Any change from the stiffness the last step ended with is a jump at t_n, found
        // or not: the acceleration must then come from equilibrium with the new one.
        let changed = self
            .k_step
            .iter()
            .zip(&self.k_end)
            .zip(&self.sys.mesh_mean)
            .any(|((a, b), m)| (a - b).abs() > 1e-12 * m);
        if changed && self.k_end_known {
            // A jump at fixed displacement adds 1/2 (k+ - k-) delta^2 of strain energy.
            self.sys.mesh_deflections(&s.y, &mut self.defl);
            for j in 0..self.sys.n_meshes() {
                self.energy.parametric_j += 0.5 * (self.k_step[j] - self.k_end[j]) * self.defl[j] * self.defl[j];
            }
        }
        self.jumped |= changed;
        drive.mesh_stiffness(t1 - inside, &mut self.k_end);
        self.k_end_known = true;
        if self.jumped {
            self.equilibrium_acceleration(drive, s);
        }
        self.advance(drive, s, h);
        if lands && t1 < target {
            self.stats.landing_steps += 1;
        }
        // The stiffness of the next step differs: its acceleration comes from equilibrium.
        self.jumped = lands;
        h
    }

    fn advance(&mut self, drive: &dyn Drive, s: &mut State, h: f64) {
        let sys = self.sys;
        let (n, m) = (sys.n_modes(), sys.n_meshes());
        let Parameters {
            alpha_m,
            alpha_f,
            beta,
            gamma,
        } = self.p;
        let t1 = s.t + h;
        drive.force(s.t, &mut self.f_now);
        drive.force(t1, &mut self.f_next);
        self.stats.force_evaluations += 2;
        // Predictors: y^ = y + h v + h^2 (1/2 - beta) a, v^ = v + h (1 - gamma) a; the
        // alpha_f point mixes them with the start: v* = (1-af) v^ + af v, y* likewise.
        for i in 0..n {
            self.v_star[i] = (1.0 - alpha_f) * (s.v[i] + h * (1.0 - gamma) * s.a[i]) + alpha_f * s.v[i];
            self.y_star[i] = s.y[i] + h * s.v[i] + h * h * (0.5 - beta) * s.a[i];
        }
        // r = f_{n+1-af} - am a_n - C v* - [(1-af) K_{n+1} y^ + af K_n y_n]; the mesh parts
        // as one rank-m term.
        for i in 0..n {
            self.work[i] = (1.0 - alpha_f) * self.f_next[i] + alpha_f * self.f_now[i]
                - alpha_m * s.a[i]
                - sys.damping[i] * self.v_star[i]
                - sys.omega2[i] * ((1.0 - alpha_f) * self.y_star[i] + alpha_f * s.y[i]);
        }
        sys.mesh_deflections(&self.v_star, &mut self.defl);
        sys.mesh_deflections(&self.y_star, &mut self.defl_y);
        sys.mesh_deflections(&s.y, &mut self.defl_start);
        for j in 0..m {
            let dk_start = self.k_step[j] - sys.mesh_mean[j];
            self.dk[j] = self.k_end[j] - sys.mesh_mean[j];
            self.mesh_w[j] = -(sys.mesh_damping[j] * self.defl[j]
                + (1.0 - alpha_f) * self.dk[j] * self.defl_y[j]
                + alpha_f * dk_start * self.defl_start[j]);
        }
        sys.add_mesh_term(&self.mesh_w, &self.ones, &mut self.work);
        // S = D + B W B^T.
        let c_f = 1.0 - alpha_f;
        for j in 0..m {
            self.mesh_w[j] = c_f * (gamma * h * sys.mesh_damping[j] + beta * h * h * self.dk[j]);
        }
        self.prepare(h);
        self.woodbury_solve();
        let v_old = s.v.clone();
        for i in 0..n {
            let a_new = self.solution[i];
            s.y[i] += h * s.v[i] + h * h * ((0.5 - beta) * s.a[i] + beta * a_new);
            s.v[i] += h * ((1.0 - gamma) * s.a[i] + gamma * a_new);
            s.a[i] = a_new;
        }
        s.t = t1;
        self.stats.steps += 1;
        self.account_work(&v_old, &s.v, h);
        // A stiffness that varies inside the step (ramps, Fourier): the step starts in
        // equilibrium with K_n (k_step) and ends with K_n+1 (k_end). With Newmark's rule
        // E_n+1 - E_n = h v_mid . (f_mid - C v_mid) + 1/2 y_n^T (K_n+1 - K_n) y_n+1 exactly
        // (derived here: v_mid . (v_n+1 - v_n) = -(y_n+1 - y_n) . (K_n y_n + K_n+1 y_n+1) / 2
        // + ..., and the strain terms leave 1/2 y_n^T (K_n+1 - K_n) y_n+1), so that is the
        // step's parametric work. Zero, and skipped, between the jumps of a
        // piecewise-constant law.
        if self.k_end.iter().zip(&self.k_step).any(|(a, b)| a != b) {
            sys.mesh_deflections(&s.y, &mut self.defl);
            for j in 0..m {
                self.energy.parametric_j += 0.5 * (self.k_end[j] - self.k_step[j]) * self.defl_start[j] * self.defl[j];
            }
        }
    }

    /// Input and dissipated work over a step, with the midpoint velocity and force.
    fn account_work(&mut self, v_old: &[f64], v_new: &[f64], h: f64) {
        let sys = self.sys;
        let v_mid: Vec<f64> = v_old.iter().zip(v_new).map(|(a, b)| 0.5 * (a + b)).collect();
        let input: f64 = (0..sys.n_modes())
            .map(|i| 0.5 * (self.f_now[i] + self.f_next[i]) * v_mid[i])
            .sum();
        let mut dissipated: f64 = (0..sys.n_modes()).map(|i| sys.damping[i] * v_mid[i] * v_mid[i]).sum();
        sys.mesh_deflections(&v_mid, &mut self.defl);
        dissipated += self
            .defl
            .iter()
            .zip(&sys.mesh_damping)
            .map(|(d, c)| c * d * d)
            .sum::<f64>();
        self.energy.input_j += h * input;
        self.energy.dissipated_j += h * dissipated;
    }

    /// D and G = B^T D^-1 B for step `h` (rebuilt only when h changes).
    fn prepare(&mut self, h: f64) {
        if h == self.g_h {
            return;
        }
        let sys = self.sys;
        let Parameters {
            alpha_m,
            alpha_f,
            beta,
            gamma,
        } = self.p;
        let (n, m) = (sys.n_modes(), sys.n_meshes());
        for i in 0..n {
            self.d[i] = (1.0 - alpha_m) + (1.0 - alpha_f) * (gamma * h * sys.damping[i] + beta * h * h * sys.omega2[i]);
        }
        // G = B^T D^-1 B as one small matrix product.
        let scaled = faer::Mat::from_fn(n, m, |i, a| sys.b[(i, a)] / self.d[i]);
        let g = sys.b.transpose() * &scaled;
        for a in 0..m {
            for b in 0..m {
                self.g[a * m + b] = g[(a, b)];
            }
        }
        self.g_h = h;
        self.stats.capacitance_builds += 1;
    }

    /// S^-1 r into `solution`, for r in `work` and S = D + B diag(mesh_w) B^T.
    fn woodbury_solve(&mut self) {
        let sys = self.sys;
        let (n, m) = (sys.n_modes(), sys.n_meshes());
        for i in 0..n {
            self.solution[i] = self.work[i] / self.d[i];
        }
        if m == 0 || self.mesh_w.iter().all(|&x| x == 0.0) {
            return;
        }
        sys.mesh_deflections(&self.solution, &mut self.defl);
        // (I + W G) z = W B^T D^-1 r.
        for i in 0..m {
            self.defl[i] *= self.mesh_w[i];
            for j in 0..m {
                self.capacitance[i * m + j] = f64::from(u8::from(i == j)) + self.mesh_w[i] * self.g[i * m + j];
            }
        }
        solve_small(&mut self.capacitance, &mut self.defl, m);
        self.correction.iter_mut().for_each(|c| *c = 0.0);
        sys.add_mesh_term(&self.ones, &self.defl, &mut self.correction);
        for i in 0..n {
            self.solution[i] -= self.correction[i] / self.d[i];
        }
    }
}

/// The end of the next step from `t` towards `target`: the first stiffness jump in
/// (t, target], or `target`. Jumps within `min_gap` of `t` are ones already passed up to
/// rounding and are skipped (reported as `at_start`). Returns (end, lands on a jump, at_start).
pub fn next_event(drive: &dyn Drive, t: f64, target: f64, min_gap: f64) -> (f64, bool, bool) {
    let mut search = t;
    let mut at_start = false;
    loop {
        match drive.next_jump(search, target) {
            Some(j) if j - t <= min_gap => {
                at_start = true;
                if j <= search {
                    return (target, false, at_start);
                }
                search = j;
            }
            Some(j) => return (j, true, at_start),
            None => return (target, false, at_start),
        }
    }
}

/// Gaussian elimination with partial pivoting on a small dense system (row-major `a`).
pub(crate) fn solve_small(a: &mut [f64], b: &mut [f64], m: usize) {
    for col in 0..m {
        let pivot = (col..m)
            .max_by(|&i, &j| a[i * m + col].abs().total_cmp(&a[j * m + col].abs()))
            .unwrap_or(col);
        if pivot != col {
            for k in 0..m {
                a.swap(col * m + k, pivot * m + k);
            }
            b.swap(col, pivot);
        }
        let p = a[col * m + col];
        for row in col + 1..m {
            let f = a[row * m + col] / p;
            if f != 0.0 {
                for k in col..m {
                    a[row * m + k] -= f * a[col * m + k];
                }
                b[row] -= f * b[col];
            }
        }
    }
    for col in (0..m).rev() {
        let s: f64 = (col + 1..m).map(|k| a[col * m + k] * b[k]).sum();
        b[col] = (b[col] - s) / a[col * m + col];
    }
}
