//! Sine-mode accuracy of each operator on perfect lattices (docs/theory.md §8): the relative error of the
//! decay rate against −k·K·k/ρ is a signed floor + c (kh)² at fixed h_fact. The floor and c
//! are fitted from a resolution sweep and checked against what the mathematics says:
//! - 2FD: no floor on lattices with an isotropic second moment (rate built on the summation
//!   density), order 2;
//! - Brookshaw: floor Ω − 1 exactly (the k → 0 limit of its lattice sum is −Ω k² k/ρ, from
//!   h ∂W/∂h = −νW − rF);
//! - Español–Revenga with K = kI is Brookshaw's operator, so the same floor;
//! - ER at an angle and the direct operator: floors measured and reported.

use sph_diffusion::conductivity::{field_aligned, isotropic_tensor, Sym3};
use sph_diffusion::kernel::KernelName;
use sph_diffusion::lattice_sum::{fit_error, lattice_state, sine_error};
use sph_diffusion::operator::OperatorName;
use sph_diffusion::particles::Lattice;

/// (kh, relative error of λ) at a wavelength of `n` spacings along x.
fn rel_error(
    op: OperatorName,
    kernel: KernelName,
    l: Lattice,
    hfact: f64,
    kt: &Sym3,
    n: f64,
) -> (f64, f64) {
    sine_error(op, kernel, l, &lattice_state(kernel, l, 1.0, hfact), kt, n)
}

/// (floor, c, max residual) of the shared fit floor + c (kh)² + d (kh)⁴: the (kh)⁴ term is
/// fitted so that it does not leak into the floor; what is left is the (kh)⁶ term, ≲ 1e-8 on
/// this sweep.
fn fit(points: &[(f64, f64)]) -> (f64, f64, f64) {
    let f = fit_error(points);
    (f.floor, f.c, f.residual)
}

/// Wavelengths of 64 … 4096 spacings: kh from ~0.15 to ~0.002, where the (kh)⁶ term left
/// after the fit is below 1e-9.
const SWEEP: [f64; 7] = [64.0, 128.0, 256.0, 512.0, 1024.0, 2048.0, 4096.0];

fn sweep(
    op: OperatorName,
    kernel: KernelName,
    l: Lattice,
    hfact: f64,
    kt: &Sym3,
) -> Vec<(f64, f64)> {
    SWEEP
        .iter()
        .map(|&n| rel_error(op, kernel, l, hfact, kt, n))
        .collect()
}

#[test]
fn two_first_derivatives_has_no_floor_and_converges_at_order_two() {
    for l in [
        Lattice::Square,
        Lattice::Hexagonal,
        Lattice::Cubic,
        Lattice::ClosePacked,
    ] {
        for kernel in KernelName::ALL {
            for hfact in [1.0, 1.2, 1.5] {
                let kt = isotropic_tensor(1.0, l.dim());
                let pts = sweep(OperatorName::TwoFirstDerivatives, kernel, l, hfact, &kt);
                let (floor, c, resid) = fit(&pts);
                let (e1, e2) = (pts[3].1, pts[4].1);
                let order = (e1 / e2).log2();
                println!("2FD {l} {kernel} hfact {hfact}: floor {floor:+.2e} c {c:+.3e} order {order:.3} (fit residual {resid:.1e})");
                // No floor: the lattice's second moment Σ s_i s_j F/s is isotropic and the rate
                // uses the summation density, so the k → 0 limit is exact; what is left of the
                // fitted floor is the (kh)⁶ term's leakage into the fit.
                assert!(
                    floor.abs() < 1e-7,
                    "2FD {l} {kernel} {hfact}: floor {floor:e}"
                );
                assert!(
                    (order - 2.0).abs() < 0.05,
                    "2FD {l} {kernel} {hfact}: order {order}"
                );
            }
        }
    }
}

#[test]
fn brookshaw_floor_is_omega_minus_one() {
    for l in Lattice::ALL {
        for kernel in KernelName::ALL {
            for hfact in [1.0, 1.2, 1.5] {
                let kt = isotropic_tensor(1.0, l.dim());
                let st = lattice_state(kernel, l, 1.0, hfact);
                for op in [OperatorName::Brookshaw, OperatorName::EspanolRevenga] {
                    let (floor, c, resid) = fit(&sweep(op, kernel, l, hfact, &kt));
                    if op == OperatorName::Brookshaw {
                        println!("brookshaw {l} {kernel} hfact {hfact}: floor {floor:+.4e} (Ω−1 = {:+.4e}) c {c:+.3e} resid {resid:.1e}", st.omega - 1.0);
                    }
                    // The fit recovers the k → 0 limit to the (kh)⁶ leakage.
                    assert!(
                        (floor - (st.omega - 1.0)).abs() < 1e-7,
                        "{op} {l} {kernel} {hfact}: floor {floor:e} vs Ω−1 {:e}",
                        st.omega - 1.0
                    );
                }
            }
        }
    }
}

#[test]
fn anisotropic_and_direct_floors_are_measured() {
    // Reported, and checked only for what the mathematics fixes: the fit must describe the
    // data (floor + c(kh)² with a residual far below the floor), and at fixed h_fact the
    // error must not converge to zero for these operators (their floor is a lattice sum that
    // differs from the continuum integral).
    let kernel = KernelName::M4;
    for l in [
        Lattice::Square,
        Lattice::Hexagonal,
        Lattice::Cubic,
        Lattice::ClosePacked,
    ] {
        for hfact in [1.0, 1.2, 1.5] {
            let dim = l.dim();
            let direct = fit(&sweep(
                OperatorName::DirectSecondDerivative,
                kernel,
                l,
                hfact,
                &isotropic_tensor(1.0, dim),
            ));
            println!(
                "direct {l} {kernel} hfact {hfact} K = I: floor {:+.4e} c {:+.3e} resid {:.1e}",
                direct.0, direct.1, direct.2
            );
            assert!(direct.2 < 0.05 * direct.0.abs());
            for deg in [0.0f64, 30.0, 45.0] {
                let th = deg.to_radians();
                // Field along the wave vector rotated by θ in the x–y plane: k·K·k = cos²θ.
                let kt = field_aligned(1.0, 0.0, [th.cos(), th.sin(), 0.0], dim);
                let er = fit(&sweep(OperatorName::EspanolRevenga, kernel, l, hfact, &kt));
                let tfd = fit(&sweep(
                    OperatorName::TwoFirstDerivatives,
                    kernel,
                    l,
                    hfact,
                    &kt,
                ));
                println!("ER {l} {kernel} hfact {hfact} K = b bᵀ at {deg}°: floor {:+.4e} c {:+.3e}; 2FD floor {:+.1e}", er.0, er.1, tfd.0);
                assert!(
                    er.2 < 0.05 * er.0.abs(),
                    "ER fit does not describe the data"
                );
                assert!(tfd.0.abs() < 1e-7, "2FD at {deg}°: floor {:e}", tfd.0);
            }
        }
    }
}
