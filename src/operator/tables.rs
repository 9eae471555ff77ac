//! Per-particle kernel factors for the fast paths: 1/h and C_ν/h^(ν+1), so that a pair's
//! F = ∂W/∂r at a neighbour's h is one multiply and a branch-free polynomial, with no division
//! and no power of h inside the neighbour loop. Filled once per evaluation, O(N).

use crate::kernel::{Kernel, Normalised};
use rayon::prelude::*;

/// 1/h_a and C_ν/h_a^(ν+1) for every particle.
#[derive(Clone, Debug, Default)]
pub(crate) struct KernelTables {
    /// 1/h.
    pub inv_h: Vec<f64>,
    /// C_ν/h^(ν+1) ([`Normalised::dw_scale`]).
    pub dw_scale: Vec<f64>,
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
}
