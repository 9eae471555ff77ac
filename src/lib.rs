//! # sph-diffusion
//!
//! Isotropic and anisotropic diffusion, ρ du/dt = ∇·(K∇T), with smoothed particle
//! hydrodynamics, after Biriukov & Price (2019, MNRAS, "Stable anisotropic heat conduction in
//! smoothed particle hydrodynamics").
//!
//! Data flows one way: particles ([`particles`]) → neighbours ([`neighbours`]) → density and
//! smoothing length ([`density`]) → conductivity → operator → stepper → output. Every kernel
//! and operator has a plain serial **reference** path, which is the definition, and a **fast**
//! path (rayon over particles, SIMD lanes over neighbours) tested against it.

// Index loops over the three axes read like the formulae they implement.
#![allow(clippy::needless_range_loop)]
// No unsafe code in this crate but the vector transposition of neighbour records
// (`lanes::transpose`: x86 intrinsics behind a run-time CPU check, each block proved sound
// where it stands); the one unchecked faer construction lives in crates/sparse.
#![deny(unsafe_code)]
#![warn(missing_docs)]

pub mod assemble;
pub mod bench;
pub mod checkpoint;
pub mod conductivity;
pub mod density;
pub mod error;
pub mod expr;
pub mod kernel;
pub mod lanes;
pub mod lattice_sum;
pub mod neighbours;
pub mod operator;
pub mod output;
pub mod particles;
pub mod physics;
pub mod plan;
pub mod problem;
pub mod run;
pub mod scene;
pub mod setup;
pub mod simd;
pub mod step;
pub mod verify;

pub use error::{Error, Result};

/// Which implementation to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CodePath {
    /// Serial, one pair at a time, reference kernel forms: the definition.
    Reference,
    /// Rayon over particles, SIMD lanes over neighbours: what users run.
    Fast,
}

impl CodePath {
    /// The scene-file spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            CodePath::Reference => "reference",
            CodePath::Fast => "fast",
        }
    }
}

impl std::str::FromStr for CodePath {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "reference" => Ok(CodePath::Reference),
            "fast" => Ok(CodePath::Fast),
            _ => Err(format!("unknown path `{s}`; expected fast or reference")),
        }
    }
}
