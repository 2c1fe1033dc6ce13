//! Blocked Householder tridiagonalization of a dense symmetric matrix, A = Q T Q^T, on two
//! cores.
//!
//! Why not faer's: faer 0.24's `tridiag_in_place` is unblocked. For every column it applies
//! the previous rank-2 update to the whole trailing matrix and forms the next product with
//! it in one fused sweep, so each of the n columns reads and writes the trailing triangle:
//! about n^3 / 3 words moved, memory bound (0.7 s at n = 2000 on one core; its rayon
//! version was slower on the 2-core machine). The blocked reduction of Dongarra, Hammarling
//! & Sorensen ("Block reduction of matrices to condensed forms for eigenvalue computations",
//! J. Comput. Appl. Math. 27 (1989) 215-227), which is LAPACK's dsytrd / dlatrd, defers the
//! rank-2 updates of a panel of `nb` columns: inside the panel each column needs only
//! y = A22 v with the trailing matrix as it was at the start of the panel (a symmetric
//! matrix-vector product, which only reads, half of the flops), corrected by the panel's
//! V W^T + W V^T terms (thin products); after the panel one symmetric rank-2k update
//! A22 -= V W^T + W V^T (level 3, the other half of the flops) brings the trailing matrix
//! up to date. The product is the memory-bound half: it is split by columns between two
//! threads (a persistent worker inside a thread scope, woken per column), and so is the
//! rank-2k update.
//!
//! The output is exactly faer's storage, so faer's tridiagonal solvers and its blocked
//! Householder application take it unchanged: T in the diagonal and subdiagonal, the
//! essential parts of the reflectors below the subdiagonal (faer's `make_householder_in_place`
//! for each, so the same signs: beta = -sign(x_0) ||x||, v_0 = 1 and H = I - v v^T / tau,
//! tau = v^T v / 2, i.e. 1 / LAPACK's tau), and the block factors of `householder` built by
//! faer's `upgrade_householder_factor`, as `tridiag_in_place` does.

use std::sync::atomic::{AtomicUsize, Ordering};

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::evd::tridiag::{tridiag_in_place, tridiag_in_place_scratch};
use faer::linalg::householder::{make_householder_in_place, upgrade_householder_factor};
use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::{self, BlockStructure};
use faer::{Accum, ColMut, MatMut, MatRef, Par};

/// Below this order faer's unblocked reduction is used (fits in cache, nothing to gain).
const BLOCKED_MIN: usize = 256;
/// Panel width: columns whose rank-2 updates are deferred to one rank-2k update.
const PANEL: usize = 32;
/// Trailing orders below which the per-column product stays on one thread (the wake-up
/// costs more than half a product).
const SPLIT_MIN: usize = 128;

/// Tridiagonalizes the symmetric matrix whose lower triangle is in `a`, in place, in faer's
/// `tridiag_in_place` storage (see the module doc); `householder` is `bs x (n - 1)` for the
/// block size bs of the factors, as for faer's. The strict upper triangle is not read and
/// left as it is.
pub fn tridiagonalize(a: MatMut<'_, f64>, householder: MatMut<'_, f64>) {
    let n = a.nrows();
    assert!(a.ncols() == n && householder.ncols() == n.saturating_sub(1));
    if n < BLOCKED_MIN || a.row_stride() != 1 {
        unblocked(a, householder);
        return;
    }
    let mut a = a;
    let mut householder = householder;
    let ctx = Context::new(a.as_mut(), PANEL);
    let threads = std::thread::available_parallelism().map_or(1, |t| t.get());
    let taus = if threads >= 2 {
        let team = Team::default();
        std::thread::scope(|scope| {
            scope.spawn(|| team.serve(&ctx));
            let _stop = StopOnDrop(&team);
            ctx.reduce(Some(&team))
        })
    } else {
        ctx.reduce(None)
    };
    drop(ctx);
    block_factors(a.as_ref(), householder.as_mut(), &taus);
}

/// faer's own reduction (small matrices, strided storage).
fn unblocked(a: MatMut<'_, f64>, householder: MatMut<'_, f64>) {
    let n = a.nrows();
    let mut memory = MemBuffer::new(tridiag_in_place_scratch::<f64>(n, Par::Seq, Default::default()));
    tridiag_in_place(a, householder, Par::Seq, MemStack::new(&mut memory), Default::default());
}

/// The block Householder factors from the reflectors below the subdiagonal of `a` and their
/// taus: the tail of faer's `tridiag_in_place` (blocks of `householder.nrows()` reflectors,
/// each factor's diagonal the taus, completed by `upgrade_householder_factor`).
fn block_factors(a: MatRef<'_, f64>, householder: MatMut<'_, f64>, taus: &[f64]) {
    let n = a.nrows() - 1;
    let bs = householder.nrows();
    let essentials = a.submatrix(1, 0, n, n);
    let mut h = householder;
    let mut j = 0;
    while j < n {
        let b = bs.min(n - j);
        let mut block = h.as_mut().submatrix_mut(0, j, b, b);
        for k in 0..b {
            block[(k, k)] = taus[j + k];
        }
        upgrade_householder_factor(block, essentials.submatrix(j, j, n - j, b), b, 1, Par::Seq);
        j += b;
    }
}

/// A column-major f64 array shared by the two threads. Who may touch which entries when is
/// fixed by the protocol of [`Team`]: between two synchronisations each thread writes a
/// set of entries the other neither reads nor writes.
#[derive(Clone, Copy)]
struct Raw {
    ptr: *mut f64,
    ld: usize,
}

// SAFETY: see the type doc; all accesses go through the raw pointer, never references that
// outlive a synchronisation.
unsafe impl Send for Raw {}
unsafe impl Sync for Raw {}

impl Raw {
    /// # Safety
    /// (i, j) within the array.
    unsafe fn at(self, i: usize, j: usize) -> *mut f64 {
        unsafe { self.ptr.add(i + j * self.ld) }
    }

    /// # Safety
    /// Block within the array, no conflicting writer for the lifetime of the view.
    unsafe fn mat<'a>(self, i: usize, j: usize, rows: usize, cols: usize) -> MatRef<'a, f64> {
        unsafe { MatRef::from_raw_parts(self.at(i, j), rows, cols, 1, self.ld as isize) }
    }

    /// # Safety
    /// Block within the array, no other reader or writer for the lifetime of the view.
    unsafe fn mat_mut<'a>(self, i: usize, j: usize, rows: usize, cols: usize) -> MatMut<'a, f64> {
        unsafe { MatMut::from_raw_parts_mut(self.at(i, j), rows, cols, 1, self.ld as isize) }
    }
}

/// The matrix being reduced and the panel workspace.
struct Context {
    n: usize,
    nb: usize,
    a: Raw,
    /// n x 2nb: [V | W] of the current panel (V with its unit entries and zeros above).
    vw: Raw,
    /// n x 2nb: [W | V], so that V W^T + W V^T is one product [V W] [W V]^T.
    wv: Raw,
    /// The worker's part of y = A22 v.
    y: Raw,
    _buffers: (Vec<f64>, Vec<f64>, Vec<f64>),
}

// SAFETY: the raw arrays are shared under `Team`'s protocol (see `Raw`).
unsafe impl Sync for Context {}

impl Context {
    fn new(a: MatMut<'_, f64>, nb: usize) -> Self {
        let n = a.nrows();
        let a = a;
        let a = Raw {
            ptr: a.as_ptr_mut(),
            ld: a.col_stride() as usize,
        };
        let mut vw = vec![0.0; n * 2 * nb];
        let mut wv = vec![0.0; n * 2 * nb];
        let mut y = vec![0.0; n];
        Context {
            n,
            nb,
            a,
            vw: Raw {
                ptr: vw.as_mut_ptr(),
                ld: n,
            },
            wv: Raw {
                ptr: wv.as_mut_ptr(),
                ld: n,
            },
            y: Raw {
                ptr: y.as_mut_ptr(),
                ld: n,
            },
            _buffers: (vw, wv, y),
        }
    }

    /// The whole reduction (main thread); returns faer's taus of the n - 1 reflectors.
    fn reduce(&self, team: Option<&Team>) -> Vec<f64> {
        let (n, nb) = (self.n, self.nb);
        let mut taus = vec![0.0; n - 1];
        let mut k0 = 0;
        while k0 < n - 1 {
            let b = nb.min(n - 1 - k0);
            if b < nb {
                // Columns b..nb of V and W enter the rank-2k product: zero them.
                // SAFETY: the worker is idle between jobs.
                unsafe {
                    self.vw.mat_mut(0, 0, n, 2 * nb).fill(0.0);
                    self.wv.mat_mut(0, 0, n, 2 * nb).fill(0.0);
                }
            }
            self.panel(k0, b, &mut taus, team);
            let t0 = k0 + b;
            let m = n - t0;
            match team {
                Some(team) if m >= SPLIT_MIN => {
                    let s = split(m);
                    team.run(Job::Update { t0, from: s, to: m });
                    self.update(t0, 0, s);
                    team.wait();
                }
                _ => self.update(t0, 0, m),
            }
            k0 = t0;
        }
        taus
    }

    /// Columns k0..k0+b: their reflectors, T's entries, and V, W of the panel.
    fn panel(&self, k0: usize, b: usize, taus: &mut [f64], team: Option<&Team>) {
        let (n, nb, a, vw, wv) = (self.n, self.nb, self.a, self.vw, self.wv);
        let mut t = vec![0.0; 2 * nb];
        for i in 0..b {
            let c = k0 + i;
            // SAFETY: the worker reads only A's trailing block (c+1.., c+1..), V's column i
            // and writes its own y, during `run .. wait`; everything here is outside that.
            unsafe {
                // 1. Column c of the current matrix: A(c.., c) -= V W(c, :)^T + W V(c, :)^T.
                let m1 = n - c;
                if i > 0 {
                    let mut col = a.mat_mut(c, c, m1, 1);
                    matmul(
                        col.as_mut(),
                        Accum::Add,
                        vw.mat(c, 0, m1, i),
                        vw.mat(c, nb, 1, i).transpose(),
                        -1.0,
                        Par::Seq,
                    );
                    matmul(
                        col.as_mut(),
                        Accum::Add,
                        vw.mat(c, nb, m1, i),
                        vw.mat(c, 0, 1, i).transpose(),
                        -1.0,
                        Par::Seq,
                    );
                }
                // 2. The reflector of A(c+1.., c); beta (T's subdiagonal) stays in A(c+1, c).
                let m = n - c - 1;
                let head = &mut *a.at(c + 1, c);
                let tail = ColMut::from_raw_parts_mut(a.at((c + 2).min(n - 1), c), m - 1, 1);
                let tau = make_householder_in_place(head, tail).tau;
                taus[c] = tau;
                let tau_inv = tau.recip();
                let v = vw.at(c + 1, i);
                *v = 1.0;
                std::ptr::copy_nonoverlapping(a.at(c + 2, c), v.add(1), m - 1);
                std::ptr::copy_nonoverlapping(v, wv.at(c + 1, nb + i), m);
                // 3. w = A22 v, A22 the trailing matrix at the start of the panel.
                let w = vw.at(c + 1, nb + i);
                std::slice::from_raw_parts_mut(w, m).fill(0.0);
                match team {
                    Some(team) if m >= SPLIT_MIN => {
                        let s = split(m);
                        team.run(Job::Product { c, i, from: s });
                        symv_columns(a.at(c + 1, c + 1), a.ld, m, 0, s, v, w);
                        team.wait();
                        let ws = std::slice::from_raw_parts_mut(w.add(s), m - s);
                        let ys = std::slice::from_raw_parts(self.y.ptr.add(s), m - s);
                        for (w, y) in ws.iter_mut().zip(ys) {
                            *w += y;
                        }
                    }
                    _ => symv_columns(a.at(c + 1, c + 1), a.ld, m, 0, m, v, w),
                }
                // ... minus the panel's deferred updates: w -= V (W^T v) + W (V^T v).
                if i > 0 {
                    let vcol = vw.mat(c + 1, i, m, 1);
                    let mut t1 = MatMut::from_raw_parts_mut(t.as_mut_ptr(), i, 1, 1, i as isize);
                    matmul(
                        t1.as_mut(),
                        Accum::Replace,
                        vw.mat(c + 1, nb, m, i).transpose(),
                        vcol,
                        1.0,
                        Par::Seq,
                    );
                    matmul(
                        vw.mat_mut(c + 1, nb + i, m, 1),
                        Accum::Add,
                        vw.mat(c + 1, 0, m, i),
                        t1.as_ref(),
                        -1.0,
                        Par::Seq,
                    );
                    matmul(
                        t1.as_mut(),
                        Accum::Replace,
                        vw.mat(c + 1, 0, m, i).transpose(),
                        vcol,
                        1.0,
                        Par::Seq,
                    );
                    matmul(
                        vw.mat_mut(c + 1, nb + i, m, 1),
                        Accum::Add,
                        vw.mat(c + 1, nb, m, i),
                        t1.as_ref(),
                        -1.0,
                        Par::Seq,
                    );
                }
                // w = tau_l (w - (tau_l / 2) (w^T v) v), tau_l = 1 / tau (dlatrd).
                let vs = std::slice::from_raw_parts(v, m);
                let ws = std::slice::from_raw_parts_mut(w, m);
                let mut dot = 0.0;
                for (w, v) in ws.iter_mut().zip(vs) {
                    *w *= tau_inv;
                    dot += *w * v;
                }
                let alpha = -0.5 * tau_inv * dot;
                for (w, v) in ws.iter_mut().zip(vs) {
                    *w += alpha * v;
                }
                std::ptr::copy_nonoverlapping(w, wv.at(c + 1, i), m);
            }
        }
    }

    /// The worker's part of column c's product: columns from.. of the trailing block, into y.
    fn product_part(&self, c: usize, i: usize, from: usize) {
        let m = self.n - c - 1;
        // SAFETY: `Team` protocol: A's trailing block and V's column are read-only now, and
        // y is the worker's.
        unsafe {
            std::slice::from_raw_parts_mut(self.y.ptr.add(from), m - from).fill(0.0);
            symv_columns(
                self.a.at(c + 1, c + 1),
                self.a.ld,
                m,
                from,
                m,
                self.vw.at(c + 1, i),
                self.y.ptr,
            );
        }
    }

    /// Columns from..to of the rank-2k update of the trailing block (t0.., t0..), lower
    /// triangle: A22 -= [V W] [W V]^T.
    fn update(&self, t0: usize, from: usize, to: usize) {
        let (n, nb) = (self.n, self.nb);
        let m = n - t0;
        if from == to {
            return;
        }
        // SAFETY: `Team` protocol: the threads update disjoint column ranges; V, W are
        // read-only now.
        unsafe {
            let w = to - from;
            let p = self.vw.mat(t0 + from, 0, m - from, 2 * nb);
            let q = self.wv.mat(t0 + from, 0, w, 2 * nb);
            let (p_top, p_bottom) = p.split_at_row(w);
            triangular::matmul(
                self.a.mat_mut(t0 + from, t0 + from, w, w),
                BlockStructure::TriangularLower,
                Accum::Add,
                p_top,
                BlockStructure::Rectangular,
                q.transpose(),
                BlockStructure::Rectangular,
                -1.0,
                Par::Seq,
            );
            if m > to {
                matmul(
                    self.a.mat_mut(t0 + to, t0 + from, m - to, w),
                    Accum::Add,
                    p_bottom,
                    q.transpose(),
                    -1.0,
                    Par::Seq,
                );
            }
        }
    }
}

/// Where to split the m columns of a lower triangle so that the two parts have equal
/// areas: columns s.. hold (m - s)^2 / 2 = m^2 / 4.
fn split(m: usize) -> usize {
    m - (m as f64 * std::f64::consts::FRAC_1_SQRT_2).round() as usize
}

/// Work handed to the worker.
#[derive(Clone, Copy)]
enum Job {
    /// Columns from.. of the product of column c (V's column i).
    Product {
        c: usize,
        i: usize,
        from: usize,
    },
    /// Columns from..to of the rank-2k update of the trailing block at t0.
    Update {
        t0: usize,
        from: usize,
        to: usize,
    },
    Stop,
}

/// One worker thread and the main thread: the main thread posts a job, does its own part,
/// and waits for the worker's. Both sides spin briefly, then yield (a job lasts from a few
/// microseconds to a few milliseconds, too short for a futex round trip per column).
#[derive(Default)]
struct Team {
    posted: AtomicUsize,
    done: AtomicUsize,
    kind: AtomicUsize,
    args: [AtomicUsize; 3],
}

impl Team {
    fn run(&self, job: Job) {
        let (kind, args) = match job {
            Job::Product { c, i, from } => (0, [c, i, from]),
            Job::Update { t0, from, to } => (1, [t0, from, to]),
            Job::Stop => (2, [0; 3]),
        };
        self.kind.store(kind, Ordering::Relaxed);
        for (slot, v) in self.args.iter().zip(args) {
            slot.store(v, Ordering::Relaxed);
        }
        self.posted.fetch_add(1, Ordering::Release);
    }

    fn wait(&self) {
        let target = self.posted.load(Ordering::Relaxed);
        spin_until(|| self.done.load(Ordering::Acquire) == target);
    }

    /// The worker's loop.
    fn serve(&self, ctx: &Context) {
        let mut seen = 0;
        loop {
            spin_until(|| self.posted.load(Ordering::Acquire) != seen);
            seen = self.posted.load(Ordering::Acquire);
            let [x, y, z] = [0, 1, 2].map(|k| self.args[k].load(Ordering::Relaxed));
            match self.kind.load(Ordering::Relaxed) {
                0 => ctx.product_part(x, y, z),
                1 => ctx.update(x, y, z),
                _ => {
                    self.done.store(seen, Ordering::Release);
                    return;
                }
            }
            self.done.store(seen, Ordering::Release);
        }
    }
}

/// Stops the worker when the main thread leaves the scope, also by a panic (else the
/// scope's join would wait for ever).
struct StopOnDrop<'a>(&'a Team);

impl Drop for StopOnDrop<'_> {
    fn drop(&mut self) {
        self.0.run(Job::Stop);
    }
}

fn spin_until(ready: impl Fn() -> bool) {
    let mut spins = 0u32;
    while !ready() {
        if spins < 1 << 14 {
            std::hint::spin_loop();
            spins += 1;
        } else {
            std::thread::yield_now();
        }
    }
}

/// y += (columns j0..j1 of the m x m symmetric matrix whose lower triangle is at `a`,
/// column stride `ld`) v: for each column j, y_j += a_jj v_j + sum_{i>j} a_ij v_i and
/// y_i += a_ij v_j, i > j, in one pass over the column. Touches y_j0..y_m only.
///
/// # Safety
/// The block, v (m entries) and y (m entries) valid; y not aliasing a or v.
unsafe fn symv_columns(a: *const f64, ld: usize, m: usize, j0: usize, j1: usize, v: *const f64, y: *mut f64) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: features checked; the rest is the caller's.
        unsafe { symv_columns_avx2(a, ld, m, j0, j1, v, y) };
        return;
    }
    for j in j0..j1 {
        // SAFETY: the caller's.
        unsafe {
            let col = a.add(j * ld);
            let vj = *v.add(j);
            let mut acc = *col.add(j) * vj;
            for i in j + 1..m {
                let aij = *col.add(i);
                acc += aij * *v.add(i);
                *y.add(i) += aij * vj;
            }
            *y.add(j) += acc;
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn symv_columns_avx2(a: *const f64, ld: usize, m: usize, j0: usize, j1: usize, v: *const f64, y: *mut f64) {
    use std::arch::x86_64::*;
    for j in j0..j1 {
        // SAFETY: the caller's (all indices below m).
        unsafe {
            let col = a.add(j * ld);
            let vj = *v.add(j);
            let vjv = _mm256_set1_pd(vj);
            let mut acc = *col.add(j) * vj;
            let (mut s0, mut s1) = (_mm256_setzero_pd(), _mm256_setzero_pd());
            let mut i = j + 1;
            while i + 8 <= m {
                let a0 = _mm256_loadu_pd(col.add(i));
                let a1 = _mm256_loadu_pd(col.add(i + 4));
                s0 = _mm256_fmadd_pd(a0, _mm256_loadu_pd(v.add(i)), s0);
                s1 = _mm256_fmadd_pd(a1, _mm256_loadu_pd(v.add(i + 4)), s1);
                _mm256_storeu_pd(y.add(i), _mm256_fmadd_pd(a0, vjv, _mm256_loadu_pd(y.add(i))));
                _mm256_storeu_pd(y.add(i + 4), _mm256_fmadd_pd(a1, vjv, _mm256_loadu_pd(y.add(i + 4))));
                i += 8;
            }
            while i < m {
                let aij = *col.add(i);
                acc += aij * *v.add(i);
                *y.add(i) += aij * vj;
                i += 1;
            }
            let s = _mm256_add_pd(s0, s1);
            let mut lanes = [0.0; 4];
            _mm256_storeu_pd(lanes.as_mut_ptr(), s);
            *y.add(j) += acc + (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::Mat;
    use faer::linalg::householder::{
        apply_block_householder_sequence_on_the_left_in_place_scratch,
        apply_block_householder_sequence_on_the_left_in_place_with_conj,
    };
    use faer::linalg::qr::no_pivoting::factor::recommended_block_size;

    /// splitmix64 in [-1, 1).
    fn random(seed: &mut u64) -> f64 {
        *seed = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = *seed;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        2.0 * ((z >> 11) as f64 / (1u64 << 53) as f64) - 1.0
    }

    fn random_symmetric(n: usize, seed: u64) -> Mat<f64> {
        let mut s = seed;
        let r = Mat::from_fn(n, n, |_, _| random(&mut s));
        Mat::from_fn(n, n, |i, j| r[(i, j)] + r[(j, i)])
    }

    /// Banded, graded over nine decades like a mass-scaled gear chain (springs of 1e4 to
    /// 1e8 on masses of 1e-2 to 5), with a dense random coupling of much smaller size.
    fn gear_like(n: usize, seed: u64) -> Mat<f64> {
        let mut s = seed;
        let scale: Vec<f64> = (0..n)
            .map(|i| if i % 6 < 3 { 1e4 } else { 1.0 } * (1.5 + random(&mut s)))
            .collect();
        let mut a = Mat::<f64>::zeros(n, n);
        for i in 0..n {
            for j in i.saturating_sub(11)..=i {
                let v = if i == j {
                    4e4 * (2.0 + random(&mut s))
                } else {
                    1e4 * random(&mut s)
                } * scale[i]
                    * scale[j];
                a[(i, j)] = v;
                a[(j, i)] = v;
            }
        }
        a
    }

    /// Frobenius norm.
    fn norm(a: MatRef<'_, f64>) -> f64 {
        a.norm_l2()
    }

    /// Runs a reduction on a copy of the lower triangle of `a`; returns (storage, factors).
    fn reduce(a: &Mat<f64>, blocked: bool) -> (Mat<f64>, Mat<f64>, usize) {
        let n = a.nrows();
        let bs = recommended_block_size::<f64>(n, n);
        let mut t = Mat::<f64>::zeros(n, n);
        t.copy_from_triangular_lower(a);
        let mut h = Mat::<f64>::zeros(bs, n - 1);
        if blocked {
            tridiagonalize(t.as_mut(), h.as_mut());
        } else {
            unblocked(t.as_mut(), h.as_mut());
        }
        (t, h, bs)
    }

    /// Q X by faer's blocked application of the stored reflectors (as the eigensolver's
    /// back-transformation does).
    fn apply_q(storage: &Mat<f64>, h: &Mat<f64>, bs: usize, x: &mut Mat<f64>) {
        let n = storage.nrows();
        let mut memory = MemBuffer::new(apply_block_householder_sequence_on_the_left_in_place_scratch::<f64>(
            n - 1,
            bs,
            x.ncols(),
        ));
        apply_block_householder_sequence_on_the_left_in_place_with_conj(
            storage.as_ref().submatrix(1, 0, n - 1, n - 1),
            h.as_ref(),
            faer::Conj::No,
            x.as_mut().subrows_mut(1, n - 1),
            Par::Seq,
            MemStack::new(&mut memory),
        );
    }

    fn check(a: &Mat<f64>, label: &str, entries_agree: bool) {
        let n = a.nrows();
        let eps = f64::EPSILON;
        let (t, h, bs) = reduce(a, true);
        // Q from the identity; T from the diagonal and subdiagonal.
        let mut q = Mat::<f64>::identity(n, n);
        apply_q(&t, &h, bs, &mut q);
        let tri = Mat::from_fn(n, n, |i, j| match i.abs_diff(j) {
            0 => t[(i, i)],
            1 => t[(i.max(j), i.min(j))],
            _ => 0.0,
        });
        let recon = &q * &tri * q.transpose();
        let residual = norm((&recon - a).as_ref()) / norm(a.as_ref());
        let orth = norm((q.transpose() * &q - Mat::<f64>::identity(n, n)).as_ref());
        assert!(
            residual < n as f64 * eps,
            "{label}: ||A - Q T Q^T|| / ||A|| = {residual:e}"
        );
        assert!(orth < n as f64 * eps, "{label}: ||Q^T Q - I|| = {orth:e}");
        // Same T as faer's reduction: same reflectors, so the same signs.
        let (f, _, _) = reduce(a, false);
        let scale = norm(a.as_ref());
        let mut worst = (0.0f64, 0usize);
        for i in 0..n {
            let mut dd = (t[(i, i)] - f[(i, i)]).abs() / scale;
            if i + 1 < n {
                dd = dd.max((t[(i + 1, i)] - f[(i + 1, i)]).abs() / scale);
            }
            if dd > worst.0 {
                worst = (dd, i);
            }
        }
        // T's entries are not well conditioned functions of A when columns are tiny beside
        // ||A|| (graded matrices): there both reductions are backward stable but pick
        // different reflectors. The eigenvalues of T are (|d lambda| <= ||dA||).
        let tri_of = |s: &Mat<f64>| {
            Mat::from_fn(n, n, |i, j| match i.abs_diff(j) {
                0 => s[(i, i)],
                1 => s[(i.max(j), i.min(j))],
                _ => 0.0,
            })
        };
        let lt = tri_of(&t)
            .self_adjoint_eigenvalues(faer::Side::Lower)
            .expect("eigenvalues");
        let lf = tri_of(&f)
            .self_adjoint_eigenvalues(faer::Side::Lower)
            .expect("eigenvalues");
        let dl = lt.iter().zip(&lf).map(|(x, y)| (x - y).abs()).fold(0.0f64, f64::max) / scale;
        eprintln!(
            "{label}: residual {residual:.1e}, orthogonality {orth:.1e}, d/e vs faer {:.1e}, eigenvalues of T vs faer {dl:.1e}",
            worst.0
        );
        assert!(
            dl < n as f64 * eps,
            "{label}: eigenvalues of T differ from faer's by {dl:e} ||A||"
        );
        if entries_agree {
            assert!(
                worst.0 < n as f64 * eps,
                "{label}: d, e differ from faer's by {:e} ||A|| at {}",
                worst.0,
                worst.1
            );
        }
    }

    #[test]
    fn random_matrices() {
        for (n, seed) in [(5, 1), (37, 2), (300, 3), (700, 4)] {
            check(&random_symmetric(n, seed), &format!("random n = {n}"), true);
        }
    }

    #[test]
    fn gear_like_matrices() {
        for (n, seed) in [(37, 5), (300, 6), (701, 7)] {
            check(&gear_like(n, seed), &format!("gear-like n = {n}"), false);
        }
    }
}
