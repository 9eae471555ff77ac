//! Which SIMD version of the fast paths runs, and a switch that forces one.
//!
//! Every fast-path kernel that vectorises is compiled three times (the `simd_versions!` macro): for
//! AVX-512 (f, vl) with AVX2 and FMA, for AVX2 with FMA, and for the x86-64 (or other
//! architecture's) baseline. At run time the best version the CPU supports is taken, unless
//! the environment variable `SPHDIFF_SIMD` (`avx512`, `avx2` or `portable`) or [`force`]
//! asks for a lower one. That is what lets the tests run every version a machine can execute,
//! not only the one it would pick (`tests/simd_versions.rs`).
//!
//! The versions compute the same numbers bit for bit: the lanes fix the order of every sum
//! ([`crate::lanes`]), no code asks for a fused multiply–add, and IEEE add, multiply, divide
//! and sqrt round the same in a vector register as in a scalar one (min and max may pick
//! either zero of ±0, which no sum can tell apart). Only their speed differs.
//!
//! Which versions a machine tests is which it can run: AVX-512 only on AVX-512 hardware. The
//! cached operator's streaming loops (`operator::cached`) are behind the switch too.

use std::fmt;
use std::sync::atomic::{AtomicU8, Ordering};

/// A compiled version of the fast paths, from the most capable to the baseline.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum SimdVersion {
    /// The build's baseline target features (SSE2 on x86-64 without `-C target-cpu`): runs on
    /// every CPU the build runs on.
    Portable,
    /// x86-64 with AVX2 and FMA.
    Avx2,
    /// x86-64 with AVX-512 F and VL, AVX2 and FMA.
    Avx512,
}

impl SimdVersion {
    /// Every version, from the baseline up.
    pub const ALL: [SimdVersion; 3] = [
        SimdVersion::Portable,
        SimdVersion::Avx2,
        SimdVersion::Avx512,
    ];

    /// The name `SPHDIFF_SIMD` takes.
    pub fn as_str(self) -> &'static str {
        match self {
            SimdVersion::Portable => "portable",
            SimdVersion::Avx2 => "avx2",
            SimdVersion::Avx512 => "avx512",
        }
    }

    /// The version named `s` (as [`SimdVersion::as_str`] spells it).
    pub fn parse(s: &str) -> Result<SimdVersion, String> {
        SimdVersion::ALL
            .into_iter()
            .find(|v| v.as_str().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| format!("unknown SIMD version `{s}`; expected portable, avx2 or avx512"))
    }

    fn code(self) -> u8 {
        self as u8 + 1
    }

    fn from_code(c: u8) -> SimdVersion {
        SimdVersion::ALL[(c - 1) as usize]
    }
}

impl fmt::Display for SimdVersion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The most capable version this CPU can run.
pub fn detected() -> SimdVersion {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::is_x86_feature_detected as has;
        // Every feature the versions enable, implied ones included, as multiversion's own
        // check of each clone has them.
        let avx2 = has!("sse3")
            && has!("ssse3")
            && has!("sse4.1")
            && has!("avx")
            && has!("avx2")
            && has!("fma");
        if avx2 && has!("f16c") && has!("avx512f") && has!("avx512vl") {
            return SimdVersion::Avx512;
        }
        if avx2 {
            return SimdVersion::Avx2;
        }
    }
    SimdVersion::Portable
}

/// The versions this CPU can run, from the baseline up.
pub fn available() -> Vec<SimdVersion> {
    let best = detected();
    SimdVersion::ALL
        .into_iter()
        .filter(|&v| v <= best)
        .collect()
}

/// The version the fast paths run now; 0 until the first call decides it.
static SELECTED: AtomicU8 = AtomicU8::new(0);

/// The version the fast paths run: the one forced by [`force`] or `SPHDIFF_SIMD`, else
/// [`detected`]. An unusable `SPHDIFF_SIMD` is ignored here; [`from_env`] reports it.
#[inline]
pub fn selected() -> SimdVersion {
    match SELECTED.load(Ordering::Relaxed) {
        0 => {
            let v = from_env()
                .unwrap_or_else(|e| {
                    eprintln!("warning: {e}; running the CPU's best version");
                    None
                })
                .unwrap_or_else(detected);
            // A `force` between the load and here wins: keep what is stored.
            match SELECTED.compare_exchange(0, v.code(), Ordering::Relaxed, Ordering::Relaxed) {
                Ok(_) => v,
                Err(c) => SimdVersion::from_code(c),
            }
        }
        c => SimdVersion::from_code(c),
    }
}

/// The version `SPHDIFF_SIMD` asks for (None when it is unset or empty), or why it cannot be
/// used: an unknown name (case is ignored), a version this CPU cannot run, or a value that is
/// not UTF-8.
pub fn from_env() -> Result<Option<SimdVersion>, String> {
    match std::env::var("SPHDIFF_SIMD") {
        Ok(s) if !s.trim().is_empty() => {
            let v = SimdVersion::parse(&s).map_err(|e| format!("SPHDIFF_SIMD: {e}"))?;
            check(v).map_err(|e| format!("SPHDIFF_SIMD: {e}"))?;
            Ok(Some(v))
        }
        Err(std::env::VarError::NotUnicode(_)) => {
            Err("SPHDIFF_SIMD is not UTF-8; expected portable, avx2 or avx512".into())
        }
        _ => Ok(None),
    }
}

/// Makes every later fast-path evaluation in this process run `version` (None: the detected
/// one). A process-wide switch for tests and benchmarks; the versions give the same numbers,
/// so a thread that evaluates while another forces a version gets the same results.
pub fn force(version: Option<SimdVersion>) -> Result<(), String> {
    let v = match version {
        Some(v) => {
            check(v)?;
            v
        }
        None => detected(),
    };
    SELECTED.store(v.code(), Ordering::Relaxed);
    Ok(())
}

/// Whether this CPU can run `v`.
fn check(v: SimdVersion) -> Result<(), String> {
    let best = detected();
    if v > best {
        Err(format!(
            "this CPU cannot run the {v} version (it has {best} at most)"
        ))
    } else {
        Ok(())
    }
}

/// Compiles a fast-path function once per [`SimdVersion`] and dispatches on [`selected`].
///
/// The body is an `#[inline(always)]` function, so each version inlines it, and with it every
/// `#[inline(always)]` helper it calls, under that version's target features (closures are
/// not inlined that way: the lane code uses traits). Generic parameters are written
/// `<K: Bound, …>` with one path bound each, or a single `<const D: usize>`; arguments are
/// plain `name: Type`.
macro_rules! simd_versions {
    // One const generic (the cached operator's dimension), the same three versions.
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident <const $c:ident: usize>
            ($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? $body:block
    ) => {
        $(#[$meta])*
        $vis fn $name<const $c: usize>($($arg: $ty),*) $(-> $ret)? {
            #[allow(clippy::too_many_arguments)]
            #[inline(always)]
            fn body<const $c: usize>($($arg: $ty),*) $(-> $ret)? $body

            #[allow(clippy::too_many_arguments)]
            #[multiversion::multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma"))]
            fn avx512<const $c: usize>($($arg: $ty),*) $(-> $ret)? {
                body::<$c>($($arg),*)
            }

            #[allow(clippy::too_many_arguments)]
            #[multiversion::multiversion(targets("x86_64+avx2+fma"))]
            fn avx2<const $c: usize>($($arg: $ty),*) $(-> $ret)? {
                body::<$c>($($arg),*)
            }

            match $crate::simd::selected() {
                $crate::simd::SimdVersion::Avx512 => avx512::<$c>($($arg),*),
                $crate::simd::SimdVersion::Avx2 => avx2::<$c>($($arg),*),
                $crate::simd::SimdVersion::Portable => body::<$c>($($arg),*),
            }
        }
    };
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident $(<$($g:ident: $b:path),* $(,)?>)?
            ($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? $body:block
    ) => {
        $(#[$meta])*
        $vis fn $name $(<$($g: $b),*>)? ($($arg: $ty),*) $(-> $ret)? {
            #[allow(clippy::too_many_arguments)]
            #[inline(always)]
            fn body $(<$($g: $b),*>)? ($($arg: $ty),*) $(-> $ret)? $body

            // One target each; `multiversion` keeps the unsafe call of a target-feature
            // function inside its own dispatch (this crate forbids unsafe code). Each is
            // called only when `selected` says its features are there, so its own runtime
            // check always takes the target clone.
            #[allow(clippy::too_many_arguments)]
            #[multiversion::multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma"))]
            fn avx512 $(<$($g: $b),*>)? ($($arg: $ty),*) $(-> $ret)? {
                body $(::<$($g),*>)? ($($arg),*)
            }

            #[allow(clippy::too_many_arguments)]
            #[multiversion::multiversion(targets("x86_64+avx2+fma"))]
            fn avx2 $(<$($g: $b),*>)? ($($arg: $ty),*) $(-> $ret)? {
                body $(::<$($g),*>)? ($($arg),*)
            }

            match $crate::simd::selected() {
                $crate::simd::SimdVersion::Avx512 => avx512 $(::<$($g),*>)? ($($arg),*),
                $crate::simd::SimdVersion::Avx2 => avx2 $(::<$($g),*>)? ($($arg),*),
                $crate::simd::SimdVersion::Portable => body $(::<$($g),*>)? ($($arg),*),
            }
        }
    };
}
pub(crate) use simd_versions;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_bad_names_are_refused() {
        for v in SimdVersion::ALL {
            assert_eq!(SimdVersion::parse(v.as_str()), Ok(v));
        }
        assert!(SimdVersion::parse("sse9")
            .unwrap_err()
            .contains("expected portable"));
    }

    #[test]
    fn the_baseline_is_always_available_and_nothing_above_the_cpu_is() {
        let all = available();
        assert_eq!(all[0], SimdVersion::Portable);
        assert_eq!(*all.last().unwrap(), detected());
        for v in SimdVersion::ALL {
            assert_eq!(check(v).is_ok(), all.contains(&v), "{v}");
        }
    }
}
