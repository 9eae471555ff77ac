//! `custom` scenes: expressions for T, K and the exact solution, and particle files.

mod common;

use sph_diffusion::run::Summary;
use sph_diffusion::scene::{parse, Scene};

fn run(scene: &Scene, tag: &str) -> (Summary, Vec<f64>, Vec<[f64; 3]>) {
    let (s, p, t) = common::try_run(scene, &format!("custom_{tag}")).unwrap();
    let pos = (0..p.set.len()).map(|a| p.set.position(a)).collect();
    (s, t, pos)
}

fn dir() -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("sphdiff_custom_files_{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// An exact solution that is not finite at some particle leaves every error norm out, with a
/// warning: an l∞ over the finite particles alone (f64::max drops a NaN) would read as a
/// measurement.
#[test]
fn an_exact_solution_that_is_nan_somewhere_gives_no_error_norms() {
    for (tag, exact) in [("half", "sqrt(x - 0.5)"), ("all", "sqrt(-1)")] {
        let scene = parse(
            "c.toml",
            &format!(
                "name = \"c\"\ndim = 2\nproblem = \"custom\"\n[particles]\nn = 16\nbox = [[0.0, 1.0], [0.0, 1.0]]\n\
                 [initial]\nexpression = \"1 + sin(2*pi*x)\"\nexact = \"{exact}\"\n[time]\nt_end = 0.001\n"
            ),
        )
        .unwrap();
        let (s, _, _) = run(&scene, &format!("nan_exact_{tag}"));
        assert!(
            s.l1.is_none() && s.l2.is_none() && s.linf.is_none(),
            "{exact}: l1 {:?} l2 {:?} linf {:?}",
            s.l1,
            s.l2,
            s.linf
        );
        assert!(
            s.warnings
                .iter()
                .any(|w| w.contains("exact solution is not finite")),
            "{exact}: {:?}",
            s.warnings
        );
    }
}

#[test]
fn expressions_reproduce_the_sine_preset_bit_for_bit() {
    // The same plane wave under the same tensor, once as the `sine` preset and once as
    // expressions: same particles, same K, same T₀ (both evaluate sin(2π(x + y)) the same
    // way up to the expression's own arithmetic), so the errors agree to round-off.
    let preset = parse("p.toml", "name = \"p\"\ndim = 2\nproblem = \"sine\"\n[particles]\nn = 32\n[conductivity]\ntensor = [[1.0, 0.2], [0.2, 0.5]]\n[time]\nt_end = 0.01\n").unwrap();
    let custom = parse(
        "c.toml",
        "name = \"c\"\ndim = 2\nproblem = \"custom\"\n[particles]\nn = 32\nbox = [[0.0, 1.0], [0.0, 1.0]]\n\
         [conductivity]\ntensor_expression = [[\"1\", \"0.2\"], [\"0.2\", \"0.5\"]]\n\
         [initial]\nexpression = \"1 + sin(2*pi*x + 2*pi*y)\"\nexact = \"1 + sin(2*pi*x + 2*pi*y) * exp(-4*pi^2*(1 + 0.4 + 0.5)*t)\"\n[time]\nt_end = 0.01\n",
    )
    .unwrap();
    let (a, ta, _) = run(&preset, "preset");
    let (b, tb, _) = run(&custom, "expr");
    assert_eq!(a.steps, b.steps);
    let diff = common::max_abs_diff(&ta, &tb);
    // T₀ differs by the rounding of the two ways of forming the phase (a few ulp of 2π·2);
    // the stable linear scheme carries that difference without growth.
    assert!(diff < 1e-12, "fields differ by {diff:e}");
    let (la, lb) = (a.l1.unwrap(), b.l1.unwrap());
    assert!((la - lb).abs() < 1e-12, "l1 {la:e} vs {lb:e}");
    println!("sine preset vs custom expressions: l1 {la:.6e} / {lb:.6e}, max |ΔT| {diff:.1e}");
}

#[test]
fn a_particle_file_gives_the_same_run_as_its_lattice() {
    // Write the square lattice of a custom expression scene to a file with its T column; the
    // file scene must give the same field bit for bit (same positions, masses, T₀, order).
    let expr_scene = "name = \"e\"\ndim = 2\nproblem = \"custom\"\n[particles]\nn = 24\nbox = [[0.0, 1.0], [0.0, 1.0]]\n\
                      [conductivity]\nk_expression = \"0.01 * (1 + 0.5 * sin(2 * pi * x))\"\n\
                      [initial]\nexpression = \"1 + exp(-((x - 0.5)^2 + (y - 0.5)^2) / 0.02)\"\n[time]\nt_end = 0.2\n";
    let a = parse("e.toml", expr_scene).unwrap();
    let (sa, ta, pa) = run(&a, "lattice");
    let d = dir();
    let (set, _) = a.lattice.build().unwrap();
    let mut text = String::from("# x y m T\nx y m T\n");
    for i in 0..set.len() {
        let x = set.position(i);
        let t0 = 1.0 + (-((x[0] - 0.5).powi(2) + (x[1] - 0.5).powi(2)) / 0.02).exp();
        text.push_str(&format!(
            "{:?} {:?} {:?} {:?}\n",
            x[0], x[1], set.mass[i], t0
        ));
    }
    std::fs::write(d.join("lattice.txt"), text).unwrap();
    let file_scene =
        "name = \"f\"\ndim = 2\nproblem = \"custom\"\n[particles]\nfile = \"lattice.txt\"\nbox = [[0.0, 1.0], [0.0, 1.0]]\n\
         [conductivity]\nk_expression = \"0.01 * (1 + 0.5 * sin(2 * pi * x))\"\n[time]\nt_end = 0.2\n";
    let b = parse(d.join("f.toml").to_str().unwrap(), file_scene).unwrap();
    let (sb, tb, pb) = run(&b, "file");
    assert_eq!(sa.n_particles, sb.n_particles);
    assert_eq!(pa, pb, "particle order differs");
    assert_eq!(ta, tb, "fields differ");
    assert_eq!(sa.energy_final, sb.energy_final);
    // And the expression is really used: a constant k (its value at the origin) gives another field.
    let constant = parse(
        "k.toml",
        &expr_scene.replace(
            "k_expression = \"0.01 * (1 + 0.5 * sin(2 * pi * x))\"",
            "k = 0.01",
        ),
    )
    .unwrap();
    let (_, tc, _) = run(&constant, "constant");
    let diff = common::max_abs_diff(&ta, &tc);
    assert!(diff > 1e-4, "k_expression had no effect ({diff:e})");
}

#[test]
fn bad_custom_scenes_and_particle_files_are_refused_clearly() {
    let d = dir();
    let scene = |body: &str| {
        format!("name = \"b\"\ndim = 2\nproblem = \"custom\"\n[particles]\nfile = \"bad.txt\"\nbox = [[0.0, 1.0], [0.0, 1.0]]\n[time]\nt_end = 1.0\n{body}")
    };
    let cases: &[(&str, &str, &str)] = &[
        (
            "x y m T\n0.1 0.1 0.25 1\n0.6 0.1 0.25\n",
            "",
            "bad.txt:3: 3 columns",
        ),
        (
            "0.1 0.1 0.25 1\n0.6 0.1 0.25 nan\n",
            "",
            "bad.txt:2: `nan` is not finite",
        ),
        (
            "0.1 0.1 0.25 1\n0.6 0.1 0 1\n",
            "",
            "bad.txt:2: mass 0 must be positive",
        ),
        (
            "0.1 0.1 0.25 1\n0.1 0.1 0.25 2\n",
            "",
            "lines 1 and 2 have the same position",
        ),
        ("0.1 1.5 0.25 1\n", "", "outside the box"),
        (
            "0.1 0.1 0.25 1\n0.6 abc 0.25 1\n",
            "",
            "`abc` is not a number",
        ),
        // Named columns in another order were read by position (T as m, m as T).
        (
            "x y T m\n0.1 0.1 1 0.25\n",
            "",
            "bad.txt:1: the header `x y T m` is not the column order x y m [T]",
        ),
        (
            "0.1 0.1 0.25 1 7\n",
            "",
            "bad.txt:1: expected 3 or 4 columns (x y m [T]), found 5",
        ),
        ("# nothing\n", "", "no particles"),
        ("0.1 0.1 0.25\n", "", "needs an initial field"),
        // T given two ways: the file's column won silently.
        (
            "0.1 0.1 0.25 1\n",
            "[initial]\nexpression = \"5\"\n",
            "initial.expression: conflicts with the particle file's T column",
        ),
        // An axis the scene does not have read as 0 at every particle, silently.
        (
            "0.1 0.1 0.25\n",
            "[initial]\nexpression = \"1 + sin(z)\"\n",
            "initial.expression: at character 9: `z` is 0 at every particle of a 2D scene",
        ),
    ];
    for (file, body, want) in cases {
        std::fs::write(d.join("bad.txt"), file).unwrap();
        let err = parse(d.join("b.toml").to_str().unwrap(), &scene(body))
            .unwrap_err()
            .to_string();
        assert!(err.contains(want), "{want:?} not in: {err}");
        assert!(err.contains("b.toml:"), "no scene line in: {err}");
    }
    // A lattice key beside a file makes no particles: refused, where it passed silently.
    std::fs::write(d.join("bad.txt"), "0.1 0.1 0.25 1\n").unwrap();
    let with_n = scene("").replace("[particles]\n", "[particles]\nn = 32\n");
    let err = parse(d.join("b.toml").to_str().unwrap(), &with_n)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("particles.n: has no effect with particles.file"),
        "{err}"
    );
    // A byte-order mark before the header (as Windows editors save) is not part of it.
    std::fs::write(d.join("bad.txt"), "\u{feff}x y m T\n0.1 0.1 0.25 1\n").unwrap();
    let sc = parse(d.join("b.toml").to_str().unwrap(), &scene("")).unwrap();
    assert!(sc.particle_file.is_some());
    let expr = |init: &str| {
        format!("name = \"b\"\ndim = 2\nproblem = \"custom\"\n[initial]\nexpression = \"{init}\"\n[time]\nt_end = 1.0\n")
    };
    let err = parse("b.toml", &expr("1 + foo")).unwrap_err().to_string();
    assert!(
        err.contains("b.toml:5: initial.expression: at character 5: unknown name `foo`"),
        "{err}"
    );
    let err = parse("b.toml", &expr("1 + t")).unwrap_err().to_string();
    assert!(err.contains("unknown name `t`"), "{err}");
    let no_t_end = "name = \"b\"\ndim = 2\nproblem = \"custom\"\n[initial]\nexpression = \"1\"\n";
    assert!(parse("b.toml", no_t_end)
        .unwrap_err()
        .to_string()
        .contains("time.t_end"));
    let preset_with_expr =
        "name = \"b\"\ndim = 2\nproblem = \"ring\"\n[initial]\nexpression = \"1\"\n";
    assert!(parse("b.toml", preset_with_expr)
        .unwrap_err()
        .to_string()
        .contains("for `custom` scenes"));
    // A tensor expression of the wrong shape is refused with the scene, at its key and line
    // (it was found at the first particle evaluated, as `K at particle 0`).
    let err = parse(
        "b.toml",
        "name = \"b\"\ndim = 2\nproblem = \"custom\"\n[conductivity]\ntensor_expression = [[\"1\", \"0\", \"0\"], [\"0\", \"1\"]]\n[initial]\nexpression = \"1\"\n[time]\nt_end = 1.0\n",
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("b.toml:5: conductivity.tensor_expression: expected a 2×2 matrix of expressions (one row per axis), got 2 row(s) of [3, 2] entries"),
        "{err}"
    );
    // A tensor expression that is indefinite somewhere is refused at run time naming the particle.
    let indefinite = parse(
        "b.toml",
        "name = \"b\"\ndim = 2\nproblem = \"custom\"\n[particles]\nn = 16\n[conductivity]\ntensor_expression = [[\"1\", \"2*x\"], [\"2*x\", \"1\"]]\n[initial]\nexpression = \"1\"\n[time]\nt_end = 1.0\n",
    )
    .unwrap();
    let err = match common::try_run(&indefinite, "custom_indef") {
        Ok(_) => panic!("an indefinite K was accepted"),
        Err(e) => e.to_string(),
    };
    assert!(
        err.contains("K at particle") && err.contains("positive semi-definite"),
        "{err}"
    );
}
