#!/usr/bin/env python3
"""Read what `sphdiff matrix` wrote with SciPy and print, one line per particle,
dT/dt = (L T0)/C and the scale (|L| |T0|)/C of that sum, as shortest round-trip floats.

Usage: read_matrix.py DIR
Checks on the way: L is N x N, C is diagonal and positive, T0 is N x 1, positions a dense N x 3 array,
L's rows sum to zero to round-off (a constant field is steady). Exits 1 with a message on
a mismatch, and also (with a message) when SciPy is missing or the usage is wrong.
"""

import sys


def main(argv):
    try:
        import numpy as np
        import scipy.io
        (d,) = argv[1:]
    except ImportError as e:
        sys.exit(f"read_matrix.py: no scipy/numpy in {sys.executable} ({e}): .venv/bin/pip install scipy")
    except ValueError:
        sys.exit(f"usage: {argv[0]} DIR")
    L = scipy.io.mmread(f"{d}/L.mtx").tocsr()
    C = scipy.io.mmread(f"{d}/capacity.mtx").tocsr()
    T0 = np.asarray(scipy.io.mmread(f"{d}/T0.mtx")).ravel()
    X = scipy.io.mmread(f"{d}/positions.mtx")
    n = T0.size
    problems = []
    if L.shape != (n, n):
        problems.append(f"L is {L.shape}, T0 has {n} values")
    if C.shape != (n, n) or C.nnz != n or (C - scipy.sparse.diags(C.diagonal())).nnz != 0:
        problems.append("capacity.mtx is not an N x N diagonal")
    c = C.diagonal()
    if not (c > 0).all():
        problems.append("a capacity is not positive")
    if X.shape != (n, 3):
        problems.append(f"positions are {X.shape}")
    if not isinstance(X, np.ndarray):
        problems.append(f"positions.mtx reads as a {type(X).__name__}, not a dense array")
    row_sum = np.asarray(L @ np.ones(n)).ravel()
    row_abs = np.asarray(abs(L) @ np.ones(n)).ravel()
    worst = (abs(row_sum) / np.maximum(row_abs, 1e-300)).max()
    if worst > 1e-12:
        problems.append(f"a row of L sums to {worst:e} of its magnitude")
    if problems:
        print("read_matrix.py: " + "; ".join(problems), file=sys.stderr)
        return 1
    rate = (L @ T0) / c
    scale = (abs(L) @ abs(T0)) / c
    for r, s in zip(rate, scale):
        print(f"{float(r)!r} {float(s)!r}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
