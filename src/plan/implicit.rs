//! The implicit stepper's share of a scene's memory estimate ([`super::estimate`]) and the
//! solver the stepper will choose.

use super::unit_ball;
use crate::operator::OperatorName;
use crate::particles::Lattice;
use crate::scene::Scene;
use crate::step::implicit::Solver;

/// The implicit solver a scene with no `time.solver` gets, as the stepper chooses it
/// ([`crate::step::implicit::Implicit::new`]): the operator's direct solver, AMG-CG where
/// Cholesky would fill in more than 200×, ILU(0)-BiCGStab where LU would see over 1e5
/// particles.
pub fn automatic_solver(op: OperatorName, dim: usize, n: f64) -> Solver {
    let defaults = crate::step::implicit::ImplicitOptions::default();
    match Solver::automatic(op) {
        Solver::Cholesky if cholesky_fill(op, dim, n) > defaults.max_fill => Solver::Amg,
        Solver::Lu if n > defaults.max_lu_particles as f64 => Solver::Bicgstab,
        s => s,
    }
}

/// Fill of a sparse Cholesky factor (factor entries per entry of A's lower triangle) at N
/// unknowns: power laws through the measured fill of the assembled operators (AMD ordering;
/// 2D 1e3–1e6, 3D 1e3–6.4e4; BENCHMARKS.md's implicit tables).
fn cholesky_fill(op: OperatorName, dim: usize, n: f64) -> f64 {
    let two_fd = op == OperatorName::TwoFirstDerivatives;
    let (c, p) = match (dim, two_fd) {
        (1, _) => (2.0, 0.0),
        (2, true) => (1.83, 0.244),
        (2, false) => (2.5, 0.213),
        (_, true) => (0.026, 0.749),
        (_, false) => (0.196, 0.654),
    };
    (c * n.max(1.0).powf(p)).max(1.0)
}

/// The assembled matrix, and the solver's memory or the assembly's transients beyond the
/// matrix, whichever is larger, for `n` particles `spacing` apart with `neighbours` each, the
/// kernel support `support` in units of the spacing.
pub(super) fn memory(
    scene: &Scene,
    solver: Option<Solver>,
    n: f64,
    spacing: f64,
    neighbours: f64,
    support: f64,
) -> [(&'static str, f64); 2] {
    let dim = scene.dim;
    // 2FD's matrix couples neighbours of neighbours: twice the support.
    let row = if scene.operator == OperatorName::TwoFirstDerivatives {
        unit_ball(dim) * (2.0 * support).powi(dim as i32)
    } else {
        neighbours + 1.0
    };
    // A = C − θ dt L, values and indices (L is turned into it in place).
    let matrix = n * row * 16.0;
    // The assembly's peak, before the solver exists. A matrix built from triplets holds them
    // twice while rayon's chunks of them are joined (24 bytes an entry each, the chunks' up to
    // twice that from their growth: 72), then two sort orders (16) and itself (16); 88 bytes
    // an entry covers both phases. 2FD's G and D have ν N (neighbours + 1) entries each, and
    // so has K G (each of a's ν rows couples a's neighbours, whatever K's block): D is built
    // beside K G (16 + 88 bytes an entry of G), then L = D (K G) beside both. Artificial
    // conductivity adds its pairwise matrix to L through triplets of both (L, the sum and
    // their triplets: about 72 bytes an entry of L). Measured with the product allocated at
    // its size (`sphdiff matrix` of the ring, n = 128 / 512: 82 and 1121 MB peaks, 97 and 90
    // bytes an entry of G beyond the particles, against 104 here; 3D, the ring extruded,
    // 8192 particles, a CG run: 116 MB against 164 MB).
    let factor_entries = dim as f64 * n * (neighbours + 1.0);
    let assembly = match scene.operator {
        OperatorName::TwoFirstDerivatives => {
            let kg = 16.0 * factor_entries;
            let product = (kg + 88.0 * factor_entries).max(kg + 16.0 * factor_entries + matrix);
            if scene.artificial.is_some() {
                product.max(72.0 * n * row)
            } else {
                product
            }
        }
        _ => 88.0 * n * row,
    };
    let lower = n * (row + 1.0) / 2.0;
    let fill = cholesky_fill(scene.operator, dim, n);
    let solver = solver.unwrap_or_else(|| automatic_solver(scene.operator, dim, n));
    let factor = match solver {
        Solver::Cholesky => lower * fill * 16.0,
        // L and U, each about a Cholesky factor, twice for faer's workspace. 2FD's LU (a user's
        // choice: its L is SPD, Cholesky the automatic one) fills faster with N: measured
        // on the ring, 118 MB at 4096 particles and 1077 MB at 16 384 against 133 and 753
        // without the growth term (the direct operator's, LU's real use, 1.2–1.3× above
        // its peaks at 4096 to 32 761).
        Solver::Lu => {
            let growth = if scene.operator == OperatorName::TwoFirstDerivatives {
                (n / 4096.0).max(1.0).powf(0.3)
            } else {
                1.0
            };
            2.0 * 2.0 * lower * fill * 16.0 * growth
        }
        Solver::Cg | Solver::Minres => n * 8.0 * 8.0,
        // The hierarchy (BENCHMARKS.md §10), the finest matrix's f32 copy (8 bytes per
        // entry) and the Krylov vectors.
        Solver::Amg => {
            // Against the finest matrix: below it with constants alone (0.46–0.64
            // Brookshaw, 0.05–0.17 2FD); where the hierarchy carries 2FD's parity patterns
            // (an unjittered square or cubic lattice, where they are null; in 2D also a
            // stiff system with an isotropic K, [`may_keep_patterns`]), operator complexity
            // 1.9 (2D), 3.0 (3D). In 2D the multi-vector setup's transients (the smoothed P
            // with a column per vector, A P, the QR per aggregate) set the peak: about 5×
            // A's bytes beyond A itself (measured 2026-12-25: the n = 256 ring at 1305× the
            // limit, 505 MB against A's 76 MB; 1e6 particles with jitter 0.1 at 10⁴×,
            // 7.35 GB against 1.16 GB).
            let two_fd = scene.operator == OperatorName::TwoFirstDerivatives;
            let null = two_fd
                && scene.particle_file.is_none()
                && scene.lattice.jitter == 0.0
                && matches!(scene.lattice.lattice, Lattice::Square | Lattice::Cubic);
            let hierarchy = match (null || (two_fd && may_keep_patterns(scene, spacing)), dim) {
                (true, 3) => 3.0,
                (true, _) => 5.0,
                (false, _) => 1.0,
            };
            n * row * (16.0 * hierarchy + 8.0) + n * 8.0 * 12.0
        }
        // ILU(0) on A's pattern, the transposed copy it is built from, and the copy the
        // factorisation works in (measured: the n = 128 ring peaked 2% above two copies).
        Solver::Bicgstab => 3.0 * n * row * 16.0 + n * 8.0 * 12.0,
    };
    // The assembly's transients and the solver are never held together.
    [
        ("assembled matrix", matrix),
        (
            "implicit solver, or the assembly's transients",
            factor.max(assembly - matrix),
        ),
    ]
}

/// Whether a 2D 2FD run's hierarchy may keep the lattice's parity patterns although they are
/// not null (`amg_options_for`: θ dt past about 900× the explicit limit, K isotropic): a square
/// lattice with jitter up to 0.15 (at 0.2 and 0.3 they were never kept, even at 10⁴×) or a
/// particle file, whose order is unknown. The step is judged against the paper's step
/// C h²/κ (docs/theory.md §5, an estimate of the limit) with a margin of 3, for a constant
/// K; a K(x), and the radiation and dust models, may be stiff anywhere, so they count as
/// stiff; a K(T) never keeps them (the stepper's rule is off where the hierarchy is rebuilt at
/// every Picard iterate).
fn may_keep_patterns(scene: &Scene, spacing: f64) -> bool {
    use crate::scene::{ConductivitySpec, Stepper};
    let lattice = match &scene.particle_file {
        Some(_) => true,
        None => scene.lattice.lattice == Lattice::Square && scene.lattice.jitter <= 0.15,
    };
    let Stepper::Implicit { theta, .. } = scene.stepper else {
        return false;
    };
    if scene.dim != 2 || !lattice {
        return false;
    }
    let h = scene.hfact * spacing;
    let dt = scene.dt.unwrap_or(scene.every);
    match &scene.conductivity {
        // Radiation and dust set their own diffusivities: counted as stiff.
        _ if !matches!(scene.model, crate::physics::Model::Heat) => true,
        // K(T) rebuilds the hierarchy at every Picard iterate: the stepper keeps the rule off.
        ConductivitySpec::PorousMedium { .. } => false,
        ConductivitySpec::Expression(_) => true,
        // The run's K is a scalar where a constant tensor is k I (`run::system`).
        spec @ (ConductivitySpec::Isotropic(_)
        | ConductivitySpec::Tensor(_)
        | ConductivitySpec::FieldAligned { .. }) => {
            let t = spec.tensor(2);
            if t[3] != 0.0 || t[0] != t[1] {
                return false;
            }
            let paper = crate::step::timestep::paper_coefficient(scene.operator, 2)
                * h
                * h
                * scene.rho0
                * scene.c_v
                / t[0];
            // NaN (an unknown count) counts as stiff: the estimate stays an upper bound.
            let ratio = theta * dt / paper;
            ratio.is_nan() || ratio >= 300.0
        }
        _ => false,
    }
}
