//! Kernel invariants (docs/theory.md §2), in every dimension and for every kernel.

use proptest::prelude::*;
use sph_diffusion::kernel::batch::{eval_fast, eval_reference, ShapeValues};
use sph_diffusion::kernel::{
    integrate_pieces, quadrature, with_kernel, Kernel, KernelName, Normalised,
};
use std::f64::consts::PI;

mod common;

const EPS: f64 = f64::EPSILON;

/// C_ν from docs/theory.md §2 (closed forms), an independent check of the quadrature.
fn table(k: KernelName, dim: usize) -> f64 {
    use KernelName::*;
    let e9 = (-9.0f64).exp();
    let erf3 = libm::erf(3.0);
    let t = match k {
        M4 => [2.0 / 3.0, 10.0 / (7.0 * PI), 1.0 / PI],
        M5 => [1.0 / 24.0, 96.0 / (1199.0 * PI), 1.0 / (20.0 * PI)],
        M6 => [1.0 / 120.0, 7.0 / (478.0 * PI), 1.0 / (120.0 * PI)],
        WendlandC2 => [3.0 / 4.0, 7.0 / (4.0 * PI), 21.0 / (16.0 * PI)],
        WendlandC4 => [27.0 / 32.0, 9.0 / (4.0 * PI), 495.0 / (256.0 * PI)],
        WendlandC6 => [15.0 / 16.0, 39.0 / (14.0 * PI), 1365.0 / (512.0 * PI)],
        // ∫₀³ e^(−q²) q^(ν−1) dq in closed form, times the sphere area.
        Gaussian => [
            1.0 / (PI.sqrt() * erf3),
            1.0 / (PI * (1.0 - e9)),
            1.0 / (PI.powf(1.5) * erf3 - 6.0 * PI * e9),
        ],
    };
    t[dim - 1]
}

#[test]
fn normalisation_matches_closed_forms() {
    for k in KernelName::ALL {
        for dim in 1..=3 {
            let c = k.normalisation(dim);
            let want = table(k, dim);
            // Gauss–Legendre is exact for these polynomials; what is left is the round-off
            // of ~100 positive terms (and of erf/exp for the Gaussian).
            assert!(
                (c - want).abs() <= 1e-14 * want,
                "{k} {dim}D: C = {c:.17e}, table {want:.17e}"
            );
            println!("C_nu {k} {dim}D = {c:.15e}");
        }
    }
}

/// ∫ g(x⃗) dV over the ball of radius R, by Gauss–Legendre in r (on the kernel's pieces) times
/// an angular rule that is exact for the low-order polynomials in the direction used here.
fn ball_integral<K: Kernel>(dim: usize, g: impl Fn([f64; 3], f64) -> f64) -> f64 {
    match dim {
        1 => integrate_pieces::<K>(|r| g([r, 0.0, 0.0], r) + g([-r, 0.0, 0.0], r)),
        2 => {
            let m = 16; // trapezoid in φ: exact for trigonometric degree < 16
            (0..m)
                .map(|j| {
                    let phi = 2.0 * PI * (j as f64 + 0.5) / m as f64;
                    let (s, c) = phi.sin_cos();
                    integrate_pieces::<K>(|r| g([r * c, r * s, 0.0], r) * r) * 2.0 * PI / m as f64
                })
                .sum()
        }
        _ => {
            let (mu, wmu) = quadrature::nodes_weights();
            let m = 16;
            let mut total = 0.0;
            for (i, &ct) in mu.iter().enumerate() {
                let st = (1.0 - ct * ct).sqrt();
                for j in 0..m {
                    let phi = 2.0 * PI * (j as f64 + 0.5) / m as f64;
                    let (s, c) = phi.sin_cos();
                    let dir = [st * c, st * s, ct];
                    total += wmu[i] * 2.0 * PI / m as f64
                        * integrate_pieces::<K>(|r| {
                            g([r * dir[0], r * dir[1], r * dir[2]], r) * r * r
                        });
                }
            }
            total
        }
    }
}

fn moments<K: Kernel>(dim: usize) {
    let kern = Normalised::<K>::new(dim);
    let h = 1.0;
    let w = ball_integral::<K>(dim, |_, r| kern.w(r, h));
    let xw = ball_integral::<K>(dim, |x, r| x[0] * kern.w(r, h));
    let yw = ball_integral::<K>(dim, |x, r| x[dim - 1] * kern.w(r, h));
    let grad = ball_integral::<K>(dim, |x, r| {
        if r > 0.0 {
            x[0] / r * kern.dw(r, h)
        } else {
            0.0
        }
    });
    let xdw = ball_integral::<K>(dim, |x, r| {
        if r > 0.0 {
            x[0] * x[0] / r * kern.dw(r, h)
        } else {
            0.0
        }
    });
    let (tol_w, want_xdw, tol_xdw) = if K::NAME == KernelName::Gaussian {
        // The truncated Gaussian is renormalised (∫W = 1 exactly) but jumps at q = 3, so the
        // integration by parts behind ∫ x ∂W/∂x = −1 misses the boundary term (docs/theory.md §2).
        (1e-13, [-0.9996, -0.9989, -0.9975][dim - 1], 1e-4)
    } else {
        (1e-13, -1.0, 1e-12)
    };
    let name = K::NAME;
    assert!((w - 1.0).abs() < tol_w, "{name} {dim}D ∫W = {w}");
    // Odd moments cancel between opposite directions of the angular rule: round-off only.
    assert!(
        xw.abs() < 1e-14 && yw.abs() < 1e-14,
        "{name} {dim}D ∫xW = {xw}, {yw}"
    );
    assert!(grad.abs() < 1e-13, "{name} {dim}D ∫∇W = {grad}");
    assert!(
        (xdw - want_xdw).abs() < tol_xdw,
        "{name} {dim}D ∫x∂W/∂x = {xdw:.6}, want {want_xdw}"
    );
}

#[test]
fn moments_in_every_dimension() {
    for k in KernelName::ALL {
        for dim in 1..=3 {
            with_kernel!(k, K => moments::<K>(dim));
        }
    }
}

fn max_abs(g: impl Fn(f64) -> f64, radius: f64) -> f64 {
    (0..=20_000)
        .map(|i| g(radius * i as f64 / 20_000.0).abs())
        .fold(0.0, f64::max)
}

fn signs_and_derivatives<K: Kernel>() {
    let r = K::RADIUS;
    let n = 100_000;
    for i in 0..n {
        let q = r * i as f64 / n as f64;
        assert!(K::f(q) >= 0.0, "{} f({q}) < 0", K::NAME);
        assert!(K::df(q) <= 0.0, "{} f'({q}) > 0", K::NAME);
    }
    // Central differences: truncation δ²/6 |f'''| ≲ 1e-10·max|f'''| with δ = 1e-5, round-off
    // ε·max|f|/δ ≈ 2e-11·max|f|; a relative tolerance of 1e-8 of the scale covers both.
    let delta = 1e-5;
    let s1 = max_abs(K::df, r) + max_abs(K::f, r);
    let s2 = max_abs(K::d2f, r) + max_abs(K::df, r);
    for i in 1..2000 {
        let q = (r - 3.0 * delta) * i as f64 / 2000.0;
        let fd1 = (K::f(q + delta) - K::f(q - delta)) / (2.0 * delta);
        let fd2 = (K::df(q + delta) - K::df(q - delta)) / (2.0 * delta);
        assert!(
            (fd1 - K::df(q)).abs() < 1e-8 * s1,
            "{} f'({q}): {fd1} vs {}",
            K::NAME,
            K::df(q)
        );
        assert!(
            (fd2 - K::d2f(q)).abs() < 1e-8 * s2,
            "{} f''({q}): {fd2} vs {}",
            K::NAME,
            K::d2f(q)
        );
    }
    // Support: zero at and beyond R. The polynomial kernels reach zero continuously (their
    // value just inside R is tiny); the truncated Gaussian jumps from e^(−9).
    for q in [r, r + 1e-12, r + 0.5, 1e3] {
        assert_eq!(
            (K::f(q), K::df(q), K::d2f(q)),
            (0.0, 0.0, 0.0),
            "{} at {q}",
            K::NAME
        );
        assert_eq!(
            (K::f_fast(q), K::df_fast(q), K::d2f_fast(q)),
            (0.0, 0.0, 0.0)
        );
    }
    let just_inside = r * (1.0 - 1e-9);
    if K::NAME == KernelName::Gaussian {
        let jump = K::f(just_inside) / K::f(0.0);
        assert!(
            (jump - (-9.0f64).exp()).abs() < 1e-11,
            "Gaussian jump {jump}"
        );
    } else {
        assert!(K::f(just_inside).abs() < 1e-20 && K::df(just_inside).abs() < 1e-14);
    }
}

#[test]
fn signs_finite_differences_and_support() {
    for k in KernelName::ALL {
        with_kernel!(k, K => signs_and_derivatives::<K>());
    }
}

/// Scale for the reference-vs-fast comparison: each form is ≤ ~15 flops on terms bounded by
/// the largest |f|, |f'|, |f''|, so 16 ulp of that scale bounds their difference.
fn scale<K: Kernel>() -> f64 {
    let r = K::RADIUS;
    max_abs(K::f, r) + max_abs(K::df, r) + max_abs(K::d2f, r)
}

fn check_fast_matches<K: Kernel>(q: f64) -> Result<(), TestCaseError> {
    let tol = 16.0 * EPS * scale::<K>();
    for (a, b, what) in [
        (K::f(q), K::f_fast(q), "f"),
        (K::df(q), K::df_fast(q), "f'"),
        (K::d2f(q), K::d2f_fast(q), "f''"),
    ] {
        prop_assert!(
            (a - b).abs() <= tol,
            "{} {what}({q:e}): ref {a:e} fast {b:e}",
            K::NAME
        );
    }
    Ok(())
}

/// q values that stress the pieces: exactly 0, R and the break points, their ulp neighbours,
/// beyond R, and uniform values in [0, R].
fn q_strategy(k: KernelName) -> impl Strategy<Value = f64> {
    let r = k.radius();
    let special: Vec<f64> = with_kernel!(k, K => {
        let mut v = vec![0.0, r];
        v.extend_from_slice(K::BREAKS);
        v
    });
    prop_oneof![
        (0usize..special.len(), -4i64..=4).prop_map(move |(i, ulps)| {
            let x = special[i];
            f64::from_bits((x.to_bits() as i64 + ulps).max(0) as u64)
        }),
        (0u64..1_000_000).prop_map(move |i| r * i as f64 / 1_000_000.0),
        (0u64..1000).prop_map(move |i| r * (1.0 + i as f64 / 100.0)),
    ]
}

proptest! {
    #![proptest_config(common::proptest_config(None))]

    #[test]
    fn fast_forms_match_reference(
        (k, q) in prop::sample::select(KernelName::ALL.to_vec())
            .prop_flat_map(|k| (Just(k), q_strategy(k)))
    ) {
        with_kernel!(k, K => check_fast_matches::<K>(q))?;
    }

    /// The density solve's (W, ∂W/∂h) at one h forms the h-only factors once: the same
    /// numbers as `w_fast` and `dw_dh_fast`, to the bit.
    #[test]
    fn w_and_dw_dh_at_one_h_match_the_single_forms(
        k in prop::sample::select(KernelName::ALL.to_vec()),
        dim in 1usize..=3,
        h in 1e-3f64..1e3,
        qs in prop::collection::vec(0.0f64..3.5, 1..20),
    ) {
        with_kernel!(k, K => {
            let kern = Normalised::<K>::new(dim);
            let at = kern.w_and_dw_dh_fast(h);
            for &q in &qs {
                let r = q * h;
                let (w, dw_dh) = at(r);
                prop_assert_eq!(w.to_bits(), kern.w_fast(r, h).to_bits(), "W at r = {}", r);
                prop_assert_eq!(dw_dh.to_bits(), kern.dw_dh_fast(r, h).to_bits(), "dW/dh at r = {}", r);
            }
        });
    }

    #[test]
    fn batch_paths_agree(k in prop::sample::select(KernelName::ALL.to_vec()),
                         qs in prop::collection::vec(0u64..3_500_000, 0..70)) {
        // Lengths 0..70 cover empty batches, partial lanes and tails.
        let q: Vec<f64> = qs.iter().map(|&i| i as f64 * 1e-6).collect();
        let mut a = ShapeValues::zeros(q.len());
        let mut b = ShapeValues::zeros(q.len());
        with_kernel!(k, K => {
            eval_reference::<K>(&q, &mut a);
            eval_fast::<K>(&q, &mut b);
            let tol = 16.0 * EPS * scale::<K>();
            for i in 0..q.len() {
                prop_assert!((a.f[i] - b.f[i]).abs() <= tol);
                prop_assert!((a.df[i] - b.df[i]).abs() <= tol);
                prop_assert!((a.d2f[i] - b.d2f[i]).abs() <= tol);
            }
        });
    }
}

#[test]
fn gaussian_fast_exp_is_within_two_ulp() {
    // The fast Gaussian's exp is a polynomial; check it directly against libm over the range
    // the kernel uses (q² ≤ 9) and beyond.
    use sph_diffusion::kernel::Gaussian;
    for i in 0..100_000 {
        let q = 3.0 * i as f64 / 100_000.0;
        let want = (-q * q).exp();
        let got = Gaussian::f_fast(q);
        assert!(
            (got - want).abs() <= 2.0 * EPS * want,
            "exp(-{}) = {got:e} vs {want:e}",
            q * q
        );
    }
}
