//! Property tests of the four operators: fast vs reference, conservation, 2FD
//! stability, signs, exactness on constant and linear fields, sine-mode eigenvalues.
// Index loops over particles read like the sums they check.
#![allow(clippy::needless_range_loop)]

mod common;

use common::{n_for, prepared, psd_from};
use proptest::prelude::*;
use sph_diffusion::conductivity::{apply, field_aligned, Conductivity, Mean, Sym3};
use sph_diffusion::kernel::KernelName;
use sph_diffusion::lattice_sum::sine_rate;
use sph_diffusion::operator::{
    cached::cannot_cache, rate, ArtificialConductivity, CachedOperator, Context, OperatorName,
    Rates,
};
use sph_diffusion::particles::Lattice;
use sph_diffusion::setup::Prepared;
use sph_diffusion::CodePath;
use std::f64::consts::PI;

const EPS: f64 = f64::EPSILON;

/// Which conductivity field a case uses.
#[derive(Clone, Copy, Debug)]
enum Field {
    /// One random PSD tensor (rank 1 to ν).
    Constant,
    /// K = k_a I with k_a varying by two orders of magnitude (harmonic mean).
    VariableIsotropic,
    /// κ_∥ φ̂φ̂ᵀ + κ_⊥(I − φ̂φ̂ᵀ) about the z axis (the ring), K = 0 on the axis.
    Ring,
}

use common::OperatorCase as Case;

fn case() -> impl Strategy<Value = Case> {
    common::operator_case(150)
}

/// The conductivity field a case names (1D has no ring).
fn field(c: &Case) -> Field {
    match (c.field, c.lattice.dim()) {
        (2, 1) | (0, _) => Field::Constant,
        (1, _) => Field::VariableIsotropic,
        _ => Field::Ring,
    }
}

fn conductivity(c: &Case, p: &Prepared) -> Conductivity {
    let dim = p.set.dim();
    match field(c) {
        Field::Constant => {
            Conductivity::constant_tensor(p.set.len(), psd_from(&c.tensor, dim)).unwrap()
        }
        Field::VariableIsotropic => {
            let k = (0..p.set.len())
                .map(|a| 10f64.powf((p.set.pos[0][a] * 3.0 + p.set.pos[1][a]).sin()))
                .collect();
            Conductivity::isotropic_field(k, dim, Mean::Harmonic).unwrap()
        }
        Field::Ring => Conductivity::azimuthal(&p.set, 1.0, 0.05, [0.1, -0.05]).unwrap(),
    }
}

fn field_values(p: &Prepared, seed: u64) -> Vec<f64> {
    let mut rng = sph_diffusion::particles::SplitMix64::new(seed ^ 0xABCD);
    (0..p.set.len())
        .map(|a| p.set.pos[0][a].sin() + 0.5 * rng.symmetric())
        .collect()
}

fn operators_for(k: &Conductivity) -> Vec<OperatorName> {
    OperatorName::ALL
        .iter()
        .copied()
        .filter(|op| op.anisotropic() || k.scalar().is_some())
        .collect()
}

fn both_paths(op: OperatorName, ctx: &Context, t: &[f64]) -> (Rates, Rates) {
    let mut r = Rates::new(t.len());
    let mut f = Rates::new(t.len());
    rate(op, CodePath::Reference, ctx, t, &mut r).unwrap();
    rate(op, CodePath::Fast, ctx, t, &mut f).unwrap();
    (r, f)
}

/// The cached operator's rate (src/operator/cached.rs).
fn cached(op: OperatorName, ctx: &Context, t: &[f64]) -> Rates {
    let mut c = Rates::new(t.len());
    CachedOperator::new(op, ctx)
        .unwrap()
        .rate(ctx, t, &mut c)
        .unwrap();
    c
}

proptest! {
    #![proptest_config(common::proptest_config(Some(48)))]

    /// Fast and cached vs reference per particle, conservation, and the 2FD energy identity.
    #[test]
    fn paths_agree_conserve_and_2fd_is_stable(c in case()) {
        let n = n_for(c.lattice, c.kernel, c.hfact, c.jitter);
        let p = prepared(c.lattice, n, c.jitter, c.seed, c.kernel, c.hfact);
        let k = conductivity(&c, &p);
        let ctx = Context {
            artificial: c.artificial.then_some(ArtificialConductivity { alpha: 0.5, v_sig: 0.3 }),
            ..Context::new(&p.set, &p.neighbours, c.kernel, &k)
        };
        let t = field_values(&p, c.seed);
        // Reordering a sum of N terms changes it by ≤ 2(N−1) ε Σ|terms| (Higham 2002, §4.2);
        // each term's own evaluation (≤ ~40 flops, kernel forms within 16 ulp of their scale)
        // adds a few tens of ε. Twice the neighbour count plus 64 covers both.
        let n_ngb = (0..p.set.len()).map(|a| p.neighbours.of(a).len()).max().unwrap() as f64;
        let c_round = 2.0 * n_ngb + 64.0;
        for op in operators_for(&k) {
            let (r, f) = both_paths(op, &ctx, &t);
            // The cache sums the same pair terms in another grouping (2FD: Q_a·Σ_b against
            // Σ_b Q_a·), within the same reordering bound.
            let cached_rates = if cannot_cache(op, true, ctx.artificial.is_some()).is_none() {
                Some(cached(op, &ctx, &t))
            } else {
                None
            };
            let mut paths = vec![("fast", &f)];
            paths.extend(cached_rates.as_ref().map(|c| ("cached", c)));
            for (path, other) in &paths {
                for a in 0..t.len() {
                    let tol = c_round * EPS * r.magnitude[a];
                    prop_assert!((r.du_dt[a] - other.du_dt[a]).abs() <= tol,
                        "{op} particle {a}: ref {:e} {path} {:e} (tol {tol:e})", r.du_dt[a], other.du_dt[a]);
                }
            }
            let m = &p.set.mass;
            let total_scale: f64 = (0..t.len()).map(|a| m[a] * r.magnitude[a]).sum();
            // Σ_a m_a du_a: N more terms summed, so the same reordering bound with N particles.
            let c_sum = c_round + 2.0 * t.len() as f64;
            paths.push(("reference", &r));
            for &(path, rates) in &paths {
                let total: f64 = (0..t.len()).map(|a| m[a] * rates.du_dt[a]).sum();
                if op.properties().conservative {
                    prop_assert!(total.abs() <= c_sum * EPS * total_scale,
                        "{op} {path}: Σ m du = {total:e}, scale {total_scale:e}");
                }
            }
            if op == OperatorName::TwoFirstDerivatives {
                for &(path, rates) in &paths {
                    let lhs: f64 = (0..t.len()).map(|a| m[a] * t[a] * rates.du_dt[a]).sum();
                    let mut rhs = 0.0;
                    let mut rhs_scale = 0.0;
                    for a in 0..t.len() {
                        let g = rates.gradient[a];
                        let kg = apply(&k.tensor()[a], g);
                        let v = p.set.volume(a);
                        rhs -= v * (g[0] * kg[0] + g[1] * kg[1] + g[2] * kg[2]);
                        rhs_scale += v * g.iter().map(|x| x.abs()).sum::<f64>()
                            * kg.iter().map(|x| x.abs()).sum::<f64>();
                    }
                    let scale: f64 = (0..t.len()).map(|a| m[a] * t[a].abs() * r.magnitude[a]).sum::<f64>() + rhs_scale;
                    prop_assert!(lhs <= c_sum * EPS * scale, "{path}: d/dt Σ m T²/2 = {lhs:e} > 0");
                    if !c.artificial {
                        prop_assert!((lhs - rhs).abs() <= c_sum * EPS * scale,
                            "{path}: Σ m T du = {lhs:e} but −Σ V G·K·G = {rhs:e}");
                    }
                }
            }
        }
    }

    /// Constant T gives exactly zero; Brookshaw's pair coefficients all have the diffusive
    /// sign (a unit spike at one particle heats every neighbour and cools only itself).
    #[test]
    fn constant_field_is_exactly_still_and_brookshaw_heats_neighbours(c in case(), spike in 0usize..1000) {
        let n = n_for(c.lattice, c.kernel, c.hfact, c.jitter);
        let p = prepared(c.lattice, n, c.jitter, c.seed, c.kernel, c.hfact);
        let k = conductivity(&c, &p);
        let ctx = Context::new(&p.set, &p.neighbours, c.kernel, &k);
        let t = vec![3.25; p.set.len()];
        for op in operators_for(&k) {
            let (r, f) = both_paths(op, &ctx, &t);
            prop_assert!(r.du_dt.iter().chain(f.du_dt.iter()).all(|&x| x == 0.0), "{op}: constant T moved");
        }
        if k.scalar().is_some() {
            let b = spike % p.set.len();
            let mut t = vec![0.0; p.set.len()];
            t[b] = 1.0;
            for path in [CodePath::Reference, CodePath::Fast] {
                let mut out = Rates::new(t.len());
                rate(OperatorName::Brookshaw, path, &ctx, &t, &mut out).unwrap();
                prop_assert!(out.du_dt[b] <= 0.0);
                for (a, &d) in out.du_dt.iter().enumerate() {
                    if a != b {
                        prop_assert!(d >= 0.0, "particle {a} cooled by a hot neighbour: {d:e}");
                    }
                }
            }
        }
    }
}

fn perfect(l: Lattice, kernel: KernelName, hfact: f64, n_mult: usize) -> Prepared {
    let n = n_for(l, kernel, hfact, 0.0) * n_mult;
    prepared(l, n, 0.0, 0, kernel, hfact)
}

#[test]
fn linear_field_gives_zero_away_from_the_seam() {
    for &l in &Lattice::ALL {
        for kernel in [KernelName::M4, KernelName::WendlandC4] {
            let p = perfect(l, kernel, 1.2, 3);
            let dim = p.set.dim();
            let k = Conductivity::constant_tensor(
                p.set.len(),
                psd_from(&[[3, 1, 0], [1, 2, 1], [0, 1, 2]], dim),
            )
            .unwrap();
            let ctx = Context::new(&p.set, &p.neighbours, kernel, &k);
            let grad = [0.7, -0.3, 0.2];
            let t: Vec<f64> = (0..p.set.len())
                .map(|a| (0..dim).map(|d| grad[d] * p.set.pos[d][a]).sum())
                .collect();
            let support = kernel.radius() * p.set.h.iter().copied().fold(0.0, f64::max);
            for op in OperatorName::ALL.into_iter().filter(|o| o.anisotropic()) {
                let (r, f) = both_paths(op, &ctx, &t);
                // 2FD's stencil reaches two supports; keep 2 stencil radii from the seam.
                let reach = if op == OperatorName::TwoFirstDerivatives {
                    4.0 * support
                } else {
                    2.0 * support
                };
                let mut checked = 0;
                for a in 0..t.len() {
                    let inside = (0..dim).all(|d| {
                        let x = p.set.pos[d][a] - p.set.domain.lo[d];
                        x > reach && x < p.set.domain.len[d] - reach
                    });
                    if inside {
                        checked += 1;
                        let n_ngb = p.neighbours.of(a).len() as f64;
                        let tol = (2.0 * n_ngb + 64.0) * EPS * r.magnitude[a];
                        assert!(
                            r.du_dt[a].abs() <= tol && f.du_dt[a].abs() <= tol,
                            "{l} {kernel} {op} particle {a}: {:e} / {:e} (tol {tol:e})",
                            r.du_dt[a],
                            f.du_dt[a]
                        );
                    }
                }
                assert!(checked > 0, "{l}: no particle far enough from the seam");
            }
        }
    }
}

#[test]
fn sine_modes_are_eigenvectors_with_the_lattice_sum_rate() {
    for &l in &[
        Lattice::Line,
        Lattice::Square,
        Lattice::Hexagonal,
        Lattice::Cubic,
        Lattice::ClosePacked,
    ] {
        for kernel in [KernelName::M4, KernelName::M6, KernelName::WendlandC2] {
            let p = perfect(l, kernel, 1.2, 2);
            let dim = p.set.dim();
            let d = p.set.domain;
            let dx = p.lattice.spacing;
            let mut kv = [0.0; 3];
            let waves = [1.0, 2.0, 1.0];
            for i in 0..dim {
                kv[i] = 2.0 * PI * waves[i] / d.len[i];
            }
            let fields = [
                Conductivity::isotropic(p.set.len(), dim, 1.0).unwrap(),
                Conductivity::constant_tensor(
                    p.set.len(),
                    psd_from(&[[2, 1, 0], [1, 3, 1], [0, 1, 2]], dim),
                )
                .unwrap(),
            ];
            for k in &fields {
                let kt = &k.tensor()[0];
                let ctx = Context::new(&p.set, &p.neighbours, kernel, k);
                let t: Vec<f64> = (0..p.set.len())
                    .map(|a| {
                        (0..3)
                            .map(|i| kv[i] * (p.set.pos[i][a] - d.lo[i]))
                            .sum::<f64>()
                            .sin()
                    })
                    .collect();
                for op in operators_for(k) {
                    let lambda = {
                        let st = common::lattice_state(&p);
                        sine_rate(op, kernel, l, dx, &st, kt, kv)
                    };
                    let (r, f) = both_paths(op, &ctx, &t);
                    for a in 0..t.len() {
                        // Round-off of the sums, plus the h iteration's 1e-12 spread in ρ, h, Ω
                        // between particles of the perfect lattice.
                        let n_ngb = p.neighbours.of(a).len() as f64;
                        let tol =
                            (2.0 * n_ngb + 64.0) * EPS * r.magnitude[a] + 1e-10 * lambda.abs();
                        for (path, du) in [("reference", r.du_dt[a]), ("fast", f.du_dt[a])] {
                            assert!(
                                (du - lambda * t[a]).abs() <= tol,
                                "{l} {kernel} {op} {path} particle {a}: {du:e} vs λT = {:e}",
                                lambda * t[a]
                            );
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn field_across_the_gradient_does_not_conduct_with_2fd() {
    // K = κ x̂x̂ with T varying only along y: 2FD gives 0 to round-off on a perfect lattice;
    // the others are measured and printed.
    for &l in &[
        Lattice::Square,
        Lattice::Hexagonal,
        Lattice::Cubic,
        Lattice::ClosePacked,
    ] {
        let kernel = KernelName::M4;
        let p = perfect(l, kernel, 1.2, 2);
        let dim = p.set.dim();
        let d = p.set.domain;
        let k = Conductivity::constant_tensor(
            p.set.len(),
            field_aligned(1.0, 0.0, [1.0, 0.0, 0.0], dim),
        )
        .unwrap();
        let ctx = Context::new(&p.set, &p.neighbours, kernel, &k);
        let ky = 2.0 * PI / d.len[1];
        let t: Vec<f64> = (0..p.set.len())
            .map(|a| (ky * (p.set.pos[1][a] - d.lo[1])).sin())
            .collect();
        let iso = ky * ky / p.set.rho[0]; // the isotropic decay rate of the same κ
        for op in [
            OperatorName::TwoFirstDerivatives,
            OperatorName::EspanolRevenga,
            OperatorName::DirectSecondDerivative,
        ] {
            let (r, f) = both_paths(op, &ctx, &t);
            let worst = f.du_dt.iter().map(|x| x.abs()).fold(0.0, f64::max);
            println!(
                "{l} {op}: max |du/dt| across the field = {:.3e} of the isotropic rate",
                worst / iso
            );
            if op == OperatorName::TwoFirstDerivatives {
                for a in 0..t.len() {
                    let n_ngb = p.neighbours.of(a).len() as f64;
                    let tol = (2.0 * n_ngb + 64.0) * EPS * r.magnitude[a];
                    assert!(
                        r.du_dt[a].abs() <= tol && f.du_dt[a].abs() <= tol,
                        "{l} particle {a}: {:e}",
                        f.du_dt[a]
                    );
                }
            }
        }
    }
}

#[test]
fn azimuthal_tensor_conducts_along_phi_not_r() {
    // docs/theory.md §9: the ring needs φ̂φ̂ᵀ. With T = T(r), 2FD's rate away from the axis is small
    // against the isotropic rate of the same κ and falls as the lattice is refined.
    let kernel = KernelName::M4;
    let mut previous = f64::INFINITY;
    for n in [32, 64, 128] {
        let p = prepared(Lattice::Square, n, 0.0, 0, kernel, 1.2);
        let set = &p.set;
        let t: Vec<f64> = (0..set.len())
            .map(|a| {
                let r2 = set.pos[0][a].powi(2) + set.pos[1][a].powi(2);
                (-r2 / 0.08).exp()
            })
            .collect();
        let ring = Conductivity::azimuthal(set, 1.0, 0.0, [0.0, 0.0]).unwrap();
        let iso = Conductivity::isotropic(set.len(), 2, 1.0).unwrap();
        let mut rates = Vec::new();
        for k in [&ring, &iso] {
            let ctx = Context::new(set, &p.neighbours, kernel, k);
            let mut out = Rates::new(set.len());
            rate(
                OperatorName::TwoFirstDerivatives,
                CodePath::Fast,
                &ctx,
                &t,
                &mut out,
            )
            .unwrap();
            rates.push(out.du_dt);
        }
        let mut worst = 0.0f64;
        let mut iso_max = 0.0f64;
        for a in 0..set.len() {
            let r = (set.pos[0][a].powi(2) + set.pos[1][a].powi(2)).sqrt();
            if (0.2..0.5).contains(&r) {
                worst = worst.max(rates[0][a].abs());
                iso_max = iso_max.max(rates[1][a].abs());
            }
        }
        let ratio = worst / iso_max;
        println!("n = {n}: max |ring rate| / max |isotropic rate| for 0.2 < r < 0.5 = {ratio:.3e}");
        assert!(
            ratio < 0.05,
            "n = {n}: ring tensor conducts radially ({ratio:e})"
        );
        assert!(
            ratio < previous,
            "n = {n}: radial leak did not fall with resolution"
        );
        previous = ratio;
    }
}

#[test]
fn conductivity_validation() {
    use sph_diffusion::conductivity::{eigenvalues, validated};
    // b bᵀ in floating point, at many angles: accepted (round-off PSD), eigenvalues {0, 0, 1}.
    for i in 0..100 {
        let th = i as f64 * 0.0731;
        let b = [th.cos(), th.sin() * 0.6, th.sin() * 0.8];
        let t = field_aligned(1.0, 0.0, b, 3);
        let e = eigenvalues(&t);
        assert!(
            e[0].abs() < 1e-15 && e[1].abs() < 1e-15 && (e[2] - 1.0).abs() < 1e-15,
            "{e:?}"
        );
        Conductivity::constant_tensor(1, t).unwrap();
    }
    // A clearly indefinite tensor is refused, naming the parameter.
    let err = validated(&[vec![1.0, 2.0], vec![2.0, 1.0]], 2, "conductivity.tensor").unwrap_err();
    assert!(
        err.to_string().contains("conductivity.tensor")
            && err.to_string().contains("positive semi-definite"),
        "{err}"
    );
    let err = validated(&[vec![1.0, 0.1], vec![0.2, 1.0]], 2, "tensor").unwrap_err();
    assert!(err.to_string().contains("not symmetric"), "{err}");
    let err = validated(&[vec![f64::NAN, 0.0], vec![0.0, 1.0]], 2, "tensor").unwrap_err();
    assert!(err.to_string().contains("not finite"), "{err}");
    // Per particle: the message names the particle.
    let mut field = vec![field_aligned(1.0, 0.0, [1.0, 0.0, 0.0], 2); 5];
    field[3] = Sym3([1.0, 1.0, 0.0, 2.0, 0.0, 0.0]);
    let err = Conductivity::tensor_field(field).unwrap_err();
    assert!(err.to_string().contains("particle 3"), "{err}");
    assert!(Conductivity::isotropic(3, 2, -1.0).is_err());
}
