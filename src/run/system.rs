//! From a scene to the system it runs: the particles, the initial field and the conductivity.

use crate::conductivity::{Conductivity, NonlinearK};
use crate::error::{Error, Result};
use crate::physics::Model;
use crate::scene::{ConductivitySpec, Scene};
use crate::setup::{prepare, Prepared};
use crate::step::{ConductivitySource, Diffusion};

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
        // The column holds the model's reported field (T, E or ε).
        return t0
            .iter()
            .zip(&p.set.rho)
            .map(|(&v, &rho)| scene.model.field(rho, v))
            .collect();
    }
    let rho_cv = scene.exact_rho_cv();
    (0..p.set.len())
        .map(|a| {
            let value = scene.problem.initial(
                p.set.position(a),
                &p.set.domain,
                &scene.conductivity,
                rho_cv,
            );
            scene.model.field(p.set.rho[a], value)
        })
        .collect()
}

/// Refuses an initial field that is not finite anywhere (a custom expression such as
/// `sqrt(-1)` or `log(x - 2)`), or outside the model's range: E < 0 for radiation, ε outside
/// [0, 1] for dust (bad input at the key that gave the field, before any step).
pub fn check_initial_bounds(scene: &Scene, p: &Prepared, t: &[f64]) -> Result<()> {
    let set = &p.set;
    let (section, key) = if set.field("T0").is_some() {
        ("particles", "file")
    } else if matches!(scene.problem, crate::scene::ProblemSpec::Custom { .. }) {
        ("initial", "expression")
    } else {
        ("", "problem")
    };
    if let Some(a) = t.iter().position(|v| !v.is_finite()) {
        return Err(Error::Scene(scene.error(
            section,
            key,
            format!(
                "the initial field is {} at particle {a} at {:?}; it must be finite everywhere",
                t[a],
                &set.position(a)[..scene.dim]
            ),
        )));
    }
    let Some((lo, hi, what)) = scene.model.bounds() else {
        return Ok(());
    };
    let Some(a) = (0..set.len()).find(|&a| {
        let v = scene.model.primary(set.rho[a], t[a]);
        !(lo..=hi).contains(&v)
    }) else {
        return Ok(());
    };
    Err(Error::Scene(scene.error(
        section,
        key,
        format!(
            "{what}; particle {a} at {:?} has {} = {:e}",
            &set.position(a)[..scene.dim],
            scene.model.primary_name(),
            scene.model.primary(set.rho[a], t[a])
        ),
    )))
}

/// Builds the conductivity of a scene on its particles.
pub fn conductivity(scene: &Scene, p: &Prepared) -> Result<ConductivitySource> {
    let set = &p.set;
    let n = set.len();
    let dim = scene.dim;
    match scene.model {
        Model::Heat => {}
        Model::Radiation(r) => return Ok(ConductivitySource::Radiation(r)),
        Model::Dust(d) => return Ok(ConductivitySource::Dust(d)),
    }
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
        ConductivitySpec::Expression(ref e) => ConductivitySource::Fixed(
            Conductivity::isotropic_field(
                (0..n).map(|a| e.eval(set.position(a), 0.0)).collect(),
                dim,
                scene.mean,
            )
            .map_err(|err| at_key(scene, "k_expression", err))?,
        ),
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
                .collect::<Result<Vec<_>>>()
                .map_err(|err| at_key(scene, "tensor_expression", err))?;
            ConductivitySource::Fixed(
                Conductivity::tensor_field(tensors)
                    .map_err(|err| at_key(scene, "tensor_expression", err))?,
            )
        }
        ref spec => {
            let t = spec.tensor(dim);
            match t.scalar(dim) {
                Some(k) => ConductivitySource::Fixed(Conductivity::isotropic(n, dim, k)?),
                None => ConductivitySource::Fixed(Conductivity::constant_tensor(n, t)?),
            }
        }
    })
}

/// An expression's K that fails at some particle is bad input: the error names the scene's
/// line and key (`conductivity.k_expression`), so `run` exits 2 as `check` does.
fn at_key(scene: &Scene, key: &str, err: crate::error::Error) -> crate::error::Error {
    let text = err.to_string();
    let text = text.strip_prefix("conductivity: ").unwrap_or(&text);
    crate::error::Error::Scene(scene.error("conductivity", key, text.to_string()))
}

/// The system a run of `scene` steps on the prepared particles `p` with conductivity
/// `source`: the operator, path, kernel, c_v, artificial conductivity and the monotone
/// limiter's options, as the scene sets them (`check` measures on the same one).
pub fn system<'a>(scene: &Scene, p: &'a Prepared, source: ConductivitySource) -> Diffusion<'a> {
    let mut sys = Diffusion::new(
        scene.operator,
        scene.path,
        &p.set,
        &p.neighbours,
        scene.kernel,
        source,
        scene.c_v,
        scene.artificial,
    );
    sys.c_v = scene.model.specific_heat(&p.set, scene.c_v);
    sys.model = scene.model;
    sys.monotone = scene.monotone;
    sys.limiter_passes = scene.limiter_passes;
    sys.checkerboard_damping = scene.checkerboard_damping;
    sys
}
