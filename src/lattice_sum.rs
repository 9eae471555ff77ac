//! Linear analysis on perfect Bravais lattices (docs/theory.md §8): uniform ρ, h, Ω, so a sine mode
//! T = sin(k·x) is an eigenvector of every operator, with a decay rate given by a sum over the
//! lattice vectors s = r_a − r_b. These sums are independent of the neighbour search and of
//! the operator code, which the tests compare against them.

use crate::conductivity::{quad, trace, Sym3};
use crate::kernel::{with_kernel, Kernel, KernelName, Normalised};
use crate::operator::OperatorName;
use crate::particles::Lattice;

/// Lattice vectors within `radius` of the origin (self excluded), x-spacing `dx`.
pub fn lattice_vectors(l: Lattice, dx: f64, radius: f64) -> Vec<[f64; 3]> {
    let basis: Vec<[f64; 3]> = match l {
        Lattice::Line => vec![[dx, 0.0, 0.0]],
        Lattice::Square => vec![[dx, 0.0, 0.0], [0.0, dx, 0.0]],
        Lattice::Hexagonal => vec![[dx, 0.0, 0.0], [0.5 * dx, 0.5 * 3f64.sqrt() * dx, 0.0]],
        Lattice::Cubic => vec![[dx, 0.0, 0.0], [0.0, dx, 0.0], [0.0, 0.0, dx]],
        // Primitive vectors of fcc with conventional cube side 2 dx.
        Lattice::ClosePacked => vec![[dx, dx, 0.0], [dx, 0.0, dx], [0.0, dx, dx]],
    };
    let m = (radius / dx).ceil() as i64 + 2;
    let range = |k: usize| if k < basis.len() { -m..=m } else { 0..=0 };
    let mut out = Vec::new();
    for i in range(0) {
        for j in range(1) {
            for k in range(2) {
                let mut v = [0.0; 3];
                for (b, c) in basis.iter().zip([i, j, k]) {
                    for ax in 0..3 {
                        v[ax] += c as f64 * b[ax];
                    }
                }
                let r2: f64 = v.iter().map(|x| x * x).sum();
                if r2 > 0.0 && r2 < radius * radius {
                    out.push(v);
                }
            }
        }
    }
    out
}

/// Volume per particle of lattice `l` with x-spacing `dx`.
pub fn volume_per_particle(l: Lattice, dx: f64) -> f64 {
    match l {
        Lattice::Line => dx,
        Lattice::Square => dx * dx,
        Lattice::Hexagonal => 0.5 * 3f64.sqrt() * dx * dx,
        Lattice::Cubic => dx * dx * dx,
        Lattice::ClosePacked => 2.0 * dx * dx * dx,
    }
}

/// The uniform state of a perfect lattice: m, ρ (summation), h, Ω.
#[derive(Clone, Copy, Debug)]
pub struct LatticeState {
    /// Particle mass (ρ₀ = 1).
    pub m: f64,
    /// Summation density.
    pub rho: f64,
    /// Smoothing length, h = h_fact (m/ρ)^(1/ν).
    pub h: f64,
    /// Grad-h term.
    pub omega: f64,
    /// Neighbours inside the support, self excluded.
    pub neighbours: usize,
}

/// Solves the h–ρ equation of the infinite perfect lattice by bisection (ρ₀ = 1).
pub fn lattice_state(kernel: KernelName, l: Lattice, dx: f64, hfact: f64) -> LatticeState {
    with_kernel!(kernel, K => state::<K>(l, dx, hfact))
}

fn state<K: Kernel>(l: Lattice, dx: f64, hfact: f64) -> LatticeState {
    let dim = l.dim();
    let kern = Normalised::<K>::new(dim);
    let m = volume_per_particle(l, dx);
    let sums = |h: f64| {
        let vs = lattice_vectors(l, dx, K::RADIUS * h);
        let mut rho = m * kern.w(0.0, h);
        let mut drho = m * kern.dw_dh(0.0, h);
        for v in &vs {
            let r = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            rho += m * kern.w(r, h);
            drho += m * kern.dw_dh(r, h);
        }
        (rho, drho, vs.len())
    };
    let g = |h: f64| sums(h).0 - m * (hfact / h).powi(dim as i32);
    let h0 = hfact * m.powf(1.0 / dim as f64);
    let (mut lo, mut hi) = (0.5 * h0, 2.0 * h0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if g(mid) < 0.0 {
            lo = mid
        } else {
            hi = mid
        }
    }
    let h = 0.5 * (lo + hi);
    let (rho, drho, neighbours) = sums(h);
    LatticeState {
        m,
        rho,
        h,
        omega: 1.0 + h / (dim as f64 * rho) * drho,
        neighbours,
    }
}

/// The summation density ρ(h) = Σ_b m W(|s_b|, h) of the perfect lattice (ρ₀ = 1), self
/// included. Inverting h = h_fact (m/ρ(h))^(1/ν) gives h_fact = h (ρ(h)/m)^(1/ν): the h_fact
/// at which the support R h reaches a given distance, without solving for h.
pub fn lattice_density(kernel: KernelName, l: Lattice, dx: f64, h: f64) -> f64 {
    with_kernel!(kernel, K => density::<K>(l, dx, h))
}

fn density<K: Kernel>(l: Lattice, dx: f64, h: f64) -> f64 {
    let kern = Normalised::<K>::new(l.dim());
    let m = volume_per_particle(l, dx);
    let r = |v: &[f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    m * kern.w(0.0, h)
        + lattice_vectors(l, dx, K::RADIUS * h)
            .iter()
            .map(|v| m * kern.w(r(v), h))
            .sum::<f64>()
}

/// The 2FD gradient symbol g(k) = Σ_s (m/(Ωρ)) sin(k·s) ŝ F(s): the differenced gradient of
/// sin(k·x) is −g cos(k·x) on the perfect lattice, so g → k as kh → 0 and |g − k| is the
/// gradient's own error.
pub fn gradient_symbol(
    kernel: KernelName,
    l: Lattice,
    dx: f64,
    st: &LatticeState,
    k: [f64; 3],
) -> [f64; 3] {
    with_kernel!(kernel, K => symbol::<K>(l, dx, st, k))
}

fn symbol<K: Kernel>(l: Lattice, dx: f64, st: &LatticeState, k: [f64; 3]) -> [f64; 3] {
    let kern = Normalised::<K>::new(l.dim());
    let mut g = [0.0; 3];
    for s in &lattice_vectors(l, dx, K::RADIUS * st.h) {
        let r = (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt();
        let c = st.m / (st.omega * st.rho)
            * (k[0] * s[0] + k[1] * s[1] + k[2] * s[2]).sin()
            * kern.dw(r, st.h)
            / r;
        for d in 0..3 {
            g[d] += c * s[d];
        }
    }
    g
}

/// λ(k) with du/dt = λ T for T = sin(k·x), operator `op`, constant K, c_v = 1.
pub fn sine_rate(
    op: OperatorName,
    kernel: KernelName,
    l: Lattice,
    dx: f64,
    st: &LatticeState,
    k_tensor: &Sym3,
    k: [f64; 3],
) -> f64 {
    with_kernel!(kernel, K => rate::<K>(op, l, dx, st, k_tensor, k))
}

fn rate<K: Kernel>(
    op: OperatorName,
    l: Lattice,
    dx: f64,
    st: &LatticeState,
    kt: &Sym3,
    k: [f64; 3],
) -> f64 {
    let dim = l.dim();
    let kern = Normalised::<K>::new(dim);
    let (m, rho, h) = (st.m, st.rho, st.h);
    let nu = dim as f64;
    let vs = lattice_vectors(l, dx, K::RADIUS * h);
    let ks = |s: &[f64; 3]| k[0] * s[0] + k[1] * s[1] + k[2] * s[2];
    let unit = |s: &[f64; 3]| {
        let r = (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt();
        (r, [s[0] / r, s[1] / r, s[2] / r])
    };
    match op {
        // du_a = Σ c(s)(T_a − T_b) with T_a − T_b = sin θ (1 − cos k·s) + cos θ sin k·s; the odd
        // part cancels between ±s.
        OperatorName::Brookshaw | OperatorName::EspanolRevenga => vs
            .iter()
            .map(|s| {
                let (r, sh) = unit(s);
                let bracket = if op == OperatorName::Brookshaw {
                    2.0 * trace(kt) / nu
                } else {
                    (nu + 2.0) * quad(kt, sh) - trace(kt)
                };
                m / (rho * rho) * bracket * kern.dw(r, h) / r * (1.0 - ks(s).cos())
            })
            .sum(),
        OperatorName::DirectSecondDerivative => vs
            .iter()
            .map(|s| {
                let (r, sh) = unit(s);
                let rkr = quad(kt, sh);
                let hess = kern.d2w(r, h) * rkr + kern.dw(r, h) / r * (trace(kt) - rkr);
                m / rho * (ks(s).cos() - 1.0) * hess / rho
            })
            .sum(),
        // G = −cos θ g; the divergence returns −sin θ g·K·g/ρ.
        OperatorName::TwoFirstDerivatives => -quad(kt, symbol::<K>(l, dx, st, k)) / rho,
    }
}

/// A least-squares fit of a signed error e(kh) = floor + c (kh)² + d (kh)⁴ (docs/theory.md §8).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ErrorFit {
    /// The k → 0 limit: the error that refinement at fixed h_fact does not remove.
    pub floor: f64,
    /// The (kh)² coefficient: the leading smoothing error.
    pub c: f64,
    /// The (kh)⁴ coefficient, fitted so that it does not leak into the floor.
    pub d: f64,
    /// The largest |residual| left (the unfitted (kh)⁶ term and round-off).
    pub residual: f64,
}

impl ErrorFit {
    /// floor + c (kh)², the model drawn beside the data.
    pub fn leading(&self, kh: f64) -> f64 {
        self.floor + self.c * kh * kh
    }
}

/// Fits e = floor + c (kh)² + d (kh)⁴ to `points` = (kh, e) by least squares.
///
/// The error is signed and can cross zero, so an order is not assumed but fitted; with
/// wavelengths of 64 … 4096 spacings (kh ≲ 0.2) what the fit leaves is ≲ 1e-8.
pub fn fit_error(points: &[(f64, f64)]) -> ErrorFit {
    // Normal equations of the 3-parameter linear model in x = (kh)²; Gaussian elimination is
    // enough for a 3×3 system this well scaled (kh ≤ 0.3).
    let mut a = [[0.0; 3]; 3];
    let mut rhs = [0.0; 3];
    for &(kh, e) in points {
        let x = kh * kh;
        let basis = [1.0, x, x * x];
        for i in 0..3 {
            rhs[i] += basis[i] * e;
            for j in 0..3 {
                a[i][j] += basis[i] * basis[j];
            }
        }
    }
    for p in 0..3 {
        for r in p + 1..3 {
            let f = a[r][p] / a[p][p];
            for c in p..3 {
                a[r][c] -= f * a[p][c];
            }
            rhs[r] -= f * rhs[p];
        }
    }
    let mut coef = [0.0; 3];
    for i in (0..3).rev() {
        let s: f64 = (i + 1..3).map(|j| a[i][j] * coef[j]).sum();
        coef[i] = (rhs[i] - s) / a[i][i];
    }
    let residual = points
        .iter()
        .map(|&(kh, e)| {
            let x = kh * kh;
            (e - coef[0] - coef[1] * x - coef[2] * x * x).abs()
        })
        .fold(0.0, f64::max);
    ErrorFit {
        floor: coef[0],
        c: coef[1],
        d: coef[2],
        residual,
    }
}

/// The relative error of the sine-mode rate along x at a wavelength of `wavelength` spacings,
/// against the exact −k·K·k/ρ with ρ the summation density (docs/theory.md §8), on the lattice of unit
/// x-spacing that `st` was solved for; returns (kh, error).
pub fn sine_error(
    op: OperatorName,
    kernel: KernelName,
    l: Lattice,
    st: &LatticeState,
    k_tensor: &Sym3,
    wavelength: f64,
) -> (f64, f64) {
    let k = [2.0 * std::f64::consts::PI / wavelength, 0.0, 0.0];
    let exact = -quad(k_tensor, k) / st.rho;
    let lambda = sine_rate(op, kernel, l, 1.0, st, k_tensor, k);
    (k[0] * st.h, lambda / exact - 1.0)
}
