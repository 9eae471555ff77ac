//! Property tests of the anisotropic cases: sine modes with random PSD K, the angled
//! slab, and the ring. Each bound is derived from the operator's rate error on the lattice
//! (docs/theory.md §8) and the integrator's exact amplification factor, so nothing here is a guess.
#![allow(clippy::needless_range_loop)]

mod common;

use common::{n_for, prepared};
use proptest::prelude::*;
use sph_diffusion::conductivity::{eigenvalues, field_aligned, quad, Conductivity, Sym3};
use sph_diffusion::kernel::KernelName;
use sph_diffusion::lattice_sum::{gradient_symbol, sine_rate};
use sph_diffusion::operator::{pair_diagonal, Context, OperatorName};
use sph_diffusion::particles::Lattice;
use sph_diffusion::setup::Prepared;
use sph_diffusion::step::explicit::{self, Integrator};
use sph_diffusion::step::timestep::estimate;
use sph_diffusion::step::Diffusion;
use sph_diffusion::CodePath;
use std::f64::consts::PI;

/// RK2's amplification per step for dT/dt = λT: 1 + z + z²/2.
fn rk2_gain(z: f64) -> f64 {
    1.0 + z + 0.5 * z * z
}

fn system<'a>(
    p: &'a Prepared,
    op: OperatorName,
    kernel: KernelName,
    k: Conductivity,
) -> Diffusion<'a> {
    Diffusion::fixed(op, CodePath::Fast, &p.set, &p.neighbours, kernel, k)
}

fn psd(a: &[[i32; 3]; 3], dim: usize) -> Sym3 {
    let mut m = [[0.0; 3]; 3];
    for i in 0..dim {
        for j in 0..dim {
            m[i][j] = (0..dim).map(|k| (a[i][k] * a[j][k]) as f64).sum::<f64>() / 8.0
                + if i == j { 0.05 } else { 0.0 };
        }
    }
    Sym3([m[0][0], m[1][1], m[2][2], m[0][1], m[0][2], m[1][2]])
}

proptest! {
    #![proptest_config(common::proptest_config(Some(16)))]

    /// The decay rate of a sine mode matches k·K·k for a random PSD K within the operator's
    /// own error: for 2FD, λ = −g·K·g/ρ with g the gradient symbol, so
    /// |λ − λ_exact| = |(g − k)·K·(g + k)|/ρ ≤ ‖K‖ |g − k| |g + k| / ρ, plus RK2's error, which is
    /// known exactly per step (|ln G(λdt)/dt − λ|).
    #[test]
    fn sine_decay_matches_k_dot_k_dot_k(
        dim in 2usize..=3, li in 0usize..2, kernel in prop::sample::select(vec![KernelName::M4, KernelName::M5, KernelName::WendlandC2, KernelName::WendlandC4]),
        hf in 110u32..=150, a in prop::array::uniform3(prop::array::uniform3(-3i32..=3)),
        wave in prop::array::uniform3(-2i64..=2),
    ) {
        prop_assume!(wave[..dim].iter().any(|&w| w != 0));
        let l = [[Lattice::Square, Lattice::Hexagonal], [Lattice::Cubic, Lattice::ClosePacked]][dim - 2][li];
        let hfact = hf as f64 / 100.0;
        let p = prepared(l, n_for(l, kernel, hfact, 0.0) * 2, 0.0, 0, kernel, hfact);
        let kt = psd(&a, dim);
        let mut sys = system(&p, OperatorName::TwoFirstDerivatives, kernel, Conductivity::constant_tensor(p.set.len(), kt).unwrap());
        let d = p.set.domain;
        let mut kv = [0.0; 3];
        for i in 0..dim { kv[i] = 2.0 * PI * wave[i] as f64 / d.len[i]; }
        let phase = |a: usize| (0..3).map(|i| kv[i] * p.set.pos[i][a]).sum::<f64>();
        let t0: Vec<f64> = (0..p.set.len()).map(|a| phase(a).sin()).collect();
        let est = estimate(&mut sys, &t0, 40).unwrap();
        let dt = 0.5 * 2.0 / est.radius;
        let steps = 40;
        let mut t = t0.clone();
        let mut ws = explicit::Workspace::new(t.len());
        for _ in 0..steps { explicit::step(&mut sys, Integrator::Rk2, &mut t, dt, &mut ws).unwrap(); }
        // Measured rate from the projection on the mode (mass-weighted).
        let proj = |f: &[f64]| (0..f.len()).map(|a| p.set.mass[a] * f[a] * t0[a]).sum::<f64>();
        let lambda_run = (proj(&t) / proj(&t0)).ln() / (steps as f64 * dt);
        let st = common::lattice_state(&p);
        let rho = st.rho;
        let lambda_exact = -quad(&kt, kv) / rho;
        let lambda_lat = sine_rate(OperatorName::TwoFirstDerivatives, kernel, l, p.lattice.spacing, &st, &kt, kv);
        let g = gradient_symbol(kernel, l, p.lattice.spacing, &st, kv);
        let norm = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        let gm = norm([g[0] - kv[0], g[1] - kv[1], g[2] - kv[2]]);
        let gp = norm([g[0] + kv[0], g[1] + kv[1], g[2] + kv[2]]);
        let space_bound = eigenvalues(&kt)[2] * gm * gp / rho;
        let time_error = (rk2_gain(lambda_lat * dt).ln() / dt - lambda_lat).abs();
        // Round-off in the projections: ~1e-13 relative on a decay of e^{λt}.
        let roundoff = 1e-10 * lambda_exact.abs();
        prop_assert!((lambda_run - lambda_exact).abs() <= space_bound + time_error + roundoff,
            "{l} {kernel} hfact {hfact}: λ_run {lambda_run:e}, exact {lambda_exact:e}, bound {space_bound:e} + {time_error:e}");
        // And the run is the lattice mode itself: with the exact RK2 gain, to round-off.
        prop_assert!((lambda_run - rk2_gain(lambda_lat * dt).ln() / dt).abs() <= roundoff);
    }
}

/// A Fourier mode on the period [−1, 1): the mean, cos(mπx) or sin(mπx).
#[derive(Clone, Copy, Debug)]
enum Mode {
    Mean,
    Cos(usize),
    Sin(usize),
}

impl Mode {
    fn m(self) -> usize {
        match self {
            Mode::Mean => 0,
            Mode::Cos(m) | Mode::Sin(m) => m,
        }
    }
    fn k(self) -> f64 {
        PI * self.m() as f64
    }
    fn at(self, x: f64) -> f64 {
        match self {
            Mode::Mean => 1.0,
            Mode::Cos(_) => (self.k() * x).cos(),
            Mode::Sin(_) => (self.k() * x).sin(),
        }
    }
    /// The exact initial step's coefficient: 11 for the mean, 4/(mπ) for odd sines.
    fn exact_coefficient(self) -> f64 {
        match self {
            Mode::Mean => 11.0,
            Mode::Sin(m) if m % 2 == 1 => 4.0 / (m as f64 * PI),
            _ => 0.0,
        }
    }
}

/// Modes m = 0 … n/2, which are orthogonal on the n cell-centred points.
fn basis(n_modes: usize) -> Vec<Mode> {
    let mut b = vec![Mode::Mean];
    for m in 1..=n_modes {
        b.push(Mode::Cos(m));
        b.push(Mode::Sin(m));
    }
    b
}

proptest! {
    #![proptest_config(common::proptest_config(Some(8)))]

    /// The angled slab (AthenaPK convention) on a perfect square lattice with 2FD. The lattice's
    /// Fourier modes along x are eigenvectors, so the fully discrete solution is known exactly:
    /// T = Σ c_φ G(λ_φ dt)^N φ(x) with c_φ the sampled initial data's coefficients. The run must
    /// equal it to round-off, and its error against the exact solution (D_eff = κ cos²θ) is
    /// bounded by the rate errors and the sampling of the step:
    /// |T − T_exact| ≤ Σ|c_φ| |G^N − e^{−Dk²t}| + Σ|c_φ − c_φ^exact| e^{−Dk²t} + Σ_{m > n/2} 4/(mπ) e^{−D(mπ)²t}.
    #[test]
    fn slab_follows_the_exact_solution_within_the_rate_error_bound(
        angle in 0u32..=89, ni in 0usize..3,
        kernel in prop::sample::select(vec![KernelName::M4, KernelName::M5, KernelName::M6, KernelName::WendlandC2, KernelName::WendlandC4, KernelName::WendlandC6]),
        hf in 110u32..=150,
    ) {
        let n = [32, 48, 64][ni];
        let hfact = hf as f64 / 100.0;
        let theta = (angle as f64).to_radians();
        let kappa = 0.01;
        let spec = sph_diffusion::particles::LatticeSpec {
            lattice: Lattice::Square, n, lo: [-1.0, -0.4, 0.0], hi: [1.0, 0.4, 0.0], jitter: 0.0, seed: 0, rho0: 1.0,
        };
        let p = sph_diffusion::setup::prepare(&spec, kernel, hfact, CodePath::Fast).unwrap();
        let kt = field_aligned(kappa, 0.0, [theta.cos(), theta.sin(), 0.0], 2);
        let mut sys = system(&p, OperatorName::TwoFirstDerivatives, kernel, Conductivity::constant_tensor(p.set.len(), kt).unwrap());
        let x: Vec<f64> = p.set.pos[0].clone();
        let t0: Vec<f64> = x.iter().map(|&xi| sph_diffusion::problem::slab::initial(xi)).collect();
        let est = estimate(&mut sys, &t0, 40).unwrap();
        let t_end = 10.0;
        let steps = (t_end / (0.5 * 2.0 / est.radius)).ceil() as usize;
        let dt = t_end / steps as f64;
        let mut t = t0.clone();
        let mut ws = explicit::Workspace::new(t.len());
        for _ in 0..steps { explicit::step(&mut sys, Integrator::Rk2, &mut t, dt, &mut ws).unwrap(); }

        let st = common::lattice_state(&p);
        let d_eff = kappa * theta.cos().powi(2);
        let mut predicted = vec![0.0; t.len()];
        let mut bound = 0.0;
        for mode in basis(n / 2) {
            let k = mode.k();
            let norm: f64 = x.iter().map(|&xi| mode.at(xi).powi(2)).sum();
            if norm < 0.5 {
                continue; // the Nyquist cosine vanishes on a cell-centred grid
            }
            let c: f64 = x.iter().zip(&t0).map(|(&xi, &ti)| mode.at(xi) * ti).sum::<f64>() / norm;
            let lambda = if k == 0.0 {
                0.0
            } else {
                sine_rate(OperatorName::TwoFirstDerivatives, kernel, Lattice::Square, p.lattice.spacing, &st, &kt, [k, 0.0, 0.0])
            };
            let gain = rk2_gain(lambda * dt).powi(steps as i32);
            for a in 0..t.len() {
                predicted[a] += c * gain * mode.at(x[a]);
            }
            let exact_decay = (-d_eff * k * k * t_end).exp();
            bound += c.abs() * (gain - exact_decay).abs() + (c - mode.exact_coefficient()).abs() * exact_decay;
        }
        for m in (n / 2 + 1..100_000).filter(|m| m % 2 == 1) {
            let term = 4.0 / (m as f64 * PI) * (-d_eff * (PI * m as f64).powi(2) * t_end).exp();
            bound += term;
            if term < 1e-17 { break; }
        }
        let run_vs_pred = common::max_abs_diff(&t, &predicted);
        // Round-off: N steps of sums of ~40 terms of size ≤ 12, ~1e-14 each.
        prop_assert!(run_vs_pred < 1e-10 * steps as f64, "{kernel} n={n} θ={angle}: run differs from the lattice-mode prediction by {run_vs_pred:e}");
        let err = (0..t.len()).map(|a| (t[a] - sph_diffusion::problem::slab::exact(x[a], t_end, kappa, theta)).abs()).fold(0.0, f64::max);
        prop_assert!(err <= bound + 1e-9, "{kernel} n={n} θ={angle}: max error {err:e} above the bound {bound:e}");
    }
}

#[test]
fn slab_with_field_perpendicular_to_the_gradient_does_not_change() {
    // θ = 90°: K = κ ŷŷ, ∂T/∂y = 0. 2FD on a perfect mirror-symmetric lattice gives G_y = 0
    // to round-off, so nothing moves (docs/theory.md §6.2).
    for kernel in [KernelName::M4, KernelName::WendlandC4] {
        let p = prepared(Lattice::Square, 48, 0.0, 0, kernel, 1.2);
        let kt = field_aligned(0.01, 0.0, [0.0, 1.0, 0.0], 2);
        let mut sys = system(
            &p,
            OperatorName::TwoFirstDerivatives,
            kernel,
            Conductivity::constant_tensor(p.set.len(), kt).unwrap(),
        );
        let t0: Vec<f64> = p.set.pos[0]
            .iter()
            .map(|&x| sph_diffusion::problem::slab::initial(x))
            .collect();
        let dt = 0.9 * 2.0 / estimate(&mut sys, &t0, 40).unwrap().radius;
        let mut t = t0.clone();
        let mut ws = explicit::Workspace::new(t.len());
        for _ in 0..200 {
            explicit::step(&mut sys, Integrator::Rk2, &mut t, dt, &mut ws).unwrap();
        }
        let change = common::max_abs_diff(&t, &t0);
        // Each rate is a sum of ~20 terms of size κ·12/h² ≈ 1e2 cancelling to ~1e-14; 200 steps.
        assert!(change < 1e-10, "{kernel}: changed by {change:e}");
    }
}

#[test]
fn brookshaw_keeps_the_extremes_below_its_monotone_step() {
    // docs/theory.md §3.1: forward Euler with dt ≤ 1/max|A_aa| is monotone on any particle set.
    for jitter in [0.0, 0.2, 0.4] {
        let p = prepared(Lattice::Square, 32, jitter, 5, KernelName::M4, 1.2);
        let k = Conductivity::isotropic(p.set.len(), 2, 0.01).unwrap();
        let ctx = Context::new(&p.set, &p.neighbours, KernelName::M4, &k);
        let diag = pair_diagonal(OperatorName::Brookshaw, &ctx)
            .unwrap()
            .unwrap();
        let dt = 1.0 / diag.iter().map(|x| x.abs()).fold(0.0, f64::max);
        let mut sys = system(&p, OperatorName::Brookshaw, KernelName::M4, k.clone());
        let mut t: Vec<f64> = p.set.pos[0]
            .iter()
            .map(|&x| sph_diffusion::problem::slab::initial(x))
            .collect();
        let mut ws = explicit::Workspace::new(t.len());
        for step in 0..300 {
            explicit::step(&mut sys, Integrator::Euler, &mut t, dt, &mut ws).unwrap();
            let (lo, hi) = t
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| {
                    (l.min(x), h.max(x))
                });
            // Convex combinations of the previous values: only round-off (a few ulp of 12).
            assert!(
                lo >= 10.0 - 1e-13 && hi <= 12.0 + 1e-13,
                "jitter {jitter} step {step}: [{lo}, {hi}]"
            );
        }
    }
}

/// Runs the ring preset with 2FD to t = 20 and returns (L1 against the exact series, e_leak, mean h).
fn ring(n: usize, kernel: KernelName, hfact: f64) -> (f64, f64, f64) {
    let text = format!(
        "name = \"ring_test\"\ndim = 2\nproblem = \"ring\"\n[particles]\nn = {n}\n[kernel]\nname = \"{kernel}\"\nhfact = {hfact}\n[time]\nt_end = 20.0\n[output]\nevery = 20.0\n"
    );
    let scene = sph_diffusion::scene::parse("ring_test.toml", &text).unwrap();
    let (summary, p, t) = common::try_run(&scene, &format!("ring_{n}_{kernel}_{hfact}")).unwrap();
    let set = &p.set;
    let (mut l1, mut vol) = (0.0, 0.0);
    for a in 0..set.len() {
        let e = t[a] - sph_diffusion::problem::ring::exact(set.position(a), 20.0, 0.01);
        l1 += set.volume(a) * e.abs();
        vol += set.volume(a);
    }
    let h = set.h.iter().sum::<f64>() / set.len() as f64;
    (l1 / vol, summary.e_leak.unwrap(), h)
}

proptest! {
    #![proptest_config(common::proptest_config(Some(4)))]

    /// The ring: the hot patch spreads along φ as the exact series says, and heat leaks out of
    /// the annulus only through the discretisation. The particles represent the jump of 2 at
    /// the patch boundary (perimeter P = 2·0.2 + 1.2·π/6 ≈ 1.03) over a band about 2h wide, so
    /// L1 ≲ 2 · P · 2h / 4 (box area 4); the leak crosses the two arcs (length 1.2·π/6) over the
    /// same band: e_leak ≲ 2 · 0.63 · 2h. Both bounds shrink ∝ h, and so must the measured leak.
    #[test]
    fn ring_spreads_along_phi_and_leaks_less_with_resolution(
        kernel in prop::sample::select(vec![KernelName::M4, KernelName::M5, KernelName::WendlandC2]),
        hf in 110u32..=140,
    ) {
        let hfact = hf as f64 / 100.0;
        let mut leaks = Vec::new();
        for n in [32, 64] {
            let (l1, leak, h) = ring(n, kernel, hfact);
            let perimeter = 0.4 + 1.2 * PI / 6.0;
            let l1_bound = 2.0 * perimeter * 2.0 * h / 4.0;
            let leak_bound = 2.0 * 1.2 * PI / 6.0 * 2.0 * h;
            println!("ring n={n} {kernel} hfact {hfact}: L1 {l1:.3e} (bound {l1_bound:.3e}), e_leak {leak:.3e} (bound {leak_bound:.3e})");
            prop_assert!(l1 <= l1_bound, "n={n}: L1 {l1:e} > {l1_bound:e}");
            prop_assert!(leak.abs() <= leak_bound, "n={n}: leak {leak:e} > {leak_bound:e}");
            leaks.push(leak.abs());
        }
        prop_assert!(leaks[1] < leaks[0], "leak did not fall with resolution: {leaks:?}");
    }
}
