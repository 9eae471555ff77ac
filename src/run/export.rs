//! `sphdiff matrix`: the assembled operator of a scene's initial state as Matrix Market
//! files, so that the system can be handed to SciPy, PETSc or one's own code.

use super::{conductivity, initial_field, particles, setup_error, system};
use crate::assemble::{capacity, operator_l, Csc};
use crate::error::{Error, Result};
use crate::operator::Context;
use crate::output::matrix_market::{write_dense, write_sparse, write_vector};
use crate::output::write_atomically;
use crate::scene::Scene;
use std::path::{Path, PathBuf};

/// What [`export_matrix`] wrote.
#[derive(Clone, Debug)]
pub struct MatrixExport {
    /// Particles (the order of rows and columns).
    pub n: usize,
    /// Stored entries of L.
    pub nnz: usize,
    /// The files written.
    pub files: Vec<PathBuf>,
}

/// Writes `L.mtx`, `capacity.mtx`, `T0.mtx`, `positions.mtx` and a `README.md` stating the
/// convention into `dir` (created): C dT/dt = L T with C = diag(m c_v) (so m du/dt = L T),
/// for the scene's
/// particles, operator, path, kernel and K at its initial field.
///
/// # Errors
/// A scene with `[operator] monotone = true` has no matrix (the limiter is nonlinear): bad
/// input at `operator.monotone`. Setup errors as for a run; assembly and I/O errors.
pub fn export_matrix(scene: &Scene, dir: &Path) -> Result<MatrixExport> {
    if scene.monotone {
        return Err(Error::Scene(scene.error(
            "operator",
            "monotone",
            "the flux limiter is nonlinear in T, so the limited operator has no matrix; export with monotone = false",
        )));
    }
    let p = particles(scene).map_err(|e| setup_error(scene, e))?;
    let source = conductivity(scene, &p)?;
    let t0 = initial_field(scene, &p);
    let sys = system(scene, &p, source);
    let k = sys.conductivity_at(&t0)?;
    let ctx = Context {
        c_v: &sys.c_v,
        artificial: scene.artificial,
        ..Context::new(&p.set, &p.neighbours, scene.kernel, &k)
    };
    let l = operator_l(scene.operator, scene.path, &ctx)?;
    let c = capacity(&ctx);
    std::fs::create_dir_all(dir)
        .map_err(|e| Error::Io(format!("cannot create {}: {e}", dir.display())))?;
    let io = |path: &Path, e: std::io::Error| Error::Io(format!("writing {}: {e}", path.display()));
    let what = format!(
        "{} ({}D {}), {} on the {} path, kernel {} at hfact {}",
        scene.name,
        scene.dim,
        scene.problem.name(),
        scene.operator,
        scene.path.as_str(),
        scene.kernel,
        scene.hfact
    );
    let files = [
        (
            "L.mtx",
            "L: C dT/dt = L T (rows and columns in particle order)",
        ),
        ("capacity.mtx", "C = diag(m c_v)"),
        ("T0.mtx", "T at t = 0"),
        (
            "positions.mtx",
            "particle positions, N x 3 (x, y, z; unused axes 0)",
        ),
    ];
    let mut written = Vec::new();
    for (name, meaning) in files {
        let path = dir.join(name);
        let comment = [meaning, what.as_str()];
        match name {
            "L.mtx" => write_sparse(&path, &l, &comment),
            "capacity.mtx" => write_sparse(&path, &Csc::diagonal_matrix(&c), &comment),
            "T0.mtx" => write_vector(&path, &t0, &comment),
            _ => write_dense(&path, p.set.len(), 3, |a, d| p.set.position(a)[d], &comment),
        }
        .map_err(|e| io(&path, e))?;
        written.push(path);
    }
    let readme = dir.join("README.md");
    write_atomically(&readme, |w| {
        w.write_all(readme_text(scene, &what).as_bytes())
    })
    .map_err(|e| io(&readme, e))?;
    written.push(readme);
    Ok(MatrixExport {
        n: p.set.len(),
        nnz: l.nnz(),
        files: written,
    })
}

fn readme_text(scene: &Scene, what: &str) -> String {
    let frozen = if matches!(
        scene.conductivity,
        crate::scene::ConductivitySpec::PorousMedium { .. }
    ) {
        "\nK depends on T here (porous medium): L is assembled with K frozen at T0, as one Picard\n\
         iterate of the implicit stepper is.\n"
    } else {
        ""
    };
    // The models evolve another u than c_v T with one c_v: say which, and that their
    // coefficient is frozen at the initial field like K(T)'s.
    let model = match scene.model {
        crate::physics::Model::Heat => "",
        crate::physics::Model::Radiation(_) => {
            "\nRadiation model: T is the radiation energy density E and u = ξ = E/ρ, so c_v = 1/ρ_a\n\
             per particle and C = diag(m_a/ρ_a); dT/dt = C⁻¹ L T is dE/dt, and ρ_a times the\n\
             snapshots' du/dt (dξ/dt). L is assembled with D = cλ(R)/(κρ) frozen at E⁰ (the flux\n\
             limiter and the opacity depend on E).\n"
        }
        crate::physics::Model::Dust(_) => {
            "\nDust model: T = (ε − 1) ρ c_s² and u = ε − 1, so c_v = 1/(ρ_a c_s²) per particle and\n\
             C = diag(m_a c_v,a); dT/dt = C⁻¹ L T is ρ_a c_s² dε/dt. L is assembled with\n\
             K = ε t_s frozen at ε⁰.\n"
        }
    };
    format!(
        "# The operator of {what}\n\n\
         Written by `sphdiff matrix`. The semi-discrete system is\n\n\
         \x20   C dT/dt = L T,    C = diag(m_a c_v,a),\n\n\
         with c_v,a the scene's c_v for heat and the model's per-particle one for radiation and\n\
         dust (below): m du/dt = L T with u = c_v T, so dT/dt = C⁻¹ L T is du/dt only where\n\
         c_v = 1, and L T is what the code's rate gives times m (up to the round-off of\n\
         summing in another order). The sign convention is the code's: L is\n\
         negative semi-definite for a stable operator (Brookshaw, 2FD), its rows sum to zero\n\
         (a constant T is steady), and a backward-Euler step of dt solves\n\
         (C − dt L) T¹ = C T⁰.\n\n\
         | file | what |\n|---|---|\n\
         | `L.mtx` | L, N × N, coordinate real general (not symmetric for the direct operator) |\n\
         | `capacity.mtx` | C, N × N diagonal |\n\
         | `T0.mtx` | the initial field T⁰, N × 1 array |\n\
         | `positions.mtx` | the particle positions, N × 3 array (x, y, z; unused axes 0) |\n\n\
         Row and column k belong to the k-th point of the snapshots (their k-th entry of every\n\
         field; the `id` array gives that particle's id, which need not be k).\n\
         Indices are 1-based (Matrix Market); values are written so that they read back bit\n\
         for bit.{frozen}{model}\n\n\
         ```python\n\
         import scipy.io\n\
         L = scipy.io.mmread(\"L.mtx\").tocsr()\n\
         C = scipy.io.mmread(\"capacity.mtx\").diagonal()\n\
         T0 = scipy.io.mmread(\"T0.mtx\").ravel()\n\
         dTdt = (L @ T0) / C      # = du/dt / c_v\n\
         ```\n"
    )
}
