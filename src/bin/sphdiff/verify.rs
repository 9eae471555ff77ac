//! `sphdiff verify`: runs the cases, writes the report, results and figures (and JUnit XML).

use std::path::PathBuf;
use std::process::ExitCode;

pub(crate) fn verify(
    quick: bool,
    full: bool,
    names: &[String],
    dir: &std::path::Path,
    out: Option<PathBuf>,
    junit: Option<PathBuf>,
) -> ExitCode {
    use sph_diffusion::verify;
    // Only `--full` over every case replaces the committed report in verification/; named
    // cases (with or without --full) and a plain run write to out/verify, as --help says.
    let committed = full && names.is_empty();
    let out_dir = out.unwrap_or_else(|| {
        if committed {
            dir.parent().unwrap_or(dir).to_path_buf()
        } else {
            PathBuf::from("out/verify")
        }
    });
    // Bad input runs nothing, so an earlier run's report or JUnit file left in place would
    // read as this run's (a CI reporter would show it green beside exit 2): they go, except
    // the committed report, which git keeps.
    let refuse = |why: String| {
        err!("error: {why}");
        let mut earlier: Vec<PathBuf> = junit.iter().cloned().collect();
        // The committed report (in the cases directory's parent) is git's to keep, however
        // the run got there (--full, or --out verification).
        let same = |a: &std::path::Path, b: &std::path::Path| matches!((a.canonicalize(), b.canonicalize()), (Ok(x), Ok(y)) if x == y);
        if !committed && !dir.parent().is_some_and(|p| same(p, &out_dir)) {
            earlier.extend(["report.md", "results.json"].map(|f| out_dir.join(f)));
        }
        // Moved aside, not removed: a mistyped --case lost a half-hour report.
        for f in earlier.iter().filter(|f| written_by_verify(f)) {
            let aside = previous(f);
            match std::fs::rename(f, &aside) {
                Ok(()) => err!(
                    "moved {} to {}, an earlier run's (this run wrote none)",
                    f.display(),
                    aside.display()
                ),
                Err(e) => err!(
                    "warning: {} is an earlier run's and stays: {e}",
                    f.display()
                ),
            }
        }
        // The JUnit file CI reads says why (a file there that is not the verifier's stays;
        // a --junit that cannot be written is the reason itself).
        if let Some(path) = junit
            .as_ref()
            .filter(|p| !p.exists() && !why.starts_with("--junit"))
        {
            let written = path
                .parent()
                .filter(|p| !p.as_os_str().is_empty())
                .map_or(Ok(()), std::fs::create_dir_all)
                .and_then(|()| std::fs::write(path, verify::junit_refusal(&why)));
            match written {
                Ok(()) => err!("wrote the refusal to {}", path.display()),
                Err(e) => err!("warning: cannot write {}: {e}", path.display()),
            }
        }
        ExitCode::from(2)
    };
    let default_dir = dir == std::path::Path::new("verification/cases");
    let all = match verify::load_cases(dir) {
        Ok(c) => c,
        Err(e) if default_dir => {
            return refuse(format!(
                "{e} (the cases are read from verification/cases under the current directory: run from the repository's top level, or give --cases DIR)"
            ))
        }
        Err(e) => return refuse(e),
    };
    for n in names {
        if !all.iter().any(|c| &c.name == n) {
            // A file name or path (sine_brookshaw_line.toml) or part of a name: the cases it
            // may mean first, then every name.
            let stem = std::path::Path::new(n)
                .file_stem()
                .map_or(n.as_str(), |s| s.to_str().unwrap_or(n));
            let near: Vec<&str> = all
                .iter()
                .map(|c| c.name.as_str())
                .filter(|c| !stem.is_empty() && c.contains(stem))
                .collect();
            let known: Vec<&str> = all.iter().map(|c| c.name.as_str()).collect();
            let hint = match near.as_slice() {
                [] => String::new(),
                [one] => format!(" (did you mean `{one}`?)"),
                many if many.len() <= 12 => {
                    format!(" (did you mean one of: {}?)", many.join(", "))
                }
                _ => String::new(),
            };
            return refuse(format!(
                "no case named `{n}` in {}{hint}; the cases are: {}",
                dir.display(),
                known.join(", ")
            ));
        }
    }
    let selected: Vec<_> = all
        .iter()
        .filter(|c| {
            if !names.is_empty() {
                names.contains(&c.name)
            } else {
                full || c.quick || !quick
            }
        })
        .collect();
    // --quick picks the quick cases only where no case is named: a named case runs whatever
    // its mark, which is said rather than done silently.
    if quick && !names.is_empty() {
        for c in all.iter().filter(|c| names.contains(&c.name) && !c.quick) {
            err!(
                "warning: {} is not a quick case: it runs in full, as named (--quick selects the quick cases only where no --case is given)",
                c.name
            );
        }
    }
    // Where the results go is known before the cases run: a report that cannot be written
    // was found after a full run's half hour.
    let parent = |p: &std::path::Path| {
        p.parent()
            .filter(|d| !d.as_os_str().is_empty())
            .map_or(PathBuf::from("."), std::path::Path::to_path_buf)
    };
    if let Some(path) = junit.as_ref().filter(|p| p.is_dir()) {
        return refuse(format!(
            "--junit: {} is a directory; give the file to write, e.g. {}",
            path.display(),
            path.join("junit.xml").display()
        ));
    }
    for (flag, place) in [
        ("--out", Some(out_dir.clone())),
        ("--junit", junit.as_deref().map(parent)),
    ] {
        if let Some(why) = place.and_then(|d| sph_diffusion::plan::unwritable(&d)) {
            return refuse(format!("{flag}: {why}"));
        }
    }
    // A gate that runs nothing passes nothing: an empty or mistyped --cases directory (or a
    // --quick with no quick case) is bad input, not a green run.
    if selected.is_empty() {
        return refuse(format!(
            "no {}case to run in {} (cases are .toml files there)",
            if quick { "quick " } else { "" },
            dir.display()
        ));
    }
    // One verify (or run) at a time writes a directory: two into the same out/verify mixed
    // one's report.md with the other's results.json. The lock goes with the process.
    if let Err(e) = std::fs::create_dir_all(&out_dir) {
        err!("error: cannot create {}: {e}", out_dir.display());
        return ExitCode::from(1);
    }
    let _lock = match crate::run::lock_directory(&out_dir) {
        Ok(lock) => lock,
        Err(why) => {
            // Not `refuse`: the files there are the other process's.
            err!("error: {why}");
            return ExitCode::from(2);
        }
    };
    // The JUnit file must not be one of the report's own files, which it would replace (a
    // --junit out/verify/report.md wrote XML there and exited 0). The directory exists now,
    // so the two compare by their real places.
    if let Some(path) = &junit {
        let place = |p: &std::path::Path| {
            parent(p)
                .canonicalize()
                .ok()
                .zip(p.file_name().map(std::ffi::OsStr::to_os_string))
        };
        let given = place(path);
        for own in ["report.md", "results.json"] {
            if given.is_some() && given == place(&out_dir.join(own)) {
                return refuse(format!(
                    "--junit: {} is the report's own {own}; give another file, e.g. {}",
                    path.display(),
                    out_dir.join("junit.xml").display()
                ));
            }
        }
    }
    // Nothing is written until every case has run, so an interrupt loses only this run.
    if let Err(e) = ctrlc::set_handler(|| {
        eprintln!("\ninterrupt: verify stopped before its report; it wrote no report.md, results.json or JUnit file");
        std::process::exit(130);
    }) {
        err!("warning: cannot catch interrupts ({e})");
    }
    // Without --quick every case runs, as with --full.
    let mode = if !names.is_empty() {
        "case"
    } else if quick {
        "quick"
    } else {
        "full"
    };
    // Scene paths in the cases are relative to the repository: the parent of verification/.
    let root = dir
        .parent()
        .and_then(|p| p.parent())
        .unwrap_or(std::path::Path::new("."));
    let mut results = Vec::new();
    for c in selected {
        let r = verify::run_case(c, root);
        // A case without gates has nothing to pass: it ran (for its figures and report).
        let status = if verify::unexpected(&r) {
            "UNEXPECTED"
        } else if r.gates.is_empty() {
            "ran"
        } else {
            "ok"
        };
        out!("{status:>10}  {} ({:.2} s)", r.name, r.seconds);
        // The cause first: a case that could not run also misses its gates' metrics.
        if let Some(e) = &r.error {
            err!("  case {}: error: {e}", r.name);
        }
        for g in r.gates.iter().filter(|g| g.unexpected) {
            let value = g
                .value
                .map_or("missing".to_string(), |v| format!("{v:.6e}"));
            let bounds: Vec<String> = [
                ("≥", g.gate.min),
                ("≤", g.gate.max),
                ("|·| ≤", g.gate.abs_max),
            ]
            .iter()
            .filter_map(|(op, v)| v.map(|v| format!("{op} {v:e}")))
            .collect();
            err!(
                "  case {}: {} = {value} {} the gate ({}): {}",
                r.name,
                g.gate.metric,
                if g.passed {
                    "unexpectedly passes"
                } else {
                    "fails"
                },
                bounds.join(", "),
                g.gate.reason
            );
        }
        results.push(r);
    }
    if let Err(e) = std::fs::create_dir_all(&out_dir) {
        err!("error: cannot create {}: {e}", out_dir.display());
        return ExitCode::from(1);
    }
    let (figures, figure_errors) = match verify::write_figures(&results, &out_dir) {
        Ok(f) => f,
        Err(e) => {
            err!("error: {e}");
            return ExitCode::from(1);
        }
    };
    for e in &figure_errors {
        err!("error: a figure was not written, and the report leaves it out: {e}");
    }
    let run = verify::RunInfo {
        mode: mode.into(),
        command: std::env::args()
            .enumerate()
            .map(|(i, a)| if i == 0 { "sphdiff".to_string() } else { a })
            .collect::<Vec<_>>()
            .join(" "),
        cases: dir.display().to_string(),
        machine: verify::machine(),
    };
    let report = verify::report(&results, &run, &figures);
    let json = serde_json::to_string_pretty(&results).expect("results serialise");
    let mut files = vec![
        (out_dir.join("report.md"), report),
        (out_dir.join("results.json"), json),
    ];
    if let Some(path) = junit {
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            if let Err(e) = std::fs::create_dir_all(parent) {
                err!("error: cannot create {}: {e}", parent.display());
                return ExitCode::from(1);
            }
        }
        files.push((
            path,
            verify::junit(&results, &format!("sphdiff verify ({mode})"), &run),
        ));
    }
    for (path, body) in files {
        if let Err(e) =
            sph_diffusion::output::write_atomically(&path, |w| w.write_all(body.as_bytes()))
        {
            err!("error: writing {}: {e}", path.display());
            return ExitCode::from(1);
        }
    }
    let bad = results.iter().filter(|r| verify::unexpected(r)).count();
    let gates: usize = results.iter().map(|r| r.gates.len()).sum();
    let expected: usize = results
        .iter()
        .flat_map(|r| &r.gates)
        .filter(|g| g.gate.expected_failure)
        .count();
    out!(
        "verify: {} passed, {} failed ({} cases, {gates} gates, {expected} expected failures); report in {}",
        results.len() - bad,
        bad,
        results.len(),
        out_dir.join("report.md").display()
    );
    if bad > 0 || !figure_errors.is_empty() {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    }
}

/// Whether `path` is a file a verify run wrote: a report (its title and "Generated by"
/// line), results (a JSON list of cases, each with its gates) or JUnit XML (the
/// `sphdiff verify` test suites). Anything else, a case file or a user's notes under the
/// same name, is never removed.
/// Where an earlier run's `path` is moved aside to: `report.md` → `report.previous.md`.
fn previous(path: &std::path::Path) -> PathBuf {
    let stem = path
        .file_stem()
        .map_or_else(Default::default, |s| s.to_string_lossy().to_string());
    let name = match path.extension() {
        Some(ext) => format!("{stem}.previous.{}", ext.to_string_lossy()),
        None => format!("{stem}.previous"),
    };
    path.with_file_name(name)
}

fn written_by_verify(path: &std::path::Path) -> bool {
    let Ok(text) = std::fs::read_to_string(path) else {
        return false;
    };
    if text.starts_with("# Verification report (") {
        return text.contains("Generated by `sphdiff verify");
    }
    if text.starts_with("<?xml") {
        return text.contains("<testsuites name=\"sphdiff verify");
    }
    match serde_json::from_str::<serde_json::Value>(&text) {
        // A run has at least one case: `[]` is not one of its files.
        Ok(serde_json::Value::Array(cases)) => {
            !cases.is_empty()
                && cases
                    .iter()
                    .all(|c| c.get("name").is_some() && c.get("gates").is_some())
        }
        _ => false,
    }
}
