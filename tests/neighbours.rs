//! The cell list returns exactly the brute-force neighbour set, in the same order.

use proptest::prelude::*;
use sph_diffusion::neighbours::{brute_force, cell_list, Criterion};
use sph_diffusion::particles::{Lattice, LatticeSpec, ParticleSet, PeriodicBox, SplitMix64};
use sph_diffusion::Error;

mod common;

/// A random set: jittered lattice or uniform points, in a box of random shape, with random
/// smoothing lengths, some points placed exactly on faces and corners.
fn random_set() -> impl Strategy<Value = (ParticleSet, f64)> {
    (
        1usize..=3,
        0u64..u64::MAX,
        0usize..3,
        4usize..14,
        [1u32..40, 1u32..40, 1u32..40],
    )
        .prop_map(|(dim, seed, kind, n, sides)| {
            let mut rng = SplitMix64::new(seed);
            let mut hi = [0.0; 3];
            let mut lo = [0.0; 3];
            for k in 0..dim {
                lo[k] = -(sides[k] as f64) * 0.05;
                hi[k] = lo[k] + 0.5 + sides[k] as f64 * 0.1;
            }
            let (mut set, spacing) = if kind == 0 {
                let lattice = [Lattice::Line, Lattice::Square, Lattice::Cubic][dim - 1];
                let spec = LatticeSpec {
                    lattice,
                    n,
                    lo,
                    hi,
                    jitter: 0.3,
                    seed,
                    rho0: 1.0,
                };
                let (set, info) = spec.build().unwrap();
                (set, info.spacing)
            } else {
                let domain = PeriodicBox::new(dim, lo, hi);
                let count = n.pow(dim as u32).min(400);
                let pts: Vec<[f64; 3]> = (0..count)
                    .map(|i| {
                        let mut p = [0.0; 3];
                        for k in 0..dim {
                            p[k] = match (kind, i % 5) {
                                // On a face (lower or upper edge of the box: wrap folds hi to lo).
                                (2, 0) => lo[k],
                                (2, 1) => hi[k],
                                _ => lo[k] + rng.next_f64() * domain.len[k],
                            };
                        }
                        p
                    })
                    .collect();
                let spacing = (domain.volume() / count as f64).powf(1.0 / dim as f64);
                (
                    ParticleSet::from_positions(domain, &pts, vec![1.0; count]),
                    spacing,
                )
            };
            for a in 0..set.len() {
                set.h[a] = spacing * (0.6 + 0.8 * rng.next_f64());
            }
            let min_len = (0..dim)
                .map(|k| set.domain.len[k])
                .fold(f64::INFINITY, f64::min);
            (set, min_len)
        })
}

proptest! {
    #![proptest_config(common::proptest_config(None))]

    #[test]
    fn cell_list_equals_brute_force((set, min_len) in random_set(), radius_frac in 1u32..50) {
        let symmetric = Criterion::Symmetric { kernel_radius: 2.0 };
        let fixed = Criterion::Fixed(min_len * radius_frac as f64 / 100.0);
        for criterion in [symmetric, fixed] {
            let fast = cell_list(&set, criterion);
            let slow = brute_force(&set, criterion);
            match (fast, slow) {
                (Ok(f), Ok(s)) => {
                    prop_assert_eq!(&f, &s);
                    for a in 0..set.len() {
                        prop_assert!(f.of(a).windows(2).all(|w| w[0] < w[1]), "sorted, no repeats");
                    }
                }
                // A box narrower than two supports is refused by both, never answered wrongly.
                (Err(Error::BoxTooNarrow { .. }), Err(Error::BoxTooNarrow { .. })) => {}
                (f, s) => prop_assert!(false, "cell list {:?} vs brute force {:?}", f.err(), s.err()),
            }
        }
    }

    /// A fixed-radius list filtered by the symmetric rule is the symmetric list the brute force
    /// finds, both when the radius covers every R h (the filter) and when it does not (the
    /// fresh search it falls back to), and a narrow box is refused as before.
    #[test]
    fn a_filtered_candidate_list_is_the_symmetric_list((set, min_len) in random_set(), radius_frac in 1u32..50) {
        let symmetric = Criterion::Symmetric { kernel_radius: 2.0 };
        let radius = min_len * radius_frac as f64 / 100.0;
        let Ok(candidates) = cell_list(&set, Criterion::Fixed(radius)) else {
            return Ok(());
        };
        match (candidates.filtered(&set, symmetric, radius), brute_force(&set, symmetric)) {
            (Ok(f), Ok(s)) => prop_assert_eq!(f, s),
            (Err(Error::BoxTooNarrow { .. }), Err(Error::BoxTooNarrow { .. })) => {}
            (f, s) => prop_assert!(false, "filtered {:?} vs brute force {:?}", f.err(), s.err()),
        }
    }
}

#[test]
fn narrow_box_is_refused() {
    let domain = PeriodicBox::new(1, [0.0; 3], [1.0, 0.0, 0.0]);
    let mut set =
        ParticleSet::from_positions(domain, &[[0.1, 0.0, 0.0], [0.6, 0.0, 0.0]], vec![1.0; 2]);
    set.h = vec![0.3, 0.3]; // support 0.6 > L/2
    let err = cell_list(&set, Criterion::Symmetric { kernel_radius: 2.0 }).unwrap_err();
    assert!(matches!(err, Error::BoxTooNarrow { axis: 0, .. }), "{err}");
    assert!(err.to_string().contains("needs at least 1.2"), "{err}");
}

#[test]
fn pair_at_exactly_the_support_is_excluded_by_both() {
    // r = 0.25 exactly representable; support R·h = 2 · 0.125 = 0.25; the rule is strict r < R h.
    let domain = PeriodicBox::new(1, [0.0; 3], [1.0, 0.0, 0.0]);
    let mut set = ParticleSet::from_positions(domain, &[[0.0; 3], [0.25, 0.0, 0.0]], vec![1.0; 2]);
    set.h = vec![0.125, 0.125];
    let c = Criterion::Symmetric { kernel_radius: 2.0 };
    assert_eq!(cell_list(&set, c).unwrap().pairs(), 0);
    assert_eq!(brute_force(&set, c).unwrap().pairs(), 0);
    set.h[1] = 0.125 * (1.0 + 1e-15); // now max(h) R > r: both see the pair, both ways
    assert_eq!(cell_list(&set, c).unwrap().pairs(), 2);
    assert_eq!(brute_force(&set, c).unwrap().pairs(), 2);
}

/// The density solve's list (its last candidate list, filtered) is the list a fresh symmetric
/// search gives, on jittered lattices of each dimension and kernels of radius 2 and 3.
#[test]
fn the_density_solves_list_is_a_fresh_symmetric_search() {
    use sph_diffusion::kernel::KernelName;
    for (dim, lattice) in [
        (1, Lattice::Line),
        (2, Lattice::Square),
        (3, Lattice::Cubic),
    ] {
        for kernel in [KernelName::M4, KernelName::Gaussian] {
            let n = [64, 24, 10][dim - 1];
            let p = common::prepared(lattice, n, 0.3, 5, kernel, 1.3);
            let fresh = cell_list(
                &p.set,
                Criterion::Symmetric {
                    kernel_radius: kernel.radius(),
                },
            )
            .unwrap();
            assert_eq!(p.neighbours, fresh, "{dim}D {kernel}");
            assert!(p.neighbours.pairs() > 0);
        }
    }
}
