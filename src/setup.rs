//! From a lattice description to particles ready for an operator: generate, order by cell,
//! solve ρ, h, Ω, and build the symmetric neighbour list.

use crate::density::{solve_density, DensityOptions, DensityReport};
use crate::error::Result;
use crate::kernel::KernelName;
use crate::neighbours::NeighbourList;
use crate::particles::{LatticeInfo, LatticeSpec, ParticleSet};
use crate::CodePath;

/// Particles with density solved and their neighbour list.
#[derive(Clone, Debug)]
pub struct Prepared {
    /// The particles.
    pub set: ParticleSet,
    /// Symmetric neighbour list.
    pub neighbours: NeighbourList,
    /// What the lattice generator did.
    pub lattice: LatticeInfo,
    /// What the density solve did; its neighbour list has moved to [`Prepared::neighbours`]
    /// and is empty here.
    pub density: DensityReport,
}

/// Builds the lattice, reorders it by cells of the kernel support (neighbours close in
/// memory), and solves the density on `path`.
pub fn prepare(
    spec: &LatticeSpec,
    kernel: KernelName,
    hfact: f64,
    path: CodePath,
) -> Result<Prepared> {
    let (set, lattice) = spec.build()?;
    prepare_set(set, lattice, kernel, hfact, path)
}

/// As [`prepare`] for particles that already exist (a particle file); named fields travel
/// with the reordering.
pub fn prepare_set(
    mut set: ParticleSet,
    lattice: LatticeInfo,
    kernel: KernelName,
    hfact: f64,
    path: CodePath,
) -> Result<Prepared> {
    let h0 = hfact * lattice.volume_per_particle.powf(1.0 / set.dim() as f64);
    set.sort_by_cell(kernel.radius() * h0);
    let mut density = solve_density(&mut set, kernel, &DensityOptions::new(hfact), path)?;
    // One list: the density solve's moves here (a clone kept a second ~240 B per particle).
    let neighbours = std::mem::take(&mut density.neighbours);
    Ok(Prepared {
        neighbours,
        set,
        lattice,
        density,
    })
}
