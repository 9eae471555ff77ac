//! `[physics] model`: heat, radiation or dust, each model's keys validated, and the
//! conductivity that stands for the model's K in the exact solutions (docs/theory.md §4).

use super::file::SceneFile;
use super::presets::Preset;
use super::{ConductivitySpec, Reporter, SceneError};
use crate::physics::{Dust, Limiter, Model, Opacity, Radiation, StoppingTime};

/// The largest |exponent| of the opacity law κ = κ₀ ρ^a T_r^b that a scene may give.
const MAX_OPACITY_EXPONENT: f64 = 20.0;

type Result<T> = std::result::Result<T, SceneError>;

/// The values `physics.model` takes.
const MODELS: [&str; 3] = ["heat", "radiation", "dust"];

fn unknown_model(m: &str) -> String {
    format!("unknown model `{m}`; expected heat, radiation or dust")
}

/// The model a scene asks for. The radiation_* problems are radiation, dust_diffusion is dust,
/// custom may be any, the other problems are heat; each model's keys are refused elsewhere.
pub(super) fn model(raw: &SceneFile, r: &Reporter, preset: Preset) -> Result<Model> {
    let p = &raw.physics;
    let implied = match preset {
        Preset::RadiationDiffusion | Preset::RadiationFront => Some("radiation"),
        Preset::DustDiffusion => Some("dust"),
        Preset::Custom => None,
        _ => Some("heat"),
    };
    // An unknown name is named as such first: compared with the problem's model, a typo
    // would read as a request for another model.
    if let Some(m) = p.model.as_deref() {
        if !MODELS.contains(&m) {
            return Err(r.err("physics", "model", unknown_model(m)));
        }
    }
    let name = match (p.model.as_deref(), implied) {
        (Some(m), Some(i)) if m != i => {
            return Err(r.err(
                "physics",
                "model",
                format!(
                    "problem `{}` is a {i} problem; model `{m}` runs with problem = \"custom\"",
                    preset.as_str()
                ),
            ))
        }
        (Some(m), _) => m,
        (None, i) => i.unwrap_or("heat"),
    };
    let keys: [(&str, bool, &str); 11] = [
        ("c", p.c.is_some(), "radiation"),
        ("kappa", p.kappa.is_some(), "radiation"),
        (
            "kappa_rho_exponent",
            p.kappa_rho_exponent.is_some(),
            "radiation",
        ),
        (
            "kappa_t_exponent",
            p.kappa_t_exponent.is_some(),
            "radiation",
        ),
        ("a_rad", p.a_rad.is_some(), "radiation"),
        ("limiter", p.limiter.is_some(), "radiation"),
        ("c_s", p.c_s.is_some(), "dust"),
        ("stopping_time", p.stopping_time.is_some(), "dust"),
        ("grain_density", p.grain_density.is_some(), "dust"),
        ("grain_size", p.grain_size.is_some(), "dust"),
        ("c_v", p.c_v.is_some(), "heat"),
    ];
    for (key, given, owner) in keys {
        if given && owner != name {
            return Err(r.err(
                "physics",
                key,
                format!("is a key of model = \"{owner}\"; this scene's model is {name}"),
            ));
        }
    }
    let positive = |key: &str, v: f64| {
        if v > 0.0 && v.is_finite() {
            Ok(v)
        } else {
            Err(r.err(
                "physics",
                key,
                format!("must be a positive finite number, got {v}"),
            ))
        }
    };
    // κ₀ ρ^a T_r^b overflows or underflows for exponents of hundreds (ρ = 1.0018 to the
    // power 1e300 is infinite, and the run then does nothing); opacity laws have a few.
    let exponent = |key: &str, v: f64| {
        if v.is_finite() && v.abs() <= MAX_OPACITY_EXPONENT {
            Ok(v)
        } else {
            Err(r.err(
                "physics",
                key,
                format!("must be in [−{MAX_OPACITY_EXPONENT}, {MAX_OPACITY_EXPONENT}] (opacity laws have exponents of a few: Kramers' κ ∝ ρ T^−3.5), got {v}"),
            ))
        }
    };
    Ok(match name {
        "heat" => Model::Heat,
        "radiation" => {
            let Some(c) = p.c else {
                return Err(r.err(
                    "physics",
                    "c",
                    "the radiation model needs the speed of light c in the scene's units",
                ));
            };
            let c = positive("c", c)?;
            let default_kappa = if preset == Preset::RadiationDiffusion {
                100.0
            } else {
                1.0
            };
            let opacity = Opacity {
                kappa0: positive("kappa", p.kappa.unwrap_or(default_kappa))?,
                rho_exponent: exponent("kappa_rho_exponent", p.kappa_rho_exponent.unwrap_or(0.0))?,
                t_exponent: exponent("kappa_t_exponent", p.kappa_t_exponent.unwrap_or(0.0))?,
                a_rad: positive("a_rad", p.a_rad.unwrap_or(1.0))?,
            };
            if preset == Preset::RadiationDiffusion
                && (opacity.rho_exponent != 0.0 || opacity.t_exponent != 0.0)
            {
                let key = if opacity.rho_exponent != 0.0 {
                    "kappa_rho_exponent"
                } else {
                    "kappa_t_exponent"
                };
                return Err(r.err("physics", key, "radiation_diffusion's exact solution is for a constant κ; use problem = \"custom\" for a power-law opacity"));
            }
            let limiter = match p.limiter.as_deref().unwrap_or("levermore_pomraning") {
                "levermore_pomraning" => Limiter::LevermorePomraning,
                "none" => Limiter::None,
                o => {
                    return Err(r.err(
                        "physics",
                        "limiter",
                        format!(
                            "unknown limiter `{o}`; expected levermore_pomraning or none (λ = 1/3)"
                        ),
                    ))
                }
            };
            Model::Radiation(Radiation {
                c,
                opacity,
                limiter,
            })
        }
        "dust" => {
            let c_s = positive("c_s", p.c_s.unwrap_or(1.0))?;
            let stopping = match (p.stopping_time, p.grain_density, p.grain_size) {
                (Some(_), Some(_), _) | (Some(_), _, Some(_)) => return Err(r.err(
                    "physics",
                    "stopping_time",
                    "give either stopping_time or grain_density and grain_size (Epstein), not both",
                )),
                (Some(t), None, None) => StoppingTime::Constant(positive("stopping_time", t)?),
                (None, Some(d), Some(s)) => StoppingTime::Epstein {
                    grain_density: positive("grain_density", d)?,
                    grain_size: positive("grain_size", s)?,
                },
                (None, Some(_), None) => {
                    return Err(r.err(
                        "physics",
                        "grain_density",
                        "Epstein drag needs grain_size too",
                    ))
                }
                (None, None, Some(_)) => {
                    return Err(r.err(
                        "physics",
                        "grain_size",
                        "Epstein drag needs grain_density too",
                    ))
                }
                (None, None, None) => StoppingTime::Constant(1.0),
            };
            Model::Dust(Dust { c_s, stopping })
        }
        o => return Err(r.err("physics", "model", unknown_model(o))),
    })
}

/// The K that the exact solutions read for a radiation or dust scene: D = c/(3κρ₀) (the
/// optically thick limit) and η = t_s c_s² (∂ε/∂t = ∇·(η ε ∇ε) at constant ρ); the run's K
/// comes from the model itself.
pub(super) fn equivalent_conductivity(model: &Model, rho0: f64) -> Option<ConductivitySpec> {
    match model {
        Model::Heat => None,
        Model::Radiation(rad) => Some(ConductivitySpec::Isotropic(
            rad.c / (3.0 * rad.opacity.kappa(rho0, 1.0) * rho0),
        )),
        Model::Dust(d) => Some(ConductivitySpec::PorousMedium {
            eta: d.stopping_time(rho0) * d.c_s * d.c_s,
        }),
    }
}
