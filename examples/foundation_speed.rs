//! Reference vs fast speed of kernel batches and of the neighbour build (release, medians).
//!
//! `cargo run --release --example foundation_speed`

use sph_diffusion::kernel::batch::{eval_fast, eval_reference, ShapeValues};
use sph_diffusion::kernel::{with_kernel, KernelName};
use sph_diffusion::neighbours::{brute_force, cell_list, Criterion};
use sph_diffusion::particles::{Lattice, LatticeSpec};
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time(runs: usize, mut f: impl FnMut()) -> f64 {
    median(
        (0..runs)
            .map(|_| {
                let s = Instant::now();
                f();
                s.elapsed().as_secs_f64()
            })
            .collect(),
    )
}

fn main() {
    // A batch that stays in L1/L2 cache, evaluated many times: with 1e7 values both paths
    // only measure the memory bus (32 bytes per q at ~10 GB/s).
    let n = 4096;
    let repeats = 2500;
    println!("kernel batches: f, f', f'' at {n} q values in [0, 1.1 R) × {repeats}, one thread, median of 5");
    println!("| kernel | reference ns/q | fast ns/q | ratio |");
    println!("|---|---|---|---|");
    for k in KernelName::ALL {
        let r = k.radius();
        let q: Vec<f64> = (0..n)
            .map(|i| 1.1 * r * ((i * 7919) % n) as f64 / n as f64)
            .collect();
        let mut out = ShapeValues::zeros(n);
        let (tr, tf) = with_kernel!(k, K => (
            time(5, || (0..repeats).for_each(|_| eval_reference::<K>(std::hint::black_box(&q), &mut out))),
            time(5, || (0..repeats).for_each(|_| eval_fast::<K>(std::hint::black_box(&q), &mut out))),
        ));
        println!(
            "| {k} | {:.2} | {:.2} | {:.1} |",
            tr * 1e9 / (n * repeats) as f64,
            tf * 1e9 / (n * repeats) as f64,
            tr / tf
        );
    }
    println!();
    println!("neighbour build, 3D cubic lattice with 0.3 jitter, r < 2·max(h_a, h_b), h = 1.2 dx:");
    println!("| particles | brute force (s) | cell list (s) | ratio | pairs |");
    println!("|---|---|---|---|---|");
    for side in [16usize, 24, 32] {
        let spec = LatticeSpec {
            lattice: Lattice::Cubic,
            n: side,
            lo: [0.0; 3],
            hi: [1.0; 3],
            jitter: 0.3,
            seed: 1,
            rho0: 1.0,
        };
        let (mut set, info) = spec.build().unwrap();
        set.h = vec![1.2 * info.spacing; set.len()];
        let c = Criterion::Symmetric { kernel_radius: 2.0 };
        let mut pairs = 0;
        let tb = time(3, || pairs = brute_force(&set, c).unwrap().pairs());
        let tc = time(5, || {
            cell_list(&set, c).unwrap();
        });
        println!(
            "| {} | {tb:.4} | {tc:.5} | {:.0} | {pairs} |",
            set.len(),
            tb / tc
        );
    }
    let spec = LatticeSpec {
        lattice: Lattice::Cubic,
        n: 46,
        lo: [0.0; 3],
        hi: [1.0; 3],
        jitter: 0.3,
        seed: 1,
        rho0: 1.0,
    };
    let (mut set, info) = spec.build().unwrap();
    set.h = vec![1.2 * info.spacing; set.len()];
    let tc = time(5, || {
        cell_list(&set, Criterion::Symmetric { kernel_radius: 2.0 }).unwrap();
    });
    println!(
        "cell list alone at {} particles: {tc:.3} s ({:.2e} particles/s, {} threads)",
        set.len(),
        set.len() as f64 / tc,
        rayon::current_num_threads()
    );
}
