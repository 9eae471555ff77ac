//! `sphdiff matrix`'s admission: like a run's, for the assembly of L and its Matrix Market
//! text instead of the steps and snapshots.

use super::{bytes, disk_available, estimate, size_key, CACHE_PART};
use crate::scene::{Scene, SceneError, Stepper};
use std::path::Path;

/// `sphdiff matrix`'s admission: the particles and the assembly of L (its entries, from the
/// same count as the implicit stepper's, and the assembly's transients) must fit the memory,
/// and the Matrix Market text (at most 48 bytes an entry of L: two indices and a value at 17
/// digits; 31 measured at 4096 particles) the disk under `out_dir`. Refused at the key that sets the size, before anything
/// is allocated or written (a 3D n = 200 scene used to start assembling 8e6 particles).
pub fn admit_matrix(
    scene: &Scene,
    out_dir: &Path,
    memory_limit: Option<f64>,
) -> Result<(), SceneError> {
    // The run's own checks of the size and the geometry first (its output is not written).
    let mut probe = scene.clone();
    probe.stepper = Stepper::Implicit {
        theta: 1.0,
        solver: Some(crate::step::implicit::Solver::Cg),
    };
    probe.every = probe.t_end;
    probe.monotone = false;
    let est = estimate(&probe);
    let (section, key) = size_key(scene);
    let n = est.particles;
    if !n.is_finite() || n < 1.0 {
        return Err(scene.error(section, key, format!("gives {n} particles")));
    }
    let need: f64 = est
        .memory
        .iter()
        .filter(|(what, _)| *what != CACHE_PART && *what != "snapshot encoding")
        .map(|(_, b)| b)
        .sum();
    let (limit, source) = super::memory_limit_of(memory_limit);
    if let Some(limit) = limit.filter(|&l| need > l) {
        return Err(scene.error(
            section,
            key,
            format!(
                "{} particles need about {} of memory to assemble L, but {} are available ({source}); use fewer particles or a larger --memory",
                super::count(n),
                bytes(need),
                bytes(limit)
            ),
        ));
    }
    let entries = est
        .memory
        .iter()
        .find(|(what, _)| *what == "assembled matrix")
        .map_or(0.0, |(_, b)| b / 16.0);
    let text = 48.0 * entries + 3.0 * 30.0 * n * scene.dim as f64 + 4096.0;
    if let Some((free, measured)) = disk_available(out_dir) {
        if text > free {
            return Err(scene.error(
                section,
                key,
                format!(
                    "the Matrix Market files of {} particles take up to {} ({} entries of L), which do not fit the {} free under {} (measured at {}); use fewer particles",
                    super::count(n),
                    bytes(text),
                    super::count(entries.round()),
                    bytes(free),
                    out_dir.display(),
                    measured.display()
                ),
            ));
        }
    }
    Ok(())
}
