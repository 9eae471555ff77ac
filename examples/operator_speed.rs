//! Fast vs reference speed of every operator's rate (release build, medians of several runs).
//!
//! `cargo run --release --example operator_speed -- [n_per_side] [runs]`
//! Default: 3D cubic lattice, 46³ ≈ 1e5 particles, M4, h_fact 1.2, K = I (tensor path).

use sph_diffusion::conductivity::Conductivity;
use sph_diffusion::kernel::KernelName;
use sph_diffusion::operator::{rate, Context, OperatorName, Rates};
use sph_diffusion::particles::{Lattice, LatticeSpec};
use sph_diffusion::setup::prepare;
use sph_diffusion::Path;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).map_or(46, |s| s.parse().expect("n"));
    let runs: usize = args.get(2).map_or(5, |s| s.parse().expect("runs"));
    let spec = LatticeSpec {
        lattice: Lattice::Cubic,
        n,
        lo: [-1.0; 3],
        hi: [1.0; 3],
        jitter: 0.05,
        seed: 1,
        rho0: 1.0,
    };
    let t0 = Instant::now();
    let p = prepare(&spec, KernelName::M4, 1.2, Path::Fast).expect("particles");
    let setup = t0.elapsed().as_secs_f64();
    let np = p.set.len();
    println!(
        "3D cubic, {np} particles, {:.1} neighbours, setup (lattice + density + list) {setup:.3} s, threads {}",
        p.neighbours.mean_count(),
        rayon::current_num_threads()
    );
    let k = Conductivity::isotropic(np, 3, 1.0).expect("k");
    let ctx = Context {
        set: &p.set,
        neighbours: &p.neighbours,
        kernel: KernelName::M4,
        conductivity: &k,
        c_v: 1.0,
        artificial: None,
    };
    let t: Vec<f64> = (0..np).map(|a| p.set.pos[0][a].sin()).collect();
    println!("| operator | reference (s) | fast (s) | ratio | fast particle updates/s |");
    println!("|---|---|---|---|---|");
    for op in OperatorName::ALL {
        let mut out = Rates::new(np);
        let mut time = |path| {
            let s = Instant::now();
            rate(op, path, &ctx, &t, &mut out).expect("rate");
            s.elapsed().as_secs_f64()
        };
        let fast = median((0..runs).map(|_| time(Path::Fast)).collect());
        let reference = median((0..runs.min(3)).map(|_| time(Path::Reference)).collect());
        println!(
            "| {op} | {reference:.4} | {fast:.4} | {:.2} | {:.3e} |",
            reference / fast,
            np as f64 / fast
        );
    }
}
