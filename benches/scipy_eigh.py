#!/usr/bin/env python3
"""LAPACK reference for the 2,000-DOF dense modal solve (benches/eigen.rs).

The modal-analysis issue asks that faer's dense 2000-DOF solve be no slower
than LAPACK's symmetric-definite driver through numpy/scipy on the same
machine. This script builds the very same gear-train-like chain as
`gear_chain` in benches/eigen.rs (same splitmix64 stream, same formulas and
DOF layout), solves K phi = w^2 M phi with `scipy.linalg.eigh(K, M)`
(LAPACK dsygvd: Cholesky of M, reduction, divide-and-conquer; all modes),
and prints the median wall time over repeated runs in ms, plus the lowest
eigenvalues to check against the Rust bench's summary line.

Usage (numpy and scipy needed, e.g. in a venv):
    python3 benches/scipy_eigh.py [--dof 2000] [--runs 5] [--driver gvd]
Set OPENBLAS_NUM_THREADS=1 to compare with a single-threaded faer build.
"""

import argparse
import math
import statistics
import time

import numpy as np
import scipy.linalg

MASK = (1 << 64) - 1


class SplitMix:
    """splitmix64, uniform in [0, 1) with a 53-bit mantissa (as in Rust)."""

    def __init__(self, seed):
        self.state = seed

    def next(self):
        self.state = (self.state + 0x9E3779B97F4A7C15) & MASK
        z = self.state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
        z ^= z >> 31
        return (z >> 11) / float(1 << 53)


def gear_chain(dof):
    """Dense K and diagonal of M, identical to gear_chain() in eigen.rs."""
    bodies = -(-dof // 6)
    order = [1, 2, 3, 4, 5, 0]  # storage slot of x, y, z, rx, ry, rz

    def slot(b, d):
        return 6 * b + order[d]

    rng = SplitMix(0x5EED)
    n_full = 6 * bodies
    k = np.zeros((n_full, n_full))
    m = np.zeros(n_full)
    helix = 0.35
    for b in range(bodies):
        mass = 2.0 + 3.0 * rng.next()
        j_xy = 0.01 * (1.0 + rng.next())
        j_z = 0.02 * (1.0 + rng.next())
        for d, v in enumerate([mass, mass, mass, j_xy, j_xy, j_z]):
            m[slot(b, d)] = v
        k_bearing = 1e7 * (1.0 + rng.next())
        k_tilt = 1e4 * (1.0 + rng.next())
        for d in range(5):
            i = slot(b, d)
            k[i, i] += k_bearing if d < 3 else k_tilt
        if b + 1 == bodies:
            break
        k_shaft = 5e7 * (1.0 + rng.next())
        k_torsion = 5e4 * (1.0 + rng.next())
        for d in range(6):
            s = k_shaft if d < 3 else k_torsion
            i, j = slot(b, d), slot(b + 1, d)
            k[i, i] += s
            k[j, j] += s
            k[i, j] -= s
            k[j, i] -= s
        k_mesh = 2e8 * (1.0 + rng.next())
        angle = 2.0 * math.pi * rng.next()
        radius = 0.05 * (1.0 + rng.next())
        sa, ca = math.sin(angle), math.cos(angle)
        sh, ch = math.sin(helix), math.cos(helix)
        nv = [ch * ca, ch * sa, sh]
        c = [radius * ca * sh, radius * sa * sh, -radius * ch]
        v = np.array(nv + c + [-x for x in nv] + [-x for x in c])
        dofs = [slot(b + a // 6, a % 6) for a in range(12)]
        k[np.ix_(dofs, dofs)] += k_mesh * np.outer(v, v)
    return k[:dof, :dof].copy(), m[:dof].copy()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dof", type=int, default=2000)
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--driver", default="gvd", help="LAPACK driver: gv, gvd or gvx")
    parser.add_argument("--print-lowest", type=int, default=0, help="also print the N lowest w^2")
    args = parser.parse_args()

    k, m = gear_chain(args.dof)
    mm = np.diag(m)
    w2, phi = scipy.linalg.eigh(k, mm, driver=args.driver)  # warm-up
    times = []
    for _ in range(args.runs):
        start = time.perf_counter()
        w2, phi = scipy.linalg.eigh(k, mm, driver=args.driver)
        times.append(time.perf_counter() - start)
    lam_max = w2[-1]
    resid = np.linalg.norm((k @ phi - mm @ phi * w2) / np.sqrt(m)[:, None], axis=0).max()
    print(
        f"scipy.linalg.eigh(K, M, driver={args.driver!r}), {args.dof} DOF, all modes: "
        f"median {statistics.median(times) * 1e3:.0f} ms over {args.runs} runs "
        f"(min {min(times) * 1e3:.0f}, max {max(times) * 1e3:.0f}); "
        f"lowest w^2 = {w2[0]:.6e}, {w2[1]:.6e}, {w2[2]:.6e}; "
        f"worst residual/lambda_max {resid / lam_max:.1e}"
    )
    if args.print_lowest:
        print("lowest w^2:", ", ".join(f"{x:.9e}" for x in w2[: args.print_lowest]))


if __name__ == "__main__":
    main()
