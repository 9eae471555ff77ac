//! Test problems with exact solutions (docs/theory.md §6).
//!
//! Every function here is a pure function of position and time: no particles, no crate state.
//! Positions are `[f64; 3]` with the unused components zero; where the dimension matters it is
//! passed as `dim`. The only external dependency is `libm` (for `erf`/`erfc`).
//!
//! - [`sine`]: a sine mode under any constant K (§6.1).
//! - [`slab`]: the AthenaPK angled step on the periodic line (§6.2).
//! - [`pulse`]: a Gaussian blob diffusing only along a fixed unit field b (§6.3).
//! - [`ring`]: the Parrish & Stone / Sharma & Hammett ring, b = φ̂ (§6.4).
//! - [`loops`]: the perpendicular-leak diagnostic for b = φ̂ (§6.5).
//! - [`barenblatt`]: the porous-medium (K = ηT) Barenblatt solution (§6.6).

// Index loops over the three axes read like the formulae they implement.
#![allow(clippy::needless_range_loop)]

pub mod barenblatt;
pub mod loops;
pub mod pulse;
pub mod ring;
pub mod sine;
pub mod slab;
