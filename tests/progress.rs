//! The progress a run reports: the estimate of the time left is measured over the steps
//! alone (setup, the density solve and the spectrum estimate, is not stepping), from the
//! simulated time the stepping started at.

use sph_diffusion::run::{run_in_scratch_watched, Progress};

#[test]
fn progress_separates_setup_from_stepping() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures/scenes/sine_2d.toml");
    let scene = sph_diffusion::scene::load(std::path::Path::new(path)).unwrap();
    let mut seen: Vec<Progress> = Vec::new();
    let (summary, _, _) = run_in_scratch_watched(&scene, "progress", &mut |_| {}, &mut |p| {
        seen.push(p.clone())
    })
    .unwrap();
    assert_eq!(seen.len(), summary.steps, "one report per step");
    for (i, p) in seen.iter().enumerate() {
        assert_eq!(p.time_start, 0.0, "a fresh run steps from t = 0");
        // Stepping began after setup, so its clock can only be behind the run's.
        assert!(p.stepping_wall <= p.wall, "step {i}: {p:?}");
        assert!(p.stepping_wall > 0.0, "step {i}: {p:?}");
        if i > 0 {
            assert!(
                p.stepping_wall >= seen[i - 1].stepping_wall,
                "step {i}: {p:?}"
            );
        }
    }
    // Setup (density, 40 Lanczos rate evaluations, the first snapshot) takes measurable
    // time before the first step: the wall clock is ahead of the stepping clock by it.
    let first = &seen[0];
    assert!(first.wall - first.stepping_wall > 0.0, "{first:?}");
}
