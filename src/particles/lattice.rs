//! Cell-centred lattices in a periodic box: line, square, hexagonal (triangular), cubic and
//! close-packed (face-centred cubic).
//!
//! `n` is the particle count along x. The other sides are rounded to a whole number of lattice
//! periods, keeping the box centre fixed; [`LatticeInfo::box_adjusted`] says when that happened.

use super::{ParticleSet, PeriodicBox, SplitMix64};
use crate::error::{Error, Result};
use std::fmt;
use std::str::FromStr;

/// The lattices a scene can name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lattice {
    /// Evenly spaced points on a line (1D).
    Line,
    /// Square lattice (2D).
    Square,
    /// Triangular lattice, rows offset by half a spacing (2D).
    Hexagonal,
    /// Simple cubic lattice (3D).
    Cubic,
    /// Face-centred cubic (3D), a Bravais lattice (hcp is not: it has two sublattices).
    ClosePacked,
}

impl Lattice {
    /// Every lattice.
    pub const ALL: [Lattice; 5] = [
        Lattice::Line,
        Lattice::Square,
        Lattice::Hexagonal,
        Lattice::Cubic,
        Lattice::ClosePacked,
    ];

    /// The scene-file spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Lattice::Line => "line",
            Lattice::Square => "square",
            Lattice::Hexagonal => "hexagonal",
            Lattice::Cubic => "cubic",
            Lattice::ClosePacked => "close_packed",
        }
    }

    /// The dimension the lattice lives in.
    pub fn dim(self) -> usize {
        match self {
            Lattice::Line => 1,
            Lattice::Square | Lattice::Hexagonal => 2,
            Lattice::Cubic | Lattice::ClosePacked => 3,
        }
    }

    /// Particles in the primitive repeat (x-spacing `dx`): the periods along each axis and
    /// the offsets inside one period, in units of those periods.
    fn cell(self, dx: f64) -> ([f64; 3], Vec<[f64; 3]>) {
        match self {
            Lattice::Line => ([dx, 0.0, 0.0], vec![[0.5, 0.0, 0.0]]),
            Lattice::Square => ([dx, dx, 0.0], vec![[0.5, 0.5, 0.0]]),
            // Two rows per period in y, each row √3/2 dx high.
            Lattice::Hexagonal => (
                [dx, dx * 3f64.sqrt(), 0.0],
                vec![[0.25, 0.25, 0.0], [0.75, 0.75, 0.0]],
            ),
            Lattice::Cubic => ([dx, dx, dx], vec![[0.5, 0.5, 0.5]]),
            // Conventional cube of side 2 dx (two x-planes per cube), four sites.
            Lattice::ClosePacked => (
                [2.0 * dx, 2.0 * dx, 2.0 * dx],
                vec![
                    [0.25, 0.25, 0.25],
                    [0.75, 0.75, 0.25],
                    [0.75, 0.25, 0.75],
                    [0.25, 0.75, 0.75],
                ],
            ),
        }
    }
}

impl fmt::Display for Lattice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Lattice {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        Lattice::ALL
            .iter()
            .copied()
            .find(|l| l.as_str() == s)
            .ok_or_else(|| {
                format!("unknown lattice `{s}`; expected one of line, square, hexagonal, cubic, close_packed")
            })
    }
}

/// What to build.
#[derive(Clone, Debug)]
pub struct LatticeSpec {
    /// Which lattice.
    pub lattice: Lattice,
    /// Particles along x.
    pub n: usize,
    /// Requested box corners (the sides after x are rounded to whole periods).
    pub lo: [f64; 3],
    /// Requested upper corner.
    pub hi: [f64; 3],
    /// Jitter as a fraction of the spacing: each coordinate moves by U(−jitter, jitter)·dx.
    pub jitter: f64,
    /// PRNG seed for the jitter.
    pub seed: u64,
    /// Target density; the mass is ρ₀ times the volume per particle.
    pub rho0: f64,
}

impl LatticeSpec {
    /// `n` particles along x of the unit box [0, 1)^ν at ρ₀ = 1, jittered by `jitter`
    /// spacings with `seed`: the set-up of the studies and the benchmarks.
    pub fn unit_box(lattice: Lattice, n: usize, jitter: f64, seed: u64) -> Self {
        LatticeSpec {
            lattice,
            n,
            lo: [0.0; 3],
            hi: [1.0; 3],
            jitter,
            seed,
            rho0: 1.0,
        }
    }

    /// As [`Self::unit_box`] in [−1, 1)^ν (the axes beyond ν are left at zero length).
    pub fn centred_box(lattice: Lattice, n: usize, jitter: f64, seed: u64) -> Self {
        let hi: [f64; 3] = std::array::from_fn(|k| if k < lattice.dim() { 1.0 } else { 0.0 });
        LatticeSpec {
            lo: hi.map(|x| 0.0 - x),
            hi,
            ..Self::unit_box(lattice, n, jitter, seed)
        }
    }
}

/// Facts about a generated lattice.
#[derive(Clone, Debug, PartialEq)]
pub struct LatticeInfo {
    /// Spacing along x.
    pub spacing: f64,
    /// Periods along each axis.
    pub periods: [usize; 3],
    /// The box actually used.
    pub domain: PeriodicBox,
    /// True when a side differs from the requested one.
    pub box_adjusted: bool,
    /// Volume per particle.
    pub volume_per_particle: f64,
}

/// Where the sites of a lattice go: computed without generating them.
struct Layout {
    dx: f64,
    period: [f64; 3],
    sites: Vec<[f64; 3]>,
    periods: [usize; 3],
    lo: [f64; 3],
    hi: [f64; 3],
    adjusted: bool,
}

impl Layout {
    /// Sites in all (as f64: a mistyped n can ask for more than usize holds).
    fn count(&self) -> f64 {
        self.periods.iter().map(|&p| p as f64).product::<f64>() * self.sites.len() as f64
    }
}

impl LatticeSpec {
    /// How many particles [`LatticeSpec::build`] would make (after rounding the sides to
    /// whole periods), without making them: what the memory estimate of a scene starts from.
    pub fn count(&self) -> Result<f64> {
        Ok(self.layout()?.count())
    }

    fn layout(&self) -> Result<Layout> {
        let dim = self.lattice.dim();
        if self.n == 0 {
            return Err(Error::Particles("n must be at least 1".into()));
        }
        if !(0.0..0.5).contains(&self.jitter) {
            return Err(Error::Particles(format!(
                "jitter must be in [0, 0.5) of the spacing, got {}",
                self.jitter
            )));
        }
        if !(self.rho0 > 0.0 && self.rho0.is_finite()) {
            return Err(Error::Particles(format!(
                "rho0 must be positive, got {}",
                self.rho0
            )));
        }
        for k in 0..dim {
            if self.hi[k] - self.lo[k] <= 0.0 || !(self.hi[k] - self.lo[k]).is_finite() {
                return Err(Error::Particles(format!(
                    "box axis {k} is empty or not finite: [{}, {}]",
                    self.lo[k], self.hi[k]
                )));
            }
        }
        let per_x = match self.lattice {
            Lattice::ClosePacked => {
                if !self.n.is_multiple_of(2) {
                    return Err(Error::Particles(format!(
                        "close_packed needs an even n (two x-planes per cubic cell), got {}",
                        self.n
                    )));
                }
                2
            }
            _ => 1,
        };
        let dx = (self.hi[0] - self.lo[0]) / self.n as f64;
        let (period, sites) = self.lattice.cell(dx);
        let mut periods = [1usize; 3];
        periods[0] = self.n / per_x;
        let mut lo = self.lo;
        let mut hi = self.hi;
        let mut adjusted = false;
        for k in 1..dim {
            let want = self.hi[k] - self.lo[k];
            // `as` saturates: an absurd side stays an absurd (refused) count, never a wrap.
            let p = ((want / period[k]).round() as usize).max(1);
            periods[k] = p;
            let got = p as f64 * period[k];
            if (got - want).abs() > 1e-12 * want {
                adjusted = true;
                let mid = 0.5 * (self.lo[k] + self.hi[k]);
                lo[k] = mid - 0.5 * got;
                hi[k] = mid + 0.5 * got;
            }
        }
        Ok(Layout {
            dx,
            period,
            sites,
            periods,
            lo,
            hi,
            adjusted,
        })
    }

    /// Generates the particles (mass set; ρ, h, Ω left for the density solver). A count the
    /// machine cannot hold is an error, never an allocation failure.
    pub fn build(&self) -> Result<(ParticleSet, LatticeInfo)> {
        let dim = self.lattice.dim();
        let layout = self.layout()?;
        let count = layout.count();
        let (dx, period, periods, lo, hi) = (
            layout.dx,
            layout.period,
            layout.periods,
            layout.lo,
            layout.hi,
        );
        let (sites, adjusted) = (&layout.sites, layout.adjusted);
        let mut positions: Vec<[f64; 3]> = Vec::new();
        if count > (isize::MAX as f64) / 24.0
            || positions.try_reserve_exact(count as usize).is_err()
        {
            return Err(Error::Particles(format!(
                "{count:.3e} particles ({:.3e} bytes of positions alone) cannot be allocated",
                24.0 * count
            )));
        }
        let domain = PeriodicBox::new(dim, lo, hi);
        let mut rng = SplitMix64::new(self.seed);
        for k in 0..periods[2] {
            for j in 0..periods[1] {
                for i in 0..periods[0] {
                    for s in sites {
                        let cell = [i as f64, j as f64, k as f64];
                        let mut p = [0.0; 3];
                        for ax in 0..dim {
                            p[ax] = lo[ax] + (cell[ax] + s[ax]) * period[ax];
                        }
                        if self.jitter > 0.0 {
                            for x in p.iter_mut().take(dim) {
                                *x += self.jitter * dx * rng.symmetric();
                            }
                        }
                        positions.push(p);
                    }
                }
            }
        }
        let volume_per_particle = domain.volume() / positions.len() as f64;
        let mass = vec![self.rho0 * volume_per_particle; positions.len()];
        let set = ParticleSet::from_positions(domain, &positions, mass);
        let info = LatticeInfo {
            spacing: dx,
            periods,
            domain,
            box_adjusted: adjusted,
            volume_per_particle,
        };
        Ok((set, info))
    }
}
