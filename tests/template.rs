//! `sphdiff new`'s template is written from the defaults the parser fills in: parsing it must
//! give the scene a minimal file gives, for every preset and dimension. A default changed in
//! one place and not the other (or a key the template leaves out) fails here.

use sph_diffusion::scene::{self, template};

const PRESETS: [&str; 7] = [
    "sine",
    "slab",
    "gaussian_pulse",
    "ring",
    "loops",
    "barenblatt",
    "custom",
];

/// The scene as its Debug text with where it was read from left out: the two sources
/// differ in text by construction.
fn resolved(source: &str) -> String {
    let mut s = scene::parse("scene.toml", source).unwrap_or_else(|e| panic!("{e}\n{source}"));
    s.origin = Default::default();
    format!("{s:?}")
}

#[test]
fn template_parses_to_the_defaults_of_a_minimal_file() {
    let mut checked = 0;
    for p in PRESETS {
        for dim in 1..=3 {
            let Ok(minimal) = template::minimal(p, dim) else {
                continue; // the ring is 2D or 3D, the loops 2D only
            };
            let t = template::template(p, dim).unwrap();
            assert_eq!(resolved(&t), resolved(&minimal), "{p} in {dim}D:\n{t}");
            checked += 1;
        }
    }
    // 5 presets in 3 dimensions, the ring in 2D and 3D, the loops in 2D.
    assert_eq!(checked, 18);
}

/// The keys a user looks for (compress was once missing) are written as assignments, not
/// comments, and the parser reads them: flipping one changes the scene.
#[test]
fn every_template_key_is_read_by_the_parser() {
    let t = template::template("sine", 2).unwrap();
    let keys: Vec<&str> = t
        .lines()
        .filter(|l| !l.trim_start().starts_with('#') && l.contains(" = "))
        .map(|l| l.split(" = ").next().unwrap().trim())
        .collect();
    for required in [
        "jitter", "seed", "compress", "mean", "safety", "monotone", "path",
    ] {
        assert!(
            keys.contains(&required),
            "template lacks `{required}`:\n{t}"
        );
    }
    // Flipping compress must change the scene: the key is read, not ignored.
    let flipped = t.replace("compress = false", "compress = true");
    assert_ne!(resolved(&flipped), resolved(&t));
}

/// `preset`'s template in `dim` dimensions with the lines starting with any of `drop`
/// removed and the commented example `# KEY = …` written as an assignment, parsed.
fn with_example_uncommented(preset: &str, dim: usize, drop: &[&str], key: &str) -> scene::Scene {
    let t = template::template(preset, dim).unwrap();
    let commented = format!("# {key}");
    let edited: String = t
        .lines()
        .filter(|l| !drop.iter().any(|k| l.starts_with(k)))
        .map(|l| {
            l.strip_prefix(commented.as_str())
                .map_or(l.to_string(), |rest| format!("{key}{rest}"))
        })
        .collect::<Vec<_>>()
        .join("\n");
    assert_ne!(edited, t, "{preset} in {dim}D has no `{commented}`");
    scene::parse("scene.toml", &edited)
        .unwrap_or_else(|e| panic!("{preset} in {dim}D: {e}\n{edited}"))
}

/// The sine template's commented `tensor` example is K for its own dimension: uncommented in
/// place of κ_∥ (and κ_⊥ and the angle where written), it parses to that tensor (the 1D
/// template wrote a 2 × 2 example, an error there, and a κ_⊥ that means nothing in 1D).
#[test]
fn the_tensor_example_fits_each_dimension() {
    for dim in 1..=3 {
        let t = template::template("sine", dim).unwrap();
        assert_eq!(t.contains("kappa_perp"), dim > 1, "{dim}D:\n{t}");
        let drop = ["kappa_parallel", "kappa_perp", "angle_deg"];
        let s = with_example_uncommented("sine", dim, &drop, "tensor");
        assert!(
            matches!(s.conductivity, scene::ConductivitySpec::Tensor(_)),
            "{dim}D: {:?}",
            s.conductivity
        );
    }
}

/// The same for the custom template's `tensor_expression` example (it was 2 × 2 in every
/// dimension).
#[test]
fn the_tensor_expression_example_fits_each_dimension() {
    for dim in 1..=3 {
        let s = with_example_uncommented("custom", dim, &["k = "], "tensor_expression");
        assert!(
            matches!(s.conductivity, scene::ConductivitySpec::TensorExpression(_)),
            "{dim}D: {:?}",
            s.conductivity
        );
    }
}
