//! What a scene will cost, from counts alone, before anything is allocated or written: the
//! particle count (from the lattice size), the expected neighbour number (from h_fact), the
//! memory of the run and the bytes of its output. [`admit`] refuses a scene that cannot fit
//! or cannot work as bad input naming the key that sets the size; `check` prints the same
//! estimate without allocating it.
//!
//! The memory model is counted from the data structures and calibrated against measured peak
//! resident memory (`tests/plan.rs` holds it within 1.5× on the fixtures): a process base,
//! per particle the state, the neighbour list (one, moved from the density solve to the run) and the
//! snapshot being written (a compressed one holds each f64 field as values, bytes and base64
//! text), plus the
//! limiter's pair fluxes and, for the implicit stepper, the assembled matrices and the factor
//! (its fill from a power law fitted to the measured fill of `examples/implicit_speed`).

mod cache;
mod fit;
mod implicit;
mod matrix;
mod step;

pub use cache::{cache_choice, CacheChoice, CACHE_BUDGET, CACHE_PART};
pub use implicit::automatic_solver;
pub use matrix::admit_matrix;
pub use step::*;

use crate::operator::OperatorName;
use crate::particles::Lattice;
use crate::scene::{Scene, SceneError, Stepper};
use crate::step::implicit::Solver;
use std::path::{Path, PathBuf};

/// Snapshots beyond which a scene is warned about.
pub const MANY_SNAPSHOTS: f64 = 1e4;
/// Steps beyond which `check` and `run` warn (a typo in t_end, dt or every).
pub const MANY_STEPS: f64 = 1e6;

/// Resident memory of the process before any particle: binary, allocator, thread pool.
const BASE_BYTES: f64 = 8.5e6;
/// The density solve's per-particle iterates beyond the stepping's arrays (h, ρ, Ω and the
/// bracket of each particle's h iteration, and the allocator's slack on the candidate lists):
/// calibrated with the measured peaks of `tests/plan.rs`, where the total per particle was
/// 300 + 8ν B for every operator before the stepping's part was counted separately (it is
/// 212 + 4ν for 2FD; Brookshaw, ER and direct hold no G and Q, so their total is now 40 B
/// lower, and the fixtures' estimate/measured stays 0.87–1.28).
const DENSITY_SOLVE_BYTES: f64 = 88.0;

/// The estimate of one scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Estimate {
    /// Particles (f64: a mistyped n can ask for more than usize holds).
    pub particles: f64,
    /// Mean particle spacing, (volume per particle)^(1/ν).
    pub spacing: f64,
    /// Expected neighbours per particle, self excluded.
    pub neighbours: f64,
    /// Memory by part, in bytes.
    pub memory: Vec<(&'static str, f64)>,
    /// Snapshots the run writes (t = 0 included).
    pub snapshots: f64,
    /// Bytes of one snapshot (uncompressed; zlib writes at most this).
    pub snapshot_bytes: f64,
    /// Bytes of everything the run writes: snapshots, checkpoint, `.pvd`, summary.
    pub output_bytes: f64,
}

impl Estimate {
    /// Total memory, bytes.
    pub fn memory_bytes(&self) -> f64 {
        self.memory.iter().map(|(_, b)| b).sum()
    }

    /// Bytes per particle of the run (without the process base).
    pub fn bytes_per_particle(&self) -> f64 {
        (self.memory_bytes() - BASE_BYTES) / self.particles.max(1.0)
    }
}

/// Bytes held per particle by an explicit RK2 run with `op` (particle arrays, neighbour
/// list, conductivity, field, rate outputs and scratch, stepper workspace), counted from the
/// data structures; `neighbours` is the mean list length. The bench prints it, and
/// [`estimate`] adds what the density solve holds on top of it.
pub fn stepping_bytes_per_particle(op: OperatorName, neighbours: f64) -> f64 {
    let set = 3.0 * 8.0 + 4.0 * 8.0 + 4.0; // positions, m ρ h Ω, id
    let list = 8.0 + 4.0 * neighbours; // offset + u32 indices
    let conductivity = 48.0
        + if op == OperatorName::Brookshaw {
            8.0
        } else {
            0.0
        };
    let field = 8.0; // T
    let rates = 8.0 + if op == OperatorName::TwoFirstDerivatives {
            48.0 // G and Q
        } else {
            0.0
        } + 16.0 // kernel tables
        + match (crate::lanes::records_in_use(), op) {
            // The records of 8 that the AVX-512 lanes read (`lanes::Packed`): 2FD's
            // divergence's and gradient's, the others' rate's; none under other versions.
            (false, _) => 0.0,
            (true, OperatorName::TwoFirstDerivatives) => 128.0,
            (true, _) => 64.0,
        };
    let workspace = 16.0; // RK2: k1 and the stage
    set + list + conductivity + field + rates + workspace
}

/// Neighbours of a particle within `support` (in lattice spacings), self excluded: the
/// continuum's count, unit ball × support^ν − 1, or on a line, square or cubic lattice its own
/// count where that is larger (the points strictly inside the support: 20 in 2D at support
/// 2.4 against the continuum's 17.1, which left the memory estimates of such scenes 10–20%
/// under their peaks). A jittered lattice's count can exceed both: the list keeps a pair
/// within either particle's support, and jitter spreads h (measured in 3D at support 2.4:
/// 61.4 at jitter 0.2 and 57.8 at 0.45 against 56.9; the estimates move by under 5%).
fn expected_neighbours(scene: &Scene, support: f64) -> f64 {
    let dim = scene.dim;
    let continuum = (unit_ball(dim) * support.powi(dim as i32) - 1.0).max(0.0);
    let on_grid = scene.particle_file.is_none()
        && matches!(
            scene.lattice.lattice,
            Lattice::Line | Lattice::Square | Lattice::Cubic
        );
    if !on_grid || !support.is_finite() || support > 64.0 {
        return continuum;
    }
    let reach = support.floor() as i64;
    let offsets = || -reach..=reach;
    let inside = |r2: i64| (r2 as f64) < support * support;
    let count = match dim {
        1 => offsets().filter(|&i| inside(i * i)).count(),
        2 => offsets()
            .flat_map(|i| offsets().map(move |j| i * i + j * j))
            .filter(|&r2| inside(r2))
            .count(),
        _ => offsets()
            .flat_map(|i| {
                offsets().flat_map(move |j| offsets().map(move |k| i * i + j * j + k * k))
            })
            .filter(|&r2| inside(r2))
            .count(),
    };
    continuum.max(count as f64 - 1.0)
}

/// Volume of the unit ball in ν dimensions.
fn unit_ball(dim: usize) -> f64 {
    match dim {
        1 => 2.0,
        2 => std::f64::consts::PI,
        _ => 4.0 * std::f64::consts::PI / 3.0,
    }
}

/// The fields of a snapshot with their f64 per particle: T, ρ, h, m, Ω, id, du/dt, K (9),
/// ∇T (3, 2FD) and T_exact, error where the problem has an exact solution.
pub fn snapshot_field_names(scene: &Scene) -> Vec<(&'static str, usize)> {
    let mut f = vec![
        ("T", 1),
        ("rho", 1),
        ("h", 1),
        ("m", 1),
        ("omega", 1),
        ("id", 1),
        ("du_dt", 1),
        ("K", 9),
    ];
    if scene.operator == OperatorName::TwoFirstDerivatives {
        f.push(("grad_T", 3));
    }
    let domain = crate::particles::PeriodicBox::new(scene.dim, scene.lattice.lo, scene.lattice.hi);
    let rho_cv = scene.exact_rho_cv();
    if scene
        .problem
        .exact(scene.lattice.lo, 0.0, &domain, &scene.conductivity, rho_cv)
        .is_some()
    {
        let exact = match scene.model {
            crate::physics::Model::Heat => "T_exact",
            crate::physics::Model::Radiation(_) => "E_exact",
            crate::physics::Model::Dust(_) => "epsilon_exact",
        };
        f.extend([(exact, 1), ("error", 1)]);
    }
    f.extend(match scene.model {
        crate::physics::Model::Heat => vec![],
        crate::physics::Model::Radiation(_) => vec![
            ("E", 1),
            ("xi", 1),
            ("lambda", 1),
            ("R", 1),
            ("flux_ratio", 1),
        ],
        crate::physics::Model::Dust(_) => vec![("epsilon", 1), ("dust_coefficient", 1)],
    });
    f
}

/// f64 per particle in a snapshot: the points (3) and [`snapshot_field_names`].
pub fn snapshot_fields(scene: &Scene) -> usize {
    3 + snapshot_field_names(scene)
        .iter()
        .map(|(_, c)| c)
        .sum::<usize>()
}

/// The estimate of `scene`, from its counts alone (nothing proportional to its size is
/// allocated).
pub fn estimate(scene: &Scene) -> Estimate {
    let dim = scene.dim;
    let particles = match &scene.particle_file {
        Some(f) => f.positions.len() as f64,
        None => scene.lattice.count().unwrap_or(f64::NAN),
    };
    let volume: f64 = (0..dim)
        .map(|k| scene.lattice.hi[k] - scene.lattice.lo[k])
        .product();
    let spacing = (volume / particles).powf(1.0 / dim as f64);
    let support = scene.kernel.radius() * scene.hfact;
    let neighbours = expected_neighbours(scene, support);
    let fields = snapshot_fields(scene) as f64;
    let n = particles;
    let mut memory = vec![
        ("process", BASE_BYTES),
        // What the stepping holds (the bench's count), plus the density solve's peak on top of
        // it: the h iteration's candidate list (u32 per neighbour) and its per-particle
        // iterates.
        (
            "particles and neighbour lists",
            n * (stepping_bytes_per_particle(scene.operator, neighbours)
                + DENSITY_SOLVE_BYTES
                + 4.0 * neighbours),
        ),
        // A compressed .vtu holds each field as values, as bytes, as base64 text and in the
        // XML document while vtkio writes it (measured 60 B per f64 field and particle, 1e3
        // to 1e6 particles); an uncompressed one streams the values through a small buffer.
        (
            "snapshot encoding",
            n * fields * if scene.compress { 60.0 } else { 8.0 },
        ),
    ];
    if scene.monotone {
        memory.push((
            "monotone limiter",
            n * (8.0 * neighbours + crate::operator::LIMITER_BYTES_PER_PARTICLE),
        ));
    }
    if let Stepper::Implicit { solver, .. } = scene.stepper {
        memory.extend(implicit::memory(
            scene, solver, n, spacing, neighbours, support,
        ));
    }
    let snapshots = 1.0 + (scene.t_end / scene.every * (1.0 - 1e-12)).ceil();
    let mut est = Estimate {
        particles,
        spacing,
        neighbours,
        memory,
        snapshots,
        snapshot_bytes: 0.0,
        output_bytes: 0.0,
    };
    let cache = cache_choice(scene, &est, None);
    if cache.on {
        est.memory.push((CACHE_PART, cache.bytes));
    }
    // Raw bytes (8 a value, and 17 a particle for its cell), or base64 text where compressed
    // (an upper bound: zlib shrinks it).
    let snapshot_bytes = if scene.compress {
        n * fields * 8.0 * 4.0 / 3.0 + 4096.0
    } else {
        n * (fields * 8.0 + 17.0) + 4096.0
    };
    // The checkpoint (field + header) and its atomic temporary, the .pvd, the summary.
    let output_bytes = snapshots * (snapshot_bytes + 120.0) + 2.0 * (8.0 * n + 512.0) + 8192.0;
    Estimate {
        snapshot_bytes,
        output_bytes,
        ..est
    }
}

/// A count (particles, snapshots, entries) as a short text: a whole number below 1e9 as
/// digits (576, 20001), anything else in e-notation (2.5600e2 particles read as a
/// measurement, not a count).
pub fn count(x: f64) -> String {
    if x.is_finite() && x.fract() == 0.0 && x.abs() < 1e9 {
        format!("{}", x as i64)
    } else {
        format!("{x:.4e}")
    }
}

/// A scene's number (a time, an interval) as a short text: as written between 1e-4 and 1e7,
/// in e-notation outside (t_end = 1e308 printed 309 digits).
pub fn number(x: f64) -> String {
    if x == 0.0 || (1e-4..1e7).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// The memory a run or an assembly may use and where that figure comes from: `--memory`
/// where given, else what the machine has available (None where it cannot be read).
fn memory_limit_of(given: Option<f64>) -> (Option<f64>, &'static str) {
    match given {
        Some(m) => (
            Some(m),
            "the --memory limit; its k, M, G and T are powers of 1024",
        ),
        None => match memory_available() {
            Some((m, what)) => (Some(m), what),
            None => (None, ""),
        },
    }
}

/// Bytes as a short text (B, kB, MB, GB, TB, PB; powers of 1000).
pub fn bytes(b: f64) -> String {
    let units = ["B", "kB", "MB", "GB", "TB", "PB", "EB"];
    let mut v = b;
    let mut u = 0;
    while v >= 1000.0 && u + 1 < units.len() {
        v /= 1000.0;
        u += 1;
    }
    if b.is_finite() && v < 1e6 {
        format!("{v:.3} {}", units[u])
    } else if b.is_finite() {
        // Beyond 1e6 EB a fixed-point figure is hundreds of digits (t_end = 1e300).
        format!("{v:.3e} {}", units[u])
    } else {
        format!("{b}")
    }
}

/// The memory a run may take, bytes, and where the figure comes from: the smallest of
/// `/proc/meminfo`'s MemAvailable, the cgroup's `memory.max` less its `memory.current` (a
/// container's limit; MemAvailable there is often the host's) and the address-space limit
/// (`ulimit -v`, from `/proc/self/limits`). None where none can be read.
pub fn memory_available() -> Option<(f64, &'static str)> {
    let read = |p: &str| std::fs::read_to_string(p).ok();
    let mut best: Option<(f64, &'static str)> = None;
    let mut take = |v: Option<f64>, what: &'static str| {
        if let Some(v) = v.filter(|v| v.is_finite() && *v > 0.0) {
            if best.is_none_or(|(b, _)| v < b) {
                best = Some((v, what));
            }
        }
    };
    take(
        read("/proc/meminfo").and_then(|t| {
            let line = t
                .lines()
                .find(|l| l.starts_with("MemAvailable:"))?
                .to_string();
            Some(line.split_whitespace().nth(1)?.parse::<f64>().ok()? * 1024.0)
        }),
        "MemAvailable in /proc/meminfo",
    );
    let max = read("/sys/fs/cgroup/memory.max").and_then(|t| t.trim().parse::<f64>().ok());
    let current = read("/sys/fs/cgroup/memory.current").and_then(|t| t.trim().parse::<f64>().ok());
    take(
        max.map(|m| m - current.unwrap_or(0.0)),
        "the cgroup's memory.max",
    );
    take(
        read("/proc/self/limits").and_then(|t| {
            let line = t
                .lines()
                .find(|l| l.starts_with("Max address space"))?
                .to_string();
            line.split_whitespace().nth(3)?.parse::<f64>().ok()
        }),
        "the address-space limit (ulimit -v)",
    );
    best
}

/// Bytes this scene's earlier outputs take in `dir` (snapshots, `.pvd`, checkpoint,
/// summary): `--force` removes them and a resumed run keeps them, so they count as room.
fn earlier_outputs(scene: &Scene, dir: &Path) -> f64 {
    crate::run::earlier_outputs(scene, dir)
        .iter()
        .filter_map(|f| f.metadata().ok())
        .map(|m| m.len() as f64)
        .sum()
}

/// Free bytes (for an unprivileged user) on the file system that `dir` is or will be on,
/// measured at its nearest existing ancestor, and that ancestor.
pub fn disk_available(dir: &Path) -> Option<(f64, PathBuf)> {
    let mut d = if dir.is_relative() {
        std::env::current_dir().ok()?.join(dir)
    } else {
        dir.to_path_buf()
    };
    loop {
        if d.exists() {
            return fs4::available_space(&d).ok().map(|b| (b as f64, d));
        }
        if !d.pop() {
            return None;
        }
    }
}

/// A size as a number of bytes: `123`, `1.5e9`, `512M`, `16G`, `16GiB`, `2T` (k, M, G, T
/// powers of 1024 with or without `iB`, `B` alone for bytes).
pub fn parse_bytes(s: &str) -> Result<f64, String> {
    let t = s.trim();
    let split = t
        .find(|c: char| c.is_ascii_alphabetic() && c != 'e' && c != 'E')
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let v: f64 = num
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a size (examples: 8G, 512M, 1.5e9)"))?;
    let scale = match unit.trim().trim_end_matches("iB").trim_end_matches('B') {
        "" => 1.0,
        "k" | "K" => 1024.0,
        "M" | "m" => 1024f64.powi(2),
        "G" | "g" => 1024f64.powi(3),
        "T" | "t" => 1024f64.powi(4),
        _ => return Err(format!("`{s}`: unknown unit (use k, M, G or T)")),
    };
    let b = v * scale;
    if b.is_finite() && b > 0.0 {
        Ok(b)
    } else {
        Err(format!("`{s}` must be a positive size"))
    }
}

/// The key whose value sets the particle count.
fn size_key(scene: &Scene) -> (&'static str, &'static str) {
    if scene.particle_file.is_some() {
        ("particles", "file")
    } else {
        ("particles", "n")
    }
}

/// What [`admit`] found: the estimate, and warnings for the user.
#[derive(Clone, Debug)]
pub struct Admission {
    /// The estimate it judged (with the cached operator's part when the cache is on).
    pub estimate: Estimate,
    /// Whether the run caches its operator.
    pub cache: CacheChoice,
    /// The implicit solver, where the memory limit changed the automatic choice (AMG-CG
    /// where a Cholesky factor would not fit); None where the stepper chooses as usual.
    pub solver: Option<Solver>,
    /// Things that will run but probably not as meant.
    pub warnings: Vec<String>,
}

/// Refuses, before anything is allocated or written, a scene that cannot fit or cannot work:
/// more memory than `memory_limit` (default: MemAvailable), more output than the free space
/// under `out_dir`, a kernel support wider than half the box or shorter than the spacing, a
/// sine mode the particles cannot represent. Each refusal is a [`SceneError`] at the key to
/// change, with the figures. Warns about fields the particles barely resolve and about very
/// many snapshots.
pub fn admit(
    scene: &Scene,
    out_dir: &Path,
    memory_limit: Option<f64>,
) -> Result<Admission, SceneError> {
    let est = estimate(scene);
    let (section, key) = size_key(scene);
    if scene.particle_file.is_none() {
        if let Err(e) = scene.lattice.count() {
            return Err(scene.error(section, key, e.to_string()));
        }
    }
    let n = est.particles;
    if !n.is_finite() || n < 1.0 {
        return Err(scene.error(section, key, format!("gives {n} particles")));
    }
    // The particles' geometry first (lattices; a particle file's own spacing is only known
    // after its density solve): a wrong hfact also inflates the memory estimate.
    if scene.particle_file.is_none() {
        let support = scene.kernel.radius() * scene.hfact * est.spacing;
        for axis in 0..scene.dim {
            let side = scene.lattice.hi[axis] - scene.lattice.lo[axis];
            if 2.0 * support > side {
                return Err(scene.error(
                    "kernel",
                    "hfact",
                    format!(
                        "hfact {} gives a kernel support R·h ≈ {support:.4e}, more than half the box side {side:.4e} along axis {axis} ({:.4e}): a particle would meet its own periodic image; lower hfact or use a larger box or more particles",
                        scene.hfact,
                        side / 2.0
                    ),
                ));
            }
        }
        // Certainly isolated: the support is shorter than the closest two jittered lattice
        // particles can come, (1 − 2 jitter) spacings. Borderline cases are left to the density
        // solve, whose failure is bad input at the same key.
        let closest = 1.0 - 2.0 * scene.lattice.jitter;
        if scene.kernel.radius() * scene.hfact <= closest {
            return Err(scene.error(
                "kernel",
                "hfact",
                format!(
                    "hfact {} gives a kernel support R·h ≈ {support:.4e}, not beyond the particle spacing {:.4e}: particles would have no neighbour ({} needs hfact > {:.3} at jitter {})",
                    scene.hfact, est.spacing, scene.kernel, closest / scene.kernel.radius(), scene.lattice.jitter
                ),
            ));
        }
    }
    let (limit, source) = memory_limit_of(memory_limit);
    // The estimate counts the cache wherever the scene would have it with no memory limit;
    // the limit may turn `auto` off.
    let cache = cache_choice(scene, &est, limit);
    let mut est = est;
    if !cache.on {
        est.memory.retain(|(what, _)| *what != CACHE_PART);
    }
    // Where Cholesky's factor would not fit, the automatic choice takes AMG-CG (whose
    // hierarchy is a fraction of the matrix) rather than refusing the scene.
    let mut solver = None;
    let mut solver_note = None;
    if let (Some(limit), Stepper::Implicit { solver: None, .. }) = (limit, scene.stepper) {
        if est.memory_bytes() > limit
            && automatic_solver(scene.operator, scene.dim, n) == Solver::Cholesky
        {
            let mut amg = est.clone();
            implicit::replace_solver(scene, &mut amg, Solver::Amg);
            if amg.memory_bytes() <= limit {
                solver_note = Some(format!(
                    "the automatic solver takes amg: a Cholesky factor would need about {} in all, above the {} available ({source}); AMG-CG needs about {}",
                    bytes(est.memory_bytes()),
                    bytes(limit),
                    bytes(amg.memory_bytes())
                ));
                est = amg;
                solver = Some(Solver::Amg);
            }
        }
    }
    let need = est.memory_bytes();
    if let Some(limit) = limit {
        if need > limit {
            let parts: Vec<String> = est
                .memory
                .iter()
                .map(|(what, b)| format!("{what} {}", bytes(*b)))
                .collect();
            return Err(scene.error(
                section,
                key,
                format!(
                    "{} particles need about {} of memory ({}), but {} are available ({source}); {}use fewer particles{}",
                    count(n),
                    bytes(need),
                    parts.join(", "),
                    bytes(limit),
                    match est.memory.iter().find(|(what, _)| *what == CACHE_PART) {
                        Some((_, c)) if need - c <= limit => "without the cached operator it would fit: set [operator] cache = \"auto\" or \"off\", or ".to_string(),
                        _ => String::new(),
                    },
                    if memory_limit.is_some() { " or a larger --memory" } else { "" }
                ),
            ));
        }
    }
    let mut warnings = Vec::new();
    let dx = est.spacing;
    match &scene.problem {
        crate::scene::ProblemSpec::Sine { wave, .. } => {
            let k2: f64 = (0..scene.dim)
                .map(|i| (wave[i] as f64 / (scene.lattice.hi[i] - scene.lattice.lo[i])).powi(2))
                .sum();
            let wavelength = 1.0 / k2.sqrt();
            let per = wavelength / dx;
            if per < 2.0 {
                return Err(scene.error(
                    "initial",
                    "wave",
                    format!(
                        "{:?} waves per box side give a wavelength {wavelength:.4e}, {per:.3e} particle spacings: below the 2 spacings (Nyquist) the particles can represent; use fewer waves or more particles",
                        &wave[..scene.dim]
                    ),
                ));
            }
            if per < 6.0 {
                warnings.push(format!(
                    "initial.wave: the wavelength is {per:.2} particle spacings; SPH's smoothing error is large below about 6 (expect l1 near the amplitude)"
                ));
            }
        }
        crate::scene::ProblemSpec::GaussianPulse { sigma, .. }
        | crate::scene::ProblemSpec::Loops { sigma, .. }
            if *sigma < dx =>
        {
            warnings.push(format!(
                "initial.sigma = {sigma:e} is narrower than the particle spacing {dx:.4e}: the particles cannot resolve the initial field"
            ));
        }
        _ => {}
    }
    warnings.extend(fit::fit_warning(scene));
    if let Some((free, measured)) = disk_available(out_dir) {
        let free = free + earlier_outputs(scene, out_dir);
        // Where nothing is free the file system is full or read-only (/proc, a read-only
        // mount): say which directory was measured, not only the one asked for.
        let place = if free == 0.0 {
            format!(
                "{} (measured at {}: a full or read-only file system)",
                out_dir.display(),
                measured.display()
            )
        } else {
            out_dir.display().to_string()
        };
        if est.output_bytes > free && free == 0.0 && out_dir != Path::new(&scene.output_dir) {
            // Nothing free under the directory given on the command line, not the scene's.
            return Err(crate::scene::SceneError {
                file: scene.origin.file.clone(),
                line: None,
                key: "--out".into(),
                message: format!(
                    "nothing can be written under {place}; give --out a directory on a writable file system with {} free",
                    bytes(est.output_bytes)
                ),
            });
        }
        if est.output_bytes > free {
            let given = |s, k| crate::scene::line_of(&scene.origin.text, s, k).is_some();
            // Nothing free is the directory's file system (full or read-only), not the
            // snapshot count: blame output.dir where the scene gives it.
            let (s, k) = if free == 0.0 && given("output", "dir") {
                ("output", "dir")
            } else if given("output", "every") {
                ("output", "every")
            } else {
                ("time", "t_end")
            };
            return Err(scene.error(
                s,
                k,
                format!(
                    "t_end = {:e} with every = {:e} gives {} snapshots of {} each ({} with the checkpoint), which do not fit the {} free under {}; write fewer snapshots (output.every, time.t_end) or fewer particles",
                    scene.t_end,
                    scene.every,
                    count(est.snapshots),
                    bytes(est.snapshot_bytes),
                    bytes(est.output_bytes),
                    bytes(free),
                    place
                ),
            ));
        }
    }
    if let Some(why) = unwritable(out_dir) {
        let message = format!("{why}; the run writes its snapshots there");
        return Err(if out_dir != Path::new(&scene.output_dir) {
            crate::scene::SceneError {
                file: scene.origin.file.clone(),
                line: None,
                key: "--out".into(),
                message,
            }
        } else {
            scene.error("output", "dir", message)
        });
    }
    if est.snapshots > MANY_SNAPSHOTS {
        warnings.push(format!(
            "output.every = {:e} gives {} snapshots (more than {MANY_SNAPSHOTS:e}), {} in all",
            scene.every,
            count(est.snapshots),
            bytes(est.output_bytes)
        ));
    }
    warnings.extend(solver_note);
    Ok(Admission {
        estimate: est,
        cache,
        solver,
        warnings,
    })
}

/// Why nothing can be written in `dir` or, where it does not exist yet, in the directory it
/// would be created in (None: it can). A file is created there and removed at once: the
/// permission bits alone do not say (root, ACLs, read-only mounts).
pub fn unwritable(dir: &Path) -> Option<String> {
    let mut at = dir;
    while !at.exists() {
        match at.parent() {
            Some(p) if !p.as_os_str().is_empty() => at = p,
            _ => {
                at = Path::new(".");
                break;
            }
        }
    }
    if !at.is_dir() {
        return Some(format!(
            "{} cannot be created: {} is not a directory",
            dir.display(),
            at.display()
        ));
    }
    let probe = at.join(format!(".sphdiff-write-test-{}", std::process::id()));
    match std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
    {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            None
        }
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => None,
        Err(e) => Some(format!("{} is not writable ({e})", at.display())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_with_and_without_units() {
        assert_eq!(parse_bytes("123").unwrap(), 123.0);
        assert_eq!(parse_bytes("1.5e9").unwrap(), 1.5e9);
        assert_eq!(parse_bytes("512M").unwrap(), 512.0 * 1048576.0);
        assert_eq!(parse_bytes("16GiB").unwrap(), 16.0 * 1073741824.0);
        assert_eq!(parse_bytes("2 T").unwrap(), 2.0 * 1024f64.powi(4));
        for bad in ["", "x", "-1G", "0", "1Q", "nan"] {
            assert!(parse_bytes(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn bytes_print_in_powers_of_1000() {
        assert_eq!(bytes(999.0), "999.000 B");
        assert_eq!(bytes(1.5e9), "1.500 GB");
        assert_eq!(bytes(2.4e16), "24.000 PB");
        assert_eq!(bytes(1.48e305), "1.480e287 EB");
    }

    /// Counts print as digits (576 particles, not 5.7600e2), scene numbers as written unless
    /// huge or tiny (t_end = 1e308 printed 309 digits).
    #[test]
    fn counts_and_numbers_print_short() {
        assert_eq!(count(576.0), "576");
        assert_eq!(count(20001.0), "20001");
        assert_eq!(count(2.7e10), "2.7000e10");
        assert_eq!(count(2.5), "2.5000e0");
        assert_eq!(number(0.0025), "0.0025");
        assert_eq!(number(2.5e307), "2.5e307");
        assert_eq!(number(1e-9), "1e-9");
        assert_eq!(number(0.0), "0");
    }
}
