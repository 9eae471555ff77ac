//! `sphdiff verify --junit FILE` read back by a JUnit parser (junitparser, in the CI venv).

use std::process::Command;

mod common;

use common::cases::{temp_root, write_case};

/// `--junit FILE`: one test case per gate (and one for a case that stopped with an error),
/// failures naming the metric, value, threshold and reason, expected failures as skipped.
/// junitparser (in the CI venv) must read the document back to the same verdicts and the
/// totals it declares must be the counts of its test cases.
#[test]
fn junit_has_a_test_case_per_gate_that_a_junit_parser_reads_back() {
    let root = temp_root("junit");
    let cases = root.join("cases");
    // 2FD on the square lattice: C = 1.7185.
    write_case(
        &cases,
        "a_holds",
        "metric = \"c_dt\"\nmin = 1.70\nmax = 1.73\nreason = \"linear analysis\"\n\n\
         [[gates]]\nmetric = \"c_dt\"\nmax = 1.2\nexpected_failure = true\nreason = \"the <paper> & its table\"\n",
    );
    write_case(
        &cases,
        "b_fails",
        "metric = \"c_dt\"\nmax = 1.2\nreason = \"too strict\"\n\n\
         [[gates]]\nmetric = \"c_dt\"\nmin = 1.0\nexpected_failure = true\nreason = \"wrongly marked\"\n",
    );
    // A case whose kind stops with an error (an unknown operator).
    std::fs::write(
        cases.join("c_error.toml"),
        "name = \"c_error\"\nstudy = \"test\"\nquick = true\nkind = \"spectrum\"\n\
         params = { operator = \"nonesuch\", kernel = \"m4\", lattice = \"square\", hfact = 1.2, n = 16 }\n\n\
         [[gates]]\nmetric = \"c_dt\"\nmax = 2.0\nreason = \"unused\"\n",
    )
    .unwrap();
    let junit = root.join("ci/junit.xml");
    let o = Command::new(env!("CARGO_BIN_EXE_sphdiff"))
        .args(["verify", "--cases"])
        .arg(&cases)
        .arg("--out")
        .arg(root.join("out"))
        .arg("--junit")
        .arg(&junit)
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(1),
        "two unexpected gates and an error"
    );
    let xml = std::fs::read_to_string(&junit).unwrap();
    // Five gates and one case error: six test cases; three failures (the failing gate, the
    // expected failure that passes, and the errored case's gate, which has no value to
    // judge), one skipped (the expected failure that fails), one error.
    assert_eq!(xml.matches("<testcase ").count(), 6, "{xml}");
    assert_eq!(xml.matches("<testsuite ").count(), 3, "{xml}");
    assert!(
        xml.contains("tests=\"6\" failures=\"3\" errors=\"1\" skipped=\"1\""),
        "{xml}"
    );
    assert!(
        xml.contains("c_dt = 1.718542e0 against max 1.2e0: fails the gate (too strict)"),
        "{xml}"
    );
    assert!(xml.contains("the &lt;paper&gt; &amp; its table"), "{xml}");

    let Some(python) = common::python::ci_python("junitparser") else {
        return;
    };
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/read_junit.py");
    let read = Command::new(&python)
        .arg(&script)
        .arg(&junit)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&read.stdout);
    assert!(
        read.status.success(),
        "junitparser could not read it:\n{stdout}{}",
        String::from_utf8_lossy(&read.stderr)
    );
    let lines: Vec<Vec<&str>> = stdout.lines().map(|l| l.split('\t').collect()).collect();
    let verdict = |suite: &str, nth: usize| -> (&str, &str) {
        let rows: Vec<&Vec<&str>> = lines.iter().filter(|l| l[0] == suite).collect();
        (rows[nth][2], rows[nth][3])
    };
    assert_eq!(verdict("a_holds", 0).0, "pass", "{stdout}");
    let (kind, message) = verdict("a_holds", 1);
    assert_eq!(kind, "skipped", "{stdout}");
    assert!(message.contains("the <paper> & its table"), "{stdout}");
    assert_eq!(verdict("b_fails", 0).0, "failure", "{stdout}");
    let (kind, message) = verdict("b_fails", 1);
    assert_eq!(kind, "failure", "{stdout}");
    assert!(message.contains("an expected failure passes"), "{stdout}");
    let (kind, message) = verdict("c_error", 0);
    assert_eq!(kind, "error", "{stdout}");
    assert!(message.contains("nonesuch"), "{stdout}");
    let (kind, message) = verdict("c_error", 1);
    assert_eq!(kind, "failure", "{stdout}");
    assert!(message.contains("c_dt = missing"), "{stdout}");
    // The totals the document declares (read from its attributes) are its own counts.
    assert!(stdout.contains("totals 6 3 1 1"), "{stdout}");
    let _ = std::fs::remove_dir_all(&root);
}

/// A gate that runs nothing passes nothing: an empty `--cases` directory (a mistyped path in
/// CI) and a `--quick` that selects no case exit 2, where they reported "0 passed, 0 failed"
/// with exit 0.
#[test]
fn verify_with_no_case_to_run_is_bad_input() {
    let root = temp_root("no_cases");
    let empty = root.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let slow = root.join("slow");
    std::fs::create_dir_all(&slow).unwrap();
    // One case, not marked quick.
    write_case(
        &slow,
        "a_slow",
        "metric = \"c_dt\"\nmin = 1.70\nmax = 1.73\nreason = \"linear analysis\"\n",
    );
    let text = std::fs::read_to_string(slow.join("a_slow.toml")).unwrap();
    std::fs::write(
        slow.join("a_slow.toml"),
        text.replace("quick = true", "quick = false"),
    )
    .unwrap();
    for (cases, flags, says) in [
        (&empty, vec!["--quick"], "no quick case to run"),
        (&empty, vec![], "no case to run"),
        (&slow, vec!["--quick"], "no quick case to run"),
    ] {
        let o = Command::new(env!("CARGO_BIN_EXE_sphdiff"))
            .arg("verify")
            .args(&flags)
            .arg("--cases")
            .arg(cases)
            .arg("--out")
            .arg(root.join("out"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{flags:?}: {err}");
        assert!(err.contains(says), "{flags:?}: {err}");
    }
    // The slow case runs without --quick.
    let o = Command::new(env!("CARGO_BIN_EXE_sphdiff"))
        .args(["verify", "--cases"])
        .arg(&slow)
        .arg("--out")
        .arg(root.join("out"))
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let verify = |flags: &[&str], out: &std::path::Path| {
        let o = Command::new(env!("CARGO_BIN_EXE_sphdiff"))
            .arg("verify")
            .args(flags)
            .arg("--cases")
            .arg(&slow)
            .arg("--out")
            .arg(out)
            .output()
            .unwrap();
        let text = |b: &[u8]| String::from_utf8_lossy(b).to_string();
        (o.status.code(), text(&o.stdout), text(&o.stderr))
    };
    // Named with --quick, the slow case runs as named, and the run says it is not quick.
    let (code, _, err) = verify(&["--quick", "--case", "a_slow"], &root.join("out"));
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("a_slow is not a quick case"), "{err}");
    // An --out that cannot be written is bad input before any case runs.
    std::fs::write(root.join("afile"), "").unwrap();
    let (code, out, err) = verify(&[], &root.join("afile").join("out"));
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("--out") && err.contains("is not a directory"),
        "{err}"
    );
    assert!(!out.contains("a_slow"), "a case ran: {out}");
    // So is a --junit that names a directory.
    let o = Command::new(env!("CARGO_BIN_EXE_sphdiff"))
        .args(["verify", "--cases"])
        .arg(&slow)
        .arg("--out")
        .arg(root.join("out"))
        .arg("--junit")
        .arg(&root)
        .output()
        .unwrap();
    let (said, err) = (
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
    );
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--junit") && err.contains("is a directory"),
        "{err}"
    );
    assert!(!said.contains("a_slow"), "a case ran: {said}");
    // A case without gates ran; it passed nothing, so it is not "ok".
    std::fs::write(
        slow.join("a_slow.toml"),
        text.replace("quick = true", "quick = false")
            .split("[[gates]]")
            .next()
            .unwrap(),
    )
    .unwrap();
    let (code, out, err) = verify(&[], &root.join("out"));
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("ran  a_slow"), "{out}");
}

/// A run refused as bad input (here a case file that does not parse) writes nothing, so the
/// report and JUnit file an earlier run left would read as its own, green beside exit 2:
/// they are moved aside (`report.previous.md`), and a file that is not the verifier's stays.
#[test]
fn bad_input_moves_an_earlier_runs_report_and_junit_aside() {
    let root = temp_root("stale_report");
    let cases = root.join("cases");
    write_case(
        &cases,
        "a_good",
        "metric = \"c_dt\"\nmin = 1.70\nmax = 1.73\nreason = \"linear analysis\"\n",
    );
    let (out, junit) = (root.join("out"), root.join("junit.xml"));
    let verify = || {
        Command::new(env!("CARGO_BIN_EXE_sphdiff"))
            .args(["verify", "--cases"])
            .arg(&cases)
            .arg("--out")
            .arg(&out)
            .arg("--junit")
            .arg(&junit)
            .output()
            .unwrap()
    };
    let o = verify();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let earlier = [
        out.join("report.md"),
        out.join("results.json"),
        junit.clone(),
    ];
    assert!(earlier.iter().all(|f| f.is_file()));
    std::fs::write(out.join("notes.md"), "mine").unwrap();
    std::fs::write(
        cases.join("b_broken.toml"),
        "name = \"b_broken\"\nstudy = [",
    )
    .unwrap();
    let o = verify();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    // Moved aside, not lost (a mistyped --case removed a half-hour report).
    let aside = |f: &std::path::Path| {
        let name = f.file_name().unwrap().to_string_lossy().to_string();
        let (stem, ext) = name.rsplit_once('.').unwrap();
        f.with_file_name(format!("{stem}.previous.{ext}"))
    };
    for f in &earlier[..2] {
        assert!(!f.exists(), "{} stayed: {err}", f.display());
    }
    for f in &earlier {
        assert!(aside(f).is_file(), "{} not kept aside: {err}", f.display());
        assert!(err.contains(&format!("moved {} to", f.display())), "{err}");
    }
    // The JUnit file is replaced by one that says why: an error a CI reporter shows.
    let xml = std::fs::read_to_string(&junit).unwrap();
    assert!(
        xml.contains("type=\"bad input\"")
            && xml.contains("b_broken.toml")
            && !xml.contains("a_good"),
        "{xml}"
    );
    assert!(out.join("notes.md").is_file());
    // Files under those names that the verifier did not write stay: a user's report.md and
    // results.json, and a --junit that names a case file or a note.
    std::fs::write(out.join("report.md"), "my own notes").unwrap();
    std::fs::write(out.join("results.json"), "{\"mine\": 1}").unwrap();
    std::fs::write(&junit, "<x/>").unwrap();
    let o = verify();
    assert_eq!(o.status.code(), Some(2));
    for f in &earlier {
        assert!(f.is_file(), "{} was removed", f.display());
    }
    let case = cases.join("a_good.toml");
    let o = Command::new(env!("CARGO_BIN_EXE_sphdiff"))
        .args(["verify", "--cases"])
        .arg(&cases)
        .arg("--junit")
        .arg(&case)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(case.is_file(), "the case file named by --junit was removed");
    // The committed report beside the cases directory stays, even through --out.
    let committed = root.join("report.md");
    std::fs::write(
        &committed,
        "# Verification report (full)\n\nGenerated by `sphdiff verify --full`.\n",
    )
    .unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_sphdiff"))
        .args(["verify", "--cases"])
        .arg(&cases)
        .arg("--out")
        .arg(&root)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(committed.is_file(), "the committed report was removed");
    let _ = std::fs::remove_dir_all(&root);
}
