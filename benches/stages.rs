//! `cargo bench --bench stages [FILTER]`: divan timings of every stage of a run, on jittered
//! lattices (M4, h_fact 1.2, K = I), fast and reference paths side by side.
//!
//! Sizes are 1e3, 1e4 and 1e5 particles; `SPHDIFF_BENCH_LARGE=1` adds 1e6 (3D) and 4e6 (2D).
//! `sphdiff bench` prints the same stages as one readable table with throughputs, the
//! fast/reference ratio and memory per particle; this harness is for divan's statistics and
//! filters (e.g. `cargo bench --bench stages -- rate_3d`).

use divan::Bencher;
use sph_diffusion::assemble::operator_matrix;
use sph_diffusion::conductivity::Conductivity;
use sph_diffusion::kernel::batch::{eval_fast, eval_reference, ShapeValues};
use sph_diffusion::kernel::{KernelName, M4};
use sph_diffusion::neighbours::{cell_list, Criterion};
use sph_diffusion::operator::{rate, Context, OperatorName, Rates};
use sph_diffusion::particles::{Lattice, LatticeSpec};
use sph_diffusion::setup::{prepare, Prepared};
use sph_diffusion::step::explicit::{step, Integrator, Workspace};
use sph_diffusion::step::Diffusion;
use sph_diffusion::CodePath;
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

fn main() {
    divan::main();
}

fn sizes(dim: usize) -> Vec<usize> {
    let mut s = vec![1_000, 10_000, 100_000];
    if std::env::var_os("SPHDIFF_BENCH_LARGE").is_some() {
        s.push(if dim == 3 { 1_000_000 } else { 4_000_000 });
    }
    s
}

fn sizes_2d() -> Vec<usize> {
    sizes(2)
}

fn sizes_3d() -> Vec<usize> {
    sizes(3)
}

/// Prepared lattices by (dim, N).
type Cache = Mutex<HashMap<(usize, usize), Arc<Prepared>>>;

/// Prepared lattices, built once per (dim, N) for all benchmarks.
fn lattice(dim: usize, n: usize) -> Arc<Prepared> {
    static CACHE: OnceLock<Cache> = OnceLock::new();
    let mut cache = CACHE.get_or_init(Default::default).lock().unwrap();
    cache
        .entry((dim, n))
        .or_insert_with(|| {
            let side = (n as f64).powf(1.0 / dim as f64).round() as usize;
            let spec = LatticeSpec::unit_box(
                if dim == 2 {
                    Lattice::Square
                } else {
                    Lattice::Cubic
                },
                side,
                0.05,
                1,
            );
            Arc::new(prepare(&spec, KernelName::M4, 1.2, CodePath::Fast).unwrap())
        })
        .clone()
}

fn field(p: &Prepared) -> Vec<f64> {
    (0..p.set.len())
        .map(|a| (std::f64::consts::TAU * p.set.pos[0][a]).sin())
        .collect()
}

fn time_rate(b: Bencher, dim: usize, n: usize, op: OperatorName, path: CodePath) {
    let p = lattice(dim, n);
    let k = Conductivity::isotropic(p.set.len(), dim, 1.0).unwrap();
    let ctx = Context::new(&p.set, &p.neighbours, KernelName::M4, &k);
    let t = field(&p);
    let mut out = Rates::new(p.set.len());
    b.bench_local(|| rate(op, path, &ctx, &t, &mut out).unwrap());
}

macro_rules! rate_benches {
    ($($name:ident: $dim:expr, $sizes:path, $op:expr, $path:expr;)*) => {$(
        #[divan::bench(args = $sizes(), sample_count = 5, sample_size = 1)]
        fn $name(b: Bencher, n: usize) {
            time_rate(b, $dim, n, $op, $path);
        }
    )*};
}

rate_benches! {
    rate_3d_brookshaw_fast: 3, sizes_3d, OperatorName::Brookshaw, CodePath::Fast;
    rate_3d_brookshaw_reference: 3, sizes_3d, OperatorName::Brookshaw, CodePath::Reference;
    rate_3d_espanol_revenga_fast: 3, sizes_3d, OperatorName::EspanolRevenga, CodePath::Fast;
    rate_3d_espanol_revenga_reference: 3, sizes_3d, OperatorName::EspanolRevenga, CodePath::Reference;
    rate_3d_direct_fast: 3, sizes_3d, OperatorName::DirectSecondDerivative, CodePath::Fast;
    rate_3d_direct_reference: 3, sizes_3d, OperatorName::DirectSecondDerivative, CodePath::Reference;
    rate_3d_2fd_fast: 3, sizes_3d, OperatorName::TwoFirstDerivatives, CodePath::Fast;
    rate_3d_2fd_reference: 3, sizes_3d, OperatorName::TwoFirstDerivatives, CodePath::Reference;
    rate_2d_brookshaw_fast: 2, sizes_2d, OperatorName::Brookshaw, CodePath::Fast;
    rate_2d_2fd_fast: 2, sizes_2d, OperatorName::TwoFirstDerivatives, CodePath::Fast;
}

#[divan::bench(args = sizes_3d(), sample_count = 5, sample_size = 1)]
fn kernel_batch_3d(b: Bencher, n: usize) {
    // f, f′, f″ at as many q values as the lattice has pairs.
    let pairs = lattice(3, n).neighbours.pairs();
    let q: Vec<f64> = (0..pairs)
        .map(|i| 2.2 * ((i * 7919) % 4096) as f64 / 4096.0)
        .collect();
    let mut out = ShapeValues::zeros(pairs);
    b.bench_local(|| eval_fast::<M4>(divan::black_box(&q), &mut out));
}

#[divan::bench(args = sizes_3d(), sample_count = 5, sample_size = 1)]
fn kernel_batch_3d_reference(b: Bencher, n: usize) {
    let pairs = lattice(3, n).neighbours.pairs();
    let q: Vec<f64> = (0..pairs)
        .map(|i| 2.2 * ((i * 7919) % 4096) as f64 / 4096.0)
        .collect();
    let mut out = ShapeValues::zeros(pairs);
    b.bench_local(|| eval_reference::<M4>(divan::black_box(&q), &mut out));
}

#[divan::bench(args = sizes_3d(), sample_count = 5, sample_size = 1)]
fn neighbours_3d(b: Bencher, n: usize) {
    let p = lattice(3, n);
    let c = Criterion::Symmetric { kernel_radius: 2.0 };
    b.bench_local(|| cell_list(&p.set, c).unwrap());
}

#[divan::bench(args = sizes_3d(), sample_count = 3, sample_size = 1)]
fn density_3d(b: Bencher, n: usize) {
    let side = (n as f64).cbrt().round() as usize;
    let spec = LatticeSpec::unit_box(Lattice::Cubic, side, 0.05, 1);
    b.bench_local(|| prepare(&spec, KernelName::M4, 1.2, CodePath::Fast).unwrap());
}

#[divan::bench(args = sizes_3d(), sample_count = 3, sample_size = 1)]
fn assembly_3d_2fd(b: Bencher, n: usize) {
    let p = lattice(3, n);
    let k = Conductivity::isotropic(p.set.len(), 3, 1.0).unwrap();
    let ctx = Context::new(&p.set, &p.neighbours, KernelName::M4, &k);
    b.bench_local(|| {
        operator_matrix(OperatorName::TwoFirstDerivatives, CodePath::Fast, &ctx).unwrap()
    });
}

#[divan::bench(args = [1_000, 10_000, 50_000], sample_count = 3, sample_size = 1)]
fn cholesky_factor_and_solve_2d_brookshaw(b: Bencher, n: usize) {
    let p = lattice(2, n);
    let k = Conductivity::isotropic(p.set.len(), 2, 1.0).unwrap();
    let ctx = Context::new(&p.set, &p.neighbours, KernelName::M4, &k);
    let l = operator_matrix(OperatorName::Brookshaw, CodePath::Fast, &ctx)
        .unwrap()
        .l;
    let a = l.diagonal_plus_scaled(&p.set.mass, -1e-3).unwrap();
    let t = field(&p);
    b.bench_local(|| {
        let f = sph_sparse::Cholesky::factor(&a).unwrap();
        f.solve(&t)
    });
}

#[divan::bench(args = sizes_3d(), sample_count = 5, sample_size = 1)]
fn explicit_rk2_step_3d_2fd(b: Bencher, n: usize) {
    let p = lattice(3, n);
    let k = Conductivity::isotropic(p.set.len(), 3, 1.0).unwrap();
    let mut sys = Diffusion::fixed(
        OperatorName::TwoFirstDerivatives,
        CodePath::Fast,
        &p.set,
        &p.neighbours,
        KernelName::M4,
        k,
    );
    let mut t = field(&p);
    let mut ws = Workspace::new(p.set.len());
    b.bench_local(|| step(&mut sys, Integrator::Rk2, &mut t, 1e-9, &mut ws).unwrap());
}
