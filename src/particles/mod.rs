//! Particle storage (structure of arrays), the periodic box, and lattice generators.

mod lattice;
mod rng;

pub use lattice::{Lattice, LatticeInfo, LatticeSpec};
pub use rng::SplitMix64;

/// An axis-aligned periodic box; axes beyond `dim` are unused (length 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeriodicBox {
    /// Number of dimensions ν.
    pub dim: usize,
    /// Lower corner.
    pub lo: [f64; 3],
    /// Side lengths.
    pub len: [f64; 3],
}

impl PeriodicBox {
    /// A box with corners `lo` and `hi` on the first `dim` axes.
    pub fn new(dim: usize, lo: [f64; 3], hi: [f64; 3]) -> Self {
        let mut len = [0.0; 3];
        for k in 0..dim {
            len[k] = hi[k] - lo[k];
        }
        PeriodicBox { dim, lo, len }
    }

    /// Upper corner.
    pub fn hi(&self) -> [f64; 3] {
        let mut hi = self.lo;
        for k in 0..self.dim {
            hi[k] += self.len[k];
        }
        hi
    }

    /// Volume (length in 1D, area in 2D).
    pub fn volume(&self) -> f64 {
        self.len[..self.dim].iter().product()
    }

    /// Minimum-image separation r_a − r_b of two points inside the box.
    ///
    /// This one function serves the cell list and the brute-force oracle, so a pair at
    /// r ≈ R·h is classified identically by both. Positions are inside the box, so
    /// |dx| < L and one shift by ±L suffices; the selects keep it branch-free.
    #[inline(always)]
    pub fn separation(&self, a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
        self.minimum_image([a[0] - b[0], a[1] - b[1], a[2] - b[2]])
    }

    /// The minimum image of a difference of two positions inside the box (|d_k| < L_k).
    #[inline(always)]
    pub fn minimum_image(&self, d: [f64; 3]) -> [f64; 3] {
        std::array::from_fn(|k| Self::minimum_image_axis(d[k], self.len[k]))
    }

    /// The minimum image of a difference `dx` (|dx| < l) along an axis of length `l`: the one
    /// definition [`Self::minimum_image`] and the cell list's lanes share, so both classify
    /// a pair at the search radius alike.
    #[inline(always)]
    pub fn minimum_image_axis(dx: f64, l: f64) -> f64 {
        let dx = if dx > 0.5 * l { dx - l } else { dx };
        if dx < -0.5 * l {
            dx + l
        } else {
            dx
        }
    }

    /// Maps a point into the box.
    pub fn wrap(&self, p: [f64; 3]) -> [f64; 3] {
        let mut w = p;
        for k in 0..self.dim {
            let l = self.len[k];
            let mut x = (p[k] - self.lo[k]).rem_euclid(l);
            if x >= l {
                x -= l; // rem_euclid can round up to exactly l
            }
            w[k] = self.lo[k] + x;
        }
        w
    }
}

/// Particles as a structure of arrays.
///
/// Positions have three components in every dimension (unused ones are zero), so one code path
/// serves 1D, 2D and 3D.
#[derive(Clone, Debug)]
pub struct ParticleSet {
    /// The periodic domain.
    pub domain: PeriodicBox,
    /// Positions, one array per axis.
    pub pos: [Vec<f64>; 3],
    /// Masses.
    pub mass: Vec<f64>,
    /// Summation densities.
    pub rho: Vec<f64>,
    /// Smoothing lengths.
    pub h: Vec<f64>,
    /// Grad-h terms Ω.
    pub omega: Vec<f64>,
    /// Index of each particle in the order it was generated (kept through reordering).
    pub id: Vec<u32>,
    /// Named per-particle scalar fields.
    pub fields: Vec<(String, Vec<f64>)>,
}

impl ParticleSet {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.mass.len()
    }

    /// True when there are no particles.
    pub fn is_empty(&self) -> bool {
        self.mass.is_empty()
    }

    /// Number of dimensions.
    pub fn dim(&self) -> usize {
        self.domain.dim
    }

    /// Position of particle `a`.
    #[inline(always)]
    pub fn position(&self, a: usize) -> [f64; 3] {
        [self.pos[0][a], self.pos[1][a], self.pos[2][a]]
    }

    /// Volume m/ρ of particle `a`.
    pub fn volume(&self, a: usize) -> f64 {
        self.mass[a] / self.rho[a]
    }

    /// Builds a set from positions and masses; ρ, h, Ω are set by [`crate::density`].
    pub fn from_positions(domain: PeriodicBox, positions: &[[f64; 3]], mass: Vec<f64>) -> Self {
        let n = positions.len();
        assert_eq!(mass.len(), n, "one mass per position");
        let mut pos = [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
        for (a, p) in positions.iter().enumerate() {
            let p = domain.wrap(*p);
            for k in 0..3 {
                pos[k][a] = p[k];
            }
        }
        ParticleSet {
            domain,
            pos,
            mass,
            rho: vec![0.0; n],
            h: vec![0.0; n],
            omega: vec![1.0; n],
            id: (0..n as u32).collect(),
            fields: Vec::new(),
        }
    }

    /// The named field, if present.
    pub fn field(&self, name: &str) -> Option<&[f64]> {
        self.fields
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
    }

    /// Adds or replaces a named field.
    pub fn set_field(&mut self, name: &str, values: Vec<f64>) {
        assert_eq!(values.len(), self.len(), "one value per particle");
        match self.fields.iter_mut().find(|(n, _)| n == name) {
            Some((_, v)) => *v = values,
            None => self.fields.push((name.to_string(), values)),
        }
    }

    /// Reorders the particles so that those in the same cell of side `cell` are contiguous
    /// (cells in row-major order). Neighbours are then close in memory.
    pub fn sort_by_cell(&mut self, cell: f64) {
        let d = self.domain;
        let nc: Vec<usize> = (0..3)
            .map(|k| {
                if k < d.dim {
                    ((d.len[k] / cell).floor() as usize).max(1)
                } else {
                    1
                }
            })
            .collect();
        let key = |a: usize| {
            let mut key = 0usize;
            for k in (0..d.dim).rev() {
                let c = (((self.pos[k][a] - d.lo[k]) / d.len[k]) * nc[k] as f64) as usize;
                key = key * nc[k] + c.min(nc[k] - 1);
            }
            key
        };
        let mut order: Vec<usize> = (0..self.len()).collect();
        order.sort_by_key(|&a| (key(a), a));
        self.permute(&order);
    }

    /// Applies `order` (new index → old index) to every array.
    pub fn permute(&mut self, order: &[usize]) {
        fn take<T: Copy>(v: &[T], order: &[usize]) -> Vec<T> {
            order.iter().map(|&i| v[i]).collect()
        }
        for k in 0..3 {
            self.pos[k] = take(&self.pos[k], order);
        }
        self.mass = take(&self.mass, order);
        self.rho = take(&self.rho, order);
        self.h = take(&self.h, order);
        self.omega = take(&self.omega, order);
        self.id = take(&self.id, order);
        for (_, v) in &mut self.fields {
            *v = take(v, order);
        }
    }
}
