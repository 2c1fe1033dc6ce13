#!/usr/bin/env python3
"""The reference run of benches/simulate.rs integrated by a straightforward scipy
solve_ivp (RK45) script, for the side-by-side comparison the time-simulation issue asks.

Reads the modal system that `cargo bench --bench simulate` exports (JSON: w^2, modal
damping, B columns, mesh laws, speed, modal force, initial state, sample times and
geardyn's converged bevel transmission error), integrates
    y'' = f - c v - w^2 y - B (dk(t) * (B^T y))
with the rectangular-wave stiffness evaluated at t (no event handling: "straightforward"),
and prints the wall time, simulated seconds per wall second and the accuracy measured
like the Rust bench (bevel TE after 0.1 s, relative to its peak).

Usage: python3 benches/scipy_simulate.py target/geardyn_modal_system.json [rtol ...]
"""

import json
import math
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp


def main():
    path = sys.argv[1]
    rtols = [float(r) for r in sys.argv[2:]] or [1e-4, 1e-6]
    d = json.load(open(path))
    w2 = np.array(d["omega2"])
    c = np.array(d["damping"])
    B = np.array(d["b_columns"]).T  # n x m
    kmean = np.array(d["mesh_mean"])
    ratio = np.array(d["contact_ratio"])
    phase = np.array(d["phase_cycles"])
    rate = np.array(d["cycles_per_input_rad"])
    speed = d["input_rad_s"]
    f = np.array(d["modal_force"])
    y0 = np.array(d["y0"])
    t_eval = np.array(d["sample_times"])
    ref = np.array(d["reference_bevel_te"])
    skip = d["skip_samples"]
    n = len(w2)
    low = np.floor(ratio)
    extra = ratio - low

    def stiffness(t):
        x = rate * speed * t + phase
        s = x - np.floor(x)
        pairs = low + (s < extra)
        return kmean * pairs / ratio

    def rhs(t, state):
        y, v = state[:n], state[n:]
        dk = stiffness(t) - kmean
        a = f - c * v - w2 * y - B @ (dk * (B.T @ y))
        return np.concatenate([v, a])

    x0 = np.concatenate([y0, np.zeros(n)])
    scale = np.abs(y0).max()
    peak = np.abs(ref).max()
    for rtol in rtols:
        start = time.perf_counter()
        sol = solve_ivp(rhs, (0.0, t_eval[-1]), x0, method="RK45", t_eval=t_eval, rtol=rtol, atol=rtol * scale)
        wall = time.perf_counter() - start
        te = B[:, 0] @ sol.y[:n, :]
        error = np.abs(te[skip:] - ref).max() / peak
        print(
            f"  scipy solve_ivp RK45 rtol {rtol:.0e}: bevel TE error {error:.2e} of peak; "
            f"{t_eval[-1] / wall:.3f} simulated s per wall s ({sol.nfev} RHS calls, {wall:.1f} s)"
        )


if __name__ == "__main__":
    main()
