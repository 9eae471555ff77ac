//! `sphdiff matrix`: the Matrix Market files a user hands to SciPy. SciPy (in the CI venv)
//! reads them back, and dT/dt = C⁻¹ L T0 computed there reproduces the code's own rate on the
//! same particles; a scene with no matrix is refused as bad input.

use sph_diffusion::run::{conductivity, initial_field, particles, system};
use std::process::Command;

mod common;

use common::process::{bin, outcome, scene, temp};

/// dT/dt from the library for the scene at `path` (the run's own particles, field and
/// system), with the largest neighbour count.
fn library_rate(path: &std::path::Path) -> (Vec<f64>, usize) {
    let sc = sph_diffusion::scene::load(path).unwrap();
    let p = particles(&sc).unwrap();
    let source = conductivity(&sc, &p).unwrap();
    let t0 = initial_field(&sc, &p);
    let mut sys = system(&sc, &p, source);
    let mut out = vec![0.0; t0.len()];
    sys.dtdt(&t0, &mut out).unwrap();
    let longest = (0..p.set.len())
        .map(|a| p.neighbours.of(a).len())
        .max()
        .unwrap();
    (out, longest)
}

fn check_scene(path: &std::path::Path, dir: &std::path::Path, python: &std::path::Path) {
    let out = dir.join(path.file_stem().unwrap());
    let (code, stdout, stderr) = outcome(
        bin()
            .arg("matrix")
            .arg(path)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap(),
    );
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("L is"), "{stdout}");
    let readme = std::fs::read_to_string(out.join("README.md")).unwrap();
    assert!(readme.contains("C dT/dt = L T"), "{readme}");
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/read_matrix.py");
    let (code, read, err) = outcome(
        Command::new(python)
            .arg(&script)
            .arg(&out)
            .output()
            .unwrap(),
    );
    assert_eq!(code, 0, "{}: {err}", path.display());
    let (want, longest) = library_rate(path);
    let rows: Vec<(f64, f64)> = read
        .lines()
        .map(|l| {
            let mut it = l.split(' ').map(|x| x.parse::<f64>().unwrap());
            (it.next().unwrap(), it.next().unwrap())
        })
        .collect();
    assert_eq!(rows.len(), want.len());
    // Two summation orders of the same real sum: the rate pair by pair, SciPy over the row
    // of L. For 2FD each entry of L is itself a sum over the shared neighbours of a and b, so
    // a row collects up to (N_ngb + 1)² products, each rounded by a few ε: the difference is
    // bounded by 2 (N_ngb + 1)² ε times the scale Σ |L_ab| |T_b| / C_a, plus the same again
    // for the cancellation inside the entries that |L| does not show (a factor 2).
    let bound = 4.0 * ((longest + 1) as f64).powi(2) * f64::EPSILON;
    let mut worst = 0.0f64;
    for (a, ((got, scale), want)) in rows.iter().zip(&want).enumerate() {
        let err = (got - want).abs();
        assert!(
            err <= bound * scale,
            "{} particle {a}: C⁻¹ L T0 = {got:e}, rate {want:e}, |diff| {err:e} > {:e}",
            path.display(),
            bound * scale
        );
        worst = worst.max(err / (bound * scale).max(f64::MIN_POSITIVE));
    }
    println!("{}: worst error / bound {worst:.3e}", path.display());
}

#[test]
fn scipy_reads_the_matrix_back_and_it_reproduces_the_rate() {
    let Some(python) = common::python::ci_python("scipy") else {
        return;
    };
    let dir = temp("matrix");
    let fixtures = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes");
    // 2FD with an anisotropic ring K, Brookshaw with a harmonic-mean two-material k, a 1D
    // sine, and a jittered 2D set whose T comes from a particle file.
    for name in [
        "ring",
        "two_material_brookshaw_harmonic_n128",
        "sine_1d",
        "custom_file",
    ] {
        check_scene(&fixtures.join(format!("{name}.toml")), &dir, &python);
    }
    // The direct operator's L is not symmetric: the general format carries it.
    let direct = scene(
        &dir,
        &std::fs::read_to_string(fixtures.join("sine_2d.toml"))
            .unwrap()
            .replace(
                "name = \"two_first_derivatives\"",
                "name = \"direct_second_derivative\"",
            ),
    );
    assert!(std::fs::read_to_string(&direct)
        .unwrap()
        .contains("direct_second_derivative"));
    check_scene(&direct, &dir, &python);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_monotone_scene_has_no_matrix_and_is_refused_as_bad_input() {
    let dir = temp("matrix_monotone");
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/scenes/ring.toml"
    ))
    .unwrap();
    let sc = scene(
        &dir,
        &text.replace("[operator]", "[operator]\nmonotone = true"),
    );
    let (code, _, err) = outcome(
        bin()
            .arg("matrix")
            .arg(&sc)
            .arg("--out")
            .arg(dir.join("out"))
            .output()
            .unwrap(),
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("operator.monotone") && err.contains("no matrix"),
        "{err}"
    );
    assert!(
        !dir.join("out").exists(),
        "nothing is written for a refused scene"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
