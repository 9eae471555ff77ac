//! The cached-operator decision ([`crate::operator::cached`]): whether a run streams its
//! rate evaluations over stored pair data, from the scene and the memory budget.

use super::{bytes, Estimate};
use crate::scene::{Scene, Stepper};

/// Whether a run streams its rate evaluations over the cached operator
/// ([`crate::operator::cached`]), and why.
#[derive(Clone, Debug, PartialEq)]
pub struct CacheChoice {
    /// The cache is built.
    pub on: bool,
    /// Its predicted bytes (also when off: what it would take).
    pub bytes: f64,
    /// Why, in words, for `check` and `summary.json`.
    pub reason: String,
    /// `operator.cache = "on"` could serve this run (the fast path, a cacheable operator and
    /// K, an explicit or RKL2 stepper) within the memory limit: what `check` may suggest
    /// where the cache is off.
    pub can_serve: bool,
}

/// The name of the cached operator's part of [`Estimate::memory`].
pub const CACHE_PART: &str = "cached operator";

/// The share of the memory limit that the automatic cache may bring the run up to: the rest
/// is room for what the estimate does not count (the allocator, other processes).
pub const CACHE_BUDGET: f64 = 0.8;

/// The cache decision for `scene` with memory estimate `est` (its [`CACHE_PART`], if any,
/// is left out of the budget sum) and the limit `limit` (bytes; None where unknown). `operator.cache = on` is on wherever the
/// scene validation let it through; `auto` caches where it can serve the run's evaluations
/// and the run with it stays within [`CACHE_BUDGET`] of the limit.
pub fn cache_choice(scene: &Scene, est: &Estimate, limit: Option<f64>) -> CacheChoice {
    use crate::operator::CacheMode;
    let size = crate::operator::cached::predicted_bytes(
        scene.operator,
        scene.dim,
        est.particles,
        est.neighbours,
    );
    let nonlinear = scene.field_dependent_k();
    let refused = crate::operator::cached::refusal(
        scene.path,
        scene.operator,
        !nonlinear,
        scene.artificial.is_some(),
    );
    let implicit = matches!(scene.stepper, Stepper::Implicit { .. });
    let can_serve = refused.is_none() && !implicit;
    let off = |reason: String| CacheChoice {
        on: false,
        bytes: size,
        reason,
        can_serve,
    };
    match scene.cache {
        CacheMode::Off => return off("operator.cache = off".into()),
        CacheMode::On => {
            return CacheChoice {
                on: true,
                bytes: size,
                reason: "operator.cache = on".into(),
                can_serve,
            }
        }
        CacheMode::Auto => {}
    }
    if let Some(why) = refused {
        return off(why);
    }
    if implicit {
        return off("the implicit stepper assembles its own matrix".into());
    }
    match limit {
        Some(limit) if without_cache(est) + size > CACHE_BUDGET * limit => {
            let with = without_cache(est) + size;
            let mut choice = off(format!(
                "the run with the cache's {} would exceed {:.0}% of the {} available{}",
                bytes(size),
                100.0 * CACHE_BUDGET,
                bytes(limit),
                if with > limit {
                    format!(
                        " (it would need {}: more than the limit itself)",
                        bytes(with)
                    )
                } else {
                    String::new()
                }
            ));
            // "on" would be refused at this limit: nothing to suggest.
            choice.can_serve &= with <= limit;
            choice
        }
        _ => CacheChoice {
            on: true,
            bytes: size,
            reason: "automatic: it serves every rate evaluation and fits the memory budget".into(),
            can_serve,
        },
    }
}

/// The estimate's memory without the cached operator's part.
fn without_cache(est: &Estimate) -> f64 {
    est.memory
        .iter()
        .filter(|(what, _)| *what != CACHE_PART)
        .map(|(_, b)| b)
        .sum()
}
