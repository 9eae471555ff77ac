//! How far the spectrum estimate is from converged after 8 to 40 Lanczos iterations, against
//! 80, for each scene file given (the measurement behind `plan::SPECTRUM_ITERATIONS_CHECK` and
//! `plan::SPECTRUM_CHECK_MARGIN`):
//! `cargo run --release --example spectrum_iterations -- fixtures/scenes/*.toml`.
use sph_diffusion::run::{conductivity, initial_field, particles, system};
use sph_diffusion::step::timestep::estimate;

fn main() {
    for path in std::env::args().skip(1) {
        let text = std::fs::read_to_string(&path).unwrap();
        let scene = sph_diffusion::scene::parse(&path, &text).unwrap();
        let p = particles(&scene).unwrap();
        let t = initial_field(&scene, &p);
        let source = conductivity(&scene, &p).unwrap();
        let mut sys = system(&scene, &p, source);
        let full = estimate(&mut sys, &t, 80).unwrap().radius;
        let mut line = format!(
            "{:<45} n {:>7} rho80 {:.5e}",
            path.rsplit('/').next().unwrap(),
            t.len(),
            full
        );
        for k in [8, 12, 16, 20, 30, 40] {
            let r = estimate(&mut sys, &t, k).unwrap().radius;
            line += &format!(" {k}:{:+.2}%", 100.0 * (r / full - 1.0));
        }
        println!("{line}");
    }
}
