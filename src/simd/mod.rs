//! The SIMD level of the packet kernels, chosen at run time.
//!
//! The packet traversal (`accel::bvh`) is written once, generic over [`Lanes`] (`W` f32 lanes
//! and their masks), and compiled once per level with that level's instructions enabled and its
//! implementation of the lanes: the portable build (plain arrays of 8, no instructions beyond
//! the target's baseline; the only one on CPUs other than x86-64), SSE2 (every x86-64 CPU)
//! with 8 lanes as two halves, AVX2 with 8, AVX-512 with 16. [`run`] calls the build for the
//! level [`current`] returns: the one [`force`] picked (the CLI's `--simd`), else the one the
//! environment variable `REFRAY_SIMD` names (`portable`, `sse2`, `avx2` or `avx512`; so that a
//! whole test run, child processes included, runs at one level), else the best the CPU
//! offers. Each lane performs
//! the scalar code's IEEE operations in the scalar code's order, and none of these builds fuses
//! a multiply and an add (Rust never contracts floating-point operations by itself, whatever
//! the target features), so every level and width gives the same bits; `tests/simd_levels.rs`
//! renders at every level the machine has and compares them.
#![allow(unsafe_code)]

use std::sync::atomic::{AtomicU8, Ordering};

mod lanes;

/// Asks the CPU to bring the cache line holding `p` into its caches, without waiting for it
/// (a no-op on CPUs other than x86-64). `p` need not point into an allocation.
#[inline(always)]
pub fn prefetch(p: *const u8) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch is a hint: it reads no memory the program sees and cannot fault.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(p.cast());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

#[cfg(target_arch = "x86_64")]
pub use lanes::{Avx2, Avx512, Sse2};
pub use lanes::{Lanes, Portable, V, VMask};

/// An instruction set the packet kernels are built for.
#[derive(
    Clone,
    Copy,
    Debug,
    PartialEq,
    Eq,
    PartialOrd,
    Ord,
    clap::ValueEnum,
    serde::Serialize,
    serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Level {
    /// Plain arrays ([`Portable`]), compiled for the target's baseline: 8 lanes. Every CPU.
    Portable,
    /// SSE2 (the x86-64 baseline): 8 lanes.
    Sse2,
    /// AVX2: 8 lanes.
    Avx2,
    /// AVX-512 (F, VL, BW, DQ): 16 lanes.
    Avx512,
}

impl Level {
    /// Every level, lowest first.
    pub const ALL: [Level; 4] = [Level::Portable, Level::Sse2, Level::Avx2, Level::Avx512];

    /// Rays per packet at this level.
    #[must_use]
    pub fn lanes(self) -> usize {
        match self {
            Level::Portable | Level::Sse2 | Level::Avx2 => 8,
            Level::Avx512 => 16,
        }
    }

    /// Whether this CPU runs this level's build.
    #[must_use]
    pub fn is_available(self) -> bool {
        match self {
            Level::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Level::Sse2 => true,
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => {
                std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("avx512vl")
                    && std::arch::is_x86_feature_detected!("avx512bw")
                    && std::arch::is_x86_feature_detected!("avx512dq")
            }
            #[cfg(not(target_arch = "x86_64"))]
            Level::Sse2 | Level::Avx2 | Level::Avx512 => false,
        }
    }

    /// The levels this CPU runs, lowest first.
    #[must_use]
    pub fn available() -> Vec<Level> {
        Self::ALL.into_iter().filter(|l| l.is_available()).collect()
    }

    /// The best level this CPU runs.
    #[must_use]
    pub fn best() -> Level {
        *Self::available()
            .last()
            .expect("the portable build is always available")
    }

    /// The level named `name` as the CLI and `REFRAY_SIMD` spell it ([`name`]).
    #[must_use]
    pub fn from_name(name: &str) -> Option<Level> {
        Self::ALL.into_iter().find(|&l| self::name(l) == name)
    }

    fn from_u8(v: u8) -> Option<Level> {
        Self::ALL.get(usize::from(v)).copied()
    }
}

/// The level [`run`] uses, as `Level as u8`; `u8::MAX` until it is first needed.
static LEVEL: AtomicU8 = AtomicU8::new(u8::MAX);

/// The environment variable that sets the level of a whole process (and of the processes it
/// starts) where nothing [`force`]d one: `portable`, `sse2`, `avx2` or `avx512`.
pub const ENV: &str = "REFRAY_SIMD";

/// The list of names, for messages.
fn names(levels: impl IntoIterator<Item = Level>) -> String {
    levels.into_iter().map(name).collect::<Vec<_>>().join(", ")
}

/// The level [`ENV`] names, if it is set.
///
/// # Errors
/// If it names no level, or one this CPU does not have.
pub fn from_env() -> anyhow::Result<Option<Level>> {
    let Some(value) = std::env::var_os(ENV) else {
        return Ok(None);
    };
    let value = value.to_string_lossy();
    let Some(level) = Level::from_name(&value) else {
        anyhow::bail!(
            "{ENV}={value}: not a SIMD level (one of: {})",
            names(Level::ALL)
        );
    };
    if !level.is_available() {
        anyhow::bail!(
            "{ENV}={value}: this CPU does not support it (available: {})",
            names(Level::available())
        );
    }
    Ok(Some(level))
}

/// The level of a process where nothing was forced: [`ENV`]'s, else the best available.
///
/// # Errors
/// As [`from_env`].
pub fn default_level() -> anyhow::Result<Level> {
    Ok(from_env()?.unwrap_or_else(Level::best))
}

/// The level the packet kernels run at: the one [`force`] set, else [`default_level`].
///
/// # Panics
/// If nothing was forced and [`ENV`] is set to a name that is not a level this CPU has (never
/// silently ignored).
#[must_use]
pub fn current() -> Level {
    if let Some(l) = Level::from_u8(LEVEL.load(Ordering::Relaxed)) {
        return l;
    }
    let level = default_level().unwrap_or_else(|e| panic!("{e}"));
    LEVEL.store(level as u8, Ordering::Relaxed);
    level
}

/// Runs the packet kernels at `level` from now on (`None`: [`default_level`], so [`ENV`]'s
/// level if it is set), for the whole process.
///
/// # Errors
/// If this CPU does not have `level`, or `level` is `None` and [`ENV`] is not valid.
pub fn force(level: Option<Level>) -> anyhow::Result<()> {
    let level = match level {
        Some(l) if !l.is_available() => anyhow::bail!(
            "--simd {}: this CPU does not support it (available: {})",
            name(l),
            names(Level::available())
        ),
        Some(l) => l,
        None => default_level()?,
    };
    LEVEL.store(level as u8, Ordering::Relaxed);
    Ok(())
}

/// The level's name as the CLI spells it.
#[must_use]
pub fn name(level: Level) -> &'static str {
    match level {
        Level::Portable => "portable",
        Level::Sse2 => "sse2",
        Level::Avx2 => "avx2",
        Level::Avx512 => "avx512",
    }
}

/// Code written for `W` lanes of `S`, to be compiled at each level by [`run`]. `run` must be
/// `#[inline(always)]`, so that it is compiled into each level's build.
pub trait Kernel {
    fn run<const W: usize, S: Lanes<W>>(self);
}

/// Runs `kernel` with the lanes and instructions of [`current`].
#[inline(always)]
pub fn run<K: Kernel>(kernel: K) {
    run_at(current(), kernel);
}

/// Runs `kernel` with the lanes and instructions of `level`, whatever [`current`] is (for
/// tests that compare levels in one process).
///
/// # Panics
/// If this CPU does not have `level`.
#[inline(always)]
pub fn run_at<K: Kernel>(level: Level, kernel: K) {
    match level {
        #[cfg(target_arch = "x86_64")]
        Level::Avx512 if level.is_available() => {
            // SAFETY: this CPU was detected to have the level's features.
            unsafe { run_avx512(kernel) }
        }
        #[cfg(target_arch = "x86_64")]
        Level::Avx2 if level.is_available() => {
            // SAFETY: as above.
            unsafe { run_avx2(kernel) }
        }
        #[cfg(target_arch = "x86_64")]
        Level::Sse2 => run_sse2(kernel),
        Level::Portable => run_portable(kernel),
        #[allow(unreachable_patterns)]
        _ => panic!("SIMD level {} is not available on this CPU", name(level)),
    }
}

#[inline(never)]
fn run_portable<K: Kernel>(kernel: K) {
    kernel.run::<8, Portable>();
}

#[cfg(target_arch = "x86_64")]
#[inline(never)]
fn run_sse2<K: Kernel>(kernel: K) {
    kernel.run::<8, Sse2>();
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline(never)]
unsafe fn run_avx2<K: Kernel>(kernel: K) {
    kernel.run::<8, Avx2>();
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512bw,avx512dq")]
#[inline(never)]
unsafe fn run_avx512<K: Kernel>(kernel: K) {
    kernel.run::<16, Avx512>();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_match_the_builds() {
        assert_eq!(Level::Portable.lanes(), 8);
        assert_eq!(Level::Sse2.lanes(), 8);
        assert_eq!(Level::Avx512.lanes(), 16);
        assert!(Level::Portable.is_available());
        assert_eq!(Level::available()[0], Level::Portable);
        #[cfg(target_arch = "x86_64")]
        assert_eq!(Level::available()[1], Level::Sse2);
    }

    #[test]
    fn names_round_trip_and_serialise_lowercase() {
        for l in Level::ALL {
            assert_eq!(Level::from_name(name(l)), Some(l));
            assert_eq!(
                serde_json::to_string(&l).unwrap(),
                format!("\"{}\"", name(l))
            );
            let back: Level = serde_json::from_str(&format!("\"{}\"", name(l))).unwrap();
            assert_eq!(back, l);
        }
        assert_eq!(Level::from_name("avx"), None);
        assert_eq!(Level::from_name("Portable"), None);
    }
}
