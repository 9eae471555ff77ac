//! Errors are values with the context a user needs to act on them.
//!
//! One style across the crate: a failure of the library is a typed variant of [`Error`],
//! never a catch-all. Two domains have errors of their own, composed here with `#[from]`:
//! [`crate::scene::SceneError`] for bad scene input (it names the file, line and key; the
//! CLI exits 2 on it) and `sph_sparse::SolveError` for the linear algebra (it names the
//! solver). Output files fail as `std::io::Error` (`output`), since that is what the file
//! system says. Plain `String` errors remain where a message is the whole product: `FromStr`
//! of the names a user types (clap and the scene parser turn them into their own errors)
//! and the verification suite's case errors, which are report text.

use thiserror::Error;

/// Everything that can go wrong in the library.
#[derive(Debug, Error)]
pub enum Error {
    /// A lattice, box or particle set that cannot be built as asked.
    #[error("particles: {0}")]
    Particles(String),
    /// The periodic box is too small for minimum-image neighbour search.
    #[error(
        "box axis {axis} has length {length} but the neighbour search needs at least {needed} \
         (twice the largest support R·h = {support}); use a larger box, more particles or a smaller hfact"
    )]
    BoxTooNarrow {
        /// Axis index (0 = x).
        axis: usize,
        /// Box length on that axis.
        length: f64,
        /// Twice the search radius.
        needed: f64,
        /// The search radius.
        support: f64,
    },
    /// A particle with no neighbour but itself: its density cannot be solved.
    #[error(
        "particle {index} at {position:?} has no neighbour within the largest support the box \
         allows (R·h ≤ {max_support}); its density and smoothing length are undefined"
    )]
    IsolatedParticle {
        /// The particle's number in the order the scene gives them (lattice or particle file,
        /// from 0), kept through the run's reordering.
        index: usize,
        /// Its position.
        position: [f64; 3],
        /// Largest search radius tried.
        max_support: f64,
    },
    /// The smoothing length a particle needs has a support wider than half the box.
    #[error(
        "particle {index} at {position:?} needs a kernel support R·h larger than half the \
         shortest box side ({max_support}); use a larger box, more particles or a smaller hfact"
    )]
    SupportExceedsBox {
        /// The particle's number in the order the scene gives them (lattice or particle file,
        /// from 0), kept through the run's reordering.
        index: usize,
        /// Its position.
        position: [f64; 3],
        /// Half the shortest box side.
        max_support: f64,
    },
    /// The h–ρ iteration did not converge.
    #[error("density iteration did not converge for particle {index} at {position:?} after {iterations} iterations (h = {h}, relative change {change:e})")]
    DensityNotConverged {
        /// The particle's number in the order the scene gives them (lattice or particle file,
        /// from 0), kept through the run's reordering.
        index: usize,
        /// Its position.
        position: [f64; 3],
        /// Iterations done.
        iterations: usize,
        /// Last h.
        h: f64,
        /// Last relative change in h.
        change: f64,
    },
    /// A conductivity that is not a symmetric positive semi-definite tensor, or not finite.
    #[error("conductivity: {0}")]
    Conductivity(String),
    /// A field became NaN or infinite during a run.
    #[error("{field} became {value} at particle {particle} (position {position:?}) at t = {time}")]
    NonFinite {
        /// Field name.
        field: String,
        /// Particle index.
        particle: usize,
        /// Its position.
        position: [f64; 3],
        /// Simulated time.
        time: f64,
        /// The value.
        value: f64,
    },
    /// A file could not be written or read.
    #[error("{0}")]
    Io(String),
    /// Inputs to an operator that do not fit together (sizes, an isotropic-only operator
    /// given a tensor, a limiter option the operator has no form for).
    #[error("{0}")]
    Operator(String),
    /// A numeric parameter of a library call outside its range (h_fact, dt, θ, a dimension).
    #[error("{0}")]
    Parameter(String),
    /// A sparse matrix could not be assembled or combined.
    #[error("matrix assembly: {0}")]
    Assembly(#[source] sph_sparse::SolveError),
    /// A linear solve outside a run's stepper (the bench, a matrix export) failed.
    #[error(transparent)]
    Solve(#[from] sph_sparse::SolveError),
    /// An implicit step failed: its solver, or a check on its result.
    #[error("implicit step {step} (dt = {dt:e}, θ = {theta}): {reason}")]
    ImplicitStep {
        /// The step that failed (1 = the first).
        step: usize,
        /// Its dt.
        dt: f64,
        /// θ of the θ-method.
        theta: f64,
        /// What went wrong (the solver's error, with a hint when the system is near singular).
        reason: String,
    },
    /// A run stopped by `--max-steps` or `--max-wall` before its end time: an error, so the
    /// run is not mistaken for a complete one.
    #[error("stopped after {limit} at t = {time:e} of {t_end:e}")]
    Stopped {
        /// The limit that stopped it, as the flag reads (`--max-steps 10`).
        limit: String,
        /// Simulated time reached.
        time: f64,
        /// The scene's end time.
        t_end: f64,
    },
    /// `--resume` found a checkpoint that another scene (or particle set) wrote.
    #[error("the checkpoint {} was written by a different scene (or particle set){changed}; resume with the scene that wrote it", path.display())]
    CheckpointMismatch {
        /// The checkpoint file.
        path: std::path::PathBuf,
        /// What differs, as " (kernel.hfact: 1.2 in the checkpoint, 1.3 in the scene)", or empty.
        changed: String,
    },
    /// `--resume` found a file that is not a whole, undamaged checkpoint of this version.
    #[error("checkpoint {} is not valid: {why}", path.display())]
    CheckpointInvalid {
        /// The checkpoint file.
        path: std::path::PathBuf,
        /// What is wrong with it.
        why: String,
    },
    /// `--resume` found the series its checkpoint continues missing or incomplete (bad input:
    /// nothing has run).
    #[error("{0}")]
    ResumeSeries(String),
    /// `--resume` with a scene whose `time.t_end` is before the checkpoint's time (bad input:
    /// nothing has run).
    #[error("the checkpoint {} is at t = {time:e}, after this scene's time.t_end = {t_end:e}; a resumed run may end later than the one that wrote it, not earlier", path.display())]
    ResumePastEnd {
        /// The checkpoint file.
        path: std::path::PathBuf,
        /// Its time.
        time: f64,
        /// The scene's end time.
        t_end: f64,
    },
    /// The scene asks for something that cannot work (too large for the memory or the disk,
    /// a support wider than the box, …): bad input, with the file, line and key.
    #[error(transparent)]
    Scene(#[from] crate::scene::SceneError),
}

/// Shorthand for results of this crate.
pub type Result<T> = std::result::Result<T, Error>;
