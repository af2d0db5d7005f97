#!/usr/bin/env python3
"""Reference fixtures for the `dq` crate, from dqrobotics and, where dqrobotics is imprecise, mpmath.

Run from the repository root (the tests never run it; they read its output):

    pip install dqrobotics==26.4.0a7 mpmath numpy
    python3 tools/reference/gen_dq_fixtures.py

It writes crates/dq/tests/fixtures/dq_reference.json. Every input is a float64 exactly as the Rust
test reads it (JSON numbers printed with repr(), which round-trips); every output is computed from
those exact inputs.

Where the references come from:

- Products, conjugates, Hamilton operators H+4, H-4, H+8, H-8, rotation and translation
  extraction, exp: dqrobotics (`DQ`, `hamiplus4/8`, `haminus4/8`, `rotation`, `translation`,
  `exp`).
- Rotation angle and axis, log, Q4, Q8, the geometric power: dqrobotics, EXCEPT for the samples
  with |Im r| = |sin(phi/2)| < 0.1, that is phi near 0 or near 2 pi. dqrobotics takes the rotation
  angle as 2 acos(Re r), which loses up to about 1e-10 near zero rotation and returns exactly 0
  below about 2e-8 rad, and whose error grows as 1/sin^2(phi/2) in the log and the power near
  2 pi (2.8e-11 at phi = 2 pi - 0.004, 7.7e-5 at 2 pi - 1e-6, measured by this script). For those
  samples every angle-dependent output comes from mpmath at 50 significant digits, with the angle
  defined as 2 atan2(|Im r|, Re r) (the same value as 2 acos(Re r) for a unit r, without the
  cancellation). Near pi, acos is well conditioned and dqrobotics is used. For every sample the generator also
  computes the mpmath value and records the largest dqrobotics-vs-mpmath difference, so the
  fixture documents how far dqrobotics is off where it was not used.
- W(r) = I-bar 2 H-4(r*) Q4(r), E(x), G_log(x) and G_log^-1(x): assembled in mpmath by the
  thesis's definitions (3.20), (3.24), (3.26) from the reference Q4 above, with the inverse by
  mpmath's matrix inverse: an independent route from the Rust closed form of W^-1.
"""

import json
import math
import os
import sys
from importlib import metadata

import mpmath as mp
import numpy as np
import dqrobotics as dqr
from dqrobotics import DQ, E_

mp.mp.dps = 50
SEED = 20261214
N_GENERAL = 140
N_NEAR_ZERO = 40
N_NEAR_PI = 40
N_NEAR_TWO_PI = 10
N_HAMILTON = 60  # samples that also carry the 8x8 Hamilton operators (to keep the file small)
IMPRECISE_BELOW = 0.1  # |Im r| below which the acos-based angle of dqrobotics is not used

OUT = os.path.join("crates", "dq", "tests", "fixtures", "dq_reference.json")


def unit_axis(rng):
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def make_unit_dq(axis, phi, p):
    """x = r + eps (1/2) p r, in float64, as a plain list of 8 floats."""
    r = DQ([math.cos(phi / 2.0)] + list(math.sin(phi / 2.0) * axis))
    pq = DQ([0.0] + list(p))
    x = r + E_ * 0.5 * pq * r
    return [float(v) for v in dqr.vec8(x)]


# ---------------------------------------------------------------- mpmath references

def mq_mul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return [
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ]


def mq_conj(a):
    return [a[0], -a[1], -a[2], -a[3]]


def m_log(x8):
    """log x = theta n + eps p/2 with theta = atan2(|Im r|, Re r), in mpmath."""
    r = [mp.mpf(v) for v in x8[:4]]
    d = [mp.mpf(v) for v in x8[4:]]
    s = mp.sqrt(r[1] ** 2 + r[2] ** 2 + r[3] ** 2)
    theta = mp.atan2(s, r[0])
    prim = [r[i] * theta / s for i in (1, 2, 3)] if s != 0 else [mp.mpf(0)] * 3
    half_p = mq_mul(d, mq_conj(r))[1:]
    return prim + half_p, 2 * theta, ([r[i] / s for i in (1, 2, 3)] if s != 0 else None)


def m_exp(g6):
    g = [mp.mpf(v) for v in g6]
    t = mp.sqrt(g[0] ** 2 + g[1] ** 2 + g[2] ** 2)
    k = mp.sin(t) / t if t != 0 else mp.mpf(1)
    r = [mp.cos(t), k * g[0], k * g[1], k * g[2]]
    d = mq_mul([mp.mpf(0)] + g[3:], r)
    return r + d


def m_pow(x8, lam):
    y, _, _ = m_log(x8)
    return m_exp([v * mp.mpf(lam) for v in y])


def m_q8(x8):
    """Q8 = d vec8 exp(y) / d vec6 y at y = log x, by a central difference in mpmath.

    The step is 1e-20 at 50 digits: truncation error ~1e-40, rounding ~1e-30."""
    y, _, _ = m_log(x8)
    h = mp.mpf("1e-20")
    cols = []
    for j in range(6):
        yp = list(y)
        ym = list(y)
        yp[j] += h
        ym[j] -= h
        ep, em = m_exp(yp), m_exp(ym)
        cols.append([(ep[i] - em[i]) / (2 * h) for i in range(8)])
    return [[cols[j][i] for j in range(6)] for i in range(8)]


def fl(v):
    return [float(t) for t in v]


def fl2(m):
    return [[float(t) for t in row] for row in m]


def max_diff(a, b):
    return float(np.max(np.abs(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))))


# ---------------------------------------------------------------- thesis matrices, in numpy

def thesis_blocks(x8, q4):
    """W4 = 2 H-4(r*) Q4(r), W = I-bar W4 (3.20), E (3.20), G_log = A E (3.24), (3.26) and
    G_log^-1, in mpmath from the given Q4 (dqrobotics' or mpmath's); the inverse by mpmath."""
    r = [mp.mpf(v) for v in x8[:4]]
    d = [mp.mpf(v) for v in x8[4:]]
    p = [2 * v for v in mq_mul(d, mq_conj(r))[1:]]
    w, a, b, c = r[0], -r[1], -r[2], -r[3]  # r*
    hm_rc = mp.matrix([[w, -a, -b, -c], [a, w, c, -b], [b, -c, w, a], [c, b, -a, w]])
    W4 = 2 * hm_rc * mp.matrix(q4)
    W = W4[1:4, 0:3]
    G = mp.zeros(6, 6)
    E = mp.zeros(6, 6)
    S = mp.matrix([[0, -p[2], p[1]], [p[2], 0, -p[0]], [-p[1], p[0], 0]])
    SW = S * W
    for i in range(3):
        for j in range(3):
            E[i, j] = W[i, j]
            G[i, j] = W[i, j]
            G[i + 3, j] = SW[i, j]
        E[i + 3, i + 3] = 2
        G[i + 3, i + 3] = 2
    to = lambda m: [[float(m[i, j]) for j in range(m.cols)] for i in range(m.rows)]
    return to(W4), to(W), to(E), to(G), to(mp.inverse(G))


# ---------------------------------------------------------------- sampling

def main():
    rng = np.random.default_rng(SEED)
    samples = []
    kinds = (
        [("general", None)] * N_GENERAL
        + [("near_zero", None)] * N_NEAR_ZERO
        + [("near_pi", None)] * N_NEAR_PI
        + [("near_two_pi", None)] * N_NEAR_TWO_PI
    )
    worst_dqr_vs_mp = {}
    for idx, (kind, _) in enumerate(kinds):
        axis = unit_axis(rng)
        if kind == "general":
            phi = float(rng.uniform(0.0, 2.0 * math.pi))
        elif kind == "near_zero":
            # rotation angles from 1e-13 to 1e-6 rad (log-uniform), and a few exact zeros
            phi = 0.0 if idx % 10 == 0 else float(10.0 ** rng.uniform(-13, -6))
        elif kind == "near_pi":
            phi = math.pi + float(rng.choice([-1, 1]) * 10.0 ** rng.uniform(-12, -6))
        else:
            phi = 2.0 * math.pi - float(10.0 ** rng.uniform(-6, -3))
        p = rng.normal(scale=0.6, size=3)
        x8 = make_unit_dq(axis, phi, p)
        x = DQ(x8)

        b8 = make_unit_dq(unit_axis(rng), float(rng.uniform(0, 2 * math.pi)), rng.normal(size=3))
        b = DQ(b8)
        # a general (non-unit) DQ for the Hamilton operators and the product
        h8 = [float(v) for v in rng.normal(size=8)]
        h = DQ(h8)
        # a pure DQ for exp: magnitudes from tiny to 3 rad
        mag = 10.0 ** rng.uniform(-12, 0.5) if idx % 3 else float(rng.uniform(0, 3.0))
        g6 = [float(v) for v in np.concatenate([unit_axis(rng) * mag, rng.normal(size=3)])]
        g = DQ([0.0] + g6[:3] + [0.0] + g6[3:])
        lam = float(rng.uniform(-1.5, 1.5))

        imprecise = float(np.linalg.norm(x8[1:4])) < IMPRECISE_BELOW
        y_mp, ang_mp, axis_mp = m_log(x8)
        q8_mp = m_q8(x8)
        pow_mp = m_pow(x8, lam)
        exp_mp = m_exp(g6)

        ang_dqr = float(dqr.rotation_angle(x))
        log_dqr = [float(v) for v in dqr.vec6(dqr.log(x))]
        q8_dqr = dqr.Q8(x)
        q4_dqr = dqr.Q4(dqr.rotation(x))
        pow_dqr = [float(v) for v in dqr.vec8(dqr.pow(x, lam))]
        axis_dqr = [float(v) for v in dqr.vec3(dqr.rotation_axis(x))]
        exp_dqr = [float(v) for v in dqr.vec8(dqr.exp(g))]

        diffs = {
            "angle": abs(ang_dqr - float(ang_mp)),
            "log": max_diff(log_dqr, fl(y_mp)),
            "q8": max_diff(q8_dqr, fl2(q8_mp)),
            "pow": max_diff(pow_dqr, fl(pow_mp)),
            "exp": max_diff(exp_dqr, fl(exp_mp)),
        }
        for k, v in diffs.items():
            key = (kind, k)
            worst_dqr_vs_mp[key] = max(worst_dqr_vs_mp.get(key, 0.0), v)

        if imprecise:
            source = "mpmath"
            angle = float(ang_mp)
            axis_ref = fl(axis_mp) if axis_mp is not None else [0.0, 0.0, 1.0]
            log_ref = fl(y_mp)
            q8_ref = fl2(q8_mp)
            q4_ref = [row[:3] for row in q8_ref[:4]]
            pow_ref = fl(pow_mp)
        else:
            source = "dqrobotics"
            angle = ang_dqr
            axis_ref = axis_dqr
            log_ref = log_dqr
            q8_ref = q8_dqr.tolist()
            q4_ref = q4_dqr.tolist()
            pow_ref = pow_dqr
        W4, W, E, G, Ginv = thesis_blocks(x8, [row[:3] for row in (q8_mp if imprecise else q8_dqr.tolist())[:4]])

        s = {
            "kind": kind,
            "angle_source": source,
            "x": x8,
            "b": b8,
            "h": h8,
            "g": g6,
            "lambda": lam,
            "xb": [float(v) for v in dqr.vec8(x * b)],
            "hb": [float(v) for v in dqr.vec8(h * b)],
            "x_conj": [float(v) for v in dqr.vec8(dqr.conj(x))],
            "hamiplus4": dqr.hamiplus4(dqr.P(h)).tolist(),
            "haminus4": dqr.haminus4(dqr.P(h)).tolist(),
            "rotation": [float(v) for v in dqr.vec4(dqr.rotation(x))],
            "translation": [float(v) for v in dqr.vec3(dqr.translation(x))],
            "angle": angle,
            "axis": axis_ref,
            "log": log_ref,
            "exp_g": exp_dqr if max(g6[:3], key=abs) != 0 else fl(exp_mp),
            "pow": pow_ref,
            "q4": q4_ref,
            "q8": q8_ref,
            "w4": W4,
            "w": W,
            "e": E,
            "g_log": G,
            "g_log_inv": Ginv,
        }
        if idx < N_HAMILTON:
            s["hamiplus8"] = dqr.hamiplus8(h).tolist()
            s["haminus8"] = dqr.haminus8(h).tolist()
        samples.append(s)

    meta = {
        "generator": "tools/reference/gen_dq_fixtures.py",
        "seed": SEED,
        "dqrobotics": metadata.version("dqrobotics"),
        "mpmath": mp.__version__,
        "numpy": np.__version__,
        "mpmath_where_im_r_below": IMPRECISE_BELOW,
        "dqrobotics_vs_mpmath_worst": {f"{k[0]}/{k[1]}": v for k, v in sorted(worst_dqr_vs_mp.items())},
    }
    os.makedirs(os.path.dirname(OUT), exist_ok=True)
    with open(OUT, "w") as f:
        json.dump({"meta": meta, "samples": samples}, f, separators=(",", ":"))
        f.write("\n")
    print(f"wrote {len(samples)} samples to {OUT}")
    for k, v in meta["dqrobotics_vs_mpmath_worst"].items():
        print(f"  dqrobotics vs mpmath, worst {k}: {v:.3e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
