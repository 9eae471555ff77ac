//! Summation density, smoothing length and Ω (docs/theory.md §1, §8).

use sph_diffusion::density::{solve_density, sums_fast, sums_reference, DensityOptions};
use sph_diffusion::kernel::{with_kernel, Kernel, KernelName, Normalised};
use sph_diffusion::neighbours::{cell_list, Criterion};
use sph_diffusion::particles::{Lattice, LatticeSpec, ParticleSet, PeriodicBox};
use sph_diffusion::{CodePath, Error};

fn lattice(lattice: Lattice, n: usize, jitter: f64) -> ParticleSet {
    LatticeSpec::centred_box(lattice, n, jitter, 7)
        .build()
        .unwrap()
        .0
}

#[test]
fn perfect_lattices_match_independent_lattice_sums_and_spec() {
    // docs/theory.md §8, M4 at h_fact 1.2: ρ/ρ₀ − 1 and neighbours excluding self (two significant digits).
    let cases = [
        (Lattice::Line, 32, 1.8e-3, 4),
        (Lattice::Square, 32, -2.4e-4, 20),
        (Lattice::Hexagonal, 32, -8.8e-4, 18),
        (Lattice::Cubic, 16, 8.3e-4, 56),
        (Lattice::ClosePacked, 16, -2.0e-3, 54),
    ];
    for (l, n, spec_dev, spec_ngb) in cases {
        let mut set = lattice(l, n, 0.0);
        let vol = set.domain.volume() / set.len() as f64;
        let dx = 2.0 / n as f64;
        let report = solve_density(
            &mut set,
            KernelName::M4,
            &DensityOptions::new(1.2),
            CodePath::Fast,
        )
        .unwrap();
        let st = sph_diffusion::lattice_sum::lattice_state(KernelName::M4, l, dx, 1.2);
        assert!((st.m - vol).abs() < 1e-15);
        let (rho_lat, ngb_lat) = (st.rho, st.neighbours);
        let dev = set.rho[0] - 1.0;
        println!(
            "{l}: rho/rho0 - 1 = {dev:+.3e}, neighbours {}",
            report.neighbours.mean_count()
        );
        for a in 0..set.len() {
            // Two solutions of the same equation to 1e-12 in h: ρ agrees to ~ν·1e-12.
            assert!(
                (set.rho[a] - rho_lat).abs() < 1e-11,
                "{l} particle {a}: {} vs {rho_lat}",
                set.rho[a]
            );
            assert_eq!(report.neighbours.of(a).len(), ngb_lat, "{l} particle {a}");
        }
        assert_eq!(ngb_lat, spec_ngb, "{l}");
        assert!(
            (dev - spec_dev).abs() < 0.06 * spec_dev.abs(),
            "{l}: {dev:e} vs SPEC {spec_dev:e}"
        );
    }
}

#[test]
fn jittered_sets_converge_everywhere_on_every_kernel() {
    for k in KernelName::ALL {
        for (l, n) in [
            (Lattice::Line, 40),
            (Lattice::Hexagonal, 20),
            (Lattice::Cubic, 10),
        ] {
            let mut set = lattice(l, n, 0.4);
            let opts = DensityOptions::new(1.2);
            let rep = solve_density(&mut set, k, &opts, CodePath::Fast)
                .unwrap_or_else(|e| panic!("{k} {l}: {e}"));
            let dim = set.dim() as i32;
            let c_nu = k.normalisation(set.dim());
            for a in 0..set.len() {
                let rho_h = set.mass[a] * (1.2 / set.h[a]).powi(dim);
                // Converged to 1e-12 in h: ρ_h(h) then holds to ν·1e-12 relative. The truncated
                // Gaussian's ρ_sum(h) jumps by m C_ν e⁻⁹ / h^ν when a neighbour crosses q = 3,
                // so its equation may have no root: the iteration stops on the jump.
                let jump = if k == KernelName::Gaussian {
                    2.0 * set.mass[a] * c_nu * (-9.0f64).exp() / set.h[a].powi(dim)
                } else {
                    0.0
                };
                let resid = (set.rho[a] - rho_h).abs();
                assert!(
                    resid < 1e-10 * rho_h + jump,
                    "{k} {l} {a}: {} vs {rho_h}",
                    set.rho[a]
                );
                assert!(set.omega[a].is_finite() && set.omega[a] > 0.0);
            }
            assert!(
                rep.max_iterations <= 50,
                "{k} {l}: {} iterations",
                rep.max_iterations
            );
        }
    }
}

#[test]
fn dw_dh_and_omega_match_finite_differences() {
    for k in KernelName::ALL {
        with_kernel!(k, K => {
            for dim in 1..=3 {
                let kern = Normalised::<K>::new(dim);
                for i in 0..50 {
                    let r = K::RADIUS * 1.1 * i as f64 / 50.0;
                    let h = 0.7;
                    let d = 1e-6;
                    let fd = (kern.w(r, h + d) - kern.w(r, h - d)) / (2.0 * d);
                    // Central difference: truncation ~d²·|∂³W/∂h³| ≲ 1e-11, round-off ε/d ≈ 2e-10.
                    assert!((fd - kern.dw_dh(r, h)).abs() < 1e-8, "{k} {dim}D r={r}: {fd} vs {}", kern.dw_dh(r, h));
                }
            }
        });
    }
    // Ω = 1 + h/(νρ) ∂ρ_sum/∂h against a finite difference of ρ_sum in h.
    let mut set = lattice(Lattice::Square, 16, 0.3);
    solve_density(
        &mut set,
        KernelName::M4,
        &DensityOptions::new(1.2),
        CodePath::Reference,
    )
    .unwrap();
    let cand = cell_list(&set, Criterion::Fixed(0.9)).unwrap();
    let kern = Normalised::<sph_diffusion::kernel::M4>::new(2);
    for a in [0, 17, 100] {
        let h = set.h[a];
        let d = 1e-6 * h;
        let (rp, _) = sums_reference(&kern, &set, a, cand.of(a), h + d);
        let (rm, _) = sums_reference(&kern, &set, a, cand.of(a), h - d);
        let omega_fd = 1.0 + h / (2.0 * set.rho[a]) * (rp - rm) / (2.0 * d);
        assert!(
            (omega_fd - set.omega[a]).abs() < 1e-7,
            "Ω {a}: {omega_fd} vs {}",
            set.omega[a]
        );
    }
}

#[test]
fn reference_and_fast_agree() {
    for k in KernelName::ALL {
        for (l, n) in [
            (Lattice::Line, 30),
            (Lattice::Square, 14),
            (Lattice::ClosePacked, 12),
        ] {
            let base = lattice(l, n, 0.35);
            let mut r = base.clone();
            let mut f = base.clone();
            let opts = DensityOptions::new(1.3);
            solve_density(&mut r, k, &opts, CodePath::Reference).unwrap();
            let rep = solve_density(&mut f, k, &opts, CodePath::Fast).unwrap();
            let dim = f.dim() as f64;
            for a in 0..f.len() {
                // Both stop within 1e-12 of the same root in h; ρ ∝ h^−ν then differs by
                // ≤ ν·2e-12 relative (plus round-off).
                assert!(
                    (r.rho[a] - f.rho[a]).abs() <= 4.0 * dim * 1e-12 * r.rho[a],
                    "{k} {l} ρ {a}"
                );
                assert!((r.h[a] - f.h[a]).abs() <= 4e-12 * r.h[a], "{k} {l} h {a}");
            }
            // One evaluation at the same h: round-off only. ρ's terms are all positive, so
            // 32 ε relative; ∂ρ/∂h has mixed signs, bounded by 32 ε Σ|terms|.
            with_kernel!(k, K => {
                let kern = Normalised::<K>::new(f.dim());
                for a in 0..f.len() {
                    let cand = rep.neighbours.of(a);
                    let (r1, d1) = sums_reference(&kern, &f, a, cand, f.h[a]);
                    let (r2, d2) = sums_fast(&kern, &f, a, cand, f.h[a]);
                    let abs_d: f64 = f.mass[a] * kern.dw_dh(0.0, f.h[a]).abs()
                        + cand.iter().map(|&b| {
                            let r = sph_diffusion::neighbours::distance2(&f, a, b as usize).sqrt();
                            f.mass[b as usize] * kern.dw_dh(r, f.h[a]).abs()
                        }).sum::<f64>();
                    assert!((r1 - r2).abs() <= 32.0 * f64::EPSILON * r1, "{k} ρ {a}");
                    assert!((d1 - d2).abs() <= 32.0 * f64::EPSILON * abs_d, "{k} ∂ρ/∂h {a}");
                }
            });
        }
    }
}

#[test]
fn support_wider_than_the_box_is_a_clear_error() {
    // M6 at h_fact 1.3 on an 8³ fcc lattice in [−1, 1]³ needs R·h ≈ 1.23 > L/2 = 1.
    let mut set = lattice(Lattice::ClosePacked, 8, 0.0);
    let err = solve_density(
        &mut set,
        KernelName::M6,
        &DensityOptions::new(1.3),
        CodePath::Fast,
    )
    .unwrap_err();
    assert!(matches!(err, Error::SupportExceedsBox { .. }), "{err}");
}

#[test]
fn isolated_particle_is_a_clear_error() {
    let domain = PeriodicBox::new(1, [0.0; 3], [10.0, 0.0, 0.0]);
    let mut set =
        ParticleSet::from_positions(domain, &[[2.5, 0.0, 0.0], [7.5, 0.0, 0.0]], vec![1.0; 2]);
    let err = solve_density(
        &mut set,
        KernelName::M4,
        &DensityOptions::new(1.2),
        CodePath::Fast,
    )
    .unwrap_err();
    assert!(matches!(err, Error::IsolatedParticle { .. }), "{err}");
    assert!(err.to_string().contains("no neighbour"));
    let mut one = ParticleSet::from_positions(domain, &[[2.5, 0.0, 0.0]], vec![1.0]);
    assert!(matches!(
        solve_density(
            &mut one,
            KernelName::M4,
            &DensityOptions::new(1.2),
            CodePath::Reference
        ),
        Err(Error::IsolatedParticle { index: 0, .. })
    ));
    // Reordered by cell (as a run reorders them), the particle is still named by its number
    // in the order given, with its position (review 2026-12-24: the place after sorting).
    let mut sorted =
        ParticleSet::from_positions(domain, &[[7.5, 0.0, 0.0], [2.5, 0.0, 0.0]], vec![1.0; 2]);
    sorted.sort_by_cell(1.0);
    assert_eq!(sorted.id, [1, 0]);
    let err = solve_density(
        &mut sorted,
        KernelName::M4,
        &DensityOptions::new(1.2),
        CodePath::Fast,
    )
    .unwrap_err();
    let Error::IsolatedParticle {
        index, position, ..
    } = err
    else {
        panic!("{err}");
    };
    assert_eq!((index, position), (1, [2.5, 0.0, 0.0]));
}
