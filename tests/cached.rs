//! The cached operator (src/operator/cached.rs) beyond the per-particle agreement with the
//! reference path that `tests/operators.rs` checks: the same bits for any thread count, K(T)
//! applied per evaluation for 2FD, clear refusals where it cannot serve, and a whole run that
//! reaches the on-the-fly run's field and says in `summary.json` what it cached.
// Index loops over particles read like the sums they check.
#![allow(clippy::needless_range_loop)]

mod common;

use common::{max_abs_diff, prepared};
use sph_diffusion::conductivity::{Conductivity, Mean, NonlinearK};
use sph_diffusion::kernel::KernelName;
use sph_diffusion::operator::{
    rate, ArtificialConductivity, CachedOperator, Context, OperatorName, Rates,
};
use sph_diffusion::particles::{Lattice, SplitMix64};
use sph_diffusion::run::run_in_scratch;
use sph_diffusion::scene::parse;
use sph_diffusion::step::{ConductivitySource, Diffusion};
use sph_diffusion::CodePath;

const EPS: f64 = f64::EPSILON;

fn field(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = SplitMix64::new(seed);
    (0..n).map(|_| 10.0 + rng.symmetric()).collect()
}

/// Every operator on a jittered 3D lattice with a variable K (Brookshaw: isotropic k_a
/// over two decades; the others: the ring's tensor): the cached rate, its G and its Q are
/// bit for bit the same with one thread and with three (each particle sums its neighbours
/// in list order; rayon only splits the particles).
#[test]
fn the_cached_rate_is_the_same_for_any_thread_count() {
    let p = prepared(Lattice::Cubic, 10, 0.2, 7, KernelName::M4, 1.2);
    let n = p.set.len();
    let iso = Conductivity::isotropic_field(
        (0..n).map(|a| 10f64.powf(p.set.pos[0][a].sin())).collect(),
        3,
        Mean::Harmonic,
    )
    .unwrap();
    let ring = Conductivity::azimuthal(&p.set, 1.0, 0.05, [0.1, -0.05]).unwrap();
    let t = field(n, 3);
    for op in OperatorName::ALL {
        let k = if op == OperatorName::Brookshaw {
            &iso
        } else {
            &ring
        };
        let ctx = Context::new(&p.set, &p.neighbours, KernelName::M4, k);
        let cache = CachedOperator::new(op, &ctx).unwrap();
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut r = Rates::new(n);
                cache.rate(&ctx, &t, &mut r).unwrap();
                r
            })
        };
        let (one, three) = (run(1), run(3));
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&one.du_dt), bits(&three.du_dt), "{op}: du/dt");
        let flat = |v: &[[f64; 3]]| bits(&v.concat());
        assert_eq!(flat(&one.gradient), flat(&three.gradient), "{op}: G");
        assert_eq!(flat(&one.flux), flat(&three.flux), "{op}: Q");
    }
}

/// 2FD with K(T) (the porous-medium k = T): the cache stores geometry only and applies the
/// K of the current field, so after the field changes it still agrees with the reference
/// path evaluated at that field's K. Tolerance: the reordering bound of tests/operators.rs,
/// (2 N_ngb + 64) ε Σ_b |terms| (the reference's `magnitude`).
#[test]
fn a_cached_2fd_applies_k_of_the_current_field() {
    let p = prepared(Lattice::Square, 24, 0.1, 2, KernelName::M4, 1.2);
    let n = p.set.len();
    let nl = NonlinearK::PorousMedium { eta: 1.0 };
    let mut sys = Diffusion::new(
        OperatorName::TwoFirstDerivatives,
        CodePath::Fast,
        &p.set,
        &p.neighbours,
        KernelName::M4,
        ConductivitySource::Nonlinear(nl),
        1.0,
        None,
    );
    let t0 = field(n, 11);
    sys.enable_cache(&t0).unwrap();
    let n_ngb = (0..n).map(|a| p.neighbours.of(a).len()).max().unwrap() as f64;
    for seed in [12, 13] {
        let t: Vec<f64> = field(n, seed).iter().map(|x| x * 0.5).collect();
        let mut cached = vec![0.0; n];
        sys.dtdt(&t, &mut cached).unwrap();
        let k = nl.conductivity(&t, 2).unwrap();
        let ctx = Context::new(&p.set, &p.neighbours, KernelName::M4, &k);
        let mut r = Rates::new(n);
        rate(
            OperatorName::TwoFirstDerivatives,
            CodePath::Reference,
            &ctx,
            &t,
            &mut r,
        )
        .unwrap();
        for a in 0..n {
            let tol = (2.0 * n_ngb + 64.0) * EPS * r.magnitude[a];
            assert!(
                (cached[a] - r.du_dt[a]).abs() <= tol,
                "particle {a}: cached {:e}, reference {:e} (tol {tol:e})",
                cached[a],
                r.du_dt[a]
            );
        }
    }
}

/// Where the cache cannot serve, enabling it is an error that says why, and the system
/// keeps evaluating on the fly.
#[test]
fn the_cache_refuses_what_it_cannot_serve() {
    let p = prepared(Lattice::Square, 16, 0.0, 1, KernelName::M4, 1.2);
    let n = p.set.len();
    let t = field(n, 1);
    let iso = || ConductivitySource::Fixed(Conductivity::isotropic(n, 2, 1.0).unwrap());
    let nonlinear = || ConductivitySource::Nonlinear(NonlinearK::PorousMedium { eta: 1.0 });
    let artificial = Some(ArtificialConductivity {
        alpha: 0.5,
        v_sig: 0.3,
    });
    let cases = [
        (
            OperatorName::Brookshaw,
            CodePath::Reference,
            iso(),
            None,
            "reference path",
        ),
        (
            OperatorName::Brookshaw,
            CodePath::Fast,
            nonlinear(),
            None,
            "K(T)",
        ),
        (
            OperatorName::TwoFirstDerivatives,
            CodePath::Fast,
            iso(),
            artificial,
            "artificial",
        ),
    ];
    for (op, path, k, ac, says) in cases {
        let mut sys = Diffusion::new(op, path, &p.set, &p.neighbours, KernelName::M4, k, 1.0, ac);
        let e = sys.enable_cache(&t).unwrap_err().to_string();
        assert!(e.contains(says), "{op} {path:?}: {e}");
        assert!(sys.cache().is_none());
        sys.dtdt(&t, &mut vec![0.0; n]).unwrap();
    }
    // Brookshaw with artificial conductivity is pairwise: it caches.
    let mut sys = Diffusion::new(
        OperatorName::Brookshaw,
        CodePath::Fast,
        &p.set,
        &p.neighbours,
        KernelName::M4,
        iso(),
        1.0,
        artificial,
    );
    assert!(sys.enable_cache(&t).is_ok());
}

/// A whole run (2D sine, 2FD, RK2) with the cache forced on and off: the same steps, and
/// final fields equal to round-off. Each step changes T by dt·du/dt, whose two evaluations
/// differ by ≤ ~100 ε |Σ terms| ≲ 1e-13 of T's variation; over ~100 contractive steps that
/// stays below 1e-11 of the amplitude. `summary.json` says what was cached.
#[test]
fn a_cached_run_reaches_the_on_the_fly_runs_field() {
    let text = |mode: &str| {
        format!(
            "name = \"cache_{mode}\"\ndim = 2\nproblem = \"sine\"\n[particles]\nn = 32\njitter = 0.1\n\
             [operator]\nname = \"two_first_derivatives\"\ncache = \"{mode}\"\n\
             [conductivity]\nkappa_parallel = 1.0\nkappa_perp = 0.2\nangle_deg = 30.0\n[time]\nt_end = 0.05\n"
        )
    };
    let mut runs = Vec::new();
    for mode in ["on", "off"] {
        let scene = parse("c.toml", &text(mode)).unwrap();
        let (summary, _, t) =
            run_in_scratch(&scene, &format!("cache_{mode}"), &mut |_| {}).unwrap();
        runs.push((summary, t));
    }
    let (on, off) = (&runs[0], &runs[1]);
    assert_eq!(on.0.cache, "on");
    assert_eq!(off.0.cache, "off");
    assert_eq!(on.0.cache_reason, "operator.cache = on");
    // 32² particles × ~20 neighbours × (ν + 2) f64, and 3 f64 per particle.
    let pairs = on.0.neighbours_mean * on.0.n_particles as f64;
    assert_eq!(
        on.0.cache_bytes as f64,
        pairs * 32.0 + 24.0 * on.0.n_particles as f64
    );
    assert_eq!(off.0.cache_bytes, 0);
    assert_eq!(on.0.steps, off.0.steps);
    assert!(on.0.steps > 20, "{} steps", on.0.steps);
    let worst = max_abs_diff(&on.1, &off.1);
    assert!(worst <= 1e-11, "final fields differ by {worst:e}");
}

/// `cache = "auto"` respects the memory budget: with a limit that holds the run without the
/// cache (within the 80% budget) but not with it, the plan turns the cache off, says why, and
/// drops it from the estimate, and the run evaluates on the fly; with room, it is on.
#[test]
fn the_automatic_cache_falls_back_when_the_budget_is_small() {
    use sph_diffusion::plan::{admit, estimate, CACHE_BUDGET, CACHE_PART};
    use sph_diffusion::run::{run_with_field, Progress, RunOptions};
    let text = "name = \"budget\"\ndim = 2\nproblem = \"sine\"\n[particles]\nn = 48\n[time]\nt_end = 1e-3\n";
    let scene = parse("b.toml", text).unwrap();
    let est = estimate(&scene);
    let cache = est
        .memory
        .iter()
        .find(|(what, _)| *what == CACHE_PART)
        .map(|(_, b)| *b)
        .expect("the estimate counts the cache a 2FD explicit scene would have");
    let without = est.memory_bytes() - cache;
    let dir = std::env::temp_dir().join(format!("sphdiff_budget_{}", std::process::id()));
    let tight = (without + 0.5 * cache) / CACHE_BUDGET;
    let a = admit(&scene, &dir, Some(tight)).unwrap();
    assert!(!a.cache.on, "{:?}", a.cache);
    assert!(a.cache.reason.contains("exceed"), "{}", a.cache.reason);
    assert!(a.estimate.memory.iter().all(|(w, _)| *w != CACHE_PART));
    let roomy = 2.0 * (without + cache) / CACHE_BUDGET;
    assert!(admit(&scene, &dir, Some(roomy)).unwrap().cache.on);
    for (limit, want) in [(tight, "off"), (roomy, "on")] {
        let mut progress = |_: &Progress| {};
        let mut warn = |_: &str| {};
        let mut opts = RunOptions {
            out_dir: dir.clone(),
            max_steps: None,
            max_wall: None,
            progress: &mut progress,
            warn: &mut warn,
            resume: false,
            memory_limit: Some(limit),
            interrupt: None,
            replace_earlier: false,
        };
        let (summary, _, _) = run_with_field(&scene, &mut opts).unwrap();
        assert_eq!(
            summary.cache, want,
            "limit {limit:e}: {}",
            summary.cache_reason
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// The radiation model's ∇E (for R and λ) streams from 2FD's cache when there is one: a
/// cached front run reaches the on-the-fly run's field, flux ratio and front. The two differ
/// only in how each gradient's and rate's terms are rounded (≤ (2N + 64) ε of their scale per
/// evaluation, tests/operators.rs, N = 4 in 1D). A stable step does not amplify a
/// perturbation of E (K's dependence on ∇E is bounded, dlnλ/dR ∈ [−0.2, 0]), so the
/// differences add at most linearly over the run's ~560 evaluations (278 RK2 steps) of a
/// field E ≤ 1: 560 · 72 ε ≈ 9e-12.
#[test]
fn a_cached_radiation_run_streams_its_gradient_and_reaches_the_same_field() {
    let base = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/scenes/models/radiation_front_1d.toml"
    ))
    .unwrap();
    let mut runs = Vec::new();
    for mode in ["on", "off"] {
        let text = format!("{base}\n[operator]\ncache = \"{mode}\"\n");
        let scene = parse("r.toml", &text).unwrap();
        let (summary, _, t) =
            run_in_scratch(&scene, &format!("radiation_cache_{mode}"), &mut |_| {}).unwrap();
        runs.push((summary, t));
    }
    let (on, off) = (&runs[0], &runs[1]);
    assert_eq!((on.0.cache.as_str(), off.0.cache.as_str()), ("on", "off"));
    assert_eq!(on.0.steps, off.0.steps);
    let worst = max_abs_diff(&on.1, &off.1);
    assert!(worst <= 1e-11, "final fields differ by {worst:e}");
    let (f_on, f_off) = (on.0.flux_ratio_max.unwrap(), off.0.flux_ratio_max.unwrap());
    assert!((f_on - f_off).abs() <= 1e-12, "{f_on} vs {f_off}");
    // The front is a threshold crossing: the same particle, or its neighbour (spacing 1/128).
    let (r_on, r_off) = (on.0.front_radius.unwrap(), off.0.front_radius.unwrap());
    assert!((r_on - r_off).abs() <= 1.0 / 128.0, "{r_on} vs {r_off}");
}
