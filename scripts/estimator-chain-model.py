#!/usr/bin/env python3
"""A one-axis model of `paper`'s followers and their neighbour estimators:
what an estimator can and cannot gain in the closed loop, in seconds.

Each follower i tracks its neighbours as the law does in small-signal
terms, ṗ_i = v̂_i + Λ (p̂_i − p_i), where p̂_i, v̂_i are the averages over its
neighbours (the graph of `paper`: F1 {L1, F2}, F2 {L2, F1, F3}, F3 {F2, F4},
F4 {L3, F3}) of each neighbour's estimate from measurements z = p + noise,
taken every 10 ms. The leaders all move as `paper`'s (0.03 m at 0.3 rad/s
plus 0.04 m at 0.15 rad/s, here on one axis), so every follower's
containment target moves with them, and its error is p_i − p_L.

With `sigma` = 2 mm (the depth noise that 1 px of jitter puts on the axis
that matters here) it reproduces the simulator's 1 px figures
(docs/results.md, *Estimators*: `exact` 0.218, `window` 0.720, `kalman`
0.751 mm over 3 seeds; here 0.232, 0.845, 0.80), and shows why: with a
velocity consistent with its position (v̂ = d p̂/dt) the error is
(I − A)⁻¹ times each estimate's position error (A the followers' weights
of each other), so a filter must both follow the leaders' turns without
lag and average the noise; a polynomial model cannot do both, a model of
higher order or with the leaders' frequencies peaks above 1 and the
followers, feeding each other's estimates forward, go unstable.

usage: scripts/estimator-chain-model.py [SIGMA_M] [SEEDS]
Needs numpy.
"""
import math
import sys

import numpy as np

DT, T, T0, LAMBDA = 0.01, 62.0, 20.0, 1.0
NEIGHBOURS = {0: ["L", 1], 1: ["L", 0, 2], 2: [1, 3], 3: ["L", 2]}


def leader(t):
    p = 0.03 * np.sin(0.3 * t) + 0.04 * np.sin(0.15 * t)
    v = 0.009 * np.cos(0.3 * t) + 0.006 * np.cos(0.15 * t)
    return p, v


def polynomial(k, q):
    """F, Q, H (position) and V (velocity) of k derivatives, white noise
    of intensity q in the next (Bar-Shalom et al. 2001, §6.2)."""
    fact = math.factorial
    F = np.array([[DT ** (j - i) / fact(j - i) if j >= i else 0 for j in range(k)] for i in range(k)])
    Q = np.array(
        [
            [q * DT ** (2 * k - 1 - i - j) / ((2 * k - 1 - i - j) * fact(k - 1 - i) * fact(k - 1 - j)) for j in range(k)]
            for i in range(k)
        ]
    )
    H, V = np.eye(k)[0], np.eye(k)[1]
    return F, Q, H, V


def harmonic(omegas, q):
    """An offset and an oscillator per frequency (the leaders' own, as if
    the followers knew them), each driven by white noise of intensity q."""
    n = 1 + 2 * len(omegas)
    F, Q, H, V = np.eye(n), np.zeros((n, n)), np.zeros(n), np.zeros(n)
    Q[0, 0], H[0] = 1e-8 * DT, 1.0
    for i, w in enumerate(omegas):
        c, s, j = math.cos(w * DT), math.sin(w * DT), 1 + 2 * i
        F[j : j + 2, j : j + 2] = [[c, s], [-s, c]]
        Q[j, j] = Q[j + 1, j + 1] = q * DT
        H[j], V[j + 1] = 1.0, w
    return F, Q, H, V


class Kalman:
    def __init__(self, model, sigma):
        self.F, self.Q, self.H, self.V = model
        self.R, self.x = sigma**2, None

    def step(self, z):
        n = len(self.H)
        if self.x is None:
            self.x, self.P = np.zeros(n), np.eye(n) * 1e-2
            self.x[0], self.P[0, 0] = z, self.R
        else:
            self.x, self.P = self.F @ self.x, self.F @ self.P @ self.F.T + self.Q
        S = self.H @ self.P @ self.H + self.R
        K = self.P @ self.H / S
        self.x = self.x + K * (z - self.H @ self.x)
        self.P = (np.eye(n) - np.outer(K, self.H)) @ self.P
        return self.H @ self.x, self.V @ self.x


class Window:
    """The `window` estimator: the measured point, and the slope at the
    newest sample of a least-squares quadratic over 0.5 s."""

    M = 50

    def __init__(self, _sigma):
        tt = (np.arange(self.M) - (self.M - 1)) * DT
        self.pinv, self.h = np.linalg.pinv(np.vstack([np.ones(self.M), tt, tt**2]).T), []

    def step(self, z):
        self.h = (self.h + [z])[-self.M :]
        return z, (self.pinv @ np.array(self.h))[1] if len(self.h) == self.M else 0.0


class Exact:
    """The measured point and the neighbour's true velocity."""

    def __init__(self, _sigma):
        pass

    def step(self, z):
        return z, None


def run(make, sigma, seed):
    """The worst follower's RMS error over [T0, T], mm."""
    rng = np.random.default_rng(seed)
    n = int(T / DT)
    p, v = np.zeros(4), np.zeros(4)
    estimators = {(i, k): make(sigma) for i in NEIGHBOURS for k in range(len(NEIGHBOURS[i]))}
    errors = []
    for step in range(n):
        p_l, v_l = leader(step * DT)
        new_v = np.zeros(4)
        for i, nbs in NEIGHBOURS.items():
            ps, vs = [], []
            for k, j in enumerate(nbs):
                true_p, true_v = (p_l, v_l) if j == "L" else (p[j], v[j])
                p_hat, v_hat = estimators[(i, k)].step(true_p + rng.normal(0.0, sigma))
                ps.append(p_hat)
                vs.append(true_v if v_hat is None else v_hat)
            new_v[i] = np.mean(vs) + LAMBDA * (np.mean(ps) - p[i])
        if step * DT >= T0:
            errors.append(p - p_l)
        v = new_v
        p = p + DT * v
    return float(np.sqrt(np.mean(np.array(errors) ** 2, axis=0)).max() * 1e3)


def main():
    sigma = float(sys.argv[1]) if len(sys.argv) > 1 else 2e-3
    seeds = int(sys.argv[2]) if len(sys.argv) > 2 else 2
    rows = [("exact", Exact), ("window", Window)]
    for k, name in ((2, "constant velocity"), (3, "constant acceleration")):
        for sa in (0.1, 0.03, 0.01):
            rows.append((f"kalman, {name}, sigma_a = {sa}", lambda s, k=k, q=sa * sa: Kalman(polynomial(k, q), s)))
    for q in (1e-6, 1e-8):
        rows.append((f"kalman, the leaders' frequencies, q = {q:g}", lambda s, q=q: Kalman(harmonic([0.3, 0.15], q), s)))
    print(f"sigma = {sigma * 1e3:g} mm, {seeds} seeds: worst follower's RMS error over [{T0:g}, {T:g}] s, mm")
    for name, make in rows:
        errors = [run(make, sigma, seed) for seed in range(seeds)]
        print(f"  {name:48s} {np.mean(errors):10.3f}", flush=True)


if __name__ == "__main__":
    main()
