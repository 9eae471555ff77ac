//! Verification cases written by the tests: a scratch root with a `cases/` directory, and a
//! `spectrum` case (2FD on a 16 × 16 square lattice, C = 1.7185) with the gates given.

/// A fresh scratch root for `tag` with an empty `cases/` directory in it.
pub fn temp_root(tag: &str) -> std::path::PathBuf {
    let root = std::env::temp_dir().join(format!("sphdiff_verify_{tag}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(root.join("cases")).unwrap();
    root
}

/// Writes `DIR/NAME.toml`: a quick `spectrum` case of study `test` with the `[[gates]]`
/// table `gate` (TOML text, more tables may follow it).
pub fn write_case(dir: &std::path::Path, name: &str, gate: &str) {
    std::fs::write(
        dir.join(format!("{name}.toml")),
        format!(
            "name = \"{name}\"\nstudy = \"test\"\nquick = true\nkind = \"spectrum\"\n\
             params = {{ operator = \"two_first_derivatives\", kernel = \"m4\", lattice = \"square\", hfact = 1.2, n = 16 }}\n\n[[gates]]\n{gate}"
        ),
    )
    .unwrap();
}
