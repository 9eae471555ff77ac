//! Every compiled SIMD version of the fast paths (`sph_diffusion::simd`), not only the one this
//! machine would pick: each version the CPU can run is forced in turn, and each must give the
//! portable version's numbers bit for bit.
//!
//! Why bit for bit and not a tolerance: the versions differ only in the instructions the
//! compiler may use. Every sum runs in the lanes' fixed order, no code asks for a fused
//! multiply–add (Rust never contracts a·b + c on its own), and IEEE add, multiply, divide,
//! sqrt, min and max round the same in a vector register as in a scalar one. So any
//! difference is a bug in a version (or a kernel that reads past its lanes). The versions'
//! agreement with the reference path is `tests/operators.rs`'s bound, which then holds for
//! every version.
//!
//! This binary holds the only tests that force a version, run one after another (the switch is
//! process-wide).

mod common;

use common::{n_for, operator_case, psd_from, OperatorCase};
use proptest::prelude::*;
use sph_diffusion::conductivity::{Conductivity, Mean};
use sph_diffusion::kernel::batch::{eval_fast, ShapeValues};
use sph_diffusion::kernel::{with_kernel, KernelName};
use sph_diffusion::operator::{
    limited_rate, rate, ArtificialConductivity, CachedOperator, Context, OperatorName, Rates,
};
use sph_diffusion::particles::{LatticeSpec, SplitMix64};
use sph_diffusion::setup::prepare;
use sph_diffusion::simd::{self, SimdVersion};
use sph_diffusion::CodePath;
use std::sync::Mutex;

/// The process-wide switch, held while a test forces versions (the tests of this binary run
/// on parallel threads otherwise).
static SWITCH: Mutex<()> = Mutex::new(());

/// Everything the fast paths compute for one case, as bits.
#[derive(Debug, PartialEq)]
struct Outputs(Vec<(String, Vec<u64>)>);

impl Outputs {
    fn put(&mut self, what: impl Into<String>, values: impl IntoIterator<Item = f64>) {
        self.0
            .push((what.into(), values.into_iter().map(f64::to_bits).collect()));
    }
}

/// A rough field: a sine, noise and a step (so the limiter acts).
fn field(pos: &[Vec<f64>; 3], seed: u64) -> Vec<f64> {
    let mut rng = SplitMix64::new(seed ^ 0x51AD);
    (0..pos[0].len())
        .map(|a| {
            let x = pos[0][a];
            (3.0 * x).sin() + 0.3 * rng.symmetric() + 2.0 * (x > 0.1) as u8 as f64
        })
        .collect()
}

/// The fast paths of one case under the version now selected: density and h (the
/// vectorised density sums), kernel batches, every operator's rate, 2FD's gradient, artificial
/// conductivity, the cached rates and the monotone limiter.
fn outputs(c: &OperatorCase) -> Outputs {
    let mut o = Outputs(Vec::new());
    let n = n_for(c.lattice, c.kernel, c.hfact, c.jitter);
    let spec = LatticeSpec::centred_box(c.lattice, n, c.jitter, c.seed);
    let p = prepare(&spec, c.kernel, c.hfact, CodePath::Fast).unwrap();
    let (set, dim) = (&p.set, p.set.dim());
    o.put("h", set.h.iter().copied());
    o.put("rho", set.rho.iter().copied());
    o.put("omega", set.omega.iter().copied());

    // Past radius 3 (M6, Gaussian), so every kernel's zero region is in.
    let q: Vec<f64> = (0..257).map(|i| i as f64 * 0.0125).collect();
    let mut shape = ShapeValues::zeros(q.len());
    with_kernel!(c.kernel, K => eval_fast::<K>(&q, &mut shape));
    o.put("kernel f", shape.f);
    o.put("kernel df", shape.df);
    o.put("kernel d2f", shape.d2f);

    let t = field(&set.pos, c.seed);
    let isotropic = Conductivity::isotropic(set.len(), dim, 0.7).unwrap();
    let tensor = Conductivity::constant_tensor(set.len(), psd_from(&c.tensor, dim)).unwrap();
    // Varying K takes other lane branches: Brookshaw's harmonic mean, direct's ∇K pass,
    // Español–Revenga's per-pair K.
    let varying = (0..set.len())
        .map(|a| 10f64.powf((set.pos[0][a] * 3.0 + set.pos[1][a]).sin()))
        .collect();
    let harmonic = Conductivity::isotropic_field(varying, dim, Mean::Harmonic).unwrap();
    let ring = (dim >= 2).then(|| Conductivity::azimuthal(set, 1.0, 0.05, [0.1, -0.05]).unwrap());
    let artificial = c.artificial.then_some(ArtificialConductivity {
        alpha: 0.5,
        v_sig: 0.3,
    });
    let mut fields = vec![
        ("K = 0.7 I", &isotropic),
        ("K tensor", &tensor),
        ("K harmonic field", &harmonic),
    ];
    fields.extend(ring.as_ref().map(|k| ("K ring", k)));
    for (k_name, k) in fields {
        let ctx = Context {
            artificial,
            ..Context::new(set, &p.neighbours, c.kernel, k)
        };
        for op in OperatorName::ALL {
            if !op.anisotropic() && k.scalar().is_none() {
                continue;
            }
            let mut out = Rates::new(t.len());
            rate(op, CodePath::Fast, &ctx, &t, &mut out).unwrap();
            o.put(format!("{k_name} {op} rate"), out.du_dt.iter().copied());
            if op == OperatorName::TwoFirstDerivatives {
                o.put(
                    format!("{k_name} 2FD gradient"),
                    out.gradient.iter().flatten().copied(),
                );
                // About 100× 2FD's stable step for K = 0.7 I (~h²/K), so the bounds bind.
                let dt = 100.0 * set.h[0] * set.h[0];
                for passes in [1, 2] {
                    let count =
                        limited_rate(op, CodePath::Fast, &ctx, &t, dt, passes, &mut out).unwrap();
                    if k_name == "K = 0.7 I" {
                        // The rough field has fluxes everywhere: the limiter must act, or
                        // its passes are not under test.
                        assert!(count.limited > 0, "{k_name}: nothing limited");
                    }
                    o.put(
                        format!("{k_name} monotone, {passes} passes"),
                        out.du_dt.iter().copied(),
                    );
                    o.put(
                        format!("{k_name} monotone, {passes} passes, limited pairs"),
                        [count.limited as f64, count.pairs as f64],
                    );
                }
            }
            if artificial.is_none() {
                if let Ok(cache) = CachedOperator::new(op, &ctx) {
                    cache.rate(&ctx, &t, &mut out).unwrap();
                    o.put(format!("{k_name} {op} cached"), out.du_dt.iter().copied());
                    if op == OperatorName::TwoFirstDerivatives {
                        cache.gradient(&ctx, &t, &mut out).unwrap().unwrap();
                        o.put(
                            format!("{k_name} 2FD cached gradient"),
                            out.gradient.iter().flatten().copied(),
                        );
                        let dt = 100.0 * set.h[0] * set.h[0];
                        let count = cache.limited_rate(&ctx, &t, dt, 2, &mut out).unwrap();
                        if k_name == "K = 0.7 I" {
                            assert!(count.limited > 0, "{k_name} cached: nothing limited");
                        }
                        o.put(
                            format!("{k_name} monotone cached"),
                            out.du_dt.iter().copied(),
                        );
                        o.put(
                            format!("{k_name} monotone cached, limited pairs"),
                            [count.limited as f64, count.pairs as f64],
                        );
                    }
                }
            }
        }
    }
    o
}

/// Every version's outputs beside the portable one's; the version in force afterwards is the
/// detected one again.
fn compare_versions(c: &OperatorCase) -> Result<(), TestCaseError> {
    let versions = simd::available();
    let mut baseline = None;
    for &v in &versions {
        simd::force(Some(v)).unwrap();
        prop_assert_eq!(simd::selected(), v);
        let out = outputs(c);
        match &baseline {
            None => baseline = Some(out),
            Some(base) => {
                let base: &Outputs = base;
                prop_assert_eq!(base.0.len(), out.0.len());
                for ((what, a), (what_v, b)) in base.0.iter().zip(&out.0) {
                    prop_assert_eq!(what, what_v);
                    prop_assert_eq!(a.len(), b.len(), "{}", what);
                    if let Some(i) = a.iter().zip(b).position(|(x, y)| x != y) {
                        prop_assert!(
                            false,
                            "{v} differs from portable in {what} at entry {i}: {:e} against {:e}",
                            f64::from_bits(b[i]),
                            f64::from_bits(a[i])
                        );
                    }
                }
            }
        }
    }
    simd::force(None).unwrap();
    Ok(())
}

/// Every kernel on one lattice of each dimension (the random cases need not reach each pair).
#[test]
fn every_kernel_and_dimension_gives_the_portable_bits() {
    let _switch = SWITCH.lock().unwrap_or_else(|e| e.into_inner());
    if simd::available().len() == 1 {
        eprintln!("warning: this CPU runs the portable version only; nothing to compare");
    }
    for kernel in KernelName::ALL {
        for dim in 1..=3 {
            let c = OperatorCase {
                lattice: common::lattices(dim)[0],
                kernel,
                hfact: 1.2,
                jitter: 0.2,
                seed: 7,
                field: 0,
                tensor: [[2, 1, 0], [-1, 1, 1], [0, 2, 1]],
                artificial: dim == 2,
            };
            compare_versions(&c).unwrap_or_else(|e| panic!("{kernel} {dim}D: {e}"));
        }
    }
}

proptest! {
    #![proptest_config(common::proptest_config(Some(32)))]

    /// Random lattices (1D–3D, jitter up to 0.3), kernels, h_fact, PSD tensors and rough
    /// fields: every version the CPU runs gives the portable version's bits.
    #[test]
    fn every_version_gives_the_portable_bits(c in operator_case(150)) {
        let _switch = SWITCH.lock().unwrap_or_else(|e| e.into_inner());
        compare_versions(&c)?;
    }
}

/// The switch itself: the baseline is always there, nothing above the CPU can be forced, and a
/// forced version is the one selected until the switch is released.
#[test]
fn the_switch_forces_what_the_cpu_can_run_and_refuses_the_rest() {
    let _switch = SWITCH.lock().unwrap_or_else(|e| e.into_inner());
    let best = simd::detected();
    eprintln!("this CPU runs {:?} (best {best})", simd::available());
    for v in SimdVersion::ALL {
        let forced = simd::force(Some(v));
        if v <= best {
            assert!(forced.is_ok(), "{v}: {forced:?}");
            assert_eq!(simd::selected(), v);
        } else {
            let e = forced.unwrap_err();
            assert!(e.contains("cannot run") && e.contains(v.as_str()), "{e}");
            // A refused version leaves the last one in force.
            assert_eq!(simd::selected(), best);
        }
    }
    simd::force(None).unwrap();
    assert_eq!(simd::selected(), best);
}

/// `sphdiff run` with `SPHDIFF_SIMD=portable` writes the same summary as the CPU's best version
/// (every number, bit for bit, in shortest round-trip text) and names the version it ran; a
/// version the CPU lacks or an unknown name is bad input (exit 2) with a message naming it.
#[test]
fn the_cli_takes_the_version_from_the_environment() {
    use common::cli::{fixture, utf8, TempDir};
    let dir = TempDir::new("simd");
    let scene = fixture("sine_2d");
    let mut texts = Vec::new();
    for v in ["portable", ""] {
        let out = dir.join(&format!("out_{v}"));
        let o = std::process::Command::new(common::cli::BIN)
            .args(["run", utf8(&scene), "--out", utf8(&out)])
            .env("SPHDIFF_SIMD", v)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let text = std::fs::read_to_string(out.join("summary.json")).unwrap();
        let ran = if v.is_empty() {
            simd::detected().as_str()
        } else {
            v
        };
        assert!(
            text.contains(&format!("\"simd_version\": \"{ran}\"")),
            "{text}"
        );
        texts.push(common::summary_numbers(&text, &["simd_version"]));
    }
    assert_eq!(
        texts[0], texts[1],
        "SPHDIFF_SIMD=portable changed the numbers"
    );
    for (bad, says) in [("sse9", "unknown SIMD version"), ("avx512", "cannot run")] {
        if bad == "avx512" && simd::detected() == SimdVersion::Avx512 {
            continue;
        }
        let o = std::process::Command::new(common::cli::BIN)
            .args(["check", utf8(&scene)])
            .env("SPHDIFF_SIMD", bad)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{bad}: {err}");
        assert!(
            err.contains("SPHDIFF_SIMD") && err.contains(says),
            "{bad}: {err}"
        );
    }
    // Writing a template computes nothing: the switch is not read.
    let o = std::process::Command::new(common::cli::BIN)
        .args(["new", "sine"])
        .env("SPHDIFF_SIMD", "sse9")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}
