//! `[conductivity]`: the one form of K a scene gives, its pair mean and artificial
//! conductivity (split from `resolve.rs`, which calls it).

use super::file::{ConductivitySection, SceneFile};
use super::presets::Preset;
use super::resolve::non_negative;
use super::{ConductivitySpec, Reporter, SceneError};
use crate::conductivity::{validated, Mean};
use crate::operator::ArtificialConductivity;

type Result<T> = std::result::Result<T, SceneError>;

/// `[conductivity]`: K, the pair mean and artificial conductivity.
pub(super) fn conductivity(
    raw: &SceneFile,
    r: &Reporter,
    preset: Preset,
    dim: usize,
) -> Result<(ConductivitySpec, Mean, Option<ArtificialConductivity>)> {
    let c = &raw.conductivity;
    one_form_of_k(c, r, preset)?;
    if dim == 1 && c.angle_deg.is_some() {
        return Err(r.err(
            "conductivity",
            "angle_deg",
            "has no meaning in 1D (the field direction is x)",
        ));
    }
    let conductivity = if let Some(m) = &c.tensor {
        let t = validated(m, dim, "K").map_err(|e| {
            let msg = match e {
                crate::Error::Conductivity(m) => m,
                other => other.to_string(),
            };
            r.err("conductivity", "tensor", msg)
        })?;
        ConductivitySpec::Tensor(t)
    } else if let Some(k) = c.k {
        ConductivitySpec::Isotropic(non_negative(r, "conductivity", "k", k)?)
    } else {
        preset.conductivity(c, dim, r)?
    };
    if let Some(eta) = c.eta {
        non_negative(r, "conductivity", "eta", eta)?;
    }
    // barenblatt's K = η T takes the arithmetic mean: the harmonic one vanishes next to T = 0
    // and freezes a porous-medium front (docs/theory.md §6.6), so asking for it is refused
    // (it used to be accepted and ignored).
    let porous = matches!(conductivity, ConductivitySpec::PorousMedium { .. });
    let mean = match (c.mean.as_deref(), porous) {
        (Some("arithmetic"), _) | (None, true) => Mean::Arithmetic,
        (Some("harmonic") | None, false) => Mean::Harmonic,
        (Some("harmonic"), true) => {
            return Err(r.err(
                "conductivity",
                "mean",
                "barenblatt's K = η T takes the arithmetic pair mean: the harmonic one vanishes next to T = 0 and would freeze the front (docs/theory.md §6.6)",
            ))
        }
        (Some(o), _) => {
            return Err(r.err(
                "conductivity",
                "mean",
                format!("unknown mean `{o}`; expected harmonic or arithmetic"),
            ))
        }
    };
    let artificial = match c.artificial_conductivity {
        Some(a) => Some(ArtificialConductivity {
            alpha: non_negative(r, "conductivity", "artificial_conductivity", a.alpha)?,
            v_sig: non_negative(r, "conductivity", "artificial_conductivity", a.v_sig)?,
        }),
        None => None,
    };

    Ok((conductivity, mean, artificial))
}

/// K is given one way: a constant `tensor`, an isotropic `k`, a `custom` scene's expression, or
/// the preset's own parameters (κ_∥, κ_⊥ and the angle; barenblatt's η). A second form would
/// be dropped without a word (a `k` beside `kappa_parallel` used to run isotropic), so it is
/// refused, naming both keys; so is a preset parameter on a preset that has no use for it.
fn one_form_of_k(c: &ConductivitySection, r: &Reporter, preset: Preset) -> Result<()> {
    let forms = [
        ("tensor", c.tensor.is_some()),
        ("k", c.k.is_some()),
        ("k_expression", c.k_expression.is_some()),
        ("tensor_expression", c.tensor_expression.is_some()),
    ];
    let parameters = [
        ("kappa_parallel", c.kappa_parallel.is_some()),
        ("kappa_perp", c.kappa_perp.is_some()),
        ("angle_deg", c.angle_deg.is_some()),
        ("eta", c.eta.is_some()),
    ];
    let given = |keys: &[(&'static str, bool)]| -> Vec<&'static str> {
        keys.iter().filter(|k| k.1).map(|k| k.0).collect()
    };
    let (forms, parameters) = (given(&forms), given(&parameters));
    if let [first, second, ..] = forms[..] {
        return Err(r.err(
            "conductivity",
            second,
            format!("conflicts with conductivity.{first}: give K one way"),
        ));
    }
    if let (Some(form), Some(parameter)) = (forms.first(), parameters.first()) {
        return Err(r.err(
            "conductivity",
            parameter,
            format!("conflicts with conductivity.{form}, which gives K on its own"),
        ));
    }
    if preset == Preset::Barenblatt {
        if let Some(key) = forms.first().or(parameters.iter().find(|&&k| k != "eta")) {
            return Err(r.err(
                "conductivity",
                key,
                "barenblatt's K is η T (its exact solution needs it): set conductivity.eta",
            ));
        }
    } else if c.eta.is_some() {
        return Err(r.err(
            "conductivity",
            "eta",
            "applies to barenblatt (K = η T) only",
        ));
    }
    Ok(())
}

/// Whether K is isotropic (a scalar times the identity at every particle).
pub(super) fn is_isotropic(conductivity: &ConductivitySpec, dim: usize) -> bool {
    match conductivity {
        ConductivitySpec::Isotropic(_)
        | ConductivitySpec::PorousMedium { .. }
        | ConductivitySpec::Expression(_) => true,
        ConductivitySpec::TensorExpression(_) => false,
        ConductivitySpec::Tensor(t) => {
            let d = t[0];
            t[3] == 0.0 && t[4] == 0.0 && t[5] == 0.0 && (0..dim).all(|i| t[i] == d)
        }
        ConductivitySpec::FieldAligned {
            kappa_parallel,
            kappa_perp,
            ..
        }
        | ConductivitySpec::Azimuthal {
            kappa_parallel,
            kappa_perp,
        } => kappa_parallel == kappa_perp || dim == 1,
    }
}
