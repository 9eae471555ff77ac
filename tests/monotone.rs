//! The monotone (flux-limited) 2FD rate: local bounds, conservation, fast against reference,
//! 2FD's rate where the limiter holds nothing back, determinism, and the scene contract.
#![allow(clippy::needless_range_loop)]

mod common;

use common::{lattices, n_for, prepared, psd_from};
use proptest::prelude::*;
use sph_diffusion::conductivity::Conductivity;
use sph_diffusion::kernel::KernelName;
use sph_diffusion::operator::cached::CachedOperator;
use sph_diffusion::operator::{
    limited_rate, rate, Context, OperatorName, Rates, DEFAULT_CHECKERBOARD_DAMPING,
};
use sph_diffusion::particles::{Lattice, SplitMix64};
use sph_diffusion::setup::Prepared;
use sph_diffusion::step::timestep::estimate;
use sph_diffusion::step::Diffusion;
use sph_diffusion::CodePath;

const EPS: f64 = f64::EPSILON;
const OP: OperatorName = OperatorName::TwoFirstDerivatives;
const PASSES: usize = sph_diffusion::operator::DEFAULT_LIMITER_PASSES;

#[derive(Clone, Debug)]
struct Case {
    lattice: Lattice,
    kernel: KernelName,
    jitter: f64,
    seed: u64,
    tensor: [[i32; 3]; 3],
    /// 0 steps, 1 spikes, 2 noise, 3 a smooth mode.
    data: u8,
    /// dt as a multiple of the stable forward-Euler step.
    dt_factor: f64,
    /// Limiter passes (every pass keeps the bounds).
    passes: usize,
    /// Artificial conductivity joins the limited fluxes (on the fly only: no cache).
    artificial: bool,
}

fn case() -> impl Strategy<Value = Case> {
    (
        1usize..=3,
        0usize..2,
        prop::sample::select(vec![KernelName::M4, KernelName::WendlandC2, KernelName::M6]),
        0u32..=30,
        0u64..1000,
        prop::array::uniform3(prop::array::uniform3(-4i32..=4)),
        0u8..4,
        prop::sample::select(vec![0.5, 1.0, 10.0]),
        1usize..=3,
        prop::bool::weighted(0.25),
    )
        .prop_map(
            |(dim, li, kernel, jit, seed, tensor, data, dt_factor, passes, artificial)| {
                let ls = lattices(dim);
                Case {
                    lattice: ls[li % ls.len()],
                    kernel,
                    jitter: jit as f64 / 100.0,
                    seed,
                    tensor,
                    data,
                    dt_factor,
                    passes,
                    artificial,
                }
            },
        )
}

/// Rough data: steps, isolated spikes, noise, or a smooth mode (which the limiter should
/// mostly leave alone).
fn rough_field(p: &Prepared, data: u8, seed: u64) -> Vec<f64> {
    let mut rng = SplitMix64::new(seed ^ 0x5EED);
    (0..p.set.len())
        .map(|a| {
            let x = p.set.position(a);
            match data {
                0 => 10.0 + 2.0 * ((x[0] + 0.3 * x[1] > 0.1) as u8 as f64),
                1 => 1.0 + 5.0 * ((rng.symmetric() > 0.9) as u8 as f64),
                2 => rng.symmetric(),
                _ => (3.0 * x[0]).sin() + (2.0 * x[1] - x[2]).cos(),
            }
        })
        .collect()
}

fn stable_dt(p: &Prepared, k: &Conductivity, kernel: KernelName, t: &[f64]) -> f64 {
    stable_dt_with(p, k, kernel, t, None)
}

/// The stable forward-Euler step of 2FD plus the artificial conductivity `ac`, if any.
fn stable_dt_with(
    p: &Prepared,
    k: &Conductivity,
    kernel: KernelName,
    t: &[f64],
    ac: Option<sph_diffusion::operator::ArtificialConductivity>,
) -> f64 {
    let mut sys = Diffusion::fixed(OP, CodePath::Fast, &p.set, &p.neighbours, kernel, k.clone());
    sys.artificial = ac;
    let s = estimate(&mut sys, t, 40).unwrap();
    if s.radius > 0.0 {
        2.0 / s.radius
    } else {
        1.0
    }
}

proptest! {
    #![proptest_config(common::proptest_config(Some(32)))]

    /// One forward-Euler step with the limited rate stays inside every particle's local
    /// bounds, conserves Σ m u, and the fast path, on the fly and over the cache, equals the
    /// reference path.
    #[test]
    fn a_limited_step_keeps_local_bounds_conserves_and_paths_agree(c in case()) {
        let n = n_for(c.lattice, c.kernel, 1.2, c.jitter);
        let p = prepared(c.lattice, n, c.jitter, c.seed, c.kernel, 1.2);
        let dim = p.set.dim();
        let k = Conductivity::constant_tensor(p.set.len(), psd_from(&c.tensor, dim)).unwrap();
        let mut ctx = Context::new(&p.set, &p.neighbours, c.kernel, &k);
        if c.artificial {
            ctx.artificial = Some(ARTIFICIAL);
        }
        let t = rough_field(&p, c.data, c.seed);
        let dt = c.dt_factor * stable_dt(&p, &k, c.kernel, &t);
        let mut r = Rates::new(t.len());
        let mut f = Rates::new(t.len());
        let mut cached = Rates::new(t.len());
        limited_rate(OP, CodePath::Reference, &ctx, &t, dt, c.passes, &mut r).unwrap();
        limited_rate(OP, CodePath::Fast, &ctx, &t, dt, c.passes, &mut f).unwrap();
        if c.artificial {
            // The cache holds 2FD's geometry only; compare the on-the-fly paths.
            cached.du_dt.clone_from(&f.du_dt);
        } else {
            CachedOperator::new(OP, &ctx).unwrap()
                .limited_rate(&ctx, &t, dt, c.passes, &mut cached).unwrap();
        }
        let nb = &p.neighbours;
        let n_ngb = (0..t.len()).map(|a| nb.of(a).len()).max().unwrap() as f64;
        // 2FD's own fast/reference bound (tests/operators.rs: reordering plus term evaluation).
        let c_round = 2.0 * n_ngb + 64.0;
        let m = &p.set.mass;
        let t_scale = t.iter().fold(0.0f64, |s, x| s.max(x.abs()));
        for (path, rates) in [("reference", &r), ("fast", &f), ("cached", &cached)] {
            for a in 0..t.len() {
                let (lo, hi) = nb.of(a).iter().fold((t[a], t[a]), |(lo, hi), &b| {
                    (lo.min(t[b as usize]), hi.max(t[b as usize]))
                });
                let next = t[a] + dt * rates.du_dt[a];
                // The bound holds exactly for the accepted sums; the sums themselves round
                // by ≤ c_round ε of their terms' scale (2FD's magnitude), times dt, and the
                // update adds an ε of T.
                let tol = c_round * EPS * dt * r.magnitude[a] + 4.0 * EPS * t_scale;
                prop_assert!(next >= lo - tol && next <= hi + tol,
                    "{path} particle {a}: T {} → {next} outside [{lo}, {hi}] (tol {tol:e}, dt {dt:e})", t[a]);
            }
            // Σ m du: each accepted pair share appears once with each sign, α symmetric.
            let total: f64 = (0..t.len()).map(|a| m[a] * rates.du_dt[a]).sum();
            let scale: f64 = (0..t.len()).map(|a| m[a] * r.magnitude[a]).sum();
            let c_sum = c_round + 2.0 * t.len() as f64;
            prop_assert!(total.abs() <= c_sum * EPS * scale,
                "{path}: Σ m du/dt = {total:e} (scale {scale:e})");
        }
        // The limiter is continuous in the pair fluxes, so the paths differ by what their
        // fluxes differ: 2FD's bound at a, plus the rounding that reaches a through each
        // neighbour's ratios (its own 2FD bound, weighted by m_b/m_a) in each of the passes.
        for a in 0..t.len() {
            let through_b: f64 = nb.of(a).iter()
                .map(|&b| r.magnitude[b as usize] * m[b as usize] / m[a])
                .sum();
            let passes = c.passes as f64;
            // The cached fluxes round as the fast path's do (the same pair numbers, stored):
            // the same bound.
            let tol = c_round * EPS * (2.0 + passes) * (r.magnitude[a] + through_b);
            for (path, x) in [("fast", f.du_dt[a]), ("cached", cached.du_dt[a])] {
                prop_assert!((r.du_dt[a] - x).abs() <= tol,
                    "particle {a}: reference {:e} {path} {x:e} (tol {tol:e})", r.du_dt[a]);
            }
        }
    }
}

/// With a c_v that differs per particle (the radiation and dust models: c_v = 1/ρ, 1/(ρ c_s²)),
/// `LimiterBounds::Field` keeps T_a = u_a/c_v,a in T's range over its neighbourhood (E has the
/// maximum principle) and `LimiterBounds::Evolved` keeps u_a in u's (what bounds dust's ε); on
/// every path, conserving Σ m u. The two ranges differ: the evolved-variable limiter takes T out
/// of T's range here, so the first check is not one that any limiter passes. One long stage
/// (10× the stable step) of a step field on a jittered 2D lattice with K along 30°, κ_⊥ = 0,
/// and c_v,a = (0.5 … 2)/ρ_a.
#[test]
fn the_limiter_keeps_the_field_or_the_evolved_variable_in_range() {
    use sph_diffusion::operator::LimiterBounds;
    use sph_diffusion::physics::SpecificHeat;
    let (lattice, kernel) = (Lattice::Square, KernelName::M4);
    let p = prepared(lattice, 24, 0.2, 3, kernel, 1.2);
    let n = p.set.len();
    let b = [30f64.to_radians().cos(), 30f64.to_radians().sin(), 0.0];
    let tensor = sph_diffusion::conductivity::field_aligned(1.0, 0.0, b, 2);
    let k = Conductivity::constant_tensor(n, tensor).unwrap();
    let mut rng = SplitMix64::new(11);
    let c_v = SpecificHeat::PerParticle(
        (0..n)
            .map(|a| (1.25 + 0.75 * rng.symmetric()) / p.set.rho[a])
            .collect(),
    );
    let t = rough_field(&p, 0, 5);
    let dt = 10.0 * stable_dt(&p, &k, kernel, &t);
    let nb = &p.neighbours;
    let m = &p.set.mass;
    let n_ngb = (0..n).map(|a| nb.of(a).len()).max().unwrap() as f64;
    let c_round = 2.0 * n_ngb + 64.0;
    let mut field_run_leaves_u_range = false;
    let mut evolved_run_leaves_t_range = false;
    for kind in [LimiterBounds::Field, LimiterBounds::Evolved] {
        let ctx = Context {
            c_v: &c_v,
            limiter_bounds: kind,
            ..Context::new(&p.set, &p.neighbours, kernel, &k)
        };
        let mut reference = Rates::new(n);
        limited_rate(
            OP,
            CodePath::Reference,
            &ctx,
            &t,
            dt,
            PASSES,
            &mut reference,
        )
        .unwrap();
        let mut fast = Rates::new(n);
        limited_rate(OP, CodePath::Fast, &ctx, &t, dt, PASSES, &mut fast).unwrap();
        let mut cached = Rates::new(n);
        CachedOperator::new(OP, &ctx)
            .unwrap()
            .limited_rate(&ctx, &t, dt, PASSES, &mut cached)
            .unwrap();
        let u = |a: usize| c_v.at(a) * t[a];
        let u_scale = (0..n).fold(0.0f64, |s, a| s.max(u(a).abs()));
        for (path, r) in [
            ("reference", &reference),
            ("fast", &fast),
            ("cached", &cached),
        ] {
            for a in 0..n {
                let next = u(a) + dt * r.du_dt[a];
                // The proptest's bound above, in u: the sums' rounding times dt, and an ε of u.
                let tol = c_round * EPS * dt * reference.magnitude[a] + 4.0 * EPS * u_scale;
                let range = |x: &dyn Fn(usize) -> f64| {
                    nb.of(a).iter().fold((x(a), x(a)), |(lo, hi), &b| {
                        (lo.min(x(b as usize)), hi.max(x(b as usize)))
                    })
                };
                let (t_lo, t_hi) = range(&|b| t[b]);
                let (u_lo, u_hi) = range(&u);
                let c = c_v.at(a);
                let in_t = next >= c * t_lo - tol && next <= c * t_hi + tol;
                let in_u = next >= u_lo - tol && next <= u_hi + tol;
                match kind {
                    LimiterBounds::Field => {
                        assert!(
                            in_t,
                            "{path} particle {a}: T → {} outside [{t_lo}, {t_hi}]",
                            next / c
                        );
                        field_run_leaves_u_range |= !in_u;
                    }
                    LimiterBounds::Evolved => {
                        assert!(
                            in_u,
                            "{path} particle {a}: u → {next} outside [{u_lo}, {u_hi}]"
                        );
                        evolved_run_leaves_t_range |= !in_t;
                    }
                }
            }
            let total: f64 = (0..n).map(|a| m[a] * r.du_dt[a]).sum();
            let scale: f64 = (0..n).map(|a| m[a] * reference.magnitude[a]).sum();
            assert!(
                total.abs() <= (c_round + 2.0 * n as f64) * EPS * scale,
                "{kind:?} {path}: Σ m du/dt = {total:e} (scale {scale:e})"
            );
        }
    }
    assert!(
        evolved_run_leaves_t_range,
        "the evolved-variable limiter kept T in T's range too: the case does not tell the two apart"
    );
    assert!(
        field_run_leaves_u_range,
        "the field limiter kept u in u's range too: the case does not tell the two apart"
    );
}

/// On a linear field away from the periodic seam the limiter holds nothing back, and the rate
/// is 2FD's bit for bit on every path (the cached limited rate is the cached rate's); with
/// artificial conductivity, 2FD + AC's on the on-the-fly paths. On a smooth mode, sin(πx), the
/// same holds everywhere but within two kernel supports of its crests (|x| = ½), where the
/// room, the distance to the neighbourhood's range, shrinks to the size of the change itself
/// and the second pass's half of the room left (`LATER_PASS_ROOM`) holds some share back
/// (measured: rates there moved by up to 12% in 1D and 0.1% in 2D in this one step; the l1
/// of whole runs moves by 0.2% in 1D and 0.5% in 2D, `verification/monotonicity.md`). Those
/// particles are bounded like any other (the property tests); here they are left out.
#[test]
fn fields_the_limiter_leaves_alone_get_the_unlimited_rate_exactly() {
    for (dim, with_ac) in [1, 2, 3].into_iter().flat_map(|d| [(d, false), (d, true)]) {
        let l = lattices(dim)[0];
        let n = [64, 32, 32][dim - 1];
        let p = prepared(l, n, 0.0, 1, KernelName::M4, 1.2);
        let k = Conductivity::constant_tensor(
            p.set.len(),
            psd_from(&[[4, 1, 0], [1, 3, 1], [0, 1, 2]], dim),
        )
        .unwrap();
        let mut ctx = Context::new(&p.set, &p.neighbours, KernelName::M4, &k);
        if with_ac {
            ctx.artificial = Some(ARTIFICIAL);
        }
        let support = 2.0 * p.set.h.iter().copied().fold(0.0, f64::max);
        let sine: Vec<f64> = (0..p.set.len())
            .map(|a| (std::f64::consts::PI * p.set.pos[0][a]).sin())
            .collect();
        let linear: Vec<f64> = (0..p.set.len())
            .map(|a| {
                (0..dim)
                    .map(|d| [0.7, -0.3, 0.2][d] * p.set.pos[d][a])
                    .sum()
            })
            .collect();
        // A uniform field: every rate is zero, and the cached limited rate skips every row
        // (Q is zero at each particle and its neighbours), which must still be the cached
        // rate's +0.
        let uniform = vec![3.0; p.set.len()];
        for (name, t, reach) in [
            ("sine", &sine, 0.0),
            ("linear", &linear, 5.0 * support),
            ("uniform", &uniform, 0.0),
        ] {
            let dt = stable_dt_with(&p, &k, KernelName::M4, t, ctx.artificial) * 0.9;
            // The cache holds 2FD only: with AC the on-the-fly paths.
            let paths: &[&str] = if with_ac {
                &["reference", "fast"]
            } else {
                &["reference", "fast", "cached"]
            };
            let cache = (!with_ac).then(|| CachedOperator::new(OP, &ctx).unwrap());
            for &path in paths {
                let mut plain = Rates::new(t.len());
                let mut limited = Rates::new(t.len());
                let count = if let (Some(cache), "cached") = (&cache, path) {
                    cache.rate(&ctx, t, &mut plain).unwrap();
                    cache
                        .limited_rate(&ctx, t, dt, PASSES, &mut limited)
                        .unwrap()
                } else {
                    let path = if path == "fast" {
                        CodePath::Fast
                    } else {
                        CodePath::Reference
                    };
                    rate(OP, path, &ctx, t, &mut plain).unwrap();
                    limited_rate(OP, path, &ctx, t, dt, PASSES, &mut limited).unwrap()
                };
                let mut checked = 0;
                for a in 0..t.len() {
                    let inside = (0..dim).all(|d| {
                        let x = p.set.pos[d][a] - p.set.domain.lo[d];
                        x >= reach && x <= p.set.domain.len[d] - reach
                    });
                    let near_crest = (p.set.pos[0][a].abs() - 0.5).abs() <= 2.0 * support;
                    if inside && !(name == "sine" && near_crest) {
                        checked += 1;
                        assert_eq!(
                            limited.du_dt[a].to_bits(),
                            plain.du_dt[a].to_bits(),
                            "{dim}D {name} {path} AC {with_ac} particle {a}: {} vs {}",
                            limited.du_dt[a],
                            plain.du_dt[a]
                        );
                    }
                }
                assert!(checked > 0, "{dim}D {name}: no particle checked");
                // (The linear field is limited at its periodic seam, outside `reach`.)
                if name == "uniform" {
                    assert_eq!(
                        count.limited, 0,
                        "{dim}D {name} {path} AC {with_ac}: {count:?}"
                    );
                }
            }
        }
    }
}

/// The rate does not depend on the thread count: every sum runs over one particle's row in a
/// fixed order (list order, or the fast passes' four lanes), and the pass count is an integer
/// reduction.
#[test]
fn the_limited_rate_is_the_same_for_any_thread_count() {
    let p = prepared(Lattice::Square, 48, 0.2, 7, KernelName::M4, 1.2);
    let k = Conductivity::azimuthal(&p.set, 1.0, 0.0, [0.0, 0.0]).unwrap();
    let ctx = Context::new(&p.set, &p.neighbours, KernelName::M4, &k);
    let t = rough_field(&p, 0, 3);
    let dt = stable_dt(&p, &k, KernelName::M4, &t);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut r = Rates::new(t.len());
            let count = limited_rate(OP, CodePath::Fast, &ctx, &t, dt, PASSES, &mut r).unwrap();
            let mut c = Rates::new(t.len());
            let cached = CachedOperator::new(OP, &ctx)
                .unwrap()
                .limited_rate(&ctx, &t, dt, PASSES, &mut c)
                .unwrap();
            [(r.du_dt, count), (c.du_dt, cached)]
        })
    };
    let (one, two, three) = (run(1), run(2), run(3));
    for (i, what) in ["on the fly", "cached"].iter().enumerate() {
        let ((one, c1), (two, c2), (three, c3)) = (&one[i], &two[i], &three[i]);
        assert!(
            c1.limited > 0,
            "{what}: the case must exercise the limiter: {c1:?}"
        );
        assert_eq!((c1, c1), (c2, c3), "{what}");
        for a in 0..t.len() {
            assert_eq!(one[a].to_bits(), two[a].to_bits(), "{what} particle {a}");
            assert_eq!(one[a].to_bits(), three[a].to_bits(), "{what} particle {a}");
        }
    }
}

/// The operators without a monotone form, artificial conductivity and a bad dt are refused.
#[test]
fn limited_rate_refuses_what_it_cannot_bound() {
    let p = prepared(Lattice::Square, 16, 0.0, 1, KernelName::M4, 1.2);
    let k = Conductivity::isotropic(p.set.len(), 2, 1.0).unwrap();
    let t = vec![1.0; p.set.len()];
    let mut r = Rates::new(t.len());
    let ctx = Context::new(&p.set, &p.neighbours, KernelName::M4, &k);
    for op in [
        OperatorName::Brookshaw,
        OperatorName::EspanolRevenga,
        OperatorName::DirectSecondDerivative,
    ] {
        let e = limited_rate(op, CodePath::Fast, &ctx, &t, 1e-3, PASSES, &mut r)
            .unwrap_err()
            .to_string();
        assert!(e.contains("no monotone form"), "{op}: {e}");
        // Only Brookshaw is told about its own monotone step.
        assert_eq!(
            e.contains("brookshaw itself"),
            op == OperatorName::Brookshaw,
            "{op}: {e}"
        );
    }
    for passes in [0, sph_diffusion::operator::MAX_LIMITER_PASSES + 1] {
        let e = limited_rate(OP, CodePath::Fast, &ctx, &t, 1e-3, passes, &mut r)
            .unwrap_err()
            .to_string();
        assert!(e.contains("passes"), "passes {passes}: {e}");
    }
    for dt in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let e = limited_rate(OP, CodePath::Fast, &ctx, &t, dt, PASSES, &mut r)
            .unwrap_err()
            .to_string();
        assert!(e.contains("positive finite dt"), "dt {dt}: {e}");
    }
    // Artificial conductivity is limited with 2FD on the fly; the cache does not hold it.
    let mut with_ac = ctx;
    with_ac.artificial = Some(ARTIFICIAL);
    limited_rate(OP, CodePath::Fast, &with_ac, &t, 1e-3, PASSES, &mut r).unwrap();
    let e = CachedOperator::new(OP, &with_ac).unwrap_err().to_string();
    assert!(e.contains("artificial conductivity"), "{e}");
    let cache = CachedOperator::new(OP, &ctx).unwrap();
    let e = cache
        .limited_rate(&with_ac, &t, 1e-3, PASSES, &mut r)
        .unwrap_err()
        .to_string();
    assert!(e.contains("artificial conductivity"), "{e}");
    // Nor does the unlimited cached rate drop it silently.
    let e = cache.rate(&with_ac, &t, &mut r).unwrap_err().to_string();
    assert!(e.contains("artificial conductivity"), "{e}");
}

const ARTIFICIAL: sph_diffusion::operator::ArtificialConductivity =
    sph_diffusion::operator::ArtificialConductivity {
        alpha: 1.0,
        v_sig: 1.0,
    };

/// 2FD's checkerboard null mode (T = 10 ± 2 on alternate particles of a perfect lattice,
/// where every G_a is 0) has no 2FD flux for the limiter to act on. The limiter's damping of
/// grid-scale extrema (on by default) damps it, and so does artificial conductivity limited
/// with 2FD's fluxes; with neither it stays. Either way the steps stay inside the local
/// bounds and conservative: the damped shares are antisymmetric fluxes like 2FD's. K = b bᵀ
/// along x (κ_⊥ = 0) as on the ring.
#[test]
fn the_checkerboard_is_damped_inside_the_bounds() {
    // (damping β, artificial conductivity): off, the default, a β large enough that the
    // relaxation cap sets every pair's rate, and artificial conductivity alone.
    let cases = [
        (0.0, false),
        (DEFAULT_CHECKERBOARD_DAMPING, false),
        (1e3, false),
        (0.0, true),
    ];
    for (lattice, n) in [(Lattice::Square, 32), (Lattice::Cubic, 12)] {
        let p = prepared(lattice, n, 0.0, 1, KernelName::M4, 1.2);
        let dim = p.set.dim();
        let spacing = p.set.domain.len[0] / n as f64;
        let k = Conductivity::constant_tensor(
            p.set.len(),
            psd_from(&[[1, 0, 0], [0, 0, 0], [0, 0, 0]], dim),
        )
        .unwrap();
        let board: Vec<f64> = (0..p.set.len())
            .map(|a| {
                let parity: i64 = (0..dim)
                    .map(|d| ((p.set.pos[d][a] - p.set.domain.lo[d]) / spacing).floor() as i64)
                    .sum();
                10.0 + if parity % 2 == 0 { 2.0 } else { -2.0 }
            })
            .collect();
        let amplitude = |t: &[f64]| t.iter().map(|x| (x - 10.0).abs()).fold(0.0, f64::max);
        let energy = |t: &[f64]| (0..t.len()).map(|a| p.set.mass[a] * t[a]).sum::<f64>();
        for (beta, with_ac) in cases {
            let mut ctx = Context::new(&p.set, &p.neighbours, KernelName::M4, &k);
            ctx.checkerboard_damping = beta;
            if with_ac {
                ctx.artificial = Some(ARTIFICIAL);
            }
            // The stable forward-Euler step of the unlimited operator, AC included.
            let dt = 0.9 * stable_dt_with(&p, &k, KernelName::M4, &board, ctx.artificial);
            // The cache holds 2FD's geometry only, so not with artificial conductivity.
            let cache = (!with_ac).then(|| CachedOperator::new(OP, &ctx).unwrap());
            for path in ["reference", "fast", "cached"] {
                if path == "cached" && cache.is_none() {
                    continue;
                }
                let what = format!("{dim}D {path} β {beta} AC {with_ac}");
                let mut t = board.clone();
                let mut r = Rates::new(t.len());
                let mut after_one = f64::NAN;
                for step in 0..20 {
                    match (path, &cache) {
                        ("cached", Some(cache)) => {
                            cache.limited_rate(&ctx, &t, dt, PASSES, &mut r).unwrap();
                        }
                        ("reference", _) => {
                            limited_rate(OP, CodePath::Reference, &ctx, &t, dt, PASSES, &mut r)
                                .unwrap();
                        }
                        _ => {
                            limited_rate(OP, CodePath::Fast, &ctx, &t, dt, PASSES, &mut r).unwrap();
                        }
                    };
                    for a in 0..t.len() {
                        t[a] += dt * r.du_dt[a];
                    }
                    if step == 0 {
                        after_one = amplitude(&t) / 2.0;
                    }
                    // Inside [8, 12] to the round-off of T (the local bounds are these).
                    let (lo, hi) = t
                        .iter()
                        .fold((f64::MAX, f64::MIN), |(l, h), &x| (l.min(x), h.max(x)));
                    assert!(
                        lo >= 8.0 - 1e-13 && hi <= 12.0 + 1e-13,
                        "{what}: [{lo}, {hi}]"
                    );
                }
                let drift = (energy(&t) - energy(&board)).abs() / energy(&board);
                // The conservation target (measured ≤ 7.7e-15 over the 20 steps).
                assert!(drift <= 1e-12, "{what}: drift {drift:e}");
                let left = amplitude(&t) / 2.0;
                eprintln!("{what}: amplitude left {left:e} (after one step {after_one:e}), drift {drift:e}");
                if beta == 0.0 && !with_ac {
                    // 2FD's rate on the mode is round-off: the amplitude stays.
                    assert!(
                        (left - 1.0).abs() < 1e-10,
                        "{what}: 2FD alone changed it to {left}"
                    );
                } else {
                    // Measured: AC leaves 6.0e-4 (2D) and 1.4e-3 (3D) after 20 steps, the
                    // damping less; anything above half means the mode is not damped.
                    assert!(left < 0.5, "{what}: the checkerboard kept {left}");
                }
                if beta > 0.0 {
                    // The damping takes the mode to the mean geometrically (measured: 2D at
                    // once; 3D, where only the pairs along x damp, 25% after the first step,
                    // then a third of that each step, 7.3e-10 after 20). A stall (as with
                    // exact ties, at 8%) stays far above this.
                    assert!(left < 1e-6, "{what}: the damping left {left}");
                }
                if beta >= 1e3 {
                    // At the cap every particle moves half-way to its damped neighbours, all
                    // of the other sign and the same size: one step leaves the mean, 10,
                    // to the round-off of T.
                    assert!(
                        after_one < 1e-13,
                        "{what}: one capped step left {after_one}"
                    );
                }
            }
        }
    }
}

/// Fields that vary only across the field lines are steady solutions of ρ du/dt = ∇·(K∇T)
/// with κ_⊥ = 0, whatever their scale: rows that alternate across b = x̂ (2D and 3D), and the
/// checkerboard with b along the lattice diagonal (constant along b). 2FD keeps them (G = 0,
/// or K G = 0), and so must the damping of grid-scale extrema: its extrema are taken over the
/// neighbours along K, which are equal here. (Without that, a review measured the rows at
/// 0.97 of their amplitude after one step and 7e-13 by t = 0.5.)
#[test]
fn fields_that_vary_only_across_the_field_stay() {
    // (lattice, n, K's factor for psd_from, the axes whose cell numbers set the sign).
    let cases = [
        (
            Lattice::Square,
            32,
            [[1, 0, 0], [0, 0, 0], [0, 0, 0]],
            [0, 1, 0],
        ),
        (
            Lattice::Cubic,
            12,
            [[1, 0, 0], [0, 0, 0], [0, 0, 0]],
            [0, 1, 0],
        ),
        (
            Lattice::Square,
            32,
            [[1, 1, 0], [1, 1, 0], [0, 0, 0]],
            [1, 1, 0],
        ),
    ];
    for (lattice, n, tensor, parity_axes) in cases {
        let p = prepared(lattice, n, 0.0, 1, KernelName::M4, 1.2);
        let dim = p.set.dim();
        let spacing = p.set.domain.len[0] / n as f64;
        let k = Conductivity::constant_tensor(p.set.len(), psd_from(&tensor, dim)).unwrap();
        let field: Vec<f64> = (0..p.set.len())
            .map(|a| {
                let parity: i64 = (0..dim)
                    .map(|d| {
                        parity_axes[d]
                            * ((p.set.pos[d][a] - p.set.domain.lo[d]) / spacing).floor() as i64
                    })
                    .sum();
                10.0 + if parity % 2 == 0 { 2.0 } else { -2.0 }
            })
            .collect();
        let ctx = Context::new(&p.set, &p.neighbours, KernelName::M4, &k);
        assert!(ctx.checkerboard_damping > 0.0);
        let dt = 0.9 * stable_dt_with(&p, &k, KernelName::M4, &field, None);
        let cache = CachedOperator::new(OP, &ctx).unwrap();
        for path in ["reference", "fast", "cached"] {
            let mut t = field.clone();
            let mut r = Rates::new(t.len());
            for _ in 0..20 {
                match path {
                    "cached" => cache.limited_rate(&ctx, &t, dt, PASSES, &mut r).unwrap(),
                    "reference" => {
                        limited_rate(OP, CodePath::Reference, &ctx, &t, dt, PASSES, &mut r).unwrap()
                    }
                    _ => limited_rate(OP, CodePath::Fast, &ctx, &t, dt, PASSES, &mut r).unwrap(),
                };
                for a in 0..t.len() {
                    t[a] += dt * r.du_dt[a];
                }
            }
            // 2FD's rate on these fields is round-off of the pair terms (G or K G is zero):
            // the field moves by that, not by a damping of order 1.
            let moved = t
                .iter()
                .zip(&field)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max);
            assert!(
                moved < 1e-10,
                "{dim}D {path} K {tensor:?}: a steady field moved by {moved:e}"
            );
        }
    }
}

fn ring_scene(extra: &str) -> String {
    ring_scene_from("ring", "n = 64 ", "n = 32 ", extra)
}

/// A fixture with `monotone = true` and `extra` in [operator], n replaced, and t_end = 50.
fn ring_scene_from(fixture: &str, n_from: &str, n_to: &str, extra: &str) -> String {
    let base = std::fs::read_to_string(format!(
        "{}/fixtures/scenes/{fixture}.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    // The fixture's own `monotone` and `cache` lines (a template writes them) give way to
    // these.
    let base: String = base
        .lines()
        .filter(|l| !l.starts_with("monotone =") && !l.starts_with("cache ="))
        .map(|l| format!("{l}\n"))
        .collect();
    let base = base.replace(
        "path = \"fast\"",
        &format!("path = \"fast\"\nmonotone = true\n{extra}"),
    );
    assert!(base.contains(n_from), "{fixture}: no `{n_from}`");
    base.replace(n_from, n_to)
        .replace("t_end = 200.0", "t_end = 50.0")
}

/// The scene key: refused with the steppers and options it cannot bound, each naming
/// `operator.monotone` and its line.
#[test]
fn the_scene_refuses_combinations_without_a_bound() {
    let refusal = |src: &str| {
        sph_diffusion::scene::parse("m.toml", src)
            .unwrap_err()
            .to_string()
    };
    let cases = [
        (
            "name = \"brookshaw\"",
            "[conductivity]\nk = 1.0",
            "no monotone form",
        ),
        ("", "[time]\nstepper = \"rkl2\"", "RKL2"),
        ("", "[time]\nstepper = \"implicit\"\ndt = 1.0", "implicit"),
    ];
    for passes in ["limiter_passes = 0", "limiter_passes = 17"] {
        let src = format!(
            "name = \"m\"\ndim = 2\nproblem = \"sine\"\n[operator]\nmonotone = true\n{passes}\n"
        );
        let e = refusal(&src);
        assert!(
            e.contains("m.toml:6: operator.limiter_passes") && e.contains("must be 1 to"),
            "{e}"
        );
    }
    // The damping of grid-scale extrema: a finite β ≥ 0, with monotone only.
    for beta in ["-0.1", "inf", "nan"] {
        let src = format!(
            "name = \"m\"\ndim = 2\nproblem = \"sine\"\n[operator]\nmonotone = true\ncheckerboard_damping = {beta}\n"
        );
        let e = refusal(&src);
        assert!(
            e.contains("m.toml:6: operator.checkerboard_damping")
                && e.contains("finite number ≥ 0"),
            "{beta}: {e}"
        );
    }
    // Either key without the option is refused at its line.
    for (key, value) in [("limiter_passes", "1"), ("checkerboard_damping", "0.3")] {
        let src =
            format!("name = \"m\"\ndim = 2\nproblem = \"sine\"\n[operator]\n{key} = {value}\n");
        let e = refusal(&src);
        assert!(
            e.contains(&format!("m.toml:5: operator.{key}")) && e.contains("monotone = true only"),
            "{key}: {e}"
        );
    }
    for (beta, value) in [
        ("", DEFAULT_CHECKERBOARD_DAMPING),
        ("checkerboard_damping = 0", 0.0),
    ] {
        let src = format!(
            "name = \"m\"\ndim = 2\nproblem = \"sine\"\n[operator]\nmonotone = true\n{beta}\n"
        );
        let scene = sph_diffusion::scene::parse("m.toml", &src).unwrap();
        assert_eq!(scene.checkerboard_damping, value, "{beta}");
    }
    for (op, section, needle) in cases {
        let src = format!(
            "name = \"m\"\ndim = 2\nproblem = \"sine\"\n[operator]\n{op}\nmonotone = true\n{section}\n"
        );
        let e = refusal(&src);
        assert!(e.contains("m.toml:6: operator.monotone"), "{needle}: {e}");
        assert!(e.contains(needle), "{needle}: {e}");
    }
    // Artificial conductivity is limited with 2FD's fluxes (it damps the checkerboard).
    let src = "name = \"m\"\ndim = 2\nproblem = \"sine\"\n[operator]\nmonotone = true\n[conductivity]\nartificial_conductivity = { alpha = 1.0, v_sig = 1.0 }\n";
    let sc = sph_diffusion::scene::parse("m.toml", src).unwrap();
    assert!(sc.monotone && sc.artificial.is_some());
    // The option is off unless asked for, and the ring fixture parses with it on.
    let sc = sph_diffusion::scene::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/scenes/ring.toml"
    )))
    .unwrap();
    assert!(!sc.monotone);
    assert!(
        sph_diffusion::scene::parse("ring.toml", &ring_scene(""))
            .unwrap()
            .monotone
    );
}

/// `summary.json` states the limiter's options as the scene set them, and null where the
/// option is off.
#[test]
fn the_summary_states_the_limiter_options() {
    let src = "name = \"m\"\ndim = 2\nproblem = \"sine\"\n[particles]\nn = 16\n[time]\nt_end = 0.001\n[operator]\nmonotone = true\nlimiter_passes = 3\ncheckerboard_damping = 0.5\n";
    let sc = sph_diffusion::scene::parse("m.toml", src).unwrap();
    let (s, _, _) = common::try_run(&sc, "limiter_options").unwrap();
    assert!(s.monotone);
    assert_eq!(s.limiter_passes, Some(3));
    assert_eq!(s.checkerboard_damping, Some(0.5));
    let json = serde_json::to_value(&s).unwrap();
    assert_eq!(json["limiter_passes"], 3);
    assert_eq!(json["checkerboard_damping"], 0.5);
    assert_eq!(json["monotone"], true);
}

/// A monotone run, forward Euler, SSP-RK2 and SSPRK(4,2), on the reference path, the fast path on the
/// fly and the fast path over the cache (the default): T stays in the initial range
/// [10, 12] over the whole run (field_min/field_max are over every step), Σ m u is
/// conserved, the summary reports the limiter, and the three give the same l1.
#[test]
fn monotone_ring_runs_stay_in_the_initial_range() {
    monotone_ring_runs("ring", "n = 64 ", "n = 32 ");
}

/// The same in 3D: the ring extruded along z (n = 24: 6 layers, 3456 particles).
#[test]
fn monotone_ring_runs_stay_in_the_initial_range_in_3d() {
    monotone_ring_runs("ring_3d", "n = 32 ", "n = 24 ");
}

fn monotone_ring_runs(fixture: &str, n_from: &str, n_to: &str) {
    let scene = |extra: &str| ring_scene_from(fixture, n_from, n_to, extra);
    let mut l1 = Vec::new();
    for integrator in ["euler", "rk2", "ssprk42"] {
        for (path, cache) in [("fast", "auto"), ("fast", "off"), ("reference", "off")] {
            let src = scene(&format!("cache = \"{cache}\""))
                .replace(
                    "integrator = \"rk2\"",
                    &format!("integrator = \"{integrator}\""),
                )
                .replace("path = \"fast\"", &format!("path = \"{path}\""));
            let sc = sph_diffusion::scene::parse("ring.toml", &src).unwrap();
            let (s, _, _) =
                common::try_run(&sc, &format!("{fixture}_{integrator}_{path}_{cache}")).unwrap();
            let tag = format!("{fixture} {integrator} {path} cache {cache}");
            assert_eq!(s.cache == "on", cache == "auto", "{tag}: cache {}", s.cache);
            // Bounds hold to the round-off of T ≈ 12 over the run's steps.
            assert!(
                s.field_min.unwrap() >= 10.0 - 1e-12,
                "{tag}: {:?}",
                s.field_min
            );
            assert!(
                s.field_max.unwrap() <= 12.0 + 1e-12,
                "{tag}: {:?}",
                s.field_max
            );
            assert!(
                s.energy_rel_drift.unwrap().abs() <= 1e-12,
                "{tag}: {:?}",
                s.energy_rel_drift
            );
            let f = s.limited_fraction.expect("reported when on");
            assert!(f > 0.0 && f < 1.0, "{tag}: limited_fraction {f}");
            assert!(s.monotone, "{tag}");
            assert_eq!(s.limiter_passes, Some(PASSES), "{tag}");
            assert_eq!(
                s.checkerboard_damping,
                Some(DEFAULT_CHECKERBOARD_DAMPING),
                "{tag}"
            );
            // Unlimited 2FD undershoots on this case (the guard against a test that cannot fail).
            l1.push((tag, s.l1.unwrap()));
        }
    }
    let plain = sph_diffusion::scene::parse("ring.toml", &scene("").replace("monotone = true", ""))
        .unwrap();
    let (s, _, _) = common::try_run(&plain, &format!("{fixture}_off")).unwrap();
    assert!(
        s.field_min.unwrap() < 10.0 - 1e-3,
        "unlimited 2FD should undershoot here: {:?}",
        s.field_min
    );
    assert!(s.limited_fraction.is_none());
    assert!(!s.monotone && s.limiter_passes.is_none() && s.checkerboard_damping.is_none());
    // Written as null, not left out.
    let json = serde_json::to_value(&s).unwrap();
    for key in ["limiter_passes", "checkerboard_damping", "limited_fraction"] {
        assert_eq!(json.get(key), Some(&serde_json::Value::Null), "{key}");
    }
    // The paths agree to round-off amplified over the run (the limiter's choices are
    // continuous in the fluxes).
    for group in l1.chunks(3) {
        let a = &group[0];
        for b in &group[1..] {
            assert!(
                (a.1 - b.1).abs() <= 1e-9 * a.1,
                "{} {} vs {} {}",
                a.0,
                a.1,
                b.0,
                b.1
            );
        }
    }
}
