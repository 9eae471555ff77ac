//! `sphdiff check`: what a scene would compute, from the run's own plan, without running it.

use crate::load;
use sph_diffusion::scene;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

pub(crate) fn check(path: &std::path::Path, memory: Option<f64>) -> ExitCode {
    let sc = match load(path) {
        Ok(s) => s,
        Err(c) => return c,
    };
    let start = Instant::now();
    // From counts alone, before any particle exists.
    let est = sph_diffusion::plan::estimate(&sc);
    use sph_diffusion::plan::{count, number};
    let b = sph_diffusion::plan::bytes;
    let print_estimate = |est: &sph_diffusion::plan::Estimate| {
        out!(
        "estimate     {} particles, {:.1} neighbours each expected; memory ≈ {} ({:.0} bytes per particle: {}); output ≈ {} ({} snapshots of {})",
        count(est.particles),
        est.neighbours,
        b(est.memory_bytes()),
        est.bytes_per_particle(),
        est.memory
            .iter()
            .map(|(w, x)| format!("{w} {}", b(*x)))
            .collect::<Vec<_>>()
            .join(", "),
        b(est.output_bytes),
        count(est.snapshots),
        b(est.snapshot_bytes)
    );
    };
    let out_dir = PathBuf::from(&sc.output_dir);
    // The admitted estimate: without the cache where the limit turned `auto` off, with
    // AMG-CG's parts where a Cholesky factor would not fit.
    let (cache, planned_solver) = match sph_diffusion::plan::admit(&sc, &out_dir, memory) {
        Ok(a) => {
            print_estimate(&a.estimate);
            for w in a.warnings {
                out!("warning      {w}");
            }
            (a.cache, a.solver)
        }
        Err(e) => {
            print_estimate(&est);
            err!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let p = match sph_diffusion::run::particles(&sc) {
        Ok(p) => p,
        Err(e) => {
            err!(
                "error: {}",
                sph_diffusion::run::setup_error(&sc, e)
                    .to_string()
                    .replace('\n', " ")
            );
            return ExitCode::from(2);
        }
    };
    // The run's own initial field (a particle file's T column included), refused where the
    // run would refuse it.
    let t = sph_diffusion::run::initial_field(&sc, &p);
    if let Err(e) = sph_diffusion::run::check_initial_bounds(&sc, &p, &t) {
        err!("error: {e}");
        return ExitCode::from(2);
    }
    let n = p.set.len();
    out!(
        "scene        {} ({}, {}D)",
        sc.name,
        sc.problem.name(),
        sc.dim
    );
    match &sc.particle_file {
        Some(f) => out!("particles    {n} from {}", f.path),
        None => out!(
            "particles    {n} on a {} lattice, n = {} along x, spacing {:.4e}, jitter {}",
            sc.lattice.lattice,
            sc.lattice.n,
            p.lattice.spacing,
            sc.lattice.jitter
        ),
    }
    let d = p.set.domain;
    let sides: Vec<String> = (0..sc.dim)
        .map(|k| format!("[{:.6}, {:.6}]", d.lo[k], d.lo[k] + d.len[k]))
        .collect();
    out!(
        "box          {}{}",
        sides.join(" × "),
        if p.lattice.box_adjusted {
            "  (adjusted to whole lattice periods)"
        } else {
            ""
        }
    );
    out!(
        "kernel       {} at hfact {}: {:.1} neighbours on average (self excluded)",
        sc.kernel,
        sc.hfact,
        p.neighbours.mean_count()
    );
    out!("operator     {} ({} path)", sc.operator, sc.path.as_str());
    if sc.model == sph_diffusion::physics::Model::Heat {
        out!(
            "conductivity {}{}",
            sc.conductivity,
            if sc.artificial.is_some() {
                " + artificial conductivity"
            } else {
                ""
            }
        );
    } else {
        out!("model        {}", sc.model.describe());
    }
    let source = match sph_diffusion::run::conductivity(&sc, &p) {
        Ok(s) => s,
        Err(e) => {
            err!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let (lo, hi) = t
        .iter()
        .zip(&p.set.rho)
        .map(|(&x, &rho)| sc.model.primary(rho, x))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
            (l.min(x), h.max(x))
        });
    let from = if p.set.field("T0").is_some() {
        "the particle file's T column"
    } else {
        "the problem's initial field"
    };
    out!(
        "initial {:<4} in [{lo:.6e}, {hi:.6e}] ({from})",
        sc.model.primary_name()
    );
    let mut sys = sph_diffusion::run::system(&sc, &p, source);
    // The cache is enabled before the spectrum estimate, as the run does, so the printed dt
    // is the run's to the bit; its line is printed after the steps.
    let (cache_bytes, cache_line) = cache_cost(&mut sys, &t, &cache);
    let iterations = sph_diffusion::plan::spectrum_iterations(&sc, sys.op);
    let mut refused = None;
    let plan = match sph_diffusion::plan::estimate_spectrum(&sc, &mut sys, &t, iterations) {
        Ok(s) => {
            // The run's own steps at this spectrum, the first snapshot `every` away.
            let plan = sph_diffusion::plan::StepPlan::new(&sc, s.radius, sc.every);
            let dt_fe = plan.limit;
            let interval = sc.stepper.stability_interval();
            out!(
                "spectrum     λ ∈ [{:.4e}, {:.4e}]: stable explicit dt = {interval}/ρ = {dt_fe:.4e}",
                s.lambda_min,
                s.lambda_max
            );
            let why = if iterations < sph_diffusion::plan::SPECTRUM_ITERATIONS {
                let (share, floor) = (
                    100.0 * sph_diffusion::plan::SPECTRUM_SHARE,
                    sph_diffusion::plan::SPECTRUM_ITERATIONS_CHECK,
                );
                match sc.stepper {
                    scene::Stepper::Rkl2 => format!(
                        " (time.dt is given: held to {share:.0}% of the run's planned rate evaluations, two a super-step, at least {floor}; the stage count's safety fraction covers what fewer iterations under-estimate ρ by, within {:.0}%)",
                        100.0 * sph_diffusion::plan::SPECTRUM_CHECK_MARGIN
                    ),
                    _ => format!(
                        " (time.dt is given, so the estimate only checks it: held to {share:.0}% of the run's planned rate evaluations, at least {floor})"
                    ),
                }
            } else if iterations > sph_diffusion::plan::SPECTRUM_ITERATIONS_CHECK
                && s.evaluations == sph_diffusion::plan::SPECTRUM_ITERATIONS_CHECK
                && sph_diffusion::plan::spectrum_settles_steps(&sc, s.radius)
            {
                // Stopped by the rule, not by Lanczos finding an invariant subspace (a small
                // or very regular set, whose estimate is exact at fewer iterations).
                format!(
                    " (every step is cut to land on a snapshot, at most output.every = {} long, under {:.0}% of the stable step: {} Lanczos steps settle that, and ρ is within a few per cent of a full estimate's)",
                    sph_diffusion::plan::number(sc.every.min(sc.t_end)),
                    100.0 * sph_diffusion::plan::SPECTRUM_SETTLE_FRACTION,
                    s.evaluations
                )
            } else {
                String::new()
            };
            out!("             from {} rate evaluations{why}", s.evaluations);
            // The run's own warnings about a given step (it prints and keeps them too).
            for w in sph_diffusion::plan::given_step_warnings(&sc, dt_fe, iterations) {
                out!("warning      {w}");
            }
            if s.lambda_max > 1e-8 * s.radius {
                out!(
                    "warning      growing modes: largest eigenvalue {:+.3e}",
                    s.lambda_max
                );
            }
            let dt = plan.wanted;
            let steps = match sc.stepper {
                scene::Stepper::Rkl2 => {
                    // A given super-step is still cut to land on each snapshot.
                    let (tau, s) = (plan.step, plan.rkl2_stages());
                    let why = if sc.dt.is_some() {
                        "the super-step is time.dt".to_string()
                    } else {
                        let steps =
                            sph_diffusion::step::rkl2::default_super_steps(sc.field_dependent_k());
                        let reason = if sc.field_dependent_k() {
                            "K follows the field, so the stages must too (l1 within 5% of explicit RK2 on the dust front)"
                        } else {
                            "they damp what RKL2's stages leave of the stiff modes (l1 within 0.1% of explicit RK2 on the RKL2 fixtures, 1.5% on every fixture; a run many decay times long loses more, +18% on sine_2d to t = 0.03: set time.dt shorter there)"
                        };
                        let floor = if sc.t_end / steps < plan.stable {
                            format!(
                                "; t_end/{steps} is below the stable explicit step, so the super-step is that step, where 2 stages cost what an explicit RK2 step does: stepper = \"explicit\" is as fast"
                            )
                        } else {
                            String::new()
                        };
                        format!(
                            "default super-step min(max(t_end/{steps}, the stable explicit step), output.every): about {steps} super-steps, because {reason}{floor}; time.dt sets another"
                        )
                    };
                    format!(
                        "{} super-steps of τ = {tau:.4e} with {s} stages ({why})",
                        sph_diffusion::plan::steps_with_snapshots(sc.t_end, sc.every, plan.wanted)
                    )
                }
                _ => format!(
                    "{} steps of dt = {}{}",
                    sph_diffusion::plan::steps_with_snapshots(sc.t_end, sc.every, dt),
                    // Snapshots closer than the step cut every step to land on one: the
                    // step taken is their interval (four steps of 2.4e-3 read as 9.5e-3
                    // where the run took four of 2.5e-4 to t = 0.001).
                    match sc.every.min(sc.t_end) {
                        interval if interval < dt => format!(
                            "{interval:.4e} (the step {dt:.4e} cut to land on each snapshot)"
                        ),
                        _ => format!("{dt:.4e}"),
                    },
                    if sc.field_dependent_k() && sc.dt.is_none() {
                        " (at K(T⁰): the step follows K as it changes)"
                    } else {
                        ""
                    }
                ),
            };
            let integrator = match sc.stepper {
                scene::Stepper::Explicit(i) => format!(" (integrator {})", i.as_str()),
                _ => String::new(),
            };
            out!(
                "stepper      {} to t = {}: about {steps}, {} snapshots{integrator}",
                sc.stepper.as_str(),
                number(sc.t_end),
                count(est.snapshots)
            );
            if let scene::Stepper::Implicit { solver, theta } = sc.stepper {
                let automatic =
                    sph_diffusion::plan::automatic_solver(sc.operator, sc.dim, est.particles);
                // The stepper's own rule: a growing mode past θ dt λ₊ = ½ keeps LU at any size.
                let keeps_lu = automatic == sph_diffusion::step::implicit::Solver::Bicgstab
                    && !sph_diffusion::step::implicit::bicgstab_converges(
                        theta,
                        dt,
                        (s.lambda_max > 1e-10 * s.radius).then_some(s.lambda_max),
                    );
                let (chosen, why) = match (solver, planned_solver) {
                    (Some(v), _) => (v, "time.solver".to_string()),
                    (None, Some(v)) => (v, "automatic: a Cholesky factor would not fit".into()),
                    (None, None) if keeps_lu => (
                        sph_diffusion::step::implicit::Solver::Lu,
                        format!(
                            "automatic: θ dt λ₊ = {:.3e} ≥ ½, where BiCGStab diverges; LU's memory is more than the estimate above, which counts ILU(0)-BiCGStab",
                            theta * dt * s.lambda_max
                        ),
                    ),
                    (None, None) => (automatic, "automatic".into()),
                };
                out!(
                    "solver       {chosen} ({why}; preconditioner {}), dt = {:.3e} × the explicit limit",
                    chosen.preconditioner(),
                    dt / dt_fe
                );
            }
            for w in sph_diffusion::plan::step_warnings(&sc, dt) {
                out!("warning      {w}");
            }
            if let Some(e) = sph_diffusion::plan::step_refusal(&sc, dt) {
                refused = Some(sph_diffusion::Error::Scene(e));
            }
            Some(plan)
        }
        Err(e) => {
            // The run would refuse this scene with the same error: the report goes on (the
            // cache, memory and output lines still say something), and check exits 2.
            out!("spectrum     could not be estimated (the run refuses the scene)");
            refused = Some(e);
            None
        }
    };
    out!("{cache_line}");
    let limiter_bytes = if sc.monotone {
        // The stage length the limiter works with: the run's step's forward-Euler stage (1 if
        // no step is known).
        let dt = plan.map_or(1.0, |p| match sc.stepper {
            scene::Stepper::Explicit(i) => i.stage_length(p.step),
            _ => p.step,
        });
        let evaluations = match sc.stepper {
            scene::Stepper::Explicit(i) => i.evaluations(),
            _ => 1,
        };
        monotone_cost(&mut sys, &t, dt, evaluations)
    } else {
        out!("monotone     off: {} may leave its neighbourhood's range ([operator] monotone = true bounds it, two_first_derivatives with euler, rk2 or ssprk42)", sc.model.primary_name());
        0.0
    };
    let fields: Vec<&str> = sph_diffusion::plan::snapshot_field_names(&sc)
        .into_iter()
        .map(|(name, _)| name)
        .collect();
    out!(
        "output       {} every {} (fields {})",
        sc.output_dir,
        number(sc.every),
        fields.join(", ")
    );
    // What the stepping holds (the plan's and the bench's count) with the measured neighbours.
    let per_particle =
        sph_diffusion::plan::stepping_bytes_per_particle(sc.operator, p.neighbours.mean_count())
            + limiter_bytes
            + cache_bytes / n as f64;
    out!(
        "memory       stepping ≈ {} ({per_particle:.0} bytes per particle: particles, neighbour lists, work arrays, cache; the whole run's estimate is the first line); checked in {:.2} s",
        sph_diffusion::plan::bytes(per_particle * n as f64),
        start.elapsed().as_secs_f64()
    );
    if let Some(e) = refused {
        err!("error: {}", e.to_string().replace('\n', " "));
        return ExitCode::from(2);
    }
    ExitCode::SUCCESS
}

/// Enables the cache where the run would, and says so with what it saves: one cached rate
/// evaluation against one on the fly (medians of 5, this machine, the initial field) and the
/// build time. Returns the cache's bytes (0 when off) and the line to print.
fn cache_cost(
    sys: &mut sph_diffusion::step::Diffusion,
    t: &[f64],
    choice: &sph_diffusion::plan::CacheChoice,
) -> (f64, String) {
    let b = sph_diffusion::plan::bytes;
    if !choice.on {
        let line = if choice.can_serve {
            format!(
                "cache        off: {} (it would take {}; [operator] cache = \"on\" forces it)",
                choice.reason,
                b(choice.bytes)
            )
        } else {
            format!("cache        off: {}", choice.reason)
        };
        return (0.0, line);
    }
    let mut out = vec![0.0; t.len()];
    let mut median = |sys: &mut sph_diffusion::step::Diffusion| -> Option<f64> {
        let mut v = Vec::new();
        for _ in 0..5 {
            let start = Instant::now();
            sys.dtdt(t, &mut out).ok()?;
            v.push(start.elapsed().as_secs_f64());
        }
        v.sort_by(f64::total_cmp);
        Some(v[2])
    };
    let plain = median(sys);
    let start = Instant::now();
    let built = match sys.enable_cache(t) {
        Ok(bytes) => bytes,
        Err(e) => {
            return (
                0.0,
                format!("cache        on, but it could not be built: {e}"),
            )
        }
    };
    let build = start.elapsed().as_secs_f64();
    let cached = median(sys);
    let what = sys.cache().map(|c| c.describe()).unwrap_or_default();
    let line = match (plain, cached) {
        (Some(plain), Some(cached)) => format!(
            "cache        on ({}): {what}, {}, built in {:.2} s; a rate evaluation takes {} cached against {} on the fly ({:.2}× faster)",
            choice.reason,
            b(built as f64),
            build,
            seconds(cached),
            seconds(plain),
            plain / cached
        ),
        _ => format!("cache        on ({}): {what}, {}", choice.reason, b(built as f64)),
    };
    (built as f64, line)
}

/// Prints what the monotone option costs on this scene: a step's limited rate evaluations
/// against unlimited ones (`evaluations` per step; limited and unlimited alternated, medians
/// of 9, this machine, the initial field at the stable step), and returns the limiter's bytes
/// per particle (a pair flux per neighbour, two particle states).
fn monotone_cost(
    sys: &mut sph_diffusion::step::Diffusion,
    t: &[f64],
    dt: f64,
    evaluations: usize,
) -> f64 {
    // The plan's figure (`plan::estimate`), so the two lines agree.
    let bytes =
        8.0 * sys.neighbours.mean_count() + sph_diffusion::operator::LIMITER_BYTES_PER_PARTICLE;
    sys.monotone = true;
    let mut out = vec![0.0; t.len()];
    // Alternated, so a change of the machine's load moves both alike.
    let mut times = [Vec::new(), Vec::new()];
    let mut measure = || -> Option<(f64, f64)> {
        for _ in 0..9 {
            for (limited, v) in times.iter_mut().enumerate() {
                let start = Instant::now();
                if limited == 1 {
                    sys.dtdt_stage(t, dt, &mut out).ok()?;
                } else {
                    sys.dtdt(t, &mut out).ok()?;
                }
                v.push(start.elapsed().as_secs_f64());
            }
        }
        let median = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2] * evaluations as f64
        };
        let [plain, limited] = &mut times;
        Some((median(plain), median(limited)))
    };
    match measure() {
        Some((plain, limited)) => out!(
            "monotone     on: 2FD pair fluxes{} limited (Zalesak FCT, up to {} passes) so no particle's {} leaves its neighbourhood's range; {}; a step's {evaluations} limited rate evaluation{} take {:.2} ms against {:.2} ms unlimited ({:.2}×) on the initial field, where fewer pairs flow than in a running field (the ring: 3.5–4.5× a step over the cache), {bytes:.0} more bytes per particle",
            if sys.artificial.is_some() {
                " and artificial conductivity's"
            } else {
                ""
            },
            sys.limiter_passes,
            sys.model.primary_name(),
            if sys.checkerboard_damping > 0.0 {
                format!("pairs of opposite grid-scale extrema (2FD's checkerboard) damped at checkerboard_damping = {:?}", sys.checkerboard_damping)
            } else {
                "no damping of grid-scale extrema (checkerboard_damping = 0: 2FD's checkerboard mode stays)".to_string()
            },
            if evaluations == 1 { "" } else { "s" },
            1e3 * limited,
            1e3 * plain,
            limited / plain
        ),
        _ => out!("monotone     on (its cost could not be measured on the initial field)"),
    }
    bytes
}

/// A short time in ms, or µs below 0.1 ms (where two decimals of ms read 0.00).
fn seconds(s: f64) -> String {
    if s < 1e-4 {
        format!("{:.1} µs", 1e6 * s)
    } else {
        format!("{:.2} ms", 1e3 * s)
    }
}
