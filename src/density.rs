//! Summation density with h = h_fact (m/ρ)^(1/ν), solved together per particle, and the grad-h
//! term Ω (Price 2012, JCP 231, 759, §2.4).
//!
//! For each particle the root of g(h) = ρ_sum(h) − m (h_fact/h)^ν is found by Newton–Raphson,
//! falling back to bisection whenever a step leaves the bracket. g < 0 as h → 0 (only the self
//! term, C_ν f(0) < h_fact^ν for every kernel here at h_fact ≥ 1) and g > 0 once neighbours
//! enter, so the bracket always exists for a particle that has neighbours.
//!
//! The truncated Gaussian does not vanish at q = 3, so ρ_sum(h) jumps by m C_ν e⁻⁹ / h^ν
//! whenever a neighbour crosses the support: its equation can have no root, and the bisection
//! then stops on the jump, leaving a residual of that size (≲ 1e-5 ρ at h_fact 1.2 in 3D).
//!
//! Both paths run the same iteration over the same candidate list; they differ only in how
//! one evaluation of ρ_sum(h) and ∂ρ_sum/∂h is done (serial reference kernel, or SIMD lanes
//! of the fast kernel), which agree to round-off.

use crate::error::{Error, Result};
use crate::kernel::{with_kernel, Kernel, KernelName, Normalised};
use crate::lanes::sum_lanes;
use crate::neighbours::{cell_list, distance2, Criterion, NeighbourList};
use crate::particles::ParticleSet;
use crate::simd::simd_versions;
use crate::CodePath;
use rayon::prelude::*;

/// Options of the h–ρ iteration.
#[derive(Clone, Copy, Debug)]
pub struct DensityOptions {
    /// h = h_fact (m/ρ)^(1/ν).
    pub hfact: f64,
    /// Converged when |Δh| < tol·h.
    pub tol: f64,
    /// Iteration limit per particle.
    pub max_iter: usize,
}

impl DensityOptions {
    /// Defaults: tolerance 1e-12 (so ρ and h are consistent far below any discretisation
    /// error), at most 100 iterations.
    pub fn new(hfact: f64) -> Self {
        DensityOptions {
            hfact,
            tol: 1e-12,
            max_iter: 100,
        }
    }
}

/// What the solve did.
#[derive(Clone, Debug)]
pub struct DensityReport {
    /// Most iterations any particle needed.
    pub max_iterations: usize,
    /// Neighbour searches with a growing candidate radius.
    pub search_rounds: usize,
    /// The final symmetric list, r < R·max(h_a, h_b).
    pub neighbours: NeighbourList,
}

/// ρ_sum(h) and ∂ρ_sum/∂h at particle `a`, reference path: one pair at a time.
pub fn sums_reference<K: Kernel>(
    kern: &Normalised<K>,
    set: &ParticleSet,
    a: usize,
    candidates: &[u32],
    h: f64,
) -> (f64, f64) {
    let mut rho = set.mass[a] * kern.w(0.0, h);
    let mut drho = set.mass[a] * kern.dw_dh(0.0, h);
    for &b in candidates {
        let b = b as usize;
        let r = distance2(set, a, b).sqrt();
        rho += set.mass[b] * kern.w(r, h);
        drho += set.mass[b] * kern.dw_dh(r, h);
    }
    (rho, drho)
}

/// ρ_sum(h) and ∂ρ_sum/∂h at particle `a`, fast path.
pub fn sums_fast<K: Kernel>(
    kern: &Normalised<K>,
    set: &ParticleSet,
    a: usize,
    candidates: &[u32],
    h: f64,
) -> (f64, f64) {
    let (mut mass, mut r) = (Vec::new(), Vec::new());
    gather(set, a, candidates, &mut mass, &mut r);
    sums_lanes(kern, set.mass[a], &mass, &r, h)
}

/// The candidates' masses and distances from a, into `mass` and `r`.
fn gather(set: &ParticleSet, a: usize, candidates: &[u32], mass: &mut Vec<f64>, r: &mut Vec<f64>) {
    mass.clear();
    mass.extend(candidates.iter().map(|&b| set.mass[b as usize]));
    r.clear();
    r.extend(
        candidates
            .iter()
            .map(|&b| distance2(set, a, b as usize).sqrt()),
    );
}

/// Result of one particle's iteration.
enum Solved {
    Done {
        h: f64,
        rho: f64,
        omega: f64,
        iterations: usize,
    },
    /// R·h grew past the candidate radius: search again with a larger one.
    NeedsLargerSearch,
    NotConverged {
        h: f64,
        change: f64,
        iterations: usize,
    },
}

fn iterate(
    mut eval: impl FnMut(f64) -> (f64, f64),
    m: f64,
    h0: f64,
    dim: usize,
    radius: f64,
    search: f64,
    opts: &DensityOptions,
) -> Solved {
    let nu = dim as f64;
    let (mut lo, mut hi) = (0.0_f64, f64::INFINITY);
    let mut h = h0;
    let mut change = f64::INFINITY;
    let mut step_before_last = f64::INFINITY;
    let mut last_step = f64::INFINITY;
    for it in 1..=opts.max_iter {
        let (rho, drho) = eval(h);
        let rho_h = m * (opts.hfact / h).powi(dim as i32);
        let g = rho - rho_h;
        if g < 0.0 {
            lo = lo.max(h);
        } else {
            hi = hi.min(h);
        }
        let dg = drho + nu * rho_h / h;
        let newton = h - g / dg;
        // Safeguarded Newton (Press et al., rtsafe): take the Newton step when it stays in
        // the closed bracket (g = 0 exactly keeps h) and at least halves the step before
        // last; otherwise bisect. The bracket then shrinks even where ρ_sum(h) jumps (the
        // truncated Gaussian), where plain Newton cycles.
        let newton_ok = dg > 0.0
            && newton >= lo
            && newton <= hi
            && (newton - h).abs() <= 0.5 * step_before_last;
        let mut h_new = if newton_ok {
            newton
        } else if hi.is_finite() {
            0.5 * (lo + hi)
        } else {
            2.0 * h
        };
        // Sums are only complete for R·h ≤ search. Every h evaluated so far obeys that, so a
        // finite bracket stays inside; an open one is clamped to the largest usable h, and
        // only when g < 0 even there is a wider search needed.
        let h_max = search / radius;
        if h_new > h_max {
            if h >= h_max {
                return Solved::NeedsLargerSearch;
            }
            h_new = h_max;
        }
        change = (h_new - h).abs() / h;
        step_before_last = last_step;
        last_step = (h_new - h).abs();
        h = h_new;
        if change < opts.tol {
            let (rho, drho) = eval(h);
            let omega = 1.0 + h / (nu * rho) * drho;
            return Solved::Done {
                h,
                rho,
                omega,
                iterations: it,
            };
        }
    }
    Solved::NotConverged {
        h,
        change,
        iterations: opts.max_iter,
    }
}

/// Solves ρ, h and Ω for every particle and returns the final symmetric neighbour list.
///
/// Starts from the current `set.h` where positive, else from h_fact (m/ρ₀)^(1/ν) with ρ₀ the
/// mean density m·N/V. Candidate lists come from the cell list with radius 1.2 R·max h,
/// widened (up to half the box) while any particle's support outgrows it.
pub fn solve_density(
    set: &mut ParticleSet,
    kernel: KernelName,
    opts: &DensityOptions,
    path: CodePath,
) -> Result<DensityReport> {
    with_kernel!(kernel, K => solve_with::<K>(set, opts, path))
}

fn solve_with<K: Kernel>(
    set: &mut ParticleSet,
    opts: &DensityOptions,
    path: CodePath,
) -> Result<DensityReport> {
    let dim = set.dim();
    let n = set.len();
    if n == 0 {
        return Err(Error::Particles("no particles".into()));
    }
    if !(opts.hfact > 0.0 && opts.hfact.is_finite()) {
        return Err(Error::Parameter(format!(
            "hfact must be positive, got {}",
            opts.hfact
        )));
    }
    let kern = Normalised::<K>::new(dim);
    let mean_rho = set.mass.iter().sum::<f64>() / set.domain.volume();
    for a in 0..n {
        if set.h[a].is_nan() || set.h[a] <= 0.0 {
            set.h[a] = opts.hfact * (set.mass[a] / mean_rho).powf(1.0 / dim as f64);
        }
    }
    let half_box = (0..dim)
        .map(|k| 0.5 * set.domain.len[k])
        .fold(f64::INFINITY, f64::min);
    let mut search = (1.2 * K::RADIUS * set.h.iter().copied().fold(0.0, f64::max)).min(half_box);
    let mut pending: Vec<usize> = (0..n).collect();
    let mut max_iterations = 0;
    let mut rounds = 0;
    let mut candidates = NeighbourList::default();
    while !pending.is_empty() {
        rounds += 1;
        candidates = cell_list(set, Criterion::Fixed(search))?;
        let results: Vec<(usize, Solved)> = {
            let set_ref = &*set;
            let solve_one = |a: usize, (mass, r): &mut (Vec<f64>, Vec<f64>)| -> (usize, Solved) {
                let cand = candidates.of(a);
                let solved = match path {
                    CodePath::Reference => iterate(
                        |h| sums_reference(&kern, set_ref, a, cand, h),
                        set_ref.mass[a],
                        set_ref.h[a],
                        dim,
                        K::RADIUS,
                        search,
                        opts,
                    ),
                    CodePath::Fast => {
                        gather(set_ref, a, cand, mass, r);
                        iterate(
                            |h| sums_lanes(&kern, set_ref.mass[a], mass, r, h),
                            set_ref.mass[a],
                            set_ref.h[a],
                            dim,
                            K::RADIUS,
                            search,
                            opts,
                        )
                    }
                };
                (a, solved)
            };
            match path {
                CodePath::Reference => {
                    let mut none = (Vec::new(), Vec::new());
                    pending.iter().map(|&a| solve_one(a, &mut none)).collect()
                }
                // Each worker's buffers serve all its particles: an allocation per particle
                // made the workers wait on the allocator's lock.
                CodePath::Fast => pending
                    .par_iter()
                    .map_init(|| (Vec::new(), Vec::new()), |buf, &a| solve_one(a, buf))
                    .collect(),
            }
        };
        let mut again = Vec::new();
        for (a, solved) in results {
            match solved {
                Solved::Done {
                    h,
                    rho,
                    omega,
                    iterations,
                } => {
                    set.h[a] = h;
                    set.rho[a] = rho;
                    set.omega[a] = omega;
                    max_iterations = max_iterations.max(iterations);
                }
                Solved::NeedsLargerSearch => again.push(a),
                Solved::NotConverged {
                    h,
                    change,
                    iterations,
                } => {
                    return Err(Error::DensityNotConverged {
                        index: set.id[a] as usize,
                        position: set.position(a),
                        iterations,
                        h,
                        change,
                    })
                }
            }
        }
        if !again.is_empty() {
            if search >= half_box {
                let a = again[0];
                // Named as the scene numbers it (the lattice's or the particle file's order),
                // not by its place after the run's reordering by cell.
                let (index, position, max_support) =
                    (set.id[a] as usize, set.position(a), half_box);
                return Err(if candidates.of(a).is_empty() {
                    Error::IsolatedParticle {
                        index,
                        position,
                        max_support,
                    }
                } else {
                    Error::SupportExceedsBox {
                        index,
                        position,
                        max_support,
                    }
                });
            }
            search = (search * 1.5).min(half_box);
        }
        pending = again;
    }
    // Every solved h has R h ≤ the last round's search radius, which every particle's
    // candidates were found with, so the symmetric list is those candidates filtered (the same
    // sorted rows a fresh cell list gives, without a second search).
    let symmetric = Criterion::Symmetric {
        kernel_radius: K::RADIUS,
    };
    let neighbours = candidates.filtered(set, symmetric, search)?;
    Ok(DensityReport {
        max_iterations,
        search_rounds: rounds,
        neighbours,
    })
}

simd_versions! {
    /// ρ_sum(h) and ∂ρ_sum/∂h from precomputed distances, fast path (SIMD lanes).
    fn sums_lanes<K: Kernel>(
        kern: &Normalised<K>,
        m_self: f64,
        mass: &[f64],
        r: &[f64],
        h: f64,
    ) -> (f64, f64) {
        let at = kern.w_and_dw_dh_fast(h);
        let [rho, drho] = sum_lanes(r.len(), |i| {
            let (w, dw_dh) = at(r[i]);
            [mass[i] * w, mass[i] * dw_dh]
        });
        (
            m_self * kern.w_fast(0.0, h) + rho,
            m_self * kern.dw_dh_fast(0.0, h) + drho,
        )
    }
}
