//! What a bounded model's run does at its bounds, through the binary: radiation runs the
//! monotone 2FD by default (as dust does), an unlimited run whose E leaves its initial range
//! says so, and an implicit run near free streaming says that its front outruns c·t.

mod common;

use common::cli::{
    assert_bad_input, assert_ok, fixture_text, read_summary, sphdiff, utf8, TempDir,
};

/// The 1D radiation front with an edge far narrower than the spacing (σ = 0.001 against
/// 0.0156): unlimited 2FD overshoots E = 1 there by 3%.
fn sharp_front(extra: &str) -> String {
    format!(
        "{}[initial]\nsigma = 0.001\n{extra}",
        fixture_text("models/radiation_front_1d")
    )
}

use common::cli::summary_warnings as warnings;

#[test]
fn radiation_is_monotone_by_default_and_an_unlimited_overshoot_is_warned() {
    let dir = TempDir::new("radiation_bounds");
    let default = dir.write("default.toml", &sharp_front(""));
    let o = sphdiff(dir.path(), &["run", utf8(&default), "--out", "default"]);
    assert_ok("default", &o);
    let s = read_summary(&dir.join("default"));
    assert_eq!(s["monotone"], true, "{s}");
    // The limiter keeps every stage within its neighbourhood's range: E ≤ its initial
    // maximum to round-off (1e-12 of it, the warning's own slack).
    let initial_max = 1.0;
    assert!(
        s["field_max"].as_f64().unwrap() <= initial_max * (1.0 + 1e-12),
        "{s}"
    );
    assert!(warnings(&s).is_empty(), "{s}");

    let unlimited = dir.write(
        "unlimited.toml",
        &sharp_front("[operator]\nmonotone = false\n"),
    );
    let o = sphdiff(dir.path(), &["run", utf8(&unlimited), "--out", "unlimited"]);
    assert_ok("unlimited", &o);
    let s = read_summary(&dir.join("unlimited"));
    assert!(s["field_max"].as_f64().unwrap() > 1.01, "{s}");
    let said: Vec<String> = warnings(&s)
        .into_iter()
        .filter(|w| w.contains("E left its initial range"))
        .collect();
    assert_eq!(said.len(), 1, "{s}");
    assert!(said[0].contains("monotone = true"), "{}", said[0]);
}

#[test]
fn an_implicit_run_near_free_streaming_says_its_front_outruns_light() {
    let dir = TempDir::new("radiation_implicit");
    let said = |fixture: &str, name: &str| {
        let text = format!(
            "{}[time]\nstepper = \"implicit\"\ndt = 0.01\nt_end = 0.05\n",
            fixture_text(fixture)
        );
        let scene = dir.write(&format!("{name}.toml"), &text);
        let o = sphdiff(dir.path(), &["run", utf8(&scene), "--out", name]);
        assert_ok(name, &o);
        warnings(&read_summary(&dir.join(name)))
            .iter()
            .filter(|w| w.contains("does not keep the front within c·t"))
            .count()
    };
    // The front into a thin medium streams freely (|F|/(cE) = 0.994 at its edge); the
    // optically thick sine mode (R ≤ 0.01) does not, and is not warned about.
    assert_eq!(said("models/radiation_front_1d", "front"), 1);
    assert_eq!(said("models/radiation_diffusion_1d", "thick"), 0);
}

#[test]
fn the_pulse_form_names_the_sine_mode_key_it_does_not_use() {
    let dir = TempDir::new("pulse_wave");
    let text = format!(
        "{}[initial]\nform = \"pulse\"\nwave = [1]\n",
        fixture_text("models/radiation_diffusion_1d")
    );
    let scene = dir.write("pulse.toml", &text);
    let o = sphdiff(dir.path(), &["check", utf8(&scene)]);
    let line = assert_bad_input("pulse with wave", &o);
    assert!(line.contains("initial.wave"), "{line}");
    assert!(line.contains("not used with form = \"pulse\""), "{line}");
}
