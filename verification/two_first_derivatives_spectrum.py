#!/usr/bin/env python3
"""Where 2FD's implicit systems resist multigrid (verification/implicit_at_scale.md).

Exports the assembled operator of small sine scenes with `sphdiff matrix` (2D 64^2 and 3D
16^3, jitter 0 and 0.1, Brookshaw and 2FD, M4 at h_fact 1.2), and prints
1. the share of the eigenvalues of C^-1/2 (-L) C^-1/2 in bands of lambda / lambda_max;
2. for backward Euler at 100x and 1e4x the explicit limit (dt = f * 2 / lambda_max), the share
   of the eigenvalues of D^-1 A (A = C - dt L, D its diagonal) below 1/100 and 1/30 of the
   largest: below the AMG smoother's interval (2FD's is [lambda_max/100, lambda_max]), where
   only the coarse levels can reduce them, and they do so only for smooth modes;
3. the analytic symbol of 2FD on the unjittered lattice along the zone edges.

Usage: verification/two_first_derivatives_spectrum.py [SPHDIFF]   (numpy and scipy; about a
minute on 2 cores). SPHDIFF defaults to target/release/sphdiff.
"""
import os
import subprocess
import sys
import tempfile

import numpy as np
import scipy.io
import scipy.linalg

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = sys.argv[1] if len(sys.argv) > 1 else os.path.join(REPO, "target/release/sphdiff")


def scene(dim, jitter, op, path):
    base = open(os.path.join(REPO, f"fixtures/scenes/sine_{dim}d.toml")).read().splitlines()
    side = 64 if dim == 2 else 16
    out = []
    for line in base:
        key = line.split("=")[0].strip()
        if key == "n":
            line = f"n = {side}"
        elif key == "jitter":
            line = f"jitter = {jitter}"
        elif key == "name" and "two_first_derivatives" in line or key == "name" and "brookshaw" in line:
            line = f'name = "{op}"'
        out.append(line)
    open(path, "w").write("\n".join(out) + "\n")


def spectra(directory):
    lap = scipy.io.mmread(os.path.join(directory, "L.mtx")).toarray()
    cap = scipy.io.mmread(os.path.join(directory, "capacity.mtx")).diagonal()
    s = -(lap + lap.T) / 2
    w = 1 / np.sqrt(cap)
    lam = scipy.linalg.eigh(s * w[:, None] * w[None, :], eigvals_only=True)
    lmax = lam.max()
    bands = [(-1, 1e-4), (1e-4, 1e-3), (1e-3, 1e-2), (1e-2, 1 / 30), (1 / 30, 2)]
    shares = [np.mean((lam / lmax >= a) & (lam / lmax < b)) for a, b in bands]
    below = []
    for f in (100, 1e4):
        a = np.diag(cap) + f * 2 / lmax * s
        d = 1 / np.sqrt(np.diag(a))
        mu = scipy.linalg.eigh(a * d[:, None] * d[None, :], eigvals_only=True)
        mu /= mu.max()
        below.append((np.mean(mu < 0.01), np.mean(mu < 1 / 30)))
    return shares, below


def m4_dw(q):
    d = np.zeros_like(q)
    a, b = q < 1, (q >= 1) & (q < 2)
    d[a] = -3 * q[a] + 2.25 * q[a] ** 2
    d[b] = -0.75 * (2 - q[b]) ** 2
    return d


def symbol(dim, k, h=1.2):
    rng = np.arange(-4, 5)
    grid = np.stack([g.ravel() for g in np.meshgrid(*[rng] * dim, indexing="ij")], 1).astype(float)
    r = np.linalg.norm(grid, axis=1)
    keep = (r > 0) & (r < 2 * h)
    grid, r = grid[keep], r[keep]
    grad = (m4_dw(r / h) / r)[:, None] * grid
    return ((np.sin(np.atleast_2d(k) @ grid.T) @ grad) ** 2).sum(1)


def main():
    print("| case | lambda/max in [0, 1e-4) | [1e-4, 1e-3) | [1e-3, 1e-2) | [1e-2, 1/30) | [1/30, 1] "
          "| D^-1 A below 1/100 (1/30) at 100x | at 1e4x |")
    print("|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for dim in (2, 3):
            for jitter in (0.0, 0.1):
                for op in ("brookshaw", "two_first_derivatives"):
                    name = f"{dim}D jitter {jitter} {op}"
                    path = os.path.join(tmp, "s.toml")
                    scene(dim, jitter, op, path)
                    out = os.path.join(tmp, f"m{dim}{jitter}{op}")
                    subprocess.run([BIN, "matrix", path, "--out", out], check=True,
                                   stdout=subprocess.DEVNULL)
                    shares, below = spectra(out)
                    cells = " | ".join(f"{100 * x:.1f}%" for x in shares)
                    b = " | ".join(f"{100 * x:.1f}% ({100 * y:.1f}%)" for x, y in below)
                    print(f"| {name} | {cells} | {b} |", flush=True)
    # The zone edges of the unjittered lattice: (s, pi) in 2D, (s, pi, pi) in 3D.
    for dim in (2, 3):
        ks = np.stack(np.meshgrid(*[np.linspace(0, np.pi, 33)] * dim, indexing="ij"), -1).reshape(-1, dim)
        lmax = symbol(dim, ks).max()
        s = np.linspace(0, np.pi, 11)
        edge = np.stack([s] + [np.full_like(s, np.pi)] * (dim - 1), 1)
        print(f"{dim}D symbol |g(k)|^2 / max along k = (s, pi{', pi' if dim == 3 else ''}), "
              f"s = 0..pi: " + " ".join(f"{x:.1e}" for x in symbol(dim, edge) / lmax))
    face = np.stack(np.meshgrid(np.linspace(0, np.pi, 33), np.linspace(0, np.pi, 33), indexing="ij"), -1).reshape(-1, 2)
    face = np.concatenate([face, np.full((len(face), 1), np.pi)], 1)
    ks = np.stack(np.meshgrid(*[np.linspace(0, np.pi, 33)] * 3, indexing="ij"), -1).reshape(-1, 3)
    print(f"3D symbol on the face k_z = pi: at most {(symbol(3, face) / symbol(3, ks).max()).max():.3f} of the maximum")


if __name__ == "__main__":
    main()
