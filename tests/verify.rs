//! `sphdiff verify` fails on unexpected results and says which case, metric, threshold and
//! value; an expected failure that passes is unexpected too.

use std::process::Command;

mod common;

use common::cases::{temp_root, write_case};

fn verify(cases: &std::path::Path, out: &std::path::Path) -> (i32, String, String) {
    verify_with(cases, out, &[])
}

/// `sphdiff verify --cases CASES --out OUT EXTRA…`.
fn verify_with(
    cases: &std::path::Path,
    out: &std::path::Path,
    extra: &[&str],
) -> (i32, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_sphdiff"))
        .args(["verify", "--cases"])
        .arg(cases)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap();
    common::process::outcome(o)
}

/// `--case` takes a name per flag or a comma-separated list; an unknown name is refused with
/// the names there are, and a missing cases directory says how to point at one.
#[test]
fn cases_are_named_one_by_one_or_as_a_list_and_unknown_names_list_the_known_ones() {
    let root = temp_root("case");
    let cases = root.join("cases");
    let gate = "metric = \"c_dt\"\nmin = 1.70\nmax = 1.73\nreason = \"linear analysis\"\n";
    for name in ["first", "second", "third"] {
        write_case(&cases, name, gate);
    }
    let out = root.join("out");
    let run = |extra: &[&str]| verify_with(&cases, &out, extra);
    for args in [
        &["--case", "first,third"][..],
        &["--case", "first", "--case", "third"][..],
    ] {
        let (code, out, err) = run(args);
        assert_eq!(code, 0, "{args:?}: {out}{err}");
        assert!(out.contains("2 passed, 0 failed"), "{args:?}: {out}");
    }
    let (code, _, err) = run(&["--case", "fourth"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("no case named `fourth`") && err.contains("first, second, third"),
        "{err}"
    );
    // A case's file name is pointed to the case it names.
    let (code, _, err) = run(&["--case", "cases/third.toml"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("(did you mean `third`?)"), "{err}");
    // A --cases directory that is not there is named; the hint about running from the
    // repository's top level is for the default directory only.
    let (code, _, err) = verify_with(&root.join("nowhere"), &out, &[]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("cannot read") && err.contains("nowhere") && !err.contains("top level"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&root);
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
            && err.contains("(≤ 1.2e0)"),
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

/// A gate that no value can meet (min above max, a NaN bound, a negative abs_max) is bad
/// input, expected failure or not: it would count as "fails as expected" forever. A gate on a
/// metric the case does not produce fails the suite as a case error naming the metrics it
/// did produce, in the JUnit file too.
#[test]
fn gates_that_can_never_judge_are_refused_or_fail() {
    let root = temp_root("never");
    let cases = root.join("cases");
    let out = root.join("out");
    for (gate, says) in [
        (
            "metric = \"c_dt\"\nmin = 1.9\nmax = 1.8\nexpected_failure = true\nreason = \"r\"\n",
            "has min = 1.9e0 above max = 1.8e0",
        ),
        (
            "metric = \"c_dt\"\nmax = nan\nreason = \"r\"\n",
            "has max = nan",
        ),
        (
            "metric = \"c_dt\"\nabs_max = -1.0\nreason = \"r\"\n",
            "negative abs_max",
        ),
    ] {
        write_case(&cases, "never", gate);
        let (code, _, err) = verify(&cases, &out);
        assert_eq!(code, 2, "{gate}: {err}");
        assert!(
            err.contains("never.toml: gate on `c_dt`") && err.contains(says),
            "{err}"
        );
    }
    write_case(
        &cases,
        "never",
        "metric = \"c_dtt\"\nmax = 2.0\nexpected_failure = true\nreason = \"a typo\"\n",
    );
    let junit = root.join("junit.xml");
    let (code, _, err) = verify_with(&cases, &out, &["--junit", junit.to_str().unwrap()]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("gate metric `c_dtt` not produced by this case; it produced c_dt"),
        "{err}"
    );
    let xml = std::fs::read_to_string(&junit).unwrap();
    assert!(
        xml.contains("type=\"case error\"") && xml.contains("c_dtt"),
        "{xml}"
    );
    // The machine and the command line are in the report and the JUnit properties.
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        report.contains("Generated by `sphdiff verify --cases") && report.contains("threads"),
        "{report}"
    );
    assert!(xml.contains("property name=\"machine\""), "{xml}");
    let _ = std::fs::remove_dir_all(&root);
}

/// Tags opened minus tags closed, and whether the text is one `<svg …>…</svg>` element: a
/// well-formedness check that needs no XML crate (plotters escapes text).
fn svg_balanced(svg: &str) -> bool {
    let body = svg.trim();
    let body = match body.strip_prefix("<?xml") {
        Some(rest) => rest.split_once("?>").map_or("", |(_, b)| b).trim(),
        None => body,
    };
    if !body.starts_with("<svg") || !body.ends_with("</svg>") {
        return false;
    }
    let mut stack: Vec<String> = Vec::new();
    let mut rest = body;
    while let Some(i) = rest.find('<') {
        let Some(j) = rest[i..].find('>') else {
            return false;
        };
        let tag = &rest[i + 1..i + j];
        rest = &rest[i + j + 1..];
        if let Some(name) = tag.strip_prefix('/') {
            if stack.pop().as_deref() != Some(name.trim()) {
                return false;
            }
        } else if !tag.ends_with('/') {
            stack.push(tag.split_whitespace().next().unwrap_or("").to_string());
        }
    }
    stack.is_empty()
}

#[test]
fn figures_are_svg_files_with_the_cases_series_and_the_report_embeds_them() {
    let root = temp_root("figures");
    let cases = root.join("cases");
    for (name, lattice, with_meta) in [
        ("conv_square", "square", true),
        ("conv_cubic", "cubic", false),
    ] {
        let meta = if with_meta {
            "title = \"2FD convergence\"\nx_label = \"kh\"\ny_label = \"|e|\"\nlog_x = true\nlog_y = true\n"
        } else {
            ""
        };
        std::fs::write(
            cases.join(format!("{name}.toml")),
            format!(
                "name = \"{name}\"\nstudy = \"conv\"\nkind = \"sine_accuracy\"\n\
                 params = {{ operator = \"two_first_derivatives\", kernel = \"m4\", lattice = \"{lattice}\", hfact = 1.2 }}\n\n\
                 [[gates]]\nmetric = \"order\"\nmin = 1.8\nreason = \"order 2\"\n\n\
                 [[figure]]\nid = \"conv\"\nlabel = \"{lattice} lattice\"\n{meta}"
            ),
        )
        .unwrap();
    }
    std::fs::write(
        cases.join("shapes.toml"),
        "name = \"shapes\"\nstudy = \"kernels\"\nkind = \"kernel_shapes\"\n\
         params = { dim = 1, kernels = [\"m4\", \"gaussian\"], points = 11 }\n\n\
         [[gates]]\nmetric = \"r2_m4_1d\"\nmin = 0.3333333\nmax = 0.3333334\nreason = \"1/3\"\n\n\
         [[figure]]\nid = \"shape\"\ntitle = \"Shapes\"\nx_label = \"q\"\ny_label = \"W h\"\nseries = [\"f\", \"d2f:gaussian\"]\nlabel = \"\"\n",
    )
    .unwrap();
    let out = root.join("out");
    let (code, stdout, stderr) = verify(&cases, &out);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let conv = std::fs::read_to_string(out.join("figures/conv.svg")).unwrap();
    assert!(svg_balanced(&conv), "conv.svg is not well formed");
    for text in [
        "2FD convergence",
        "kh",
        "|e|",
        "square lattice",
        "cubic lattice",
        "square lattice fit: floor",
    ] {
        assert!(conv.contains(text), "conv.svg lacks `{text}`");
    }
    // Two data series (markers) and two fits (dashed segments) were drawn.
    assert!(conv.matches("<circle").count() >= 2 * 7, "markers missing");
    let shape = std::fs::read_to_string(out.join("figures/shape.svg")).unwrap();
    assert!(svg_balanced(&shape));
    // f of both kernels and f'' of the Gaussian only: three data lines of 11 points (axes,
    // grid and legend samples are shorter), and three legend entries, the Gaussian's two
    // told apart by their group.
    let long_lines = shape
        .split("<polyline")
        .skip(1)
        .filter(|p| {
            let pts = p
                .split("points=\"")
                .nth(1)
                .and_then(|q| q.split('"').next());
            pts.is_some_and(|q| q.split_whitespace().count() == 11)
        })
        .count();
    assert_eq!(long_lines, 3, "{shape}");
    for legend in ["m4", "gaussian (f)", "gaussian (d2f)"] {
        assert!(
            shape.contains(&format!("\n{legend}\n</text>")),
            "no legend `{legend}`: {shape}"
        );
    }
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    let conv_at = report
        .find("![2FD convergence](figures/conv.svg)")
        .expect("conv embedded");
    let shape_at = report
        .find("![Shapes](figures/shape.svg)")
        .expect("shape embedded");
    // Each under its own study.
    assert!(
        conv_at < report.find("## kernels").unwrap()
            && shape_at > report.find("## kernels").unwrap()
    );
    let _ = std::fs::remove_dir_all(&root);
}

/// Neighbour classes of the square and cubic lattices against a brute-force count of integer
/// points inside R h, with h solved independently of the kind (via the public lattice state).
#[test]
fn neighbour_class_counts_match_brute_force_enumeration() {
    use sph_diffusion::kernel::KernelName;
    use sph_diffusion::lattice_sum::lattice_state;
    use sph_diffusion::particles::Lattice;
    let root = temp_root("classes");
    let at = [0.9, 1.0, 1.2, 1.37, 1.5, 2.0, 2.3];
    for (lattice, l) in [("square", Lattice::Square), ("cubic", Lattice::Cubic)] {
        std::fs::write(
            root.join("cases").join(format!("{lattice}.toml")),
            format!(
                "name = \"{lattice}\"\nstudy = \"s\"\nkind = \"neighbour_classes\"\n\
                 params = {{ lattice = \"{lattice}\", kernel = \"m4\", hfact = [0.8, 2.5, 0.01], at = {at:?} }}\n"
            ),
        )
        .unwrap();
        let _ = l;
    }
    let (code, stdout, stderr) = verify(&root.join("cases"), &root.join("out"));
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let results: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root.join("out/results.json")).unwrap())
            .unwrap();
    for (lattice, l) in [("square", Lattice::Square), ("cubic", Lattice::Cubic)] {
        let r = results
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["name"] == lattice)
            .unwrap();
        let dim = l.dim() as i64;
        for hf in at {
            let h = lattice_state(KernelName::M4, l, 1.0, hf).h;
            let r2max = (2.0 * h) * (2.0 * h);
            let mut counts = [0usize; 4];
            let m = (2.0 * h).ceil() as i64 + 1;
            let kr = if dim == 3 { -m..=m } else { 0..=0 };
            for i in -m..=m {
                for j in -m..=m {
                    for k in kr.clone() {
                        let d2 = (i * i + j * j + k * k) as f64;
                        if d2 > 0.0 && d2 < r2max {
                            counts[[i, j, k].iter().filter(|&&c| c != 0).count()] += 1;
                        }
                    }
                }
            }
            for c in 1..=dim as usize {
                let got = r["metrics"][format!("class{c}_hfact_{hf}")]
                    .as_f64()
                    .unwrap();
                assert_eq!(got, counts[c] as f64, "{lattice} hfact {hf} class {c}");
            }
            let steps = r["metrics"][format!("steps_minus_direct_hfact_{hf}")]
                .as_f64()
                .unwrap();
            assert_eq!(
                steps, 0.0,
                "{lattice} hfact {hf}: the shell table disagrees"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn bad_figure_entries_and_series_requests_are_clear_errors() {
    let root = temp_root("badfig");
    let cases = root.join("cases");
    let base = "name = \"a\"\nstudy = \"s\"\nkind = \"kernel_shapes\"\nparams = { dim = 1 }\n\n\
                [[gates]]\nmetric = \"centre_m4\"\nmin = 0.0\nreason = \"positive\"\n\n";
    let write = |fig: &str| std::fs::write(cases.join("a.toml"), format!("{base}{fig}")).unwrap();

    write("[[figure]]\nid = \"f\"\nx_label = \"q\"\ny_label = \"W\"\ncolour = \"red\"\n");
    let (code, _, err) = verify(&cases, &root.join("out"));
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("a.toml") && err.contains("unknown field `colour`"),
        "{err}"
    );

    write("[[figure]]\nid = \"f\"\ny_label = \"W\"\n");
    let (code, _, err) = verify(&cases, &root.join("out"));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("figure `f` has no x_label"), "{err}");

    write("[[figure]]\nid = \"f/g\"\nx_label = \"q\"\ny_label = \"W\"\n");
    let (code, _, err) = verify(&cases, &root.join("out"));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("figure id `f/g`"), "{err}");

    write("[[figure]]\nid = \"f\"\nx_label = \"q\"\ny_label = \"W\"\nseries = [\"nope\"]\n");
    let (code, _, err) = verify(&cases, &root.join("out"));
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("case `a`: figure `f` asks for series `nope`") && err.contains("f, df, d2f"),
        "{err}"
    );

    // Two cases that disagree about a figure's title.
    write("[[figure]]\nid = \"f\"\ntitle = \"one\"\nx_label = \"q\"\ny_label = \"W\"\n");
    std::fs::write(
        cases.join("b.toml"),
        base.replace("\"a\"", "\"b\"") + "[[figure]]\nid = \"f\"\ntitle = \"two\"\n",
    )
    .unwrap();
    let (code, _, err) = verify(&cases, &root.join("out"));
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("case `b` gives title = \"two\" but case `a` gives \"one\""),
        "{err}"
    );
    std::fs::remove_file(cases.join("b.toml")).unwrap();

    // A bad parameter of a new kind names the case and the field.
    std::fs::write(
        cases.join("a.toml"),
        "name = \"a\"\nstudy = \"s\"\nkind = \"kernel_errors\"\n\
         params = { lattice = \"square\", hfact = 1.2, wavelength = \"long\" }\n",
    )
    .unwrap();
    let (code, _, err) = verify(&cases, &root.join("out"));
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("case `a`: params.wavelength must be a number"),
        "{err}"
    );

    // A sweep below the h_fact where the h–ρ equation has a neighbour inside is refused.
    std::fs::write(
        cases.join("a.toml"),
        "name = \"a\"\nstudy = \"s\"\nkind = \"hfact_sweep\"\n\
         params = { lattice = \"square\", kernel = \"wendland_c6\", hfact = [0.5, 0.6, 0.1], wavelength = 32, stability = false }\n",
    )
    .unwrap();
    let (code, _, err) = verify(&cases, &root.join("out"));
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("case `a`: h_fact 0.5 leaves no neighbour inside the wendland_c6 support"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&root);
}

/// A small 1D sine scene in `root`, the base of the variant kinds' tests.
fn sine_scene(root: &std::path::Path) -> std::path::PathBuf {
    let scene = root.join("sine.toml");
    std::fs::write(
        &scene,
        "name = \"s\"\ndim = 1\nproblem = \"sine\"\n[particles]\nn = 32\n[output]\nevery = 1.0\n",
    )
    .unwrap();
    scene
}

/// The metrics of case `name` in `OUT/results.json`.
fn case_metrics(out: &std::path::Path, name: &str) -> serde_json::Map<String, serde_json::Value> {
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    let cases = json.get("cases").unwrap_or(&json).as_array().unwrap();
    let case = cases.iter().find(|c| c["name"] == name).unwrap();
    case["metrics"].as_object().unwrap().clone()
}

#[test]
fn tradeoff_runs_variants_marks_the_front_and_refuses_bad_variants() {
    let root = temp_root("tradeoff");
    let cases = root.join("cases");
    let scene = sine_scene(&root);
    let case = |variants: &str| {
        format!(
            "name = \"t\"\nstudy = \"8\"\nkind = \"tradeoff\"\n[params]\nscene = \"{}\"\nrepeats = 1\n\
             variants = [{variants}]\n\n[[figure]]\nid = \"tr\"\nx_label = \"s\"\ny_label = \"l2\"\n\
             log_x = true\nlog_y = true\nseries = [\"tradeoff\"]\n",
            scene.display()
        )
    };
    std::fs::write(
        cases.join("t.toml"),
        case("{ label = \"coarse\", set = { \"particles.n\" = 16 } }, { label = \"fine\", set = {} }"),
    )
    .unwrap();
    let out = root.join("out");
    let (code, stdout, err) = verify(&cases, &out);
    assert_eq!(code, 0, "{stdout}{err}");
    let m = case_metrics(&out, "t");
    let num = |k: &str| {
        m[k].as_f64()
            .unwrap_or_else(|| panic!("{k} missing from {m:?}"))
    };
    // The finer run is more accurate, so it is on the front whatever the timings; the
    // coarse one is there exactly when it is faster.
    assert!(num("error.fine") < num("error.coarse"), "{m:?}");
    assert_eq!(num("front.fine"), 1.0, "{m:?}");
    let coarse_on = f64::from(num("wall.coarse") < num("wall.fine"));
    assert_eq!(num("front.coarse"), coarse_on, "{m:?}");
    assert_eq!(num("front_size"), 1.0 + coarse_on, "{m:?}");
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("| coarse | particles.n = 16 |"), "{report}");
    let svg = std::fs::read_to_string(out.join("figures/tr.svg")).unwrap();
    assert!(
        svg.contains("Pareto front") && svg.contains("coarse"),
        "{svg}"
    );
    for (variants, says) in [
        (
            "{ label = \"a\" }, { label = \"a\" }",
            "label `a` is used twice",
        ),
        (
            "{ label = \"a\", set = { \"nodot\" = 1 } }",
            "`nodot` is not `section.key`",
        ),
        ("{ label = \"a\", colour = 1 }", "unknown key `colour`"),
        (
            "{ label = \"a\", unset = [\"time.nope\"] }",
            "unset `time.nope` is not in the scene",
        ),
        ("{ label = \"a b\" }", "label of letters, digits and _"),
        (
            "{ label = \"a\", set = { \"kernel.name\" = \"nope\" } }",
            "kernel.name",
        ),
    ] {
        std::fs::write(cases.join("t.toml"), case(variants)).unwrap();
        let (code, stdout, err) = verify(&cases, &out);
        assert_ne!(code, 0, "{variants}: {stdout}");
        assert!(
            stdout.contains(says) || err.contains(says),
            "{variants}: `{says}` not in {stdout}{err}"
        );
    }
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn checkerboard_is_2fds_null_mode_and_bad_params_are_named() {
    let root = temp_root("checkerboard");
    let cases = root.join("cases");
    let case = |params: &str, gate: &str| {
        std::fs::write(
            cases.join("c.toml"),
            format!("name = \"c\"\nstudy = \"7\"\nkind = \"checkerboard\"\nparams = {{ {params} }}\n\n[[gates]]\n{gate}\nreason = \"r\"\n"),
        )
        .unwrap()
    };
    // The null mode, and the gate that would catch a 2FD that damped it.
    let p = "operator = \"two_first_derivatives\", kernel = \"m4\", lattice = \"square\", hfact = 1.2, n = 16";
    case(p, "metric = \"decay\"\nabs_max = 1e-12");
    let (code, out, err) = verify(&cases, &root.join("out"));
    assert_eq!(code, 0, "{out}{err}");
    case(p, "metric = \"decay\"\nmin = 1e-6");
    let (code, out, _) = verify(&cases, &root.join("out"));
    assert_eq!(code, 1, "a zero decay passed `min = 1e-6`: {out}");
    // The monotone limiter's damping takes the mode to the mean in one stage (2D); with the
    // damping off the stage leaves the whole amplitude.
    case(
        &format!("{p}, monotone = true"),
        "metric = \"amplitude_after_stage\"\nmax = 1e-12",
    );
    let (code, out, err) = verify(&cases, &root.join("out"));
    assert_eq!(code, 0, "{out}{err}");
    case(
        &format!("{p}, monotone = true, checkerboard_damping = 0"),
        "metric = \"amplitude_after_stage\"\nmin = 0.999999999999",
    );
    let (code, out, err) = verify(&cases, &root.join("out"));
    assert_eq!(code, 0, "{out}{err}");
    for (params, says) in [
        (p.replace("square", "hexagonal"), "needs square or cubic"),
        (
            p.replace("n = 16", "n = 15"),
            "n must be an even whole number",
        ),
        (
            format!("{p}, artificial = {{ alpha = -1.0, v_sig = 1.0 }}"),
            "artificial.alpha",
        ),
        (
            format!("{p}, monotone = 1"),
            "monotone must be true or false",
        ),
        (
            format!("{p}, monotone = true, checkerboard_damping = -1.0"),
            "checkerboard_damping must be a finite number",
        ),
    ] {
        case(&params, "metric = \"decay\"\nmin = 0.0");
        let (code, out, err) = verify(&cases, &root.join("out"));
        assert_ne!(code, 0, "{params}");
        assert!(
            out.contains(says) || err.contains(says),
            "`{says}` not in {out}{err}"
        );
    }
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn scene_sweep_draws_a_curve_per_label_and_refuses_bad_params() {
    let root = temp_root("sweep");
    let cases = root.join("cases");
    let scene = sine_scene(&root);
    let case = |params: &str| {
        std::fs::write(
            cases.join("w.toml"),
            format!(
                "name = \"w\"\nstudy = \"4\"\nkind = \"scene_sweep\"\n[params]\nscene = \"{}\"\n{params}\n\n\
                 [[figure]]\nid = \"sw\"\nx_label = \"n\"\ny_label = \"l2\"\nseries = [\"l2\"]\n",
                scene.display()
            ),
        )
        .unwrap()
    };
    case("key = \"particles.n\"\nvalues = [16, 32]\nmetrics = [\"l2\"]\ncurves = [{ label = \"fd2\" }, { label = \"brookshaw\", set = { \"operator.name\" = \"brookshaw\" } }]");
    let out = root.join("out");
    let (code, stdout, err) = verify(&cases, &out);
    assert_eq!(code, 0, "{stdout}{err}");
    let json = std::fs::read_to_string(out.join("results.json")).unwrap();
    for m in ["l2.fd2.at_16", "l2.fd2.at_32", "l2.brookshaw.at_32"] {
        assert!(json.contains(m), "{m} missing");
    }
    let svg = std::fs::read_to_string(out.join("figures/sw.svg")).unwrap();
    assert!(svg.contains("fd2") && svg.contains("brookshaw"), "{svg}");
    for (params, says) in [
        ("key = \"n\"\nvalues = [16]\ncurves = [{ label = \"a\" }]", "key must be `section.key`"),
        ("key = \"particles.n\"\nvalues = [16]\nmetrics = [\"nope\"]\ncurves = [{ label = \"a\" }]", "no number `nope`"),
        ("key = \"particles.n\"\nvalues = [16]\ncurves = []", "curves must be a non-empty array"),
        ("key = \"particles.n\"\nvalues = [0]\ncurves = [{ label = \"a\" }]", "particles.n"),
    ] {
        case(params);
        let (code, stdout, err) = verify(&cases, &out);
        assert_ne!(code, 0, "{params}");
        assert!(stdout.contains(says) || err.contains(says), "`{says}` not in {stdout}{err}");
    }
    let _ = std::fs::remove_dir_all(&root);
}

/// What a CI job meets around the suite, not in it:
/// - a params key that the case's kind does not read (`jiter` for `jitter`) is a case
///   error naming it; it ran the case as if the key were absent, and the gate failed as if
///   the physics had;
/// - a `|` in a gate's reason stays inside its report cell;
/// - `--junit` at the report's own report.md is refused, not written over it;
/// - a figure that cannot be written is named with its path, the report is still written,
///   and the suite fails;
/// - a directory another sphdiff holds (here a lock taken as `flock(2)` does) is refused
///   without touching its files.
#[test]
fn misspelt_params_shared_outputs_and_unwritable_figures_are_not_silent() {
    let root = temp_root("ci_edges");
    let cases = root.join("cases");
    let gate = "metric = \"c_dt\"\nmin = 1.70\nmax = 1.73\nreason = \"linear analysis: |λ| of the exact spectrum\"\n";
    write_case(&cases, "plain", gate);
    let out = root.join("out");
    let (code, stdout, err) = verify(&cases, &out);
    assert_eq!(code, 0, "{stdout}{err}");
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    let row = report
        .lines()
        .find(|l| l.starts_with("| plain | c_dt"))
        .unwrap();
    // Six cells: seven bars, the reason's two escaped.
    assert_eq!(
        row.matches('|').count() - row.matches("\\|").count(),
        7,
        "{row}"
    );
    assert!(row.contains("\\|λ\\|"), "{row}");

    // The same case with a misspelt key beside the ones it reads.
    let text = std::fs::read_to_string(cases.join("plain.toml")).unwrap();
    std::fs::write(
        cases.join("plain.toml"),
        text.replace("n = 16 }", "n = 16, jiter = 0.1 }"),
    )
    .unwrap();
    write_case(
        &cases,
        "refuted",
        "metric = \"c_dt\"\nmax = 1.2\nexpected_failure = true\nreason = \"the paper's table\"\n",
    );
    let text_refuted = std::fs::read_to_string(cases.join("refuted.toml")).unwrap();
    std::fs::write(
        cases.join("refuted.toml"),
        text_refuted.replace("n = 16 }", "n = 16, jiter = 0.1 }"),
    )
    .unwrap();
    let (code, _, err) = verify(&cases, &root.join("typo"));
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("does not read params.jiter") && err.contains("kind `spectrum`"),
        "{err}"
    );
    // Its figures are not the file's: none kept, and the claim it gates is not measured
    // (not "fails as expected").
    let report = std::fs::read_to_string(root.join("typo/report.md")).unwrap();
    let row = report
        .lines()
        .find(|l| l.starts_with("| refuted | c_dt"))
        .unwrap();
    assert!(
        row.contains("| — |") && row.contains("not measured"),
        "{row}"
    );
    std::fs::remove_file(cases.join("refuted.toml")).unwrap();
    std::fs::write(cases.join("plain.toml"), &text).unwrap();

    let (code, _, err) = verify_with(
        &cases,
        &out,
        &["--junit", out.join("report.md").to_str().unwrap()],
    );
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("is the report's own report.md"), "{err}");

    // A directory where the figure's file would go.
    std::fs::write(
        cases.join("drawn.toml"),
        "name = \"drawn\"\nstudy = \"kernels\"\nkind = \"kernel_shapes\"\n\
         params = { dim = 1, kernels = [\"m4\"], points = 11 }\n\n\
         [[gates]]\nmetric = \"r2_m4_1d\"\nmin = 0.3333333\nmax = 0.3333334\nreason = \"1/3\"\n\n\
         [[figure]]\nid = \"shape\"\ntitle = \"Shapes\"\nx_label = \"q\"\ny_label = \"W h\"\nseries = [\"f\"]\nlabel = \"\"\n",
    )
    .unwrap();
    let blocked = root.join("blocked");
    std::fs::create_dir_all(blocked.join("figures/shape.svg")).unwrap();
    let (code, _, err) = verify(&cases, &blocked);
    assert!(
        code == 1 && err.contains("figures/shape.svg") && err.contains("the report leaves it out"),
        "{code}: {err}"
    );
    assert!(blocked.join("report.md").is_file() && blocked.join("results.json").is_file());
    std::fs::remove_file(cases.join("drawn.toml")).unwrap();

    // Held by another process: refused, and its report is left as it was (the refusal above
    // moved the earlier one aside, as bad input does).
    assert_eq!(verify(&cases, &out).0, 0);
    let before = std::fs::read(out.join("report.md")).unwrap();
    let mut holder = Command::new("flock")
        .arg(&out)
        .args(["sleep", "30"])
        .spawn()
        .unwrap();
    let (mut code, mut err) = (0, String::new());
    for _ in 0..100 {
        // flock(1) takes the lock once it has started: until then the run may get it.
        std::thread::sleep(std::time::Duration::from_millis(50));
        let o = verify(&cases, &out);
        (code, err) = (o.0, o.2);
        if code == 2 {
            break;
        }
    }
    holder.kill().unwrap();
    let _ = holder.wait();
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("in use by another sphdiff"), "{err}");
    assert_eq!(std::fs::read(out.join("report.md")).unwrap(), before);
    let _ = std::fs::remove_dir_all(&root);
}
