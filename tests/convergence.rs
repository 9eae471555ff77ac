//! The `convergence` verify kind (study 6 on particle sets): its 2FD error on a perfect lattice
//! falls by ~4 when the spacing halves, the same order computed here independently from two
//! evaluations of the operator, and a bad parameter is a clear error naming case and field.

use sph_diffusion::conductivity::Conductivity;
use sph_diffusion::kernel::KernelName;
use sph_diffusion::operator::{rate, Context, OperatorName, Rates};
use sph_diffusion::particles::{Lattice, LatticeSpec};
use sph_diffusion::setup::prepare;
use sph_diffusion::CodePath;
use std::f64::consts::PI;
use std::process::Command;

mod common;

fn temp_root(tag: &str) -> std::path::PathBuf {
    let root =
        std::env::temp_dir().join(format!("sphdiff_convergence_{tag}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(root.join("cases")).unwrap();
    root
}

fn verify(root: &std::path::Path) -> (i32, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_sphdiff"))
        .args(["verify", "--cases"])
        .arg(root.join("cases"))
        .arg("--out")
        .arg(root.join("out"))
        .output()
        .unwrap();
    common::process::outcome(o)
}

fn write_case(root: &std::path::Path, name: &str, params: &str) {
    std::fs::write(
        root.join("cases").join(format!("{name}.toml")),
        format!(
            "name = \"{name}\"\nstudy = \"s\"\nkind = \"convergence\"\nparams = {{ {params} }}\n"
        ),
    )
    .unwrap();
}

/// The relative L2 error of the 2FD rate of sin(2πx) on a perfect n × n square lattice of
/// the unit box, against −(2π)² T/ρ_a, written here from the library's parts.
fn error_2fd(n: usize) -> f64 {
    let spec = LatticeSpec::unit_box(Lattice::Square, n, 0.0, 1);
    let pr = prepare(&spec, KernelName::M4, 1.2, CodePath::Reference).unwrap();
    let set = &pr.set;
    let k = 2.0 * PI;
    let t: Vec<f64> = (0..set.len()).map(|a| (k * set.pos[0][a]).sin()).collect();
    let cond = Conductivity::isotropic(set.len(), 2, 1.0).unwrap();
    let ctx = Context::new(set, &pr.neighbours, KernelName::M4, &cond);
    let mut out = Rates::new(set.len());
    rate(
        OperatorName::TwoFirstDerivatives,
        CodePath::Reference,
        &ctx,
        &t,
        &mut out,
    )
    .unwrap();
    let (mut num, mut den) = (0.0, 0.0);
    for (a, ta) in t.iter().enumerate() {
        let exact = -k * k * ta / set.rho[a];
        num += (out.du_dt[a] - exact).powi(2) * set.mass[a] / set.rho[a];
        den += exact * exact * set.mass[a] / set.rho[a];
    }
    (num / den).sqrt()
}

#[test]
fn two_fd_on_a_perfect_lattice_converges_at_order_two() {
    let root = temp_root("order");
    write_case(
        &root,
        "c",
        "operator = \"two_first_derivatives\", kernel = \"m4\", lattice = \"square\", \
         hfact = 1.2, n = [32, 64]",
    );
    let (code, stdout, stderr) = verify(&root);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let results: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root.join("out/results.json")).unwrap())
            .unwrap();
    let m = &results[0]["metrics"];
    let (e32, e64) = (
        m["error_n32"].as_f64().unwrap(),
        m["error_n64"].as_f64().unwrap(),
    );
    let ratio = e32 / e64;
    assert!((3.8..4.2).contains(&ratio), "e32/e64 = {ratio}");

    // Independently, on the reference path: the same errors and an order of 2.
    let (r32, r64) = (error_2fd(32), error_2fd(64));
    let order = (r32 / r64).log2();
    assert!((order - 2.0).abs() < 0.05, "order {order}");
    assert!((m["order"].as_f64().unwrap() - order).abs() < 1e-6);
    assert!((e32 - r32).abs() < 1e-9 * r32, "{e32} vs {r32}");
    assert!((e64 - r64).abs() < 1e-9 * r64, "{e64} vs {r64}");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn bad_parameters_are_clear_errors_naming_case_and_field() {
    let base =
        "operator = \"two_first_derivatives\", kernel = \"m4\", lattice = \"square\", hfact = 1.2";
    for (extra, want) in [
        (
            "jitter = 0.7, n = [8, 16]",
            "case `bad`: params.jitter must be in [0, 0.5)",
        ),
        (
            "n = [16, 8]",
            "case `bad`: params.n must be at least two increasing",
        ),
        ("n = [8]", "case `bad`: params.n must be at least two"),
        (
            "n = [8, 16], problem = \"wave\"",
            "case `bad`: params.problem must be `sine` or `manufactured`",
        ),
        (
            "n = [8, 16], problem = \"manufactured\", mean = \"geometric\"",
            "case `bad`: params.mean must be `harmonic` or `arithmetic`",
        ),
        (
            "n = [8, 16], wave = [1]",
            "case `bad`: params.wave must be 2 whole wave numbers",
        ),
    ] {
        let root = temp_root("bad");
        write_case(&root, "bad", &format!("{base}, {extra}"));
        let (code, stdout, stderr) = verify(&root);
        assert_eq!(code, 1, "{extra}: {stdout}\n{stderr}");
        assert!(stderr.contains(want), "{extra}: {stderr}");
        let _ = std::fs::remove_dir_all(&root);
    }
    let root = temp_root("brookshaw");
    write_case(
        &root,
        "bad",
        "operator = \"brookshaw\", kernel = \"m4\", lattice = \"square\", hfact = 1.2, \
         angle_deg = 30, n = [8, 16]",
    );
    let (code, _, stderr) = verify(&root);
    assert_eq!(code, 1);
    assert!(
        stderr.contains("case `bad`: params.angle_deg: brookshaw is isotropic only"),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&root);
}
