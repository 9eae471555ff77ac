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

// The table of bad scenes, one per refusal (its own file: it is most of this test's lines).
#[path = "cli_bad_input/cases.rs"]
mod cases;
use cases::{BadCase, BAD_CASES};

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
    // Over an earlier run's results with --force, the refused run removes none of them (they
    // went before the particles' K was evaluated).
    let good = dir.write("good.toml", &fixture_text("custom_2d"));
    let out = dir.join("out");
    assert_ok(
        "good run",
        &sphdiff(dir.path(), &["run", utf8(&good), "--out", utf8(&out)]),
    );
    let kept = contents(&out);
    // The same scene name: its earlier outputs are the ones --force would replace.
    let bad = dir.write("bad.toml", &text);
    let o = sphdiff(
        dir.path(),
        &["run", utf8(&bad), "--out", utf8(&out), "--force"],
    );
    assert_eq!(o.code, Some(2), "{}", o.err());
    assert_eq!(
        contents(&out),
        kept,
        "the refused --force run changed the earlier results"
    );
}

#[test]
fn unknown_key_error_names_section_and_key() {
    single_case(&BadCase {
        key: Some("kernel.nmae"),
        ..BAD_CASES[1]
    });
}

/// An unknown `[section]` is named once, as a section (it read `radiation.radiation:
/// unknown field`).
#[test]
fn an_unknown_section_is_named_as_a_section() {
    let dir = TempDir::new("unknown_section");
    let text = format!("{}[radiation]\nc = 1.0\n", fixture_text("sine_1d"));
    let scene = dir.write("s.toml", &text);
    let o = sphdiff(dir.path(), &["check", utf8(&scene)]);
    let line = assert_bad_input("unknown section", &o);
    assert!(
        line.contains(": radiation: unknown section `radiation`"),
        "{line}"
    );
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

/// A scene or particle file that is not UTF-8 (Latin-1 "café" in a comment) names the line
/// and byte of the first invalid sequence; it was `(file): cannot read: stream did not
/// contain valid UTF-8`, without a line.
#[test]
fn a_file_that_is_not_utf8_names_its_line() {
    let dir = TempDir::new("not-utf8");
    let mut bytes = fixture_text("sine_1d").into_bytes();
    let line = bytes.iter().filter(|&&b| b == b'\n').count() + 1;
    bytes.extend_from_slice(b"# caf\xe9\n");
    let scene = dir.join("latin1.toml");
    fs::write(&scene, &bytes).unwrap();
    let o = sphdiff(dir.path(), &["check", utf8(&scene)]);
    let err = assert_bad_input("a Latin-1 comment", &o);
    let want = format!(
        "error: {}:{line}: (file): is not UTF-8 text: byte 6 ",
        utf8(&scene)
    );
    assert!(err.starts_with(&want), "expected `{want}…`, got `{err}`");
    // The same in a custom scene's particle file, on its second line.
    fs::write(dir.join("p.txt"), b"0.5 0.5 1 1\n0.25 0.5 1 \xff\n").unwrap();
    let custom = dir.write(
        "custom.toml",
        "name = \"c\"\ndim = 2\nproblem = \"custom\"\n[particles]\nfile = \"p.txt\"\nbox = [[0.0, 1.0], [0.0, 1.0]]\n[initial]\nexpression = \"1\"\n[time]\nt_end = 0.01\n",
    );
    let o = sphdiff(dir.path(), &["check", utf8(&custom)]);
    let err = assert_bad_input("a particle file with a 0xff byte", &o);
    assert!(err.contains("p.txt:2: is not UTF-8 text: byte 12"), "{err}");
}

/// A scene opened through a symbolic link reads a relative particle file from the link's
/// directory; where the file is missing there but sits beside the link's target, the error
/// says so (it said only "cannot read"). A plain missing file gets no such note.
#[test]
fn a_symlinked_scene_says_where_its_particle_file_is() {
    let dir = TempDir::new("symlinked");
    let target = fixture("custom_file");
    let link = dir.join("cf.toml");
    std::os::unix::fs::symlink(&target, &link).unwrap();
    let o = sphdiff(dir.path(), &["check", utf8(&link)]);
    let err = assert_bad_input("a symlinked custom scene", &o);
    assert!(
        err.contains("particles.file")
            && err.contains("is a symbolic link to")
            && err.contains("read from the link's directory"),
        "{err}"
    );
    let copy = dir.write("copy.toml", &fixture_text("custom_file"));
    let o = sphdiff(dir.path(), &["check", utf8(&copy)]);
    let err = assert_bad_input("a copied custom scene", &o);
    assert!(
        err.contains("cannot read") && !err.contains("symbolic link"),
        "{err}"
    );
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
/// instead of a dt of ∞, at its key.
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
    // Refused at the key since the scene checks K/(ρ c_v h²) (it was the spectrum estimate's
    // "not finite", without a line).
    assert!(
        err.contains("huge_k.toml:")
            && err.contains("conductivity.kappa_parallel")
            && err.contains("overflow"),
        "{err}"
    );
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
            // An explicit step is held at the stable one: the remedy is a stepper that may
            // step past it, not a longer dt.
            assert!(
                !err.contains("longer time.dt") && err.contains("\"implicit\""),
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
