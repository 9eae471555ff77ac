//! Per-particle factors for the fast paths: 1/h and C_ν/h^(ν+1), so that a pair's
//! F = ∂W/∂r at a neighbour's h is one multiply and a branch-free polynomial, with no division
//! and no power of h inside the neighbour loop, and the operators' per-particle weights (m/ρ,
//! 1/(Ω ρ²)), so a lane gathers one number where it would gather two or three and divide.
//! Filled once per evaluation, O(N). Also the side of a pair lane that reads them, shared by
//! Brookshaw, Español–Revenga and 2FD's divergence.

use super::Pair;
use crate::kernel::{Kernel, Normalised};
use crate::lanes::{at, gather_position};
use crate::particles::{ParticleSet, PeriodicBox};
use rayon::prelude::*;

/// 1/h_a and C_ν/h_a^(ν+1) for every particle.
#[derive(Clone, Debug, Default)]
pub(crate) struct KernelTables {
    /// 1/h.
    pub inv_h: Vec<f64>,
    /// C_ν/h^(ν+1) ([`Normalised::dw_scale`]).
    pub dw_scale: Vec<f64>,
    /// m/ρ, filled by the operators that gather it ([`KernelTables::fill_volume`]).
    pub volume: Vec<f64>,
    /// 1/(Ω ρ²), for 2FD's divergence ([`KernelTables::fill_divergence`]).
    pub inv_omega_rho2: Vec<f64>,
    /// Every particle's first 8 gathered numbers, packed for the rate's pair lanes
    /// ([`crate::lanes::Packed`]: Brookshaw's, Español–Revenga's, the direct operator's, 2FD's
    /// divergence), by the operator that reads them.
    pub records: Vec<[f64; 8]>,
    /// The same for 2FD's gradient pass.
    pub gradient_records: Vec<[f64; 8]>,
}

impl KernelTables {
    /// Fills both tables for smoothing lengths `h` (no allocation once they are large enough).
    pub(crate) fn fill<K: Kernel>(&mut self, kern: &Normalised<K>, h: &[f64]) {
        self.inv_h.resize(h.len(), 0.0);
        self.dw_scale.resize(h.len(), 0.0);
        self.inv_h
            .par_iter_mut()
            .zip(self.dw_scale.par_iter_mut())
            .zip(h.par_iter())
            .for_each(|((inv, scale), &h)| {
                *inv = 1.0 / h;
                *scale = kern.dw_scale(h);
            });
    }

    /// Fills `inv_omega_rho2` with 1/(Ω ρ²): one number 2FD's divergence lanes gather where
    /// they would gather Ω and ρ and divide by them.
    pub(crate) fn fill_divergence(&mut self, set: &ParticleSet) {
        self.inv_omega_rho2.resize(set.len(), 0.0);
        self.inv_omega_rho2
            .par_iter_mut()
            .zip(set.omega.par_iter().zip(set.rho.par_iter()))
            .for_each(|(v, (omega, rho))| *v = 1.0 / (omega * rho * rho));
    }

    /// Fills `volume` with m/ρ: one number a lane gathers where it would gather m and ρ.
    pub(crate) fn fill_volume(&mut self, set: &ParticleSet) {
        self.volume.resize(set.len(), 0.0);
        self.volume
            .par_iter_mut()
            .zip(set.mass.par_iter().zip(set.rho.par_iter()))
            .for_each(|(v, (m, rho))| *v = m / rho);
    }
}

/// The gathered slots that every lane evaluating F at both smoothing lengths shares:
/// neighbour b's position (0–2, where [`Pair::from_lanes`] reads it) and 1/h_b and
/// C_ν/h_b^(ν+1) (its F), then one slot for b's weight (its mass for 2FD's divergence, its
/// volume m/ρ for Brookshaw and Español–Revenga). An operator's own slots start at
/// [`NEXT`](pair_slot::NEXT).
pub(crate) mod pair_slot {
    pub const INV_H: usize = 3;
    pub const DW_SCALE: usize = 4;
    pub const MASS: usize = 5;
    pub const NEXT: usize = 6;
}

/// Particle a's side of such a lane: its position and the factors of F at h_a.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PairSide {
    pub xa: [f64; 3],
    pub inv_ha: f64,
    pub scale_a: f64,
}

impl PairSide {
    /// Particle a's side.
    #[inline(always)]
    pub(crate) fn of(set: &ParticleSet, tab: &KernelTables, a: usize) -> Self {
        PairSide {
            xa: set.position(a),
            inv_ha: tab.inv_h[a],
            scale_a: tab.dw_scale[a],
        }
    }

    /// Neighbour b's position and kernel factors (slots 0–4); the rest are zero, for the
    /// operator's own.
    #[inline(always)]
    pub(crate) fn gather<const G: usize>(
        set: &ParticleSet,
        tab: &KernelTables,
        b: usize,
    ) -> [f64; G] {
        let mut g = gather_position(set, b);
        g[pair_slot::INV_H] = at(&tab.inv_h, b);
        g[pair_slot::DW_SCALE] = at(&tab.dw_scale, b);
        g
    }

    /// The pair, F at h_a and F at h_b, from neighbour b's gathered slots.
    #[inline(always)]
    pub(crate) fn pair_and_f<K: Kernel>(
        &self,
        kern: &Normalised<K>,
        domain: &PeriodicBox,
        g: &[f64],
    ) -> (Pair, f64, f64) {
        let pair = Pair::from_lanes(domain, &self.xa, g);
        let f_a = kern.dw_from(pair.r, self.inv_ha, self.scale_a);
        let f_b = kern.dw_from(pair.r, g[pair_slot::INV_H], g[pair_slot::DW_SCALE]);
        (pair, f_a, f_b)
    }
}
