"""PySPH's side of the Brookshaw comparison in BENCHMARKS.md (issue 14).

The same problem as `scripts/pysph_sine_2d.toml`: the 2D periodic sine mode
T = 1 + sin(2π(x + y)) on [0, 1]², k = 1, ρ c_v = 1, 128² particles on a square lattice,
h = 1.2 dx with the cubic spline (M4, support 2h), summation density, Brookshaw's operator

    dT_a/dt = Σ_b m_b/(ρ_a ρ_b) (k_a + k_b) (T_a − T_b) (x_ab·∇_a W_ab)/|x_ab|²,

and forward Euler with dt = 0.01/656 to t = 0.01 (656 steps). PySPH 1.0b2 ships no heat
example, so the equation is written here as a PySPH `Equation`, the way a PySPH user would.
It prints the L2 error against the exact decay e^{−8π² t} and the wall time of the solver
(`run_seconds`: setup, neighbour search and the steps; the first run also compiles the
equations into ~/.pysph, so time the second).

Run: `python scripts/pysph_brookshaw.py [--openmp] --disable-output`.
"""

import time

import numpy as np
from pysph.base.kernels import CubicSpline
from pysph.base.nnps import DomainManager
from pysph.base.utils import get_particle_array
from pysph.solver.application import Application
from pysph.solver.solver import Solver
from pysph.sph.basic_equations import SummationDensity
from pysph.sph.equation import Equation, Group
from pysph.sph.integrator import EulerIntegrator
from pysph.sph.integrator_step import IntegratorStep

N = 128
DX = 1.0 / N
HFACT = 1.2
K = 1.0
T_END = 0.01
STEPS = 656
DT = T_END / STEPS


class Brookshaw(Equation):
    """Brookshaw (1985) / Cleary & Monaghan (1999) conduction, the form sphdiff's
    `brookshaw` operator uses (no r² + η² regularisation; the self pair is skipped)."""

    def initialize(self, d_idx, d_dTdt):
        d_dTdt[d_idx] = 0.0

    def loop(self, d_idx, s_idx, d_rho, s_rho, s_m, d_T, s_T, d_k, s_k, d_dTdt, XIJ, DWIJ, R2IJ):
        if R2IJ > 1e-14:
            xdw = XIJ[0] * DWIJ[0] + XIJ[1] * DWIJ[1]
            d_dTdt[d_idx] += (
                s_m[s_idx] / (d_rho[d_idx] * s_rho[s_idx])
                * (d_k[d_idx] + s_k[s_idx])
                * (d_T[d_idx] - s_T[s_idx])
                * xdw / R2IJ
            )


class EulerHeatStep(IntegratorStep):
    """T ← T + dt dT/dt (the particles do not move)."""

    def stage1(self, d_idx, d_T, d_dTdt, dt):
        d_T[d_idx] += dt * d_dTdt[d_idx]


class SineHeat(Application):
    def create_domain(self):
        return DomainManager(
            xmin=0.0, xmax=1.0, ymin=0.0, ymax=1.0, periodic_in_x=True, periodic_in_y=True
        )

    def create_particles(self):
        x, y = np.mgrid[DX / 2 : 1.0 : DX, DX / 2 : 1.0 : DX]
        x, y = x.ravel(), y.ravel()
        m = np.full_like(x, DX * DX)
        h = np.full_like(x, HFACT * DX)
        fluid = get_particle_array(
            name="fluid", x=x, y=y, m=m, h=h, rho=np.ones_like(x),
            T=1.0 + np.sin(2.0 * np.pi * (x + y)), k=np.full_like(x, K), dTdt=np.zeros_like(x),
        )
        return [fluid]

    def create_equations(self):
        return [
            Group(equations=[SummationDensity(dest="fluid", sources=["fluid"])]),
            Group(equations=[Brookshaw(dest="fluid", sources=["fluid"])]),
        ]

    def create_solver(self):
        kernel = CubicSpline(dim=2)
        integrator = EulerIntegrator(fluid=EulerHeatStep())
        return Solver(
            kernel=kernel, dim=2, integrator=integrator, dt=DT, tf=T_END,
            adaptive_timestep=False, pfreq=10**9,
        )

    def post_process(self, info_fname):
        pass


if __name__ == "__main__":
    app = SineHeat()
    start = time.perf_counter()
    app.run()
    seconds = time.perf_counter() - start
    f = app.particles[0]
    t = app.solver.t
    exact = 1.0 + np.sin(2.0 * np.pi * (f.x + f.y)) * np.exp(-8.0 * np.pi**2 * K * t)
    l2 = float(np.sqrt(np.mean((f.T - exact) ** 2)))
    print(f"pysph t = {t:.6g} steps = {app.solver.count} l2 = {l2:.4e} "
          f"run_seconds = {seconds:.3f} rho in [{f.rho.min():.6f}, {f.rho.max():.6f}]")
