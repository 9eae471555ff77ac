//! The timed stages: each builds what it measures once, then times the fast path and, when
//! asked, the reference path in the same process.

use super::{flops_per_pair, time, BenchOptions, Row, Stage, MAX_FACTOR_ENTRIES};
use crate::assemble::{capacity, operator_matrix};
use crate::conductivity::Conductivity;
use crate::density::{solve_density, DensityOptions};
use crate::error::{Error, Result};
use crate::kernel::batch::{eval_fast, eval_reference, ShapeValues};
use crate::kernel::with_kernel;
use crate::neighbours::{brute_force, cell_list, distance2, Criterion};
use crate::operator::{limited_rate, rate, Context, OperatorName, Rates};
use crate::particles::{LatticeSpec, ParticleSet};
use crate::setup::Prepared;
use crate::step::explicit::{step, Integrator, Workspace};
use crate::step::Diffusion;
use crate::CodePath;

/// The rows of one stage at one size.
pub(super) fn stage_rows(
    opts: &BenchOptions,
    stage: Stage,
    spec: &LatticeSpec,
    p: &Prepared,
    rows: &mut Vec<Row>,
) -> Result<()> {
    let n = p.set.len();
    let pairs = p.neighbours.pairs();
    let row = |what: String, fast: f64, reference: Option<f64>, flops: Option<f64>| Row {
        stage,
        what,
        n,
        pairs,
        fast,
        reference,
        flops_per_pair: flops,
        bytes_per_pair: None,
    };
    let dim = p.set.dim();
    let k = Conductivity::isotropic(n, dim, 1.0)?;
    let ctx = Context::new(&p.set, &p.neighbours, opts.kernel, &k);
    let t: Vec<f64> = (0..n)
        .map(|a| (std::f64::consts::TAU * p.set.pos[0][a]).sin())
        .collect();
    match stage {
        Stage::Kernel => {
            // The q of every pair, as the operators see them.
            let q: Vec<f64> = (0..n)
                .flat_map(|a| {
                    let set = &p.set;
                    p.neighbours
                        .of(a)
                        .iter()
                        .map(move |&b| distance2(set, a, b as usize).sqrt() / set.h[a])
                })
                .collect();
            let mut out = ShapeValues::zeros(q.len());
            let (fast, reference) = with_kernel!(opts.kernel, K => (
                time(opts.runs, || { eval_fast::<K>(std::hint::black_box(&q), &mut out); Ok(()) })?,
                if opts.reference {
                    Some(time(opts.runs, || { eval_reference::<K>(std::hint::black_box(&q), &mut out); Ok(()) })?)
                } else { None },
            ));
            rows.push(row(
                format!("{} f, f′, f″ (1 thread)", opts.kernel),
                fast,
                reference,
                None,
            ));
        }
        Stage::Neighbours => {
            let c = Criterion::Symmetric {
                kernel_radius: opts.kernel.radius(),
            };
            let fast = time(opts.runs, || cell_list(&p.set, c).map(|_| ()))?;
            let reference = if opts.reference && n <= 20_000 {
                Some(time(opts.runs.min(3), || {
                    brute_force(&p.set, c).map(|_| ())
                })?)
            } else {
                None
            };
            rows.push(row(
                "cell list (reference: all pairs)".into(),
                fast,
                reference,
                None,
            ));
        }
        Stage::Density => {
            let (fresh, _) = spec.build()?;
            let mut order: ParticleSet = fresh;
            order.sort_by_cell(opts.kernel.radius() * p.set.h[0]);
            let solve = |path: CodePath| {
                let mut s = order.clone();
                solve_density(&mut s, opts.kernel, &DensityOptions::new(opts.hfact), path)
                    .map(|_| ())
            };
            let fast = time(opts.runs, || solve(CodePath::Fast))?;
            let reference = if opts.reference {
                Some(time(opts.runs.min(3), || solve(CodePath::Reference))?)
            } else {
                None
            };
            rows.push(row(
                "ρ, h, Ω and the final list".into(),
                fast,
                reference,
                None,
            ));
        }
        Stage::Rate => {
            for &op in &opts.operators {
                let mut out = Rates::new(n);
                let fast = time(opts.runs, || rate(op, CodePath::Fast, &ctx, &t, &mut out))?;
                let reference = if opts.reference {
                    Some(time(opts.runs, || {
                        rate(op, CodePath::Reference, &ctx, &t, &mut out)
                    })?)
                } else {
                    None
                };
                // The one array streamed per pair is the neighbour list (u32); the
                // neighbours' gathered fields mostly hit the caches.
                rows.push(Row {
                    bytes_per_pair: Some(4.0),
                    ..row(op.to_string(), fast, reference, Some(flops_per_pair(op)))
                });
            }
        }
        Stage::Cached => {
            for &op in &opts.operators {
                let build = std::time::Instant::now();
                let cache = crate::operator::CachedOperator::new(op, &ctx)?;
                let build = build.elapsed().as_secs_f64();
                let mut out = Rates::new(n);
                let cached = time(opts.runs, || cache.rate(&ctx, &t, &mut out))?;
                let fly = time(opts.runs, || rate(op, CodePath::Fast, &ctx, &t, &mut out))?;
                // Streamed per pair: the stored numbers and the u32 index, once per pass
                // (2FD makes two); the gathered neighbour values mostly hit the caches.
                let streamed = match op {
                    OperatorName::TwoFirstDerivatives => 2.0 * (8.0 * dim as f64 + 4.0),
                    _ => 12.0,
                };
                rows.push(Row {
                    bytes_per_pair: Some(streamed),
                    ..row(
                        format!("{op} (reference column: on the fly, fast path)"),
                        cached,
                        Some(fly),
                        Some(cached_flops_per_pair(op, dim)),
                    )
                });
                rows.push(row(format!("{op} cache build"), build, None, None));
            }
        }
        Stage::Assembly => {
            for &op in &opts.operators {
                let fast = time(opts.runs, || {
                    operator_matrix(op, CodePath::Fast, &ctx).map(|_| ())
                })?;
                let reference = if opts.reference {
                    Some(time(opts.runs.min(3), || {
                        operator_matrix(op, CodePath::Reference, &ctx).map(|_| ())
                    })?)
                } else {
                    None
                };
                rows.push(row(op.to_string(), fast, reference, None));
            }
        }
        Stage::Implicit => {
            for &op in &opts.operators {
                if !op.properties().negative_semidefinite {
                    continue; // Cholesky needs C − dt L SPD: Brookshaw and 2FD
                }
                let l = operator_matrix(op, CodePath::Fast, &ctx)?.l;
                let cap = capacity(&ctx);
                // dt = 100 × a forward-Euler limit estimated from the diagonal (Gershgorin).
                let diag = l.diagonal();
                let rho = diag
                    .iter()
                    .zip(&cap)
                    .map(|(d, c)| 2.0 * d.abs() / c)
                    .fold(0.0, f64::max);
                let a = l
                    .diagonal_plus_scaled(&cap, -100.0 * 2.0 / rho)
                    .map_err(Error::Solve)?;
                let predicted = sph_sparse::Cholesky::analyse(&a)
                    .map_err(Error::Solve)?
                    .factor_nnz();
                if predicted > MAX_FACTOR_ENTRIES {
                    // 3D fill grows ~N^(4/3) and its cost ~N^2: say so instead of timing it.
                    rows.push(row(
                        format!("{op} Cholesky factor (skipped: {predicted} entries predicted)"),
                        f64::NAN,
                        None,
                        None,
                    ));
                    continue;
                }
                let mut factor = None;
                let tf = time(opts.runs.min(3), || {
                    factor = Some(sph_sparse::Cholesky::factor(&a).map_err(Error::Solve)?);
                    Ok(())
                })?;
                let factor = factor.expect("timed at least once");
                let ts = time(opts.runs, || {
                    std::hint::black_box(factor.solve(&t));
                    Ok(())
                })?;
                rows.push(row(
                    format!("{op} Cholesky factor ({} entries)", factor.factor_nnz()),
                    tf,
                    None,
                    None,
                ));
                rows.push(row(format!("{op} solve with the factor"), ts, None, None));
            }
        }
        Stage::Step => {
            for &op in &opts.operators {
                let mut sys = fast_system(op, p, opts, &k);
                let mut ws = Workspace::new(n);
                let mut tt = t.clone();
                let fast = time(opts.runs, || {
                    step(&mut sys, Integrator::Rk2, &mut tt, 1e-9, &mut ws)
                })?;
                rows.push(Row {
                    bytes_per_pair: Some(8.0),
                    ..row(
                        format!("{op} RK2 step"),
                        fast,
                        None,
                        Some(2.0 * flops_per_pair(op)),
                    )
                });
            }
        }
        Stage::Monotone => monotone_rows(opts, p, &row, rows)?,
    }
    Ok(())
}

/// The monotone stage on two fields where the limiter acts: a step T = 10 + 2 (x > 0) with
/// K = b bᵀ at 30° (κ_⊥ = 0), where it acts near the step only, and in 2D the ring at t = 50
/// (the exact solution, K = φ̂φ̂ᵀ about the periodic box's centre, the box mapped to
/// [−1, 1]²), where it acts over the whole annulus. The exact state is 10 to the bit outside
/// the annulus, where a run's field never is (after a few steps no particle is exactly at 10:
/// at t = 50 of `ring_n128` every |T − 10| ≥ 1e-11, so every row has a flux); a seeded
/// perturbation of 1e-10 is added so that the cached path, which skips rows without flux,
/// does the work a run does (`verification/monotonicity.md` compares with a run's ratio).
fn monotone_rows(
    opts: &BenchOptions,
    p: &Prepared,
    row: &dyn Fn(String, f64, Option<f64>, Option<f64>) -> Row,
    rows: &mut Vec<Row>,
) -> Result<()> {
    let (n, dim) = (p.set.len(), p.set.dim());
    let th = 30f64.to_radians();
    let step_k = Conductivity::constant_tensor(
        n,
        crate::conductivity::field_aligned(1.0, 0.0, [th.cos(), th.sin(), 0.0], dim),
    )?;
    let step_t: Vec<f64> = (0..n)
        .map(|a| 10.0 + 2.0 * ((p.set.pos[0][a] > 0.0) as u8 as f64))
        .collect();
    monotone_field_rows(opts, p, ", 30° step", &step_k, &step_t, row, rows)?;
    if dim == 2 {
        let domain = &p.set.domain;
        let centre = [0, 1].map(|d| domain.lo[d] + 0.5 * domain.len[d]);
        let ring_k = Conductivity::azimuthal(&p.set, 1.0, 0.0, centre)?;
        let mut rng = crate::particles::SplitMix64::new(50);
        let ring_t: Vec<f64> = (0..n)
            .map(|a| {
                let x = p.set.position(a);
                let unit = |d: usize| 2.0 * (x[d] - centre[d]) / domain.len[d];
                crate::problem::ring::exact([unit(0), unit(1), 0.0], 50.0, 0.01)
                    + 1e-10 * rng.symmetric()
            })
            .collect();
        monotone_field_rows(opts, p, ", ring at t = 50", &ring_k, &ring_t, row, rows)?;
    }
    Ok(())
}

/// The monotone stage's rows for one field `t` and conductivity `k` (`what` names the field):
/// the limited rate on both paths and a whole RK2 step at the stable dt, on the fly and over
/// the cache, each with its ratio to the unlimited one timed in the same run.
fn monotone_field_rows(
    opts: &BenchOptions,
    p: &Prepared,
    what: &str,
    k: &Conductivity,
    t: &[f64],
    row: &dyn Fn(String, f64, Option<f64>, Option<f64>) -> Row,
    rows: &mut Vec<Row>,
) -> Result<()> {
    let op = OperatorName::TwoFirstDerivatives;
    let n = p.set.len();
    let ctx = Context::new(&p.set, &p.neighbours, opts.kernel, k);
    let t = t.to_vec();
    let mut sys = fast_system(op, p, opts, k);
    let spectrum = crate::step::timestep::estimate(&mut sys, &t, 40)?;
    let dt = 0.9 * 2.0 / spectrum.radius;
    let mut out = Rates::new(n);
    let passes = sys.limiter_passes;
    let mut limited = |path| limited_rate(op, path, &ctx, &t, dt, passes, &mut out).map(|_| ());
    let fast = time(opts.runs, || limited(CodePath::Fast))?;
    let reference = if opts.reference {
        Some(time(opts.runs, || limited(CodePath::Reference))?)
    } else {
        None
    };
    let unlimited = time(opts.runs, || rate(op, CodePath::Fast, &ctx, &t, &mut out))?;
    rows.push(row(
        format!(
            "{op} rate{what}, monotone ({:.2}× unlimited on this field and K, timed beside it)",
            fast / unlimited
        ),
        fast,
        reference,
        None,
    ));
    let mut ws = Workspace::new(n);
    let mut step_time = |sys: &mut Diffusion, monotone: bool| {
        sys.monotone = monotone;
        let mut tt = t.clone();
        time(opts.runs, || {
            tt.copy_from_slice(&t);
            step(sys, Integrator::Rk2, &mut tt, dt, &mut ws)
        })
    };
    let plain = step_time(&mut sys, false)?;
    let limited = step_time(&mut sys, true)?;
    rows.push(row(
        format!(
            "{op} RK2 step{what}, monotone ({:.2}× unlimited on this field and K)",
            limited / plain
        ),
        limited,
        None,
        None,
    ));
    // The same over the cached pair data (what a run takes by default).
    let cache = crate::operator::cached::CachedOperator::new(op, &ctx)?;
    let cached_limited = time(opts.runs, || {
        cache
            .limited_rate(&ctx, &t, dt, passes, &mut out)
            .map(|_| ())
    })?;
    let cached_plain = time(opts.runs, || cache.rate(&ctx, &t, &mut out))?;
    rows.push(row(
        format!(
            "{op} rate{what}, monotone, cached ({:.2}× cached unlimited on this field and K; {:.2}× faster than on the fly)",
            cached_limited / cached_plain,
            fast / cached_limited
        ),
        cached_limited,
        None,
        None,
    ));
    sys.enable_cache(&t)?;
    let plain = step_time(&mut sys, false)?;
    let limited = step_time(&mut sys, true)?;
    rows.push(row(
        format!(
            "{op} RK2 step{what}, monotone, cached ({:.2}× cached unlimited on this field and K)",
            limited / plain
        ),
        limited,
        None,
        None,
    ));
    Ok(())
}

/// The fast-path system of `op` on `p` with conductivity `k`.
fn fast_system<'a>(
    op: OperatorName,
    p: &'a Prepared,
    opts: &BenchOptions,
    k: &Conductivity,
) -> Diffusion<'a> {
    Diffusion::fixed(
        op,
        CodePath::Fast,
        &p.set,
        &p.neighbours,
        opts.kernel,
        k.clone(),
    )
}

/// Floating-point operations per pair of a cached rate evaluation: a stored pair
/// coefficient's T_a − T_b, product and sum (3); 2FD's gradient pass (T_b − T_a, then ν
/// products and sums) and divergence pass (two ν-dot products and their sum): 6ν + 1.
fn cached_flops_per_pair(op: OperatorName, dim: usize) -> f64 {
    match op {
        OperatorName::TwoFirstDerivatives => 6.0 * dim as f64 + 1.0,
        _ => 3.0,
    }
}
