//! `sphdiff verify` fails on unexpected results and says which case, metric, threshold and
//! value; an expected failure that passes is unexpected too.

use std::process::Command;

fn verify(cases: &std::path::Path, out: &std::path::Path) -> (i32, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_sphdiff"))
        .args(["verify", "--cases"])
        .arg(cases)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into(),
        String::from_utf8_lossy(&o.stderr).into(),
    )
}

fn write_case(dir: &std::path::Path, name: &str, gate: &str) {
    std::fs::write(
        dir.join(format!("{name}.toml")),
        format!(
            "name = \"{name}\"\nstudy = \"test\"\nquick = true\nkind = \"spectrum\"\n\
             params = {{ operator = \"two_first_derivatives\", kernel = \"m4\", lattice = \"square\", hfact = 1.2, n = 16 }}\n\n[[gates]]\n{gate}"
        ),
    )
    .unwrap();
}

#[test]
fn gates_pass_fail_and_expected_failures_are_judged() {
    let root = std::env::temp_dir().join(format!("sphdiff_verify_test_{}", std::process::id()));
    let cases = root.join("cases");
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(&cases).unwrap();
    // 2FD on the square lattice: C = 1.7185 (the exact spectrum).
    write_case(
        &cases,
        "a_holds",
        "metric = \"c_dt\"\nmin = 1.70\nmax = 1.73\nreason = \"linear analysis\"\n",
    );
    let (code, out, _) = verify(&cases, &root.join("out"));
    assert_eq!(code, 0, "{out}");
    assert!(out.contains("1 passed, 0 failed"), "{out}");
    let report = std::fs::read_to_string(root.join("out/report.md")).unwrap();
    assert!(report.contains("| a_holds | c_dt | 1.7185e0 |"), "{report}");

    write_case(
        &cases,
        "b_fails",
        "metric = \"c_dt\"\nmax = 1.2\nreason = \"the paper's table\"\n",
    );
    let (code, out, err) = verify(&cases, &root.join("out"));
    assert_eq!(code, 1);
    assert!(out.contains("1 passed, 1 failed"), "{out}");
    assert!(
        err.contains("case b_fails: c_dt = 1.718")
            && err.contains("fails the gate")
            && err.contains("max Some(1.2)"),
        "{err}"
    );

    std::fs::remove_file(cases.join("b_fails.toml")).unwrap();
    write_case(
        &cases,
        "c_expected",
        "metric = \"c_dt\"\nmin = 1.70\nexpected_failure = true\nreason = \"wrongly marked\"\n",
    );
    let (code, _, err) = verify(&cases, &root.join("out"));
    assert_eq!(
        code, 1,
        "an expected failure that passes must fail the suite"
    );
    assert!(err.contains("unexpectedly passes"), "{err}");
    let results: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root.join("out/results.json")).unwrap())
            .unwrap();
    assert_eq!(results.as_array().unwrap().len(), 2);

    write_case(
        &cases,
        "d_bad",
        "metric = \"c_dt\"\nreason = \"no threshold\"\n",
    );
    let (code, _, err) = verify(&cases, &root.join("out"));
    assert_eq!(code, 2);
    assert!(err.contains("has no threshold"), "{err}");
    let _ = std::fs::remove_dir_all(&root);
}
