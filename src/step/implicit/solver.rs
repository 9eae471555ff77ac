//! Which linear solver an implicit step uses, and the stepper's settings.

use crate::operator::OperatorName;
use sph_sparse::AmgOptions;
use std::fmt;
use std::str::FromStr;

/// The linear solver for C − θ dt L.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Solver {
    /// Sparse LLᵀ (faer, AMD ordering): SPD systems.
    Cholesky,
    /// Sparse LU with partial pivoting (faer): any non-singular system.
    Lu,
    /// Jacobi-preconditioned conjugate gradients: SPD systems.
    Cg,
    /// Jacobi-preconditioned MINRES: symmetric, possibly indefinite systems.
    Minres,
    /// Conjugate gradients preconditioned by smoothed-aggregation multigrid: SPD systems at
    /// sizes where Cholesky fills in too much.
    Amg,
    /// BiCGStab preconditioned by ILU(0): any non-singular system (the direct operator at
    /// sizes LU cannot reach).
    Bicgstab,
}

impl Solver {
    /// The solver the operator's properties call for (module notes).
    pub fn automatic(op: OperatorName) -> Solver {
        let p = op.properties();
        match (p.symmetric, p.negative_semidefinite) {
            (true, true) => Solver::Cholesky,
            (true, false) => Solver::Minres,
            (false, _) => Solver::Lu,
        }
    }

    /// The scene-file spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Solver::Cholesky => "cholesky",
            Solver::Lu => "lu",
            Solver::Cg => "cg",
            Solver::Minres => "minres",
            Solver::Amg => "amg",
            Solver::Bicgstab => "bicgstab",
        }
    }

    /// Whether the solver iterates (reports iterations and a tolerance-level residual).
    pub fn iterative(self) -> bool {
        matches!(
            self,
            Solver::Cg | Solver::Minres | Solver::Amg | Solver::Bicgstab
        )
    }

    /// Whether a step must first build something from the matrix (a factor or a
    /// preconditioner other than Jacobi): a factor is kept while dt and K stay, a
    /// preconditioner while K does.
    pub fn needs_setup(self) -> bool {
        !matches!(self, Solver::Cg | Solver::Minres)
    }

    /// The preconditioner, as `summary.json` names it: `none` for the direct solvers.
    pub fn preconditioner(self) -> &'static str {
        match self {
            Solver::Cholesky | Solver::Lu => "none",
            Solver::Cg | Solver::Minres => "jacobi",
            Solver::Amg => "amg",
            Solver::Bicgstab => "ilu0",
        }
    }

    /// Why `op` cannot use this solver, if it cannot: Cholesky, CG and MINRES need a symmetric
    /// matrix, which the direct operator's is not (they used to pass `check` and fail at the
    /// first step, or converge to a wrong answer); the AMG preconditioner is built for an SPD
    /// system (L symmetric negative semi-definite). For a symmetric but indefinite L, Cholesky
    /// and CG are left to fail at the step where they meet an indefinite matrix:
    /// Español–Revenga's system is SPD while θ dt λ₊ < 1, and a run at such a dt is legitimate.
    pub fn refusal(self, op: OperatorName) -> Option<String> {
        let p = op.properties();
        let needs_symmetric = matches!(self, Solver::Cholesky | Solver::Cg | Solver::Minres);
        if needs_symmetric && !p.symmetric {
            return Some(format!(
                "{self} needs a symmetric matrix, and {op}'s C − θ dt L is not symmetric; use bicgstab or lu"
            ));
        }
        // A symmetric L with growing modes (Español–Revenga) is judged at the step's dt, as
        // for Cholesky and CG ([`Solver::indefinite_at`]).
        (self == Solver::Amg && !p.symmetric).then(|| {
            format!(
                "the amg preconditioner needs a symmetric positive definite system, and {op}'s C − θ dt L is not symmetric; use bicgstab or lu"
            )
        })
    }

    /// Why this solver cannot take a θ-step of `dt` whose largest growth rate is
    /// `lambda_plus` (None: no growing mode): C − θ dt L is positive definite only while
    /// θ dt λ₊ < 1, and Cholesky, CG and AMG-CG need it so.
    pub fn indefinite_at(self, theta: f64, dt: f64, lambda_plus: Option<f64>) -> Option<String> {
        let lp = lambda_plus?;
        let spd_only = matches!(self, Solver::Cholesky | Solver::Cg | Solver::Amg);
        (spd_only && theta * dt * lp >= 1.0).then(|| {
            format!(
                "{self} needs C − θ dt L positive definite, which it is only for θ dt λ₊ < 1, and here θ dt λ₊ = {:.4e} (a growing mode λ₊ = {lp:.4e}); use minres or lu, or dt < {:.4e}",
                theta * dt * lp,
                1.0 / (theta * lp)
            )
        })
    }
}

impl fmt::Display for Solver {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Solver {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "cholesky" => Ok(Solver::Cholesky),
            "lu" => Ok(Solver::Lu),
            "cg" => Ok(Solver::Cg),
            "minres" => Ok(Solver::Minres),
            "amg" => Ok(Solver::Amg),
            "bicgstab" => Ok(Solver::Bicgstab),
            _ => Err(format!(
                "unknown solver `{s}`; expected cholesky, lu, cg, minres, amg or bicgstab"
            )),
        }
    }
}

/// Whether the automatic choice may take ILU(0)-BiCGStab for the non-symmetric system of a
/// θ-step of `dt` with largest growth rate `lambda_plus` (None: no growing mode): past
/// θ dt λ₊ = ½ a growing mode makes it indefinite, where BiCGStab diverges (tests/amg.rs),
/// and LU stays the choice at any size.
pub fn bicgstab_converges(theta: f64, dt: f64, lambda_plus: Option<f64>) -> bool {
    lambda_plus.is_none_or(|lp| theta * dt * lp < 0.5)
}

/// Settings of the implicit stepper.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImplicitOptions {
    /// θ ∈ [½, 1]: 1 backward Euler (L-stable, first order), ½ Crank–Nicolson (second order).
    pub theta: f64,
    /// `None`: [`Solver::automatic`].
    pub solver: Option<Solver>,
    /// Krylov solvers: stop at ‖b − A x‖₂ ≤ tolerance ‖b‖₂.
    pub tolerance: f64,
    /// Krylov solvers: iteration limit per solve.
    pub max_iterations: usize,
    /// Krylov solvers: apply L through the operator's rate instead of the assembled matrix.
    pub matrix_free: bool,
    /// Direct solvers: a relative residual above this is reported as a failed solve (a
    /// backward-stable factorisation gives ~ε cond(A), far below it).
    pub direct_residual_limit: f64,
    /// K(T): Picard iterations stop when max |ΔT| ≤ picard_tolerance · max |T|.
    pub picard_tolerance: f64,
    /// K(T): Picard iteration limit per step.
    pub max_picard: usize,
    /// Automatic choice only: when the symbolic analysis predicts a Cholesky factor with more
    /// than this many entries per entry of A's lower triangle, CG is used instead. Measured
    /// (`examples/implicit_speed.rs`, 3D Brookshaw): at fill 273 a solve with the reused
    /// factor costs more than a whole CG solve, and the factor takes 66× CG's memory; in 2D
    /// the fill stays below 50 up to 1e6 particles and Cholesky wins by 10×. Above it the
    /// automatic choice is AMG-CG.
    pub max_fill: f64,
    /// Automatic choice only: above this many particles a non-symmetric system is solved by
    /// ILU(0)-BiCGStab instead of LU (whose factor of the 2D direct operator took 4 GB at
    /// 2.6e5 particles and did not fit beyond).
    pub max_lu_particles: usize,
    /// The AMG hierarchy's settings; `None`: [`amg_options_for`] the operator and K.
    pub amg: Option<AmgOptions>,
}

impl Default for ImplicitOptions {
    fn default() -> Self {
        ImplicitOptions {
            theta: 1.0,
            solver: None,
            tolerance: 1e-12,
            max_iterations: 10_000,
            matrix_free: false,
            direct_residual_limit: 1e-8,
            picard_tolerance: 1e-10,
            max_picard: 50,
            max_fill: 200.0,
            max_lu_particles: 100_000,
            amg: None,
        }
    }
}

/// The AMG settings for an operator. 2FD's matrix has low-energy modes that are not smooth
/// (the lattice's parity modes, which its two-hop stencil barely sees, docs/theory.md §3):
/// aggregation of constants cannot represent them, so the smoother must damp them down to
/// low energies (on an unjittered lattice at large dt the hierarchy carries them instead,
/// `near_null.rs`). A degree-3 Chebyshev smoother over [λ/100, λ] took 26 iterations where
/// degree 2 over [λ/30, λ] took 39 (2D, 1.6e4 particles, dt = 100× the explicit limit,
/// BENCHMARKS.md §10). Brookshaw's first-neighbour matrix is a plain Laplacian-like
/// matrix: degree 2 gives 17 iterations.
///
/// In 3D, 2FD's two-hop rows are mostly weak couplings: the hierarchy and its smoother are
/// built without those below 10⁻³ √(a_ii a_jj) (48% of the entries), which halves the
/// cycle's bytes for 1–5 more iterations and takes 0.63–0.77× the time per step at 100× and
/// 10⁴× the explicit limit (BENCHMARKS.md §10). In 2D (30% of the entries) the iterations
/// grew about as much as the bytes fell (0.87–0.95× at 100×, 1.02–1.13× at 10⁴×), and
/// Brookshaw's 39% in 3D cost it 3 iterations for no time: they keep every entry.
///
/// In 2D, where the system is stiff (`AmgOptions::STIFF_SYSTEM`: from θ dt about 900× the
/// explicit limit), 2FD keeps the lattice's parity patterns up to 2× the smoother's lower end
/// (`stiff_near_null_quotient`): on a lattice with jitter 0.1 and K = I that halves the
/// iterations at 10³× and 10⁴× the limit (1e6 particles at 10⁴×: 36 against 67) for about
/// the same time per step, 2.2–3.6× the setup and operator complexity 1.9 (BENCHMARKS.md
/// §10). In 3D they cost 3.2× the time per step for 61 against 84 iterations, and in 1D it was
/// not measured: both keep the constant alone. These are the settings for an isotropic K;
/// the implicit stepper turns the stiff rule off for an anisotropic one
/// ([`amg_options_for`]) and for a K(T), whose hierarchy is rebuilt at every Picard iterate.
pub fn amg_options(op: OperatorName, dim: usize) -> AmgOptions {
    let mut options = AmgOptions::default();
    if op == OperatorName::TwoFirstDerivatives {
        options.smoother_degree = 3;
        options.smoother_lower = 0.01;
        if dim == 3 {
            options.drop_tolerance = 1e-3;
        } else if dim == 2 {
            options.stiff_near_null_quotient = Some(2.0);
        }
    }
    options
}

/// [`amg_options`] for a system assembled with `k`. With an anisotropic K the stiff rule is
/// off: on the ring (κ_⊥ = 0, n = 128, jitter 0.1, just above the switch) the patterns gave
/// 98 against 97 iterations for 4× the hierarchy's bytes and 1.15–2× the time per step.
pub fn amg_options_for(
    op: OperatorName,
    dim: usize,
    k: &crate::conductivity::Conductivity,
) -> AmgOptions {
    let mut options = amg_options(op, dim);
    if k.scalar().is_none() {
        options.stiff_near_null_quotient = None;
    }
    options
}
