#!/usr/bin/env python3
"""Independent reference for the compile-time Kalman filter of `#[linear_mpc(observer = kalman)]`.

For each plant below (the same matrices as the declarations in tests/mpc_kalman.rs), the
steady-state a priori covariance P of the filter's discrete Riccati equation

    P = A_e P A_eᵀ − A_e P C_eᵀ (C_e P C_eᵀ + V)⁻¹ C_e P A_eᵀ + W_e

is computed with SciPy (`scipy.linalg.solve_discrete_are(A_eᵀ, C_eᵀ, W_e, V)`), and from it the
current-form gain M = P C_eᵀ (C_e P C_eᵀ + V)⁻¹ and the predictor gain L = A_e M. With
`offset_free`, the filter's model is the disturbance model of (x, d):
A_e = [[A, B], [0, I]], B_e = [B; 0], C_e = [C, 0], W_e = diag(W, W_d).

Writes tests/fixtures/kalman_gains.json. Run: python3 scripts/gen_kalman_fixture.py
"""

import json
import os

import numpy as np
import scipy
from scipy.linalg import solve_discrete_are

PLANTS = {
    # Three states, two measured outputs, a full process-noise covariance.
    "KfThree": {
        "a": [[1.0, 0.1, 0.0], [-0.2, 0.95, 0.1], [0.0, 0.0, 0.9]],
        "b": [[0.0], [0.0], [0.1]],
        "c": [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
        "w": [[0.01, 0.002, 0.0], [0.002, 0.02, 0.0], [0.0, 0.0, 0.005]],
        "v": [[0.04, 0.0], [0.0, 0.01]],
        "offset_free": False,
    },
    # The double integrator (Ts = 0.1) measuring its position, with the input-disturbance
    # model of offset-free tracking.
    "KfDoubleIntegrator": {
        "a": [[1.0, 0.1], [0.0, 1.0]],
        "b": [[0.005], [0.1]],
        "c": [[1.0, 0.0]],
        "w": [[1e-6, 0.0], [0.0, 1e-4]],
        "v": [[1e-4]],
        "wd": [[1e-3]],
        "offset_free": True,
    },
}


def filter_model(p):
    a, b, c = (np.array(p[k], dtype=float) for k in ("a", "b", "c"))
    w = np.array(p["w"], dtype=float)
    if not p["offset_free"]:
        return a, b, c, w
    n, m = b.shape
    ny = c.shape[0]
    ae = np.block([[a, b], [np.zeros((m, n)), np.eye(m)]])
    be = np.vstack([b, np.zeros((m, m))])
    ce = np.hstack([c, np.zeros((ny, m))])
    we = np.zeros((n + m, n + m))
    we[:n, :n] = w
    we[n:, n:] = np.array(p["wd"], dtype=float)
    return ae, be, ce, we


def main():
    out = {
        "generator": "scripts/gen_kalman_fixture.py",
        "scipy": scipy.__version__,
        "numpy": np.__version__,
        "plants": {},
    }
    for name, p in PLANTS.items():
        ae, be, ce, we = filter_model(p)
        v = np.array(p["v"], dtype=float)
        pp = solve_discrete_are(ae.T, ce.T, we, v)
        s = ce @ pp @ ce.T + v
        m = pp @ ce.T @ np.linalg.inv(s)
        l = ae @ m
        rho = max(abs(np.linalg.eigvals(ae - l @ ce)))
        out["plants"][name] = {
            **p,
            "ne": ae.shape[0],
            "p": pp.tolist(),
            "m": m.tolist(),
            "l": l.tolist(),
            "rho": float(rho),
        }
    here = os.path.dirname(os.path.abspath(__file__))
    path = os.path.join(here, "..", "tests", "fixtures", "kalman_gains.json")
    with open(path, "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")
    print(f"wrote {os.path.normpath(path)}")


if __name__ == "__main__":
    main()
