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

/// The matrix row (entries per row) of the lattices that [`cholesky_fill`] was measured on
/// (M4, h_fact 1.2: a support of 2.4 spacings; 2FD couples neighbours of neighbours, twice
/// that). A wider kernel's factor fills less per entry of A.
fn reference_row(two_fd: bool, dim: usize) -> f64 {
    match (dim, two_fd) {
        (1, false) => 5.0,
        (1, true) => 9.6,
        (2, false) => 21.0,
        (2, true) => unit_ball(2) * 4.8f64.powi(2),
        (_, false) => 57.9,
        (_, true) => unit_ball(3) * 4.8f64.powi(3),
    }
}

/// A sparse LU's peak (faer: COLAMD ordering, partial pivoting; L, U and their workspace)
/// against 16 bytes an entry of the Cholesky factor's estimate of the same matrix, for a row
/// `wider` times the reference one. Fitted to peaks measured 2026-12-25 (sine and ring
/// lattices, M4 at h_fact 1.2, 1.5, 1.8 and 2.4; peak beyond the process, particles and
/// matrix, against the Cholesky estimate): in 2D the direct operator and Brookshaw 3.3 at
/// 20 neighbours and 4096–65 536 particles, 5.0–6.5 at 40 and 6.4–10.8 at 71 (LU fills
/// faster than Cholesky with the row); in 3D 1.8–2.1 at 57 neighbours and 1728–13 824
/// particles, 1.4 at 112 (slower); 2FD 3.6 at 4096 particles in 2D, growing as about N^0.4
/// (5.9 at 16 384) and falling with the row (2.4 at 163 entries, 1.8 at 290), and in 3D 1.0
/// at 4096 growing as N^0.25 (1.26 at 13 824), 0.88 at twice the row; in 1D 3.6. The fixed
/// 4× of before was 2–4.5× over in 3D and up to 1.9× under for wide kernels in 2D.
fn lu_against_cholesky(two_fd: bool, dim: usize, n: f64, wider: f64) -> f64 {
    let beyond = |p: f64| (n / 4096.0).max(1.0).powf(p);
    match (dim, two_fd) {
        // A banded matrix: L and U stay in the band (4096 and 1e5 particles, both operators:
        // 0.89–0.98 of the peaks).
        (1, _) => 3.6,
        (3, false) => 2.2 * wider.powf(-0.6),
        (3, true) => 1.05 * wider.powf(-0.2) * beyond(0.25),
        (_, false) => 3.6 * wider,
        (_, true) => 3.8 * wider.powf(-0.2) * beyond(0.4),
    }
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
    let two_fd = scene.operator == OperatorName::TwoFirstDerivatives;
    let wider = (row / reference_row(two_fd, dim)).max(1.0);
    // The factor's entries. A kernel wider than the fill laws' fills less per entry of A
    // (measured against them: 2D 0.72 at twice the row and 0.62 at 3.5 times it, 3D 0.6 at
    // twice; the exponents are the safe side of those). At most dense: n², as a supernodal
    // factor stores its diagonal blocks whole (measured 12.0e6 entries at 4096 particles,
    // 3D 2FD, where n(n + 1)/2 is 8.4e6).
    let entries = (lower
        * cholesky_fill(scene.operator, dim, n)
        * wider.powf(match dim {
            2 => -0.3,
            3 => -0.6,
            _ => 0.0,
        }))
    .min(n * n);
    let solver = solver.unwrap_or_else(|| automatic_solver(scene.operator, dim, n));
    let factor = match solver {
        // Measured beyond the process, particles and matrix (2026-12-25, 1728–32 761
        // particles, 1.4e6–1.1e8 entries): 8.5–10 bytes an entry above 2e7 entries (8 of
        // values; a supernodal factor stores its row indices per supernode), up to 17 below
        // 5e6, where the ordering's and the symbolic analysis's copies of A's pattern weigh.
        Solver::Cholesky => entries * (12.0 + 8.0 * (2e6 / entries.max(1.0)).min(1.0)),
        // At most dense, 16 bytes per n² (4096 particles in 3D with 2FD's 463-entry rows: 12.7;
        // in 2D with 112 neighbours: 8.9).
        Solver::Lu => {
            (16.0 * entries * lu_against_cholesky(two_fd, dim, n, wider)).min(16.0 * n * n)
        }
        Solver::Cg | Solver::Minres => n * 8.0 * 8.0,
        // The hierarchy (BENCHMARKS.md §10), the finest matrix's f32 copy (8 bytes per
        // entry) and the Krylov vectors.
        Solver::Amg => {
            // Against the finest matrix: below it with constants alone (0.46–0.64
            // Brookshaw, 0.05–0.17 2FD); where the hierarchy carries 2FD's parity patterns
            // (an unjittered square or cubic lattice, where they are null; in 2D also a
            // jittered lattice with an isotropic K; both only at θ dt of 300 paper steps or
            // more, [`may_keep_patterns`]), operator complexity
            // 1.9 (2D), 3.0 (3D). In 2D the multi-vector setup's transients (the smoothed P
            // with a column per vector, A P, the QR per aggregate) set the peak: about 5×
            // A's bytes beyond A itself (measured 2026-12-25: the n = 256 ring at 1305× the
            // limit, 505 MB against A's 76 MB; 1e6 particles with jitter 0.1 at 10⁴×,
            // 7.35 GB against 1.16 GB).
            let hierarchy = match (two_fd && may_keep_patterns(scene, spacing), dim) {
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

/// Replaces the implicit parts of `est` (made by [`memory`] for `scene`) with those of
/// `solver`.
pub(super) fn replace_solver(scene: &Scene, est: &mut super::Estimate, solver: Solver) {
    let support = scene.kernel.radius() * scene.hfact;
    let parts = memory(
        scene,
        Some(solver),
        est.particles,
        est.spacing,
        est.neighbours,
        support,
    );
    for (what, b) in parts {
        if let Some(part) = est.memory.iter_mut().find(|(w, _)| *w == what) {
            part.1 = b;
        }
    }
}

/// Whether a 2FD run's hierarchy may keep the lattice's parity patterns. The hierarchy keeps
/// an offered pattern whose Rayleigh quotient xᵀAx / xᵀDx is low against the smoother
/// (`sph_sparse::AmgOptions`), which takes a θ dt far past the explicit limit: the mass
/// matrix C keeps every vector's quotient near C / (C + θ dt |L_aa|).
/// - On an unjittered square or cubic lattice the patterns are null vectors of L, kept
///   where the quotient is at most 0.1 of the smoother's lower end: measured at n = 64,
///   between 474 and 1422 paper steps θ dt / (C h²/κ) with K = I (not at 474) and between
///   593 and 1778 on the ring.
/// - In 2D with an isotropic K they are kept where the system is stiffer still (the
///   stepper's stiff rule, `amg_options_for`) on a lattice with jitter up to 0.15 (at 0.2
///   and 0.3 never, even at 10⁴×) or a particle file, whose order is unknown.
///
/// Both are judged against the paper's step C h²/κ (docs/theory.md §5, an estimate of the
/// limit) at 300 of them, a margin of 2–5 below the smallest ratio measured to keep them; κ
/// is K's largest diagonal entry. A k(x) I may be stiff anywhere, so it counts as stiff. A K
/// that depends on the field (K(T), the radiation and dust models) or has no scalar form (a
/// tensor expression) counts as stiff on an unjittered lattice and never under the stiff
/// rule, which the stepper turns off for them (`amg_options_for`; a hierarchy rebuilt at
/// every Picard iterate would pay the patterns' setup each time).
fn may_keep_patterns(scene: &Scene, spacing: f64) -> bool {
    use crate::scene::{ConductivitySpec, Stepper};
    let Stepper::Implicit { theta, .. } = scene.stepper else {
        return false;
    };
    let null = scene.particle_file.is_none()
        && scene.lattice.jitter == 0.0
        && matches!(scene.lattice.lattice, Lattice::Square | Lattice::Cubic);
    let stiff_rule = scene.dim == 2
        && match &scene.particle_file {
            Some(_) => true,
            None => scene.lattice.lattice == Lattice::Square && scene.lattice.jitter <= 0.15,
        };
    if !null && !stiff_rule {
        return false;
    }
    let h = scene.hfact * spacing;
    let dt = scene.dt.unwrap_or(scene.every);
    let ratio = |kappa: f64| {
        let paper = crate::step::timestep::paper_coefficient(scene.operator, scene.dim)
            * h
            * h
            * scene.rho0
            * scene.c_v
            / kappa;
        theta * dt / paper
    };
    // NaN (an unknown count) counts as stiff: the estimate stays an upper bound.
    let stiff_past = |kappa: f64| {
        let r = ratio(kappa);
        r.is_nan() || r >= 300.0
    };
    match &scene.conductivity {
        // A K that depends on the field (radiation's and dust's diffusivities, K(T)) or has
        // no scalar form (a tensor expression): the stepper keeps the stiff rule off, and
        // the magnitude is unknown here, so an unjittered lattice counts as stiff.
        _ if !matches!(scene.model, crate::physics::Model::Heat) => null,
        ConductivitySpec::PorousMedium { .. } | ConductivitySpec::TensorExpression(_) => null,
        // k(x) I: a scalar K, the stiff rule on, its magnitude unknown.
        ConductivitySpec::Expression(_) => true,
        // The run's K is a scalar where a constant tensor is k I (`run::system`); the ring's
        // azimuthal K reaches κ_∥ on each axis.
        spec => {
            let t = spec.tensor(scene.dim);
            let largest = t.0[..scene.dim].iter().fold(0.0f64, |m, &k| m.max(k));
            let isotropic = !matches!(spec, ConductivitySpec::Azimuthal { .. })
                && t.scalar(scene.dim).is_some();
            (null || (stiff_rule && isotropic)) && stiff_past(largest)
        }
    }
}
