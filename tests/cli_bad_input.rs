//! Bad input through the built binary: every bad scene gives exit 2 with one line
//! `error: FILE:LINE: section.key: message`, and damaged values (the numeric extremes among
//! them) never crash or hang `check`.

mod common;

use common::cli::*;
use proptest::prelude::*;
use proptest::sample::Index;
use std::time::Duration;
#[allow(unused_imports)]
use std::{
    fs,
    path::{Path, PathBuf},
    process::Command,
};

// ---------------------------------------------------------------------------------------
// 3. Bad scenes
// ---------------------------------------------------------------------------------------

/// One invalid scene: a fixture with some lines replaced (or inserted after the section
/// header), the key whose line the error must point at, the `section.key` it must name
/// (`None` where a dedicated test below checks the key) and a fragment of the
/// message that shows it is the right error.
struct BadCase {
    what: &'static str,
    fixture: &'static str,
    edits: &'static [(&'static str, &'static str, &'static str)],
    at: (&'static str, &'static str),
    key: Option<&'static str>,
    says: &'static str,
}

/// A sine fixture's field-aligned K commented out, so that a `tensor` is its one form of K
/// (two forms are refused: the cases "k beside kappa_parallel" and after).
const WITHOUT_KAPPA: [(&str, &str, &str); 3] = [
    ("conductivity", "kappa_parallel", "# kappa_parallel"),
    ("conductivity", "kappa_perp", "# kappa_perp"),
    ("conductivity", "angle_deg", "# angle_deg"),
];

const BAD_CASES: &[BadCase] = &[
    BadCase {
        what: "syntax error",
        fixture: "sine_1d",
        edits: &[("kernel", "hfact", "hfact = = 1.2")],
        at: ("kernel", "hfact"),
        // A syntax error on a key's line names that key.
        key: Some("kernel.hfact"),
        says: "expected",
    },
    BadCase {
        what: "unknown key",
        fixture: "sine_1d",
        edits: &[("kernel", "name", "nmae = \"m4\"")],
        at: ("kernel", "nmae"),
        key: None, // names `nmae`, not `kernel.nmae`: see unknown_key_error_names_section_and_key
        says: "unknown field `nmae`",
    },
    BadCase {
        what: "wrong type",
        fixture: "sine_1d",
        edits: &[("particles", "n", "n = \"many\"")],
        at: ("particles", "n"),
        key: None, // names `(syntax)`: see wrong_type_error_names_the_key
        says: "invalid type",
    },
    BadCase {
        what: "n = 0",
        fixture: "sine_2d",
        edits: &[("particles", "n", "n = 0")],
        at: ("particles", "n"),
        key: Some("particles.n"),
        says: "got 0",
    },
    BadCase {
        what: "hfact = 0",
        fixture: "sine_1d",
        edits: &[("kernel", "hfact", "hfact = 0.0")],
        at: ("kernel", "hfact"),
        key: Some("kernel.hfact"),
        says: "positive",
    },
    BadCase {
        what: "negative hfact",
        fixture: "sine_1d",
        edits: &[("kernel", "hfact", "hfact = -1.2")],
        at: ("kernel", "hfact"),
        key: Some("kernel.hfact"),
        says: "positive",
    },
    BadCase {
        what: "negative kappa_parallel",
        fixture: "slab_30deg",
        edits: &[("conductivity", "kappa_parallel", "kappa_parallel = -0.01")],
        at: ("conductivity", "kappa_parallel"),
        key: Some("conductivity.kappa_parallel"),
        says: "≥ 0",
    },
    BadCase {
        what: "t_end = 0",
        fixture: "sine_1d",
        edits: &[("time", "t_end", "t_end = 0.0")],
        at: ("time", "t_end"),
        key: Some("time.t_end"),
        says: "positive",
    },
    BadCase {
        what: "non-symmetric tensor",
        fixture: "sine_2d",
        edits: &[
            WITHOUT_KAPPA[0],
            WITHOUT_KAPPA[1],
            WITHOUT_KAPPA[2],
            (
                "conductivity",
                "tensor",
                "tensor = [[1.0, 0.2], [0.3, 0.5]]",
            ),
        ],
        at: ("conductivity", "tensor"),
        key: Some("conductivity.tensor"),
        says: "symmetric",
    },
    BadCase {
        what: "indefinite tensor",
        fixture: "sine_2d",
        edits: &[
            WITHOUT_KAPPA[0],
            WITHOUT_KAPPA[1],
            WITHOUT_KAPPA[2],
            (
                "conductivity",
                "tensor",
                "tensor = [[1.0, 2.0], [2.0, 1.0]]",
            ),
        ],
        at: ("conductivity", "tensor"),
        key: Some("conductivity.tensor"),
        says: "semi-definite",
    },
    BadCase {
        what: "unknown kernel",
        fixture: "sine_2d",
        edits: &[("kernel", "name", "name = \"m7\"")],
        at: ("kernel", "name"),
        key: Some("kernel.name"),
        says: "unknown kernel `m7`",
    },
    BadCase {
        what: "unknown operator",
        fixture: "sine_2d",
        edits: &[("operator", "name", "name = \"magic\"")],
        at: ("operator", "name"),
        key: Some("operator.name"),
        says: "unknown operator `magic`",
    },
    BadCase {
        what: "unknown problem",
        fixture: "sine_2d",
        edits: &[("", "problem", "problem = \"wave\"")],
        at: ("", "problem"),
        key: Some("problem"),
        says: "unknown problem `wave`",
    },
    BadCase {
        what: "loops in 3D (its κ_⊥,eff is a 2D measure)",
        fixture: "loops",
        edits: &[("", "dim", "dim = 3")],
        at: ("", "problem"),
        key: Some("problem"),
        says: "`loops` is a 2D problem",
    },
    BadCase {
        what: "the ring in 1D",
        fixture: "ring",
        edits: &[("", "dim", "dim = 1")],
        at: ("", "problem"),
        key: Some("problem"),
        says: "set dim = 2 or 3",
    },
    BadCase {
        what: "unknown lattice",
        fixture: "sine_2d",
        edits: &[("particles", "lattice", "lattice = \"hexagon\"")],
        at: ("particles", "lattice"),
        key: Some("particles.lattice"),
        says: "unknown lattice `hexagon`",
    },
    BadCase {
        what: "angle_deg in 1D",
        fixture: "sine_1d",
        edits: &[("conductivity", "angle_deg", "angle_deg = 10.0")],
        at: ("conductivity", "angle_deg"),
        key: Some("conductivity.angle_deg"),
        says: "1D",
    },
    BadCase {
        what: "product form with a non-diagonal tensor",
        fixture: "sine_2d",
        edits: &[
            WITHOUT_KAPPA[0],
            WITHOUT_KAPPA[1],
            WITHOUT_KAPPA[2],
            (
                "conductivity",
                "tensor",
                "tensor = [[1.0, 0.2], [0.2, 0.5]]",
            ),
            ("initial", "form", "form = \"product\""),
        ],
        at: ("initial", "form"),
        key: Some("initial.form"),
        says: "diagonal",
    },
    BadCase {
        what: "rkl2 with direct_second_derivative",
        fixture: "slab_30deg_rkl2",
        edits: &[("operator", "name", "name = \"direct_second_derivative\"")],
        at: ("time", "stepper"),
        key: Some("time.stepper"),
        says: "rkl2",
    },
    BadCase {
        what: "brookshaw with anisotropic K",
        fixture: "slab_30deg",
        edits: &[("operator", "name", "name = \"brookshaw\"")],
        at: ("operator", "name"),
        key: Some("operator.name"),
        says: "anisotropic",
    },
    BadCase {
        what: "3D lattice in 2D",
        fixture: "sine_2d",
        edits: &[("particles", "lattice", "lattice = \"cubic\"")],
        at: ("particles", "lattice"),
        key: Some("particles.lattice"),
        says: "dim = 2",
    },
    BadCase {
        what: "amg preconditioner for a non-SPD operator",
        fixture: "ring_n128_implicit",
        edits: &[
            ("operator", "name", "name = \"direct_second_derivative\""),
            ("time", "solver", "solver = \"amg\""),
        ],
        at: ("time", "solver"),
        key: Some("time.solver"),
        says: "symmetric positive definite",
    },
    BadCase {
        what: "Cholesky for the non-symmetric direct operator (it used to fail at step 1)",
        fixture: "ring_n128_implicit",
        edits: &[
            ("operator", "name", "name = \"direct_second_derivative\""),
            ("time", "solver", "solver = \"cholesky\""),
        ],
        at: ("time", "solver"),
        key: Some("time.solver"),
        says: "cholesky needs a symmetric matrix",
    },
    BadCase {
        what: "CG for the non-symmetric direct operator",
        fixture: "ring_n128_implicit",
        edits: &[
            ("operator", "name", "name = \"direct_second_derivative\""),
            ("time", "solver", "solver = \"cg\""),
        ],
        at: ("time", "solver"),
        key: Some("time.solver"),
        says: "use bicgstab or lu",
    },
    BadCase {
        what: "an empty output directory (it wrote into the working directory past the guard)",
        fixture: "sine_2d",
        edits: &[("output", "dir", "dir = \"\"")],
        at: ("output", "dir"),
        key: Some("output.dir"),
        says: "is empty",
    },
    BadCase {
        what: "unknown solver",
        fixture: "ring_n128_implicit",
        edits: &[("time", "solver", "solver = \"gmres\"")],
        at: ("time", "solver"),
        key: Some("time.solver"),
        says: "amg or bicgstab",
    },
    BadCase {
        what: "unknown cache mode",
        fixture: "sine_2d",
        edits: &[("operator", "cache", "cache = \"maybe\"")],
        at: ("operator", "cache"),
        key: Some("operator.cache"),
        says: "auto, on or off",
    },
    BadCase {
        what: "cache on with the reference path",
        fixture: "sine_2d",
        edits: &[
            ("operator", "path", "path = \"reference\""),
            ("operator", "cache", "cache = \"on\""),
        ],
        at: ("operator", "cache"),
        key: Some("operator.cache"),
        says: "reference path",
    },
    BadCase {
        what: "cache on with brookshaw and K(T)",
        fixture: "barenblatt_2d",
        edits: &[
            ("operator", "name", "name = \"brookshaw\""),
            ("operator", "cache", "cache = \"on\""),
        ],
        at: ("operator", "cache"),
        key: Some("operator.cache"),
        says: "K(T)",
    },
    BadCase {
        what: "negative opacity",
        fixture: "models/radiation_diffusion_1d",
        edits: &[("physics", "kappa", "kappa = -1.0")],
        at: ("physics", "kappa"),
        key: Some("physics.kappa"),
        says: "positive",
    },
    BadCase {
        what: "dust fraction above 1",
        fixture: "models/dust_diffusion_1d",
        edits: &[("initial", "epsilon0", "epsilon0 = 1.5")],
        at: ("initial", "epsilon0"),
        key: Some("initial.epsilon0"),
        says: "dust fraction",
    },
    BadCase {
        what: "zero stopping time",
        fixture: "models/dust_diffusion_2d",
        edits: &[("physics", "stopping_time", "stopping_time = 0.0")],
        at: ("physics", "stopping_time"),
        key: Some("physics.stopping_time"),
        says: "positive",
    },
    BadCase {
        what: "a heat key in a radiation scene",
        fixture: "models/radiation_diffusion_2d",
        edits: &[("physics", "c_v", "c_v = 2.0")],
        at: ("physics", "c_v"),
        key: Some("physics.c_v"),
        says: "model = \"heat\"",
    },
    BadCase {
        what: "a conductivity in a dust scene",
        fixture: "models/dust_diffusion_1d",
        edits: &[(
            "physics",
            "stopping_time",
            "stopping_time = 1.0\n[conductivity]\nk = 2.0",
        )],
        at: ("conductivity", "k"),
        key: Some("conductivity.k"),
        says: "does not apply",
    },
    BadCase {
        what: "2D lattice in 3D",
        fixture: "sine_3d",
        edits: &[("particles", "lattice", "lattice = \"square\"")],
        at: ("particles", "lattice"),
        key: Some("particles.lattice"),
        says: "dim = 3",
    },
    BadCase {
        what: "k beside kappa_parallel (K given two ways; k used to win silently)",
        fixture: "sine_2d",
        edits: &[("conductivity", "k", "k = 1.0")],
        at: ("conductivity", "kappa_parallel"),
        key: Some("conductivity.kappa_parallel"),
        says: "conflicts with conductivity.k",
    },
    BadCase {
        what: "tensor beside k",
        fixture: "sine_2d",
        edits: &[
            WITHOUT_KAPPA[0],
            WITHOUT_KAPPA[1],
            WITHOUT_KAPPA[2],
            (
                "conductivity",
                "tensor",
                "tensor = [[1.0, 0.0], [0.0, 1.0]]",
            ),
            ("conductivity", "k", "k = 1.0"),
        ],
        at: ("conductivity", "k"),
        key: Some("conductivity.k"),
        says: "conflicts with conductivity.tensor",
    },
    BadCase {
        what: "eta on a preset whose K is not eta T",
        fixture: "sine_2d",
        edits: &[("conductivity", "eta", "eta = 2.0")],
        at: ("conductivity", "eta"),
        key: Some("conductivity.eta"),
        says: "barenblatt",
    },
    BadCase {
        what: "barenblatt with an isotropic k (it used to panic: no exact solution)",
        fixture: "barenblatt_2d",
        edits: &[
            ("conductivity", "eta", "# eta"),
            ("conductivity", "k", "k = 1.0"),
        ],
        at: ("conductivity", "k"),
        key: Some("conductivity.k"),
        says: "barenblatt's K is η T",
    },
    BadCase {
        what: "a misspelt model (it used to read as a request for another model)",
        fixture: "sine_1d",
        edits: &[("physics", "model", "model = \"radiaton\"")],
        at: ("physics", "model"),
        key: Some("physics.model"),
        says: "unknown model `radiaton`; expected heat, radiation or dust",
    },
    BadCase {
        what: "a box row of three numbers (the third was dropped silently)",
        fixture: "sine_2d",
        edits: &[("particles", "box", "box = [[0.0, 1.0, 2.0], [0.0, 1.0]]")],
        at: ("particles", "box"),
        key: Some("particles.box"),
        says: "axis 0: need [lo, hi], got 3 numbers",
    },
    BadCase {
        what: "a name with a control character (a NUL failed at the first snapshot)",
        fixture: "sine_1d",
        edits: &[("", "name", "name = \"x\\ty\"")],
        at: ("", "name"),
        key: Some("name"),
        says: "control characters",
    },
    BadCase {
        what: "a name that would hide every output file",
        fixture: "sine_1d",
        edits: &[("", "name", "name = \".hidden\"")],
        at: ("", "name"),
        key: Some("name"),
        says: "must not start with a dot",
    },
    BadCase {
        what: "a NaN amplitude (it was blamed on `problem`)",
        fixture: "sine_2d",
        edits: &[("initial", "amplitude", "amplitude = nan")],
        at: ("initial", "amplitude"),
        key: Some("initial.amplitude"),
        says: "must be finite, got NaN",
    },
    BadCase {
        what: "an initial key the ring does not read (accepted and ignored)",
        fixture: "ring",
        edits: &[("initial", "r0", "r0 = 0.01")],
        at: ("initial", "r0"),
        key: Some("initial.r0"),
        says: "is not a parameter of `ring`",
    },
    BadCase {
        what: "barenblatt's a given to the sine (accepted and ignored)",
        fixture: "sine_2d",
        edits: &[("initial", "a", "a = 2.0")],
        at: ("initial", "a"),
        key: Some("initial.a"),
        says: "is not a parameter of `sine`",
    },
    BadCase {
        what: "a harmonic mean for barenblatt's K = η T (accepted, arithmetic used)",
        fixture: "barenblatt_2d",
        edits: &[("conductivity", "mean", "mean = \"harmonic\"")],
        at: ("conductivity", "mean"),
        key: Some("conductivity.mean"),
        says: "takes the arithmetic pair mean",
    },
];

fn bad_scene_text(case: &BadCase) -> (String, usize) {
    let mut text = fixture_text(case.fixture);
    for (section, key, line) in case.edits {
        text = set_line(&text, section, key, line);
    }
    let (section, key) = case.at;
    let line = key_line(&text, section, key)
        .unwrap_or_else(|| panic!("{}: no `{key}` in [{section}]", case.what))
        + 1;
    (text, line)
}

/// Checks `check` and `run` (with and without --out) on one bad scene; returns what is
/// wrong, if anything.
fn bad_scene_problems(case: &BadCase) -> Vec<String> {
    let dir = TempDir::new("bad");
    let (text, line) = bad_scene_text(case);
    let scene = dir.write("scene.toml", &text);
    let file = utf8(&scene);
    let out = dir.join("out");
    let before = listing(dir.path());
    let prefix = match case.key {
        Some(key) => format!("error: {file}:{line}: {key}: "),
        None => format!("error: {file}:{line}: "),
    };
    let runs = [
        ("check", vec!["check", file]),
        ("run", vec!["run", file]),
        ("run --out", vec!["run", file, "--out", utf8(&out)]),
    ];
    let mut problems = Vec::new();
    for (label, args) in runs {
        let o = sphdiff(dir.path(), &args);
        let err = o.err();
        if o.code != Some(2) || err.contains('\n') || !o.stdout.is_empty() {
            problems.push(format!(
                "{label}: exit {:?}, stdout {:?}, stderr {:?}",
                o.code, o.stdout, o.stderr
            ));
        } else if !err.starts_with(&prefix) || !err[prefix.len()..].contains(case.says) {
            problems.push(format!(
                "{label}: expected `{prefix}…{}…`, got `{err}`",
                case.says
            ));
        }
        if listing(dir.path()) != before {
            problems.push(format!("{label}: wrote files: {:?}", listing(dir.path())));
        }
    }
    problems
}

/// Each bad scene: exit 2, exactly one `error: FILE:LINE: section.key: message` line on
/// stderr whose LINE is the line of the offending key, nothing on stdout, and nothing
/// written (neither `--out` nor the scene's own output dir, relative to the working dir).
#[test]
fn bad_scenes_exit_2_with_one_line_naming_file_line_and_key() {
    let mut failures = Vec::new();
    for case in BAD_CASES {
        for p in bad_scene_problems(case) {
            failures.push(format!("{} ({}): {p}", case.what, case.fixture));
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

fn single_case(case: &BadCase) {
    let problems = bad_scene_problems(case);
    assert!(
        problems.is_empty(),
        "{}:\n{}",
        case.what,
        problems.join("\n")
    );
}

/// A K expression that is negative somewhere is found when K is evaluated on the particles,
/// after `check` has printed the set: `check` and `run` exit 2 naming the key, and the run
/// writes nothing (it exited 1 and left an empty output directory).
#[test]
fn a_k_expression_negative_somewhere_is_bad_input_before_anything_is_written() {
    let dir = TempDir::new("negative-k");
    let text = fixture_text("custom_2d");
    let text = set_line(
        &text,
        "conductivity",
        "tensor_expression",
        "k_expression = \"x - 0.5\"",
    );
    let line = key_line(&text, "conductivity", "k_expression").unwrap() + 1;
    let scene = dir.write("scene.toml", &text);
    let want = format!(
        "error: {}:{line}: conductivity.k_expression: particle 0: k = ",
        utf8(&scene)
    );
    let before = listing(dir.path());
    for args in [vec!["check", utf8(&scene)], vec!["run", utf8(&scene)]] {
        let o = sphdiff(dir.path(), &args);
        let err = o.err();
        assert_eq!(o.code, Some(2), "{args:?}: {err}");
        assert!(
            err.starts_with(&want) && err.contains("must be finite and ≥ 0"),
            "{args:?}: {err}"
        );
        assert!(!err.contains("snapshots written"), "{args:?}: {err}");
        assert_eq!(listing(dir.path()), before, "{args:?} wrote files");
    }
}

#[test]
fn unknown_key_error_names_section_and_key() {
    single_case(&BadCase {
        key: Some("kernel.nmae"),
        ..BAD_CASES[1]
    });
}

#[test]
fn wrong_type_error_names_the_key() {
    single_case(&BadCase {
        key: Some("particles.n"),
        ..BAD_CASES[2]
    });
}

#[test]
fn error_line_survives_a_comment_after_the_section_header() {
    let dir = TempDir::new("header-comment");
    let text = fixture_text("sine_1d").replace("[kernel]", "[kernel]   # smoothing kernel");
    let text = set_line(&text, "kernel", "hfact", "hfact = 0.0");
    let line = key_line(&text, "kernel", "hfact").unwrap() + 1;
    let scene = dir.write("scene.toml", &text);
    let o = sphdiff(dir.path(), &["check", utf8(&scene)]);
    let err = assert_bad_input("hfact = 0 under a commented header", &o);
    let want = format!("error: {}:{line}: kernel.hfact: ", utf8(&scene));
    assert!(err.starts_with(&want), "expected `{want}…`, got `{err}`");
}

#[test]
fn tensor_errors_name_the_key_once() {
    let dir = TempDir::new("tensor-once");
    for case in &BAD_CASES[8..10] {
        let (text, _) = bad_scene_text(case);
        let scene = dir.write("scene.toml", &text);
        let o = sphdiff(dir.path(), &["check", utf8(&scene)]);
        let err = assert_bad_input(case.what, &o);
        assert_eq!(
            err.matches("conductivity").count(),
            1,
            "{}: the key should appear once: {err}",
            case.what
        );
    }
}

#[test]
fn check_of_a_huge_rkl2_super_step_finishes() {
    let dir = TempDir::new("rkl2-huge");
    let text = set_line(&fixture_text("ring_rkl2"), "time", "dt", "dt = 1e20");
    let scene = dir.write("scene.toml", &text);
    let o = sphdiff_timeout(
        dir.path(),
        &["check", utf8(&scene)],
        Duration::from_secs(30),
    );
    assert!(!o.timed_out, "check did not finish in 30 s");
    assert!(o.code == Some(0) || o.code == Some(2), "{o:?}");
}

/// Found by the mutation test below on CI: with κ_∥ = 1e308 the slab's exact solution at
/// t = 0 formed w = √(4κ·t·cos²θ) = √(∞·0) = NaN, and its image loop never ended on a NaN.
/// The exact solution now returns the step at t = 0 before forming w, its image loop is
/// bounded, and an overflowing rate (κ/h² beyond f64) is refused by `check` with exit 2
/// instead of a dt of ∞.
#[test]
fn check_of_extreme_slab_conductivity_and_time_finishes() {
    let dir = TempDir::new("slab-extreme");
    let base = fixture_text("slab_1d");
    // `check` of slab_1d with one line replaced: it must finish, and refuse the scene.
    let refusal = |file: &str, section: &str, key: &str, line: &str| -> String {
        let scene = dir.write(file, &set_line(&base, section, key, line));
        let o = sphdiff_timeout(
            dir.path(),
            &["check", utf8(&scene)],
            Duration::from_secs(30),
        );
        assert!(!o.timed_out, "check of {line} did not finish in 30 s");
        assert_bad_input(line, &o).to_string()
    };
    let err = refusal(
        "huge_k.toml",
        "conductivity",
        "kappa_parallel",
        "kappa_parallel = 1e308",
    );
    assert!(err.contains("not finite"), "{err}");
    // 4e299 snapshots do not fit any disk: a clear refusal, its sizes in short figures (it
    // printed a 290-digit one).
    let err = refusal("long.toml", "time", "t_end", "t_end = 1e300");
    let longest_number = err
        .split(|c: char| !c.is_ascii_digit())
        .map(str::len)
        .max()
        .unwrap_or(0);
    assert!(err.contains("snapshots") && longest_number < 20, "{err}");
}

/// A step count no run can reach (more than 1e12, or infinite) is refused by `check` and
/// `run` alike, naming time.dt where the scene gives it and time.t_end otherwise: `check`
/// passed them with a warning and the run went on until --max-wall stopped it.
#[test]
fn scenes_that_can_never_finish_are_refused() {
    let dir = TempDir::new("never-finish");
    let base = fixture_text("sine_2d");
    let tiny = set_line(&base, "time", "t_end", "t_end = 0.01\ndt = 1e-300");
    let endless = set_line(
        &set_line(&base, "time", "t_end", "t_end = 1e308"),
        "output",
        "every",
        "every = 1e308",
    );
    for (file, text, key) in [
        ("tiny.toml", tiny, "time.dt"),
        ("endless.toml", endless, "time.t_end"),
    ] {
        let scene = dir.write(file, &text);
        let before = listing(dir.path());
        for verb in ["check", "run"] {
            let o = sphdiff(dir.path(), &[verb, utf8(&scene)]);
            let err = assert_bad_input(file, &o).to_string();
            assert!(
                err.contains(&format!(": {key}: ")) && err.contains("more than any run can take"),
                "{verb} {file}: {err}"
            );
            assert_eq!(listing(dir.path()), before, "{verb} {file} wrote files");
        }
    }
}

// ---------------------------------------------------------------------------------------
// 8. Mutated scenes never crash or hang `check`
// ---------------------------------------------------------------------------------------

/// Fixtures that `check` handles in well under a second (1D and 2D up to the 16 384 particles
/// of ring_n128_implicit, 0.1 s): every problem's exact solution, the models and each stepper
/// (hangs in two exact solutions were found here).
const MUTATED_FIXTURES: [&str; 17] = [
    "sine_1d",
    "slab_1d",
    "barenblatt_1d",
    "slab_30deg",
    "slab_30deg_rkl2",
    "ring_rkl2",
    "sine_2d",
    "gaussian_pulse_2d",
    "barenblatt_2d",
    "ring",
    "loops",
    "custom_2d",
    "two_material_2fd_n128",
    "ring_n128_implicit",
    "models/dust_diffusion_1d",
    "models/radiation_front_1d",
    "models/radiation_pulse_2d",
];

/// Damaged values, the numeric extremes among them: every one must give exit 0 or
/// a clear exit 2 from `check`, never a panic, an abort or a hang.
const TOKENS: [&str; 15] = [
    "-1",
    "0",
    "1",
    "1e400",
    "\"x\"",
    "[1, 2]",
    "nan",
    "true",
    "-0.0",
    "1e300",
    "1e-300",
    "-1e300",
    "9223372036854775807",
    "4294967296",
    "1e308",
];

#[derive(Clone, Debug)]
enum Mutation {
    Delete(Index),
    Duplicate(Index),
    /// Replace the value of a `key = value` line by a token.
    Replace(Index, usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        any::<Index>().prop_map(Mutation::Delete),
        any::<Index>().prop_map(Mutation::Duplicate),
        (any::<Index>(), 0..TOKENS.len()).prop_map(|(i, t)| Mutation::Replace(i, t)),
    ]
}

fn apply(lines: &mut Vec<String>, m: &Mutation) {
    match m {
        Mutation::Delete(i) if !lines.is_empty() => {
            lines.remove(i.index(lines.len()));
        }
        Mutation::Duplicate(i) if !lines.is_empty() => {
            let k = i.index(lines.len());
            let line = lines[k].clone();
            lines.insert(k, line);
        }
        Mutation::Replace(i, t) => {
            let values: Vec<usize> = (0..lines.len())
                .filter(|&k| !lines[k].trim_start().starts_with('#') && lines[k].contains('='))
                .collect();
            if values.is_empty() {
                return;
            }
            let k = values[i.index(values.len())];
            let (key, rest) = lines[k].split_once('=').unwrap();
            let comment = rest.find('#').map_or("", |c| &rest[c..]);
            lines[k] = format!("{key}= {} {comment}", TOKENS[*t]);
        }
        _ => {}
    }
}

proptest! {
    #![proptest_config(common::proptest_config(Some(32)))]

    /// `check` on a damaged scene either accepts it (exit 0) or refuses it with exit 2 and
    /// one `error:` line; it never panics (exit 101) and never hangs (20 s).
    #[test]
    fn mutated_scenes_never_crash_check(
        which in 0..MUTATED_FIXTURES.len(),
        mutations in prop::collection::vec(mutation(), 1..=3),
    ) {
        let mut lines: Vec<String> =
            fixture_text(MUTATED_FIXTURES[which]).lines().map(str::to_string).collect();
        for m in &mutations {
            apply(&mut lines, m);
        }
        let text = lines.join("\n") + "\n";
        let dir = TempDir::new("mutated");
        let scene = dir.write("scene.toml", &text);
        // These fixtures check in well under a second: 20 s is a hang, and a shorter limit
        // keeps a found hang's shrinking (one limit per step) from taking the CI's hour.
        let o = sphdiff_timeout(dir.path(), &["check", utf8(&scene)], Duration::from_secs(20));
        prop_assert!(!o.timed_out, "check hung on:\n{}", text);
        prop_assert!(!o.stderr.contains("panicked"), "panic on:\n{}\n{}", text, o.stderr);
        prop_assert!(
            o.code == Some(0) || o.code == Some(2),
            "exit {:?} on:\n{}\n{}", o.code, text, o.stderr
        );
        if o.code == Some(2) {
            let err = o.err();
            prop_assert!(
                err.starts_with("error: ") && !err.contains('\n'),
                "exit 2 without one `error:` line on:\n{}\nstderr:\n{}", text, o.stderr
            );
        } else {
            prop_assert!(o.stdout.contains("particles "), "{}", o.stdout);
        }
    }
}

/// A custom initial expression that is not finite (`sqrt(-1)`) is bad input for `check` and
/// `run` alike, at its file:line, and the run writes nothing: it used to pass `check` and fail
/// the run with exit 1. (`check` has printed its estimate by then, so this is not a
/// `BAD_CASES` entry, whose stdout must be empty.)
#[test]
fn a_non_finite_initial_field_is_bad_input_before_anything_is_written() {
    let dir = TempDir::new("nan-initial");
    let text = set_line(
        &fixture_text("custom_2d"),
        "initial",
        "expression",
        "expression = \"sqrt(-1)\"",
    );
    let line = key_line(&text, "initial", "expression").unwrap() + 1;
    let scene = dir.write("scene.toml", &text);
    let want = format!("error: {}:{line}: initial.expression: ", utf8(&scene));
    let out = dir.path().join("out");
    for args in [
        vec!["check", utf8(&scene)],
        vec!["run", utf8(&scene), "--out", utf8(&out)],
    ] {
        let o = sphdiff(dir.path(), &args);
        let err = assert_bad_input(args[0], &o);
        assert!(
            err.starts_with(&want),
            "{}: expected `{want}…`, got `{err}`",
            args[0]
        );
        assert!(err.contains("must be finite everywhere"), "{err}");
    }
    assert!(!out.exists(), "the refused run created {}", out.display());
}
