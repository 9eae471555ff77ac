//! Helpers shared by the integration tests: lattices and their vectors.
#![allow(dead_code)]

pub mod cases;
pub mod cli;
pub mod process;
pub mod python;

use sph_diffusion::kernel::KernelName;
use sph_diffusion::particles::{Lattice, LatticeSpec};
use sph_diffusion::setup::{prepare, Prepared};
use sph_diffusion::CodePath;

/// The summary.json fields that measure the machine (wall clock, memory), not the run.
pub const MACHINE_FIELDS: [&str; 6] = [
    "wall_seconds",
    "seconds_per_step",
    "seconds_before_first_step",
    "spectrum_seconds",
    "setup_seconds",
    "peak_memory_bytes",
];

/// summary.json's text without the lines of [`MACHINE_FIELDS`] and of `also`. Numbers are
/// written in shortest round-trip form, so equal text means bit-identical numbers.
pub fn summary_numbers(text: &str, also: &[&str]) -> String {
    text.lines()
        .filter(|l| {
            let l = l.trim_start();
            !MACHINE_FIELDS
                .iter()
                .chain(also)
                .any(|k| l.starts_with(&format!("\"{k}\"")))
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// A lattice in [−1, 1]^ν (other sides rounded to whole periods), density solved.
pub fn prepared(
    l: Lattice,
    n: usize,
    jitter: f64,
    seed: u64,
    kernel: KernelName,
    hfact: f64,
) -> Prepared {
    let spec = LatticeSpec::centred_box(l, n, jitter, seed);
    prepare(&spec, kernel, hfact, CodePath::Fast)
        .unwrap_or_else(|e| panic!("{l} n={n} {kernel} {hfact}: {e}"))
}

/// (ν-th root of the volume per particle) / dx for each lattice.
pub fn volume_factor(l: Lattice) -> f64 {
    match l {
        Lattice::Hexagonal => (3f64.sqrt() / 2.0).sqrt(),
        Lattice::ClosePacked => 2f64.powf(1.0 / 3.0),
        _ => 1.0,
    }
}

/// The smallest n along x whose box holds twice the support with a margin for jitter.
pub fn n_for(l: Lattice, kernel: KernelName, hfact: f64, jitter: f64) -> usize {
    let support = kernel.radius() * hfact * volume_factor(l) * (1.0 + 2.0 * jitter) * 1.15;
    let n = (2.0 * support).ceil() as usize + 2;
    if l == Lattice::ClosePacked {
        n + n % 2
    } else {
        n
    }
}

/// The lattices of each dimension.
pub fn lattices(dim: usize) -> &'static [Lattice] {
    match dim {
        1 => &[Lattice::Line],
        2 => &[Lattice::Square, Lattice::Hexagonal],
        _ => &[Lattice::Cubic, Lattice::ClosePacked],
    }
}

/// K = A Aᵀ/16 on the first ν axes from an integer matrix A: PSD by construction, rank
/// deficient whenever A is.
pub fn psd_from(a: &[[i32; 3]; 3], dim: usize) -> sph_diffusion::conductivity::Sym3 {
    let mut m = [[0.0; 3]; 3];
    for i in 0..dim {
        for j in 0..dim {
            m[i][j] = (0..dim).map(|k| (a[i][k] * a[j][k]) as f64).sum::<f64>() / 16.0;
        }
    }
    sph_diffusion::conductivity::Sym3([m[0][0], m[1][1], m[2][2], m[0][1], m[0][2], m[1][2]])
}

/// Runs a scene into a fresh temporary directory (removed afterwards) and returns the
/// summary, the particles and the final field, or the run's error.
pub fn try_run(
    scene: &sph_diffusion::scene::Scene,
    tag: &str,
) -> sph_diffusion::Result<(sph_diffusion::run::Summary, Prepared, Vec<f64>)> {
    sph_diffusion::run::run_in_scratch(scene, tag, &mut |_| {})
}

/// proptest's configuration for these tests: failing cases are kept beside the test file
/// (`tests/NAME.regressions`, replayed first on the next run), with `cases` cases (`None`:
/// proptest's default, which `PROPTEST_CASES` sets). `SPHDIFF_SOAK_CASES=N` overrides both, for
/// a long local soak of a test whose CI count is fixed (each run draws a new seed).
pub fn proptest_config(cases: Option<u32>) -> proptest::test_runner::Config {
    use proptest::test_runner::{Config, FileFailurePersistence};
    let mut c = Config {
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource("regressions"))),
        ..Config::default()
    };
    if let Some(n) = cases {
        c.cases = n;
    }
    if let Some(n) = std::env::var("SPHDIFF_SOAK_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        c.cases = n;
    }
    c
}

/// The lattice state of particle 0 (every particle of a perfect lattice has the same).
pub fn lattice_state(p: &Prepared) -> sph_diffusion::lattice_sum::LatticeState {
    sph_diffusion::lattice_sum::LatticeState {
        m: p.set.mass[0],
        rho: p.set.rho[0],
        h: p.set.h[0],
        omega: p.set.omega[0],
        neighbours: 0,
    }
}

/// max_i |a_i − b_i|.
pub fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// A random case of the operator property tests: a lattice of each dimension, a kernel, h_fact
/// from 1.00 to `hfact_max_percent`/100, jitter up to 0.30 of the spacing, a seed, which of
/// three conductivity fields (`field`, 0–2: each test file names its own), an integer matrix
/// for a random PSD tensor ([`psd_from`]) and, one time in five, artificial conductivity.
#[derive(Clone, Debug)]
pub struct OperatorCase {
    pub lattice: Lattice,
    pub kernel: KernelName,
    pub hfact: f64,
    pub jitter: f64,
    pub seed: u64,
    pub field: usize,
    pub tensor: [[i32; 3]; 3],
    pub artificial: bool,
}

/// The strategy of [`OperatorCase`].
pub fn operator_case(
    hfact_max_percent: u32,
) -> impl proptest::strategy::Strategy<Value = OperatorCase> {
    use proptest::prelude::*;
    (
        1usize..=3,
        0usize..2,
        prop::sample::select(KernelName::ALL.to_vec()),
        100u32..=hfact_max_percent,
        0u32..=30,
        0u64..1000,
        0usize..3,
        prop::array::uniform3(prop::array::uniform3(-4i32..=4)),
        prop::bool::weighted(0.2),
    )
        .prop_map(
            |(dim, li, kernel, hf, jit, seed, field, tensor, artificial)| {
                let ls = lattices(dim);
                OperatorCase {
                    lattice: ls[li % ls.len()],
                    kernel,
                    hfact: hf as f64 / 100.0,
                    jitter: jit as f64 / 100.0,
                    seed,
                    field,
                    tensor,
                    artificial,
                }
            },
        )
}
