//! Conductivity fields K: isotropic, constant tensor, field-aligned, azimuthal (ring), from a
//! function, or depending on T; and the physics layers that map heat conduction, flux-limited
//! radiation diffusion and dust fraction onto K and the diffused variable (docs/theory.md §4).
//!
//! Tensors are symmetric 3×3 stored as [xx, yy, zz, xy, xz, yz] ([`Sym3`]); components on axes
//! beyond the problem's dimension are zero, so traces are over the ν axes in use.

use crate::error::{Error, Result};
use crate::particles::ParticleSet;

/// A symmetric 3×3 tensor, its six components in the order [xx, yy, zz, xy, xz, yz]
/// (indexed as `k[Sym3::XY]`, or by number in formulas that read better so).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sym3(pub [f64; 6]);

impl Sym3 {
    /// Index of the xx component.
    pub const XX: usize = 0;
    /// Index of the yy component.
    pub const YY: usize = 1;
    /// Index of the zz component.
    pub const ZZ: usize = 2;
    /// Index of the xy (= yx) component.
    pub const XY: usize = 3;
    /// Index of the xz (= zx) component.
    pub const XZ: usize = 4;
    /// Index of the yz (= zy) component.
    pub const YZ: usize = 5;

    /// The six components.
    pub fn components(&self) -> &[f64; 6] {
        &self.0
    }

    /// k where the tensor is k I in `dim` dimensions (no off-diagonal part, the first `dim`
    /// diagonal entries equal): where a run takes a constant K as a scalar (`run::system`),
    /// and the operators and solvers their isotropic forms.
    pub fn scalar(&self, dim: usize) -> Option<f64> {
        let t = &self.0;
        let iso = t[3] == 0.0 && t[4] == 0.0 && t[5] == 0.0 && (0..dim).all(|i| t[i] == t[0]);
        iso.then_some(t[0])
    }

    /// The full matrix, row-major (VTK's order for tensors).
    pub fn to_matrix(&self) -> [f64; 9] {
        let s = &self.0;
        [s[0], s[3], s[4], s[3], s[1], s[5], s[4], s[5], s[2]]
    }
}

impl std::ops::Index<usize> for Sym3 {
    type Output = f64;
    #[inline(always)]
    fn index(&self, i: usize) -> &f64 {
        &self.0[i]
    }
}

impl std::ops::IndexMut<usize> for Sym3 {
    #[inline(always)]
    fn index_mut(&mut self, i: usize) -> &mut f64 {
        &mut self.0[i]
    }
}

/// v·K·v.
#[inline(always)]
pub fn quad(k: &Sym3, v: [f64; 3]) -> f64 {
    k[0] * v[0] * v[0]
        + k[1] * v[1] * v[1]
        + k[2] * v[2] * v[2]
        + 2.0 * (k[3] * v[0] * v[1] + k[4] * v[0] * v[2] + k[5] * v[1] * v[2])
}

/// K·v.
#[inline(always)]
pub fn apply(k: &Sym3, v: [f64; 3]) -> [f64; 3] {
    [
        k[0] * v[0] + k[3] * v[1] + k[4] * v[2],
        k[3] * v[0] + k[1] * v[1] + k[5] * v[2],
        k[4] * v[0] + k[5] * v[1] + k[2] * v[2],
    ]
}

/// tr K.
#[inline(always)]
pub fn trace(k: &Sym3) -> f64 {
    k[0] + k[1] + k[2]
}

/// K = k I on the first `dim` axes.
pub fn isotropic_tensor(k: f64, dim: usize) -> Sym3 {
    let mut t = Sym3::default();
    for d in 0..dim {
        t[d] = k;
    }
    t
}

/// K = κ_∥ b bᵀ + κ_⊥ (I − b bᵀ) on the first `dim` axes, b a unit vector.
pub fn field_aligned(kappa_par: f64, kappa_perp: f64, b: [f64; 3], dim: usize) -> Sym3 {
    let d = kappa_par - kappa_perp;
    let mut t = isotropic_tensor(kappa_perp, dim);
    t[0] += d * b[0] * b[0];
    t[1] += d * b[1] * b[1];
    t[2] += d * b[2] * b[2];
    t[3] += d * b[0] * b[1];
    t[4] += d * b[0] * b[2];
    t[5] += d * b[1] * b[2];
    t
}

/// Validates a full 3×3 matrix (row-major, `dim`×`dim` used) and returns it as [`Sym3`].
///
/// Symmetric to 1e-12 of its largest entry and positive semi-definite with eigenvalues
/// ≥ −1e-12·‖K‖ (so b bᵀ rounded in floating point is accepted); anything else is refused with
/// `what` (a parameter or particle name) in the message.
pub fn validated(m: &[Vec<f64>], dim: usize, what: &str) -> Result<Sym3> {
    if m.len() != dim || m.iter().any(|row| row.len() != dim) {
        return Err(Error::Conductivity(format!(
            "{what}: expected a {dim}×{dim} matrix"
        )));
    }
    let mut full = [[0.0; 3]; 3];
    for i in 0..dim {
        for j in 0..dim {
            full[i][j] = m[i][j];
        }
    }
    let t = Sym3([
        full[0][0], full[1][1], full[2][2], full[0][1], full[0][2], full[1][2],
    ]);
    let scale = full.iter().flatten().map(|x| x.abs()).fold(0.0, f64::max);
    for i in 0..3 {
        for j in 0..3 {
            if !full[i][j].is_finite() {
                return Err(Error::Conductivity(format!(
                    "{what}: entry [{i}][{j}] is not finite"
                )));
            }
            if (full[i][j] - full[j][i]).abs() > 1e-12 * scale {
                return Err(Error::Conductivity(format!(
                    "{what}: not symmetric (K[{i}][{j}] = {} but K[{j}][{i}] = {})",
                    full[i][j], full[j][i]
                )));
            }
        }
    }
    check_psd(&t, what)?;
    Ok(t)
}

/// Refuses a tensor with an eigenvalue below −1e-12·‖K‖ or a non-finite entry.
pub fn check_psd(t: &Sym3, what: &str) -> Result<()> {
    if t.0.iter().any(|x| !x.is_finite()) {
        return Err(Error::Conductivity(format!("{what}: not finite: {t:?}")));
    }
    let lmin = min_eigenvalue(t);
    let scale = t.0.iter().map(|x| x.abs()).fold(0.0, f64::max);
    if lmin < -1e-12 * scale {
        return Err(Error::Conductivity(format!(
            "{what}: not positive semi-definite (smallest eigenvalue {lmin:e}); heat would flow from cold to hot"
        )));
    }
    Ok(())
}

/// Smallest eigenvalue of a symmetric 3×3 matrix (trigonometric closed form).
pub fn min_eigenvalue(t: &Sym3) -> f64 {
    eigenvalues(t)[0]
}

/// Eigenvalues of a symmetric 3×3 matrix in ascending order, by cyclic Jacobi rotations.
///
/// Accurate to a few ε‖K‖ even for repeated eigenvalues (the closed trigonometric form loses
/// √ε there, which would refuse a valid b bᵀ with its double zero).
pub fn eigenvalues(t: &Sym3) -> [f64; 3] {
    let mut m = [[t[0], t[3], t[4]], [t[3], t[1], t[5]], [t[4], t[5], t[2]]];
    for _sweep in 0..50 {
        let off = m[0][1].abs() + m[0][2].abs() + m[1][2].abs();
        let diag = m[0][0].abs() + m[1][1].abs() + m[2][2].abs();
        if off <= f64::EPSILON * 1e-3 * diag || off == 0.0 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if m[p][q] == 0.0 {
                continue;
            }
            // Rotation that zeroes m[p][q] (Golub & Van Loan, Algorithm 8.5.1).
            let theta = (m[q][q] - m[p][p]) / (2.0 * m[p][q]);
            let tan = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let tan = if theta == 0.0 { 1.0 } else { tan };
            let c = 1.0 / (tan * tan + 1.0).sqrt();
            let s = tan * c;
            for k in 0..3 {
                let (mkp, mkq) = (m[k][p], m[k][q]);
                m[k][p] = c * mkp - s * mkq;
                m[k][q] = s * mkp + c * mkq;
            }
            for k in 0..3 {
                let (mpk, mqk) = (m[p][k], m[q][k]);
                m[p][k] = c * mpk - s * mqk;
                m[q][k] = s * mpk + c * mqk;
            }
        }
    }
    let mut v = [m[0][0], m[1][1], m[2][2]];
    v.sort_by(f64::total_cmp);
    v
}

/// How a per-particle isotropic k is averaged over a pair.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mean {
    /// (k_a + k_b)/2.
    Arithmetic,
    /// 2 k_a k_b/(k_a + k_b): the right flux across a material interface; zero next to k = 0.
    Harmonic,
}

impl Mean {
    /// The pair average.
    #[inline(always)]
    pub fn of(self, ka: f64, kb: f64) -> f64 {
        match self {
            Mean::Arithmetic => 0.5 * (ka + kb),
            Mean::Harmonic => {
                let s = ka + kb;
                if s > 0.0 {
                    2.0 * ka * kb / s
                } else {
                    0.0
                }
            }
        }
    }
}

/// The conductivity of every particle, materialised.
///
/// The fields are private: the fast paths trust `uniform` (they skip the ∇K terms and the
/// gather of K_b), so it must describe `tensor`, and only the constructors here, which
/// derive it from the tensors they store, can make a value.
#[derive(Clone, Debug)]
pub struct Conductivity {
    /// K_a for every particle.
    tensor: Vec<Sym3>,
    /// k_a when K = k_a I (Brookshaw needs it), with the pair mean.
    scalar: Option<(Vec<f64>, Mean)>,
    /// True when every particle has the same K (∇·K vanishes).
    uniform: bool,
}

impl Conductivity {
    /// No particle's K: the conductivity of a [`Context::geometry`](crate::operator::Context::geometry),
    /// for the passes that never read K.
    pub const NONE: Conductivity = Conductivity {
        tensor: Vec::new(),
        scalar: None,
        uniform: true,
    };

    /// K_a for every particle.
    pub fn tensor(&self) -> &[Sym3] {
        &self.tensor
    }

    /// k_a for every particle and the pair mean, when K = k_a I (Brookshaw needs it).
    pub fn scalar(&self) -> Option<(&[f64], Mean)> {
        self.scalar.as_ref().map(|(k, m)| (k.as_slice(), *m))
    }

    /// Whether every particle has the same K (so ∇·K vanishes).
    pub fn is_uniform(&self) -> bool {
        self.uniform
    }

    /// K = k I, the same everywhere.
    pub fn isotropic(n: usize, dim: usize, k: f64) -> Result<Self> {
        if !(k >= 0.0 && k.is_finite()) {
            return Err(Error::Conductivity(format!(
                "k must be finite and ≥ 0, got {k}"
            )));
        }
        Ok(Conductivity {
            tensor: vec![isotropic_tensor(k, dim); n],
            scalar: Some((vec![k; n], Mean::Arithmetic)),
            uniform: true,
        })
    }

    /// K = k_a I per particle, averaged with `mean`.
    pub fn isotropic_field(k: Vec<f64>, dim: usize, mean: Mean) -> Result<Self> {
        if let Some(a) = k.iter().position(|x| !(*x >= 0.0 && x.is_finite())) {
            return Err(Error::Conductivity(format!(
                "particle {a}: k = {} must be finite and ≥ 0",
                k[a]
            )));
        }
        let uniform = k.windows(2).all(|w| w[0] == w[1]);
        Ok(Conductivity {
            tensor: k.iter().map(|&x| isotropic_tensor(x, dim)).collect(),
            scalar: Some((k, mean)),
            uniform,
        })
    }

    /// The same tensor everywhere (validated).
    pub fn constant_tensor(n: usize, t: Sym3) -> Result<Self> {
        check_psd(&t, "conductivity tensor")?;
        Ok(Conductivity {
            tensor: vec![t; n],
            scalar: None,
            uniform: true,
        })
    }

    /// A tensor per particle (each validated, errors name the particle).
    pub fn tensor_field(tensor: Vec<Sym3>) -> Result<Self> {
        for (a, t) in tensor.iter().enumerate() {
            check_psd(t, &format!("particle {a}"))?;
        }
        let uniform = tensor.windows(2).all(|w| w[0] == w[1]);
        Ok(Conductivity {
            tensor,
            scalar: None,
            uniform,
        })
    }

    /// Field-aligned K with a per-particle unit direction b(r) from `direction`; where it
    /// returns None (e.g. on the axis of a ring) K = 0.
    pub fn field_aligned(
        set: &ParticleSet,
        kappa_par: f64,
        kappa_perp: f64,
        direction: impl Fn([f64; 3]) -> Option<[f64; 3]>,
    ) -> Result<Self> {
        if !(kappa_par >= 0.0
            && kappa_perp >= 0.0
            && kappa_par.is_finite()
            && kappa_perp.is_finite())
        {
            return Err(Error::Conductivity(format!(
                "kappa_parallel = {kappa_par} and kappa_perp = {kappa_perp} must be finite and ≥ 0"
            )));
        }
        let dim = set.dim();
        let tensor = (0..set.len())
            .map(|a| match direction(set.position(a)) {
                Some(b) => field_aligned(kappa_par, kappa_perp, b, dim),
                None => Sym3::default(),
            })
            .collect();
        Conductivity::tensor_field(tensor)
    }

    /// The ring: b = φ̂ = (−y, x)/r about the z axis through `centre`, K = 0 on the axis.
    pub fn azimuthal(
        set: &ParticleSet,
        kappa_par: f64,
        kappa_perp: f64,
        centre: [f64; 2],
    ) -> Result<Self> {
        Conductivity::field_aligned(set, kappa_par, kappa_perp, |p| {
            let (x, y) = (p[0] - centre[0], p[1] - centre[1]);
            let r = (x * x + y * y).sqrt();
            (r > 0.0).then(|| [-y / r, x / r, 0.0])
        })
    }
}

/// A conductivity that depends on the field, K = k(T) I, clamped at T ≤ 0 so a small
/// undershoot cannot make it negative.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum NonlinearK {
    /// Porous medium, k = η max(T, 0).
    PorousMedium {
        /// η.
        eta: f64,
    },
    /// Power law, k = k₀ max(T, 0)^n (n = 5/2 is Spitzer-like).
    PowerLaw {
        /// k₀.
        k0: f64,
        /// n.
        n: f64,
    },
}

impl NonlinearK {
    /// k(T).
    pub fn k(&self, t: f64) -> f64 {
        let t = t.max(0.0);
        match *self {
            NonlinearK::PorousMedium { eta } => eta * t,
            NonlinearK::PowerLaw { k0, n } => k0 * t.powf(n),
        }
    }

    /// The conductivity of the field `t` (arithmetic pair mean: the harmonic one vanishes next
    /// to T = 0 and would freeze a front, docs/theory.md §6.6).
    pub fn conductivity(&self, t: &[f64], dim: usize) -> Result<Conductivity> {
        Conductivity::isotropic_field(
            t.iter().map(|&x| self.k(x)).collect(),
            dim,
            Mean::Arithmetic,
        )
    }
}

/// Flux-limited diffusion (Levermore & Pomraning 1981): λ(R) = (2 + R)/(6 + 3R + R²).
/// λ → 1/3 as R → 0 (optically thick) and λ → 1/R as R → ∞ (free streaming, |F| → cE).
pub fn levermore_pomraning(r: f64) -> f64 {
    (2.0 + r) / (6.0 + 3.0 * r + r * r)
}

/// Radiation diffusion coefficient c λ / (κ ρ) for E with opacity κ, density ρ, gradient |∇E|.
/// With `limit = false`, λ = 1/3.
pub fn radiation_coefficient(
    c: f64,
    kappa: f64,
    rho: f64,
    e: f64,
    grad_e: f64,
    limit: bool,
) -> f64 {
    let lambda = if limit {
        let r = grad_e / (kappa * rho * e.max(f64::MIN_POSITIVE));
        levermore_pomraning(r)
    } else {
        1.0 / 3.0
    };
    c * lambda / (kappa * rho)
}

/// Dust fraction (terminal-velocity approximation): dε/dt = −ρ⁻¹∇·(ε t_s ∇P). With K = ε t_s
/// and the diffused variable P it has the form of ρ du/dt = ∇·(K∇T) up to the sign of the
/// right-hand side, so the operator's rate with T = P and k = ε t_s gives −dε/dt.
pub fn dust_coefficient(epsilon: f64, stopping_time: f64) -> f64 {
    epsilon.max(0.0) * stopping_time
}
