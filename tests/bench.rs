//! `sphdiff bench`: the table a user reads (every requested operator with fast, reference and
//! their ratio; scaling exponents for two sizes; memory per particle), and clear errors.

mod common;

use common::process::run;

/// The number in the last column of a markdown row.
fn last_number(row: &str) -> f64 {
    row.trim_end_matches('|')
        .rsplit('|')
        .next()
        .unwrap()
        .trim()
        .parse()
        .unwrap_or_else(|_| panic!("no number at the end of `{row}`"))
}

#[test]
fn bench_prints_every_operator_with_ratio_and_exponents() {
    let o = common::process::bin()
        .args([
            "bench",
            "--dim",
            "2",
            "--n",
            "400,1600",
            "--runs",
            "1",
            "--stage",
            "rate,step",
        ])
        .output()
        .unwrap();
    common::process::assert_success("sphdiff bench", &o);
    // Each size's rows reach stderr as that size ends, before the table: a run stopped in
    // its last size keeps the others.
    let progress = String::from_utf8_lossy(&o.stderr);
    for n in ["N = 400 timed", "N = 1600 timed"] {
        assert!(progress.contains(n), "{n} not in: {progress}");
    }
    let all = String::from_utf8_lossy(&o.stdout);
    let (table, rest) = all
        .split_once("Scaling exponent")
        .unwrap_or_else(|| panic!("no scaling exponents: {all}"));
    for op in [
        "brookshaw",
        "espanol_revenga",
        "direct_second_derivative",
        "two_first_derivatives",
    ] {
        // A rate row at each size, with a positive fast/reference ratio in the last column.
        let rows: Vec<&str> = table
            .lines()
            .filter(|l| l.starts_with(&format!("| rate | {op} |")))
            .collect();
        assert_eq!(rows.len(), 2, "{op}: {table}");
        for r in rows {
            assert!(last_number(r) > 0.0, "{r}");
        }
        assert!(
            table.contains(&format!("| step | {op} RK2 step |")),
            "{table}"
        );
        // Its exponent over the two sizes (the value depends on the machine; it is a number).
        let line = rest
            .lines()
            .find(|l| l.starts_with(&format!("| rate | {op} |")))
            .unwrap_or_else(|| panic!("{op}: no exponent in {rest}"));
        assert!(last_number(line).is_finite(), "{line}");
    }
    assert!(rest.contains("bytes/particle"), "{rest}");
    // The machine's peaks, measured in the same run, and each rate row's fractions of them.
    assert!(
        table.contains("memory bandwidth: STREAM triad") && table.contains("floating-point peak:"),
        "{table}"
    );
    let rate = table
        .lines()
        .find(|l| l.starts_with("| rate | brookshaw |"))
        .unwrap();
    assert_eq!(rate.matches("%)").count(), 2, "{rate}");
    // The memory table counts the cache a default run takes, so it is the larger figure.
    let row = rest
        .lines()
        .find(|l| l.starts_with("| brookshaw | "))
        .unwrap_or_else(|| panic!("{rest}"));
    let cells: Vec<f64> = row
        .split('|')
        .filter_map(|c| c.trim().parse::<f64>().ok())
        .collect();
    assert!(cells.len() == 4 && cells[2] > cells[0], "{row}");
}

#[test]
fn bench_refuses_bad_flags_with_status_2() {
    for (args, says) in [
        (vec!["bench", "--dim", "4"], "--dim"),
        (vec!["bench", "--n", "abc"], "--n"),
        (vec!["bench", "--n", "2"], "--n"),
        (vec!["bench", "--operator", "nope"], "unknown operator"),
        (vec!["bench", "--stage", "nope"], "unknown stage"),
        (vec!["bench", "--kernel", "nope"], "--kernel"),
        (vec!["bench", "--runs", "0"], "--runs"),
        // A support wider than half the lattice: refused before the setup (it was found
        // after it, with exit 1).
        (
            vec!["bench", "--dim", "2", "--n", "1e3", "--hfact", "10"],
            "more than half the 31.6 particles along a side",
        ),
        // A support that does not reach the next particle (M4 at 0.4: 0.8 spacings).
        (
            vec![
                "bench", "--dim", "2", "--n", "1024", "--hfact", "0.4", "--jitter", "0",
            ],
            "not beyond the particle spacing",
        ),
        // One that barely does: the lattice's density solve fails, as bad input (exit 1
        // before, with h driven to 1e-33).
        (
            vec![
                "bench", "--dim", "2", "--n", "1024", "--hfact", "0.5", "--stage", "rate",
                "--runs", "1",
            ],
            "raise --hfact",
        ),
        // Two sizes of one lattice (32²) were timed twice, their scaling NaN.
        (
            vec!["bench", "--dim", "2", "--n", "1000,1024"],
            "give the same lattice, 32^2 = 1024 particles",
        ),
    ] {
        let os: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_ref()).collect();
        let (code, err) = run(&os);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
}
