//! The physics layers (docs/theory.md §4) against exact cases: flux-limited radiation diffusion with
//! λ = 1/3 and constant opacity is a linear sine decay; the dust fraction at constant ρ and
//! t_s is porous-medium diffusion.

#![allow(clippy::needless_range_loop)]

mod common;

use common::prepared;
use sph_diffusion::conductivity::{
    dust_coefficient, isotropic_tensor, levermore_pomraning, radiation_coefficient, Conductivity,
    Mean, NonlinearK,
};
use sph_diffusion::kernel::KernelName;
use sph_diffusion::lattice_sum::{sine_rate, LatticeState};
use sph_diffusion::operator::{rate, Context, OperatorName, Rates};
use sph_diffusion::particles::Lattice;
use sph_diffusion::CodePath;
use std::f64::consts::PI;

#[test]
fn levermore_pomraning_limits() {
    // Optically thick: λ → 1/3; free streaming: λ R → 1, i.e. |F| = cλ|∇E|/(κρ) → cE.
    assert!((levermore_pomraning(0.0) - 1.0 / 3.0).abs() < 1e-16);
    assert!((levermore_pomraning(1e-8) - 1.0 / 3.0).abs() < 1e-8);
    for r in [1e6, 1e8, 1e10] {
        assert!(
            (levermore_pomraning(r) * r - 1.0).abs() < 2.0 / r,
            "λR at R = {r:e}"
        );
    }
    // Monotone decreasing in between (a limiter, not an amplifier).
    let mut prev = levermore_pomraning(0.0);
    for i in 1..1000 {
        let l = levermore_pomraning(i as f64 * 0.1);
        assert!(l < prev);
        prev = l;
    }
    let (c, kappa, rho, e, grad) = (3e10, 0.4, 2.0, 5.0, 1e30);
    let flux = radiation_coefficient(c, kappa, rho, e, grad, true) * grad;
    assert!(
        (flux / (c * e) - 1.0).abs() < 1e-9,
        "free-streaming flux {flux:e} vs cE {:e}",
        c * e
    );
}

#[test]
fn radiation_with_lambda_one_third_decays_a_sine_mode() {
    // de/dt = ρ⁻¹∇·(D∇E), E = ρe, D = c/(3κρ): with constant ρ and κ a sine E decays at
    // D k²/ρ. The layer's D fed to 2FD must reproduce 2FD's own lattice rate for that mode
    // (docs/theory.md §8) to round-off, and the continuum rate to 2FD's c (kh)² error.
    let p = prepared(Lattice::Square, 64, 0.0, 0, KernelName::M4, 1.2);
    let (c, kappa) = (1.0, 50.0);
    let rho = p.set.rho[0];
    let d = radiation_coefficient(c, kappa, rho, 1.0, 0.0, false);
    assert!((d - c / (3.0 * kappa * rho)).abs() < 1e-16);
    let k = Conductivity::isotropic(p.set.len(), 2, d).unwrap();
    let ctx = Context::new(&p.set, &p.neighbours, KernelName::M4, &k);
    let kx = 2.0 * PI / p.set.domain.len[0];
    let e: Vec<f64> = (0..p.set.len())
        .map(|a| (kx * p.set.pos[0][a]).sin())
        .collect();
    let mut out = Rates::new(e.len());
    rate(
        OperatorName::TwoFirstDerivatives,
        CodePath::Fast,
        &ctx,
        &e,
        &mut out,
    )
    .unwrap();
    let st = LatticeState {
        m: p.set.mass[0],
        rho,
        h: p.set.h[0],
        omega: p.set.omega[0],
        neighbours: 0,
    };
    let lattice = sine_rate(
        OperatorName::TwoFirstDerivatives,
        KernelName::M4,
        Lattice::Square,
        p.lattice.spacing,
        &st,
        &isotropic_tensor(d, 2),
        [kx, 0.0, 0.0],
    );
    let exact = -d * kx * kx / rho;
    for a in 0..e.len() {
        assert!(
            (out.du_dt[a] - lattice * e[a]).abs() < 1e-12 * lattice.abs(),
            "particle {a}"
        );
    }
    let kh = kx * p.set.h[0];
    // 2FD's sine-mode error is −0.31 (kh)² for M4 at 1.2 on the square lattice (tests/accuracy.rs).
    let rel = lattice / exact - 1.0;
    assert!(
        (rel + 0.311 * kh * kh).abs() < 0.01 * kh * kh,
        "rate error {rel:e} at kh = {kh}"
    );
}

#[test]
fn dust_fraction_at_constant_density_is_porous_medium_diffusion() {
    // dε/dt = −ρ⁻¹∇·(ε t_s ∇P) with P = c_s² ρ (1 − ε). The operator is linear in its field and
    // blind to constants, so −rate(K = ε t_s, P) = rate(K = c_s² ρ t_s ε, ε): the porous-medium
    // operator with η = c_s² ρ t_s applied to ε. With ε in [0.5, 0.6] every 1 − ε and every
    // difference is exact (Sterbenz) and c_s² ρ = 2 is a power of two, so the two computations
    // round identically: equal bit for bit, not just to round-off.
    let p = prepared(Lattice::Hexagonal, 32, 0.2, 6, KernelName::M5, 1.2);
    let (t_s, cs2, rho0) = (0.3, 2.0, 1.0);
    let eps: Vec<f64> = (0..p.set.len())
        .map(|a| 0.5 + 0.05 * (-(p.set.pos[0][a].powi(2) + p.set.pos[1][a].powi(2)) / 0.1).exp())
        .collect();
    let pressure: Vec<f64> = eps.iter().map(|e| cs2 * rho0 * (1.0 - e)).collect();
    let k_dust = Conductivity::isotropic_field(
        eps.iter().map(|&e| dust_coefficient(e, t_s)).collect(),
        2,
        Mean::Arithmetic,
    )
    .unwrap();
    let k_pm = NonlinearK::PorousMedium {
        eta: cs2 * rho0 * t_s,
    }
    .conductivity(&eps, 2)
    .unwrap();
    for op in [OperatorName::TwoFirstDerivatives, OperatorName::Brookshaw] {
        for path in [CodePath::Reference, CodePath::Fast] {
            let mut dust = Rates::new(eps.len());
            let mut pm = Rates::new(eps.len());
            let ctx = |k| Context::new(&p.set, &p.neighbours, KernelName::M5, k);
            rate(op, path, &ctx(&k_dust), &pressure, &mut dust).unwrap();
            rate(op, path, &ctx(&k_pm), &eps, &mut pm).unwrap();
            for a in 0..eps.len() {
                assert_eq!(-dust.du_dt[a], pm.du_dt[a], "{op} {path:?} particle {a}");
            }
        }
    }
}
