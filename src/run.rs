//! Runs a scene: particles → density → conductivity → stepper → snapshots and summary.
//! Nothing here prints; progress goes to a callback and the CLI decides how to show it.

use crate::conductivity::{Conductivity, NonlinearK};
use crate::error::{Error, Result};
use crate::output::pvd::Collection;
use crate::output::vtk::{write_vtu, Compression, Field, FieldData};
use crate::scene::{ConductivitySpec, Scene, Stepper};
use crate::setup::{prepare, Prepared};
use crate::step::explicit::{self, Integrator};
use crate::step::timestep::{estimate, paper_coefficient, Spectrum};
use crate::step::{check_finite, rkl2, ConductivitySource, Diffusion};
use serde::Serialize;
use std::path::{Path as FsPath, PathBuf};
use std::time::Instant;

/// Lanczos iterations for the spectral radius (each one rate evaluation).
pub const SPECTRUM_ITERATIONS: usize = 40;
/// Steps between re-estimates of the spectrum when K depends on T.
pub const RESTIMATE_EVERY: usize = 20;

/// What the run reports as it goes.
#[derive(Clone, Debug)]
pub struct Progress {
    /// Simulated time.
    pub time: f64,
    /// End time.
    pub t_end: f64,
    /// Steps (super-steps for RKL2).
    pub steps: usize,
    /// Last step.
    pub dt: f64,
    /// Wall time so far.
    pub wall: f64,
    /// Smallest T now (after this step).
    pub field_min: f64,
    /// Largest T now.
    pub field_max: f64,
}

/// How to run.
pub struct RunOptions<'a> {
    /// Output directory (created).
    pub out_dir: PathBuf,
    /// Stop after this many steps (an error, so the run is not mistaken for complete).
    pub max_steps: Option<usize>,
    /// Stop after this many wall seconds.
    pub max_wall: Option<f64>,
    /// Called after every step.
    pub progress: &'a mut dyn FnMut(&Progress),
    /// Warnings for the user (an explicit dt above the stable limit, box adjusted, …).
    pub warn: &'a mut dyn FnMut(&str),
    /// Continue from the checkpoint in `out_dir` instead of starting at t = 0.
    pub resume: bool,
    /// Memory the run may use, bytes (None: MemAvailable); a scene estimated above it is
    /// refused before anything is allocated ([`crate::plan::admit`]).
    pub memory_limit: Option<f64>,
}

/// The `summary.json` contract (issue 4). Non-finite numbers are written as null.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Bumped when a field changes meaning.
    pub schema_version: u32,
    /// Scene name.
    pub name: String,
    /// Problem preset.
    pub problem: String,
    /// Dimension.
    pub dim: usize,
    /// Particle count.
    pub n_particles: usize,
    /// Mean neighbours, self excluded.
    pub neighbours_mean: f64,
    /// Operator.
    pub operator: String,
    /// Kernel.
    pub kernel: String,
    /// h_fact.
    pub hfact: f64,
    /// Path (fast | reference).
    pub path: String,
    /// Stepper.
    pub stepper: String,
    /// Steps taken (super-steps for RKL2).
    pub steps: usize,
    /// Rate evaluations, the spectrum estimates included.
    pub rate_evaluations: usize,
    /// Smallest step, not counting steps shortened to hit an output time.
    pub dt_min: Option<f64>,
    /// Largest step, likewise.
    pub dt_max: Option<f64>,
    /// Time reached.
    pub t_end: f64,
    /// Wall-clock seconds of the whole run.
    pub wall_seconds: f64,
    /// Σ m c_v T at the start.
    pub energy_initial: Option<f64>,
    /// Σ m c_v T at the end.
    pub energy_final: Option<f64>,
    /// (final − initial) / Σ m c_v |T₀|.
    pub energy_rel_drift: Option<f64>,
    /// Smallest value of T over all particles and steps.
    pub field_min: Option<f64>,
    /// Largest value of T over all particles and steps.
    pub field_max: Option<f64>,
    /// Σ V|e| / Σ V at t_end, e = T − T_ref.
    pub l1: Option<f64>,
    /// (Σ V e² / Σ V)^½.
    pub l2: Option<f64>,
    /// max |e|.
    pub linf: Option<f64>,
    /// Ring: Σ_{r ∉ (0.5, 0.7)} V (T − 10).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub e_leak: Option<f64>,
    /// Ring: Σ_{r ∉ (0.5, 0.7)} V |T − 10| (undershoots no longer cancel leaked heat).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub e_leak_abs: Option<f64>,
    /// Loops: κ_∥ / κ_⊥,eff.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kappa_ratio: Option<f64>,
    /// Spectral radius estimate of dT/dt = A T at the start.
    pub spectral_radius: Option<f64>,
    /// Largest eigenvalue estimate (> 0: growing modes).
    pub lambda_max: Option<f64>,
    /// The stable explicit step 2/ρ(A) (forward Euler and RK2).
    pub dt_stable: Option<f64>,
    /// The paper's C h²/κ_max for comparison (SPEC §5).
    pub dt_paper: Option<f64>,
    /// RKL2 stages per super-step (last one).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rkl2_stages: Option<usize>,
    /// Implicit: the linear solver used.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub solver: Option<String>,
    /// Implicit: Krylov and Picard iterations, summed over steps.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub linear_iterations: Option<usize>,
    /// Implicit, direct solvers: entries of the factor (the fill-in).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub factor_nnz: Option<usize>,
    /// Monotone runs: the mean fraction of pair fluxes (with a non-zero flux) that the
    /// limiter reduced, over every limited rate evaluation; null when the option is off.
    pub limited_fraction: Option<f64>,
    /// Mean wall seconds inside one step (the stepper alone: no setup, snapshots or
    /// checkpoints), over the steps this process took.
    pub seconds_per_step: Option<f64>,
    /// Peak resident memory of the process (VmHWM, Linux), bytes: what `check`'s memory
    /// estimate is measured against.
    pub peak_memory_bytes: Option<f64>,
    /// Snapshots written.
    pub snapshots: usize,
    /// Warnings raised.
    pub warnings: Vec<String>,
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// The particles of a scene: its lattice, or its particle file (with the file's T column,
/// if any, as the field `T0`).
pub fn particles(scene: &Scene) -> Result<Prepared> {
    let Some(file) = &scene.particle_file else {
        return prepare(&scene.lattice, scene.kernel, scene.hfact, scene.path);
    };
    let spec = &scene.lattice;
    let domain = crate::particles::PeriodicBox::new(scene.dim, spec.lo, spec.hi);
    let mut set =
        crate::particles::ParticleSet::from_positions(domain, &file.positions, file.mass.clone());
    if let Some(t) = &file.temperature {
        set.set_field("T0", t.clone());
    }
    let volume_per_particle = domain.volume() / set.len() as f64;
    let info = crate::particles::LatticeInfo {
        spacing: volume_per_particle.powf(1.0 / scene.dim as f64),
        periods: [0; 3],
        domain,
        box_adjusted: false,
        volume_per_particle,
    };
    crate::setup::prepare_set(set, info, scene.kernel, scene.hfact, scene.path)
}

/// Setup failures that come from the scene's numbers (the support against the box, a
/// particle left without neighbours, h that does not converge) are bad input at the key that
/// sets them; anything else stays as it is.
pub fn setup_error(scene: &Scene, e: Error) -> Error {
    match e {
        Error::BoxTooNarrow { .. }
        | Error::SupportExceedsBox { .. }
        | Error::IsolatedParticle { .. }
        | Error::DensityNotConverged { .. } => {
            Error::Scene(scene.error("kernel", "hfact", e.to_string()))
        }
        Error::Particles(m) if m.contains("cannot be allocated") => {
            Error::Scene(scene.error("particles", "n", m))
        }
        e => e,
    }
}

/// T at t = 0 on the prepared particles.
pub fn initial_field(scene: &Scene, p: &Prepared) -> Vec<f64> {
    if let Some(t0) = p.set.field("T0") {
        return t0.to_vec();
    }
    let rho_cv = scene.rho0 * scene.c_v;
    (0..p.set.len())
        .map(|a| {
            scene.problem.initial(
                p.set.position(a),
                &p.set.domain,
                &scene.conductivity,
                rho_cv,
            )
        })
        .collect()
}

/// Builds the conductivity of a scene on its particles.
pub fn conductivity(scene: &Scene, p: &Prepared) -> Result<ConductivitySource> {
    let set = &p.set;
    let n = set.len();
    let dim = scene.dim;
    Ok(match scene.conductivity {
        ConductivitySpec::PorousMedium { eta } => {
            ConductivitySource::Nonlinear(NonlinearK::PorousMedium { eta })
        }
        ConductivitySpec::Azimuthal {
            kappa_parallel,
            kappa_perp,
        } => ConductivitySource::Fixed(Conductivity::azimuthal(
            set,
            kappa_parallel,
            kappa_perp,
            [0.0, 0.0],
        )?),
        ConductivitySpec::Isotropic(k) => {
            ConductivitySource::Fixed(Conductivity::isotropic(n, dim, k)?)
        }
        ConductivitySpec::Expression(ref e) => {
            ConductivitySource::Fixed(Conductivity::isotropic_field(
                (0..n).map(|a| e.eval(set.position(a), 0.0)).collect(),
                dim,
                scene.mean,
            )?)
        }
        ConductivitySpec::TensorExpression(ref m) => {
            let tensors = (0..n)
                .map(|a| {
                    let x = set.position(a);
                    let rows: Vec<Vec<f64>> = m
                        .iter()
                        .map(|row| row.iter().map(|e| e.eval(x, 0.0)).collect())
                        .collect();
                    crate::conductivity::validated(
                        &rows,
                        dim,
                        &format!("K at particle {a} (position {:?})", &x[..dim]),
                    )
                })
                .collect::<Result<Vec<_>>>()?;
            ConductivitySource::Fixed(Conductivity::tensor_field(tensors)?)
        }
        ref spec => {
            let t = spec.tensor(dim);
            let iso = t[3] == 0.0 && t[4] == 0.0 && t[5] == 0.0 && (0..dim).all(|i| t[i] == t[0]);
            if iso {
                ConductivitySource::Fixed(Conductivity::isotropic(n, dim, t[0])?)
            } else {
                ConductivitySource::Fixed(Conductivity::constant_tensor(n, t)?)
            }
        }
    })
}

/// Error norms of `t` against the scene's reference at `time`.
pub fn errors(
    scene: &Scene,
    set: &crate::particles::ParticleSet,
    t: &[f64],
    time: f64,
) -> Option<(f64, f64, f64)> {
    let rho_cv = scene.rho0 * scene.c_v;
    let (mut s1, mut s2, mut vol, mut linf) = (0.0, 0.0, 0.0, 0.0f64);
    for a in 0..set.len() {
        let x = set.position(a);
        let r = scene
            .problem
            .error_reference(x, time, &set.domain, &scene.conductivity, rho_cv)?;
        let e = t[a] - r;
        let v = set.volume(a);
        s1 += v * e.abs();
        s2 += v * e * e;
        vol += v;
        linf = linf.max(e.abs());
    }
    Some((s1 / vol, (s2 / vol).sqrt(), linf))
}

/// The output paths of snapshot `index`.
pub fn snapshot_name(scene: &Scene, index: usize) -> String {
    format!("{}_{index:05}.vtu", scene.name)
}

struct Writer<'a> {
    scene: &'a Scene,
    dir: &'a FsPath,
    pvd: Collection,
    count: usize,
}

impl Writer<'_> {
    fn write(&mut self, p: &Prepared, sys: &Diffusion, t: &[f64], time: f64) -> Result<()> {
        let set = &p.set;
        let n = set.len();
        let points: Vec<[f64; 3]> = (0..n).map(|a| set.position(a)).collect();
        let mut fields = vec![
            Field {
                name: "T".into(),
                data: FieldData::Scalar(t.to_vec()),
            },
            Field {
                name: "rho".into(),
                data: FieldData::Scalar(set.rho.clone()),
            },
            Field {
                name: "h".into(),
                data: FieldData::Scalar(set.h.clone()),
            },
            Field {
                name: "m".into(),
                data: FieldData::Scalar(set.mass.clone()),
            },
            Field {
                name: "omega".into(),
                data: FieldData::Scalar(set.omega.clone()),
            },
            Field {
                name: "id".into(),
                data: FieldData::Scalar(set.id.iter().map(|&i| i as f64).collect()),
            },
        ];
        let rho_cv = self.scene.rho0 * self.scene.c_v;
        let exact: Option<Vec<f64>> = (0..n)
            .map(|a| {
                self.scene.problem.exact(
                    set.position(a),
                    time,
                    &set.domain,
                    &self.scene.conductivity,
                    rho_cv,
                )
            })
            .collect();
        if let Some(ex) = exact {
            let err = t.iter().zip(&ex).map(|(a, b)| a - b).collect();
            fields.push(Field {
                name: "T_exact".into(),
                data: FieldData::Scalar(ex),
            });
            fields.push(Field {
                name: "error".into(),
                data: FieldData::Scalar(err),
            });
        }
        if sys.rates.du_dt.len() == n {
            fields.push(Field {
                name: "du_dt".into(),
                data: FieldData::Scalar(sys.rates.du_dt.clone()),
            });
        }
        if sys.rates.gradient.len() == n {
            fields.push(Field {
                name: "grad_T".into(),
                data: FieldData::Vector(sys.rates.gradient.clone()),
            });
        }
        if let Ok(k) = sys.conductivity_at(t) {
            let full = k
                .tensor
                .iter()
                .map(|s| [s[0], s[3], s[4], s[3], s[1], s[5], s[4], s[5], s[2]])
                .collect();
            fields.push(Field {
                name: "K".into(),
                data: FieldData::Tensor(full),
            });
        }
        let name = snapshot_name(self.scene, self.count);
        let compression = if self.scene.compress {
            Compression::Zlib
        } else {
            Compression::None
        };
        write_vtu(&self.dir.join(&name), &points, &fields, compression)
            .map_err(|e| Error::Io(format!("writing {}: {e}", self.dir.join(&name).display())))?;
        self.pvd.push(time, name);
        let pvd_path = self.dir.join(format!("{}.pvd", self.scene.name));
        self.pvd
            .write(&pvd_path)
            .map_err(|e| Error::Io(format!("writing {}: {e}", pvd_path.display())))?;
        self.count += 1;
        Ok(())
    }
}

/// Runs `scene` to its end time and returns the summary (also written as `summary.json`).
pub fn run(scene: &Scene, opts: &mut RunOptions) -> Result<Summary> {
    run_with_field(scene, opts).map(|(s, _, _)| s)
}

/// Runs `scene` into a fresh scratch directory (the system's temporary directory, named by
/// `tag` and the process id; removed afterwards, whatever happened), with warnings told to
/// `warn` and no progress: for callers that want the numbers, not the files (the
/// verification suite, the tests).
pub fn run_in_scratch(
    scene: &Scene,
    tag: &str,
    warn: &mut dyn FnMut(&str),
) -> Result<(Summary, Prepared, Vec<f64>)> {
    run_in_scratch_watched(scene, tag, warn, &mut |_| {})
}

/// As [`run_in_scratch`], also calling `progress` after every step.
pub fn run_in_scratch_watched(
    scene: &Scene,
    tag: &str,
    warn: &mut dyn FnMut(&str),
    progress: &mut dyn FnMut(&Progress),
) -> Result<(Summary, Prepared, Vec<f64>)> {
    let dir = std::env::temp_dir().join(format!("sphdiff_{tag}_{}", std::process::id()));
    let mut opts = RunOptions {
        out_dir: dir.clone(),
        max_steps: None,
        max_wall: None,
        progress,
        warn,
        resume: false,
        memory_limit: None,
    };
    let result = run_with_field(scene, &mut opts);
    let _ = std::fs::remove_dir_all(&dir);
    result
}

/// As [`run`], also returning the particles and the final field.
pub fn run_with_field(
    scene: &Scene,
    opts: &mut RunOptions,
) -> Result<(Summary, Prepared, Vec<f64>)> {
    let start = Instant::now();
    let mut warnings = Vec::new();
    let mut warn = |w: String, opts: &mut RunOptions| {
        (opts.warn)(&w);
        warnings.push(w);
    };
    // Refused scenes allocate nothing and write nothing (not even the output directory).
    let admission = crate::plan::admit(scene, &opts.out_dir, opts.memory_limit)?;
    for w in admission.warnings {
        warn(w, opts);
    }
    let p = particles(scene).map_err(|e| setup_error(scene, e))?;
    std::fs::create_dir_all(&opts.out_dir)
        .map_err(|e| Error::Io(format!("cannot create {}: {e}", opts.out_dir.display())))?;
    if p.lattice.box_adjusted {
        warn(
            format!(
                "box adjusted to whole lattice periods: lengths {:?}",
                &p.set.domain.len[..scene.dim]
            ),
            opts,
        );
    }
    let source = conductivity(scene, &p)?;
    let set = &p.set;
    let n = set.len();
    let mut t = initial_field(scene, &p);
    check_finite(&t, 0.0, set, "initial T")?;
    let mut sys = Diffusion::new(
        scene.operator,
        scene.path,
        set,
        &p.neighbours,
        scene.kernel,
        source,
        scene.c_v,
        scene.artificial,
    );
    sys.monotone = scene.monotone;
    sys.limiter_passes = scene.limiter_passes;
    let fingerprint = crate::checkpoint::fingerprint(scene);
    let state_path = opts.out_dir.join(format!("{}.checkpoint", scene.name));
    let resumed = if opts.resume {
        let cp = crate::checkpoint::Checkpoint::read(&state_path)?;
        if cp.fingerprint != fingerprint || cp.field.len() != n {
            return Err(Error::Invalid(format!(
                "the checkpoint {} was written by a different scene (or particle set); resume with the scene that wrote it",
                state_path.display()
            )));
        }
        t.copy_from_slice(&cp.field);
        Some(cp)
    } else {
        None
    };
    let energy_initial = sys.energy(&t);
    let energy_abs: f64 = set
        .mass
        .iter()
        .zip(&t)
        .map(|(m, x)| m * scene.c_v * x.abs())
        .sum();
    let (energy_initial, energy_abs) = match &resumed {
        Some(cp) => (cp.energy_initial, cp.energy_abs),
        None => (energy_initial, energy_abs),
    };
    let (mut field_min, mut field_max) = match &resumed {
        Some(cp) => (cp.field_min, cp.field_max),
        None => minmax(&t),
    };

    let (mut spectrum, first_spectrum) = match &resumed {
        // The saved estimate, so the resumed run takes exactly the uninterrupted run's steps.
        Some(cp) => {
            sys.evaluations = cp.evaluations as usize;
            sys.limiter = cp.limiter;
            (cp.spectrum, cp.first_spectrum)
        }
        None => {
            let s = estimate(&mut sys, &t, SPECTRUM_ITERATIONS)?;
            (s, s)
        }
    };
    if resumed.is_none() && spectrum.radius > 0.0 {
        let dt = crate::plan::wanted_step(scene, scene.safety * 2.0 / spectrum.radius, scene.every);
        for w in crate::plan::step_warnings(scene, dt) {
            warn(w, opts);
        }
    }
    if resumed.is_none() && spectrum.lambda_max > 1e-8 * spectrum.radius {
        warn(format!(
            "{} has growing modes on these particles: largest eigenvalue {:+.3e} (e-folding time {:.3e}) against a decay rate scale {:.3e}",
            scene.operator, spectrum.lambda_max, 1.0 / spectrum.lambda_max, spectrum.radius
        ), opts);
    }
    let dt_paper = paper_dt(scene, &p, &sys, &t);
    let out_dir = opts.out_dir.clone();
    let mut writer = Writer {
        scene,
        dir: &out_dir,
        pvd: Collection::new(),
        count: 0,
    };
    let mut time = 0.0;
    let mut steps = 0usize;
    let (mut dt_min, mut dt_max) = (f64::INFINITY, 0.0f64);
    let mut next_output = scene.every.min(scene.t_end);
    let pvd_path = out_dir.join(format!("{}.pvd", scene.name));
    let mut linear_iterations = resumed
        .as_ref()
        .map_or(0, |cp| cp.linear_iterations as usize);
    match &resumed {
        Some(cp) => {
            time = cp.time;
            steps = cp.steps as usize;
            (dt_min, dt_max) = (cp.dt_min, cp.dt_max);
            next_output = cp.next_output;
            writer.count = cp.snapshots as usize;
            // Snapshots the interrupted run wrote after its last checkpoint are dropped.
            writer.pvd = Collection::read(&pvd_path)
                .map_err(|e| Error::Io(format!("cannot read {}: {e}", pvd_path.display())))?;
            writer.pvd.truncate_after(time);
        }
        None => {
            sys.dtdt(&t, &mut vec![0.0; n])?; // fills du/dt and G for the first snapshot
            writer.write(&p, &sys, &t, 0.0)?;
        }
    }
    let checkpoint = |time: f64,
                      steps: usize,
                      count: usize,
                      (evaluations, limiter): (usize, crate::operator::LimiterCount),
                      linear: usize,
                      next_output: f64,
                      dt: (f64, f64),
                      field: (f64, f64),
                      spectrum: &Spectrum,
                      t: &[f64]| {
        crate::checkpoint::Checkpoint {
            fingerprint,
            time,
            steps: steps as u64,
            snapshots: count as u64,
            evaluations: evaluations as u64,
            linear_iterations: linear as u64,
            limiter,
            next_output,
            dt_min: dt.0,
            dt_max: dt.1,
            field_min: field.0,
            field_max: field.1,
            energy_initial,
            energy_abs,
            spectrum: *spectrum,
            first_spectrum,
            field: t.to_vec(),
        }
        .write(&state_path)
    };
    if resumed.is_none() {
        checkpoint(
            time,
            steps,
            writer.count,
            (sys.evaluations, sys.limiter),
            linear_iterations,
            next_output,
            (dt_min, dt_max),
            (field_min, field_max),
            &spectrum,
            &t,
        )?;
    }
    let mut ws = explicit::Workspace::new(n);
    let mut ws_rkl = rkl2::Workspace::new(n);
    let mut stages = None;
    let mut prev_variance = variance(set, &t);
    let mut singular_warned = false;
    let mut ws_dtdt = vec![0.0; n];
    let mut implicit = match scene.stepper {
        Stepper::Implicit { theta, solver } => {
            let options = crate::step::implicit::ImplicitOptions {
                theta,
                solver,
                ..Default::default()
            };
            Some(crate::step::implicit::Implicit::new(
                &mut sys,
                &t,
                scene.dt.expect("validated"),
                options,
            )?)
        }
        _ => None,
    };
    let mut growth_reported = false;
    // Time inside the steps of this process (a resumed run reports its own part).
    let mut stepping_seconds = 0.0;
    let steps_before = steps;
    let nonlinear = matches!(sys.conductivity, ConductivitySource::Nonlinear(_));
    let dt_fe = |s: &Spectrum| {
        if s.radius > 0.0 {
            2.0 / s.radius
        } else {
            f64::INFINITY
        }
    };
    if let (Some(dt), Stepper::Explicit(_)) = (scene.dt, scene.stepper) {
        if dt > dt_fe(&spectrum) {
            warn(
                format!(
                    "dt = {dt:e} is above the stable explicit step {:.3e}: expect growth",
                    dt_fe(&spectrum)
                ),
                opts,
            );
        }
    }
    while time < scene.t_end * (1.0 - 1e-14) {
        if nonlinear && steps > 0 && steps % RESTIMATE_EVERY == 0 {
            spectrum = estimate(&mut sys, &t, SPECTRUM_ITERATIONS)?;
        }
        let stable = scene.safety * dt_fe(&spectrum);
        let wanted = crate::plan::wanted_step(scene, stable, next_output - time);
        let dt = wanted.min(next_output - time);
        let clamped = dt < wanted;
        let step_start = Instant::now();
        match scene.stepper {
            Stepper::Explicit(integ) => explicit::step(&mut sys, integ, &mut t, dt, &mut ws)?,
            Stepper::Rkl2 => {
                let s = rkl2::stages_for(dt, stable);
                stages = Some(s);
                rkl2::super_step(&mut sys, &mut t, dt, s, &mut ws_rkl)?;
            }
            Stepper::Implicit { .. } => {
                let imp = implicit.as_mut().expect("built before the loop");
                imp.set_dt(dt)?;
                let report = imp.step(&mut t)?;
                linear_iterations += report.iterations + report.picard_iterations;
                if report.near_singular && !singular_warned {
                    warn(format!(
                        "θ dt = {:.3e} is within 10% of 1/λ₊ = {:.3e}: backward Euler is near singular for this operator's growing mode",
                        imp_theta(scene) * dt,
                        1.0 / imp.lambda_plus().unwrap_or(f64::NAN)
                    ), opts);
                    singular_warned = true;
                }
                // The rates written with the next snapshot must be those of the new field.
                if time + dt >= next_output * (1.0 - 1e-14) {
                    sys.dtdt(&t, &mut ws_dtdt)?;
                }
            }
        }
        stepping_seconds += step_start.elapsed().as_secs_f64();
        time = if clamped { next_output } else { time + dt };
        steps += 1;
        if !clamped {
            dt_min = dt_min.min(dt);
            dt_max = dt_max.max(dt);
        }
        check_finite(&t, time, set, "T")?;
        // A diffusion operator never increases Σ m (T − mean)²; if it does, a growing mode is
        // at work: say so once, with the measured growth rate.
        let now = variance(set, &t);
        if !growth_reported && now > prev_variance * (1.0 + 1e-10) && prev_variance > 0.0 {
            let rate = (now / prev_variance).ln() / (2.0 * dt);
            // An explicit step above its stable limit grows every operator's top mode: say
            // which of the two is unstable.
            let cause = if matches!(scene.stepper, Stepper::Explicit(_)) && dt > dt_fe(&spectrum) {
                format!(
                    "the explicit step dt = {dt:.3e} is above its stable limit {:.3e}",
                    dt_fe(&spectrum)
                )
            } else {
                format!("{} is not stable here", scene.operator)
            };
            warn(format!(
                "the field's variance grew by a factor {:.6} in one step at t = {time:.4e}: a growing mode with rate ≈ {rate:.3e} is active ({cause})",
                now / prev_variance
            ), opts);
            growth_reported = true;
        }
        prev_variance = now;
        let (lo, hi) = minmax(&t);
        field_min = field_min.min(lo);
        field_max = field_max.max(hi);
        (opts.progress)(&Progress {
            time,
            t_end: scene.t_end,
            steps,
            dt,
            wall: start.elapsed().as_secs_f64(),
            field_min: lo,
            field_max: hi,
        });
        if time >= next_output * (1.0 - 1e-14) {
            writer.write(&p, &sys, &t, time)?;
            next_output = (next_output + scene.every).min(scene.t_end);
            checkpoint(
                time,
                steps,
                writer.count,
                (sys.evaluations, sys.limiter),
                linear_iterations,
                next_output,
                (dt_min, dt_max),
                (field_min, field_max),
                &spectrum,
                &t,
            )?;
        }
        if let Some(max) = opts.max_steps {
            if steps >= max && time < scene.t_end * (1.0 - 1e-14) {
                return Err(Error::Invalid(format!(
                    "stopped after --max-steps {max} at t = {time:e} of {}",
                    scene.t_end
                )));
            }
        }
        if let Some(max) = opts.max_wall {
            if start.elapsed().as_secs_f64() > max {
                return Err(Error::Invalid(format!(
                    "stopped after --max-wall {max} s at t = {time:e} of {}",
                    scene.t_end
                )));
            }
        }
    }
    let energy_final = sys.energy(&t);
    let errs = errors(scene, set, &t, time);
    let leak = matches!(scene.problem, crate::scene::Problem::Ring)
        .then(|| crate::problem::ring::leak(set, &t));
    let summary = Summary {
        schema_version: 1,
        name: scene.name.clone(),
        problem: scene.problem.name().into(),
        dim: scene.dim,
        n_particles: n,
        neighbours_mean: p.neighbours.mean_count(),
        operator: scene.operator.to_string(),
        kernel: scene.kernel.to_string(),
        hfact: scene.hfact,
        path: scene.path.as_str().into(),
        stepper: match scene.stepper {
            Stepper::Explicit(Integrator::Euler) => "explicit(euler)".to_string(),
            Stepper::Explicit(Integrator::Rk2) => "explicit(rk2)".to_string(),
            s => s.as_str().to_string(),
        },
        steps,
        rate_evaluations: sys.evaluations,
        dt_min: finite(dt_min),
        dt_max: finite(dt_max).filter(|&d| d > 0.0),
        t_end: time,
        wall_seconds: start.elapsed().as_secs_f64(),
        energy_initial: finite(energy_initial),
        energy_final: finite(energy_final),
        energy_rel_drift: finite((energy_final - energy_initial) / energy_abs),
        field_min: finite(field_min),
        field_max: finite(field_max),
        l1: errs.and_then(|e| finite(e.0)),
        l2: errs.and_then(|e| finite(e.1)),
        linf: errs.and_then(|e| finite(e.2)),
        e_leak: leak.map(|l| l.0).and_then(finite),
        e_leak_abs: leak.map(|l| l.1).and_then(finite),
        kappa_ratio: loops_ratio(scene, set, &t, time).and_then(finite),
        spectral_radius: finite(first_spectrum.radius),
        lambda_max: finite(first_spectrum.lambda_max),
        dt_stable: finite(dt_fe(&first_spectrum)),
        dt_paper: dt_paper.and_then(finite),
        rkl2_stages: stages,
        solver: implicit.as_ref().map(|i| i.solver().as_str().to_string()),
        linear_iterations: implicit.as_ref().map(|_| linear_iterations),
        factor_nnz: implicit.as_ref().and_then(|i| i.factor_nnz()),
        limited_fraction: scene.monotone.then(|| sys.limiter.fraction()),
        seconds_per_step: finite(stepping_seconds / (steps - steps_before).max(1) as f64),
        peak_memory_bytes: crate::bench::peak_rss(),
        snapshots: writer.count,
        warnings,
    };
    let json = serde_json::to_string_pretty(&summary).expect("summary serialises");
    crate::output::write_atomically(&opts.out_dir.join("summary.json"), |w| {
        w.write_all(json.as_bytes())
    })
    .map_err(|e| Error::Io(format!("writing summary.json: {e}")))?;
    drop(sys);
    Ok((summary, p, t))
}

/// Σ m (T − T̄)² with T̄ the mass-weighted mean.
fn variance(set: &crate::particles::ParticleSet, t: &[f64]) -> f64 {
    let m: f64 = set.mass.iter().sum();
    let mean = set.mass.iter().zip(t).map(|(m, x)| m * x).sum::<f64>() / m;
    set.mass
        .iter()
        .zip(t)
        .map(|(m, x)| m * (x - mean) * (x - mean))
        .sum()
}

fn imp_theta(scene: &Scene) -> f64 {
    match scene.stepper {
        Stepper::Implicit { theta, .. } => theta,
        _ => 1.0,
    }
}

fn minmax(t: &[f64]) -> (f64, f64) {
    t.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
            (lo.min(x), hi.max(x))
        })
}

/// The paper's explicit step C h²/κ_max with κ_max the largest eigenvalue of K/(ρ c_v).
fn paper_dt(scene: &Scene, p: &Prepared, sys: &Diffusion, t: &[f64]) -> Option<f64> {
    let k = sys.conductivity_at(t).ok()?;
    let set = &p.set;
    let mut worst = f64::INFINITY;
    for a in 0..set.len() {
        let kmax = crate::conductivity::eigenvalues(&k.tensor[a])[2] / (set.rho[a] * scene.c_v);
        if kmax > 0.0 {
            worst = worst.min(set.h[a] * set.h[a] / kmax);
        }
    }
    Some(paper_coefficient(scene.operator, scene.dim) * worst)
}

fn loops_ratio(
    scene: &Scene,
    set: &crate::particles::ParticleSet,
    t: &[f64],
    time: f64,
) -> Option<f64> {
    let (r0, sigma) = match scene.problem {
        crate::scene::Problem::Loops { r0, sigma } => (r0, sigma),
        _ => return None,
    };
    let kappa_par = match scene.conductivity {
        ConductivitySpec::Azimuthal { kappa_parallel, .. } => kappa_parallel,
        _ => return None,
    };
    let r: Vec<f64> = (0..set.len())
        .map(|a| (set.pos[0][a].powi(2) + set.pos[1][a].powi(2)).sqrt())
        .collect();
    let v: Vec<f64> = (0..set.len()).map(|a| set.volume(a)).collect();
    let t0: Vec<f64> = (0..set.len())
        .map(|a| crate::problem::loops::initial(set.position(a), r0, sigma))
        .collect();
    let s2 = crate::problem::loops::second_moment(&r, &v, t, r0);
    let s2_0 = crate::problem::loops::second_moment(&r, &v, &t0, r0);
    let k_eff = crate::problem::loops::kappa_perp_eff(s2, s2_0, time);
    Some(crate::problem::loops::kappa_ratio(kappa_par, k_eff))
}
