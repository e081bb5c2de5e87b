//! The SIMD level of the packet kernels, chosen at run time.
//!
//! The packet traversal (`accel::bvh`) is written once, generic over [`Lanes`] (`W` f32 lanes
//! and their masks), and compiled once per level with that level's instructions enabled and its
//! implementation of the lanes: SSE2 (every x86-64 CPU) with 8 lanes as two halves, AVX2 with
//! 8, AVX-512 with 16 (on other CPUs, plain arrays of 8). [`run`] calls the build for the best
//! level the CPU offers, or the one [`force`] picked (the CLI's `--simd`). Each lane performs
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
pub use lanes::{Lanes, Portable};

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
    /// SSE2 (the x86-64 baseline; on other CPUs, the portable build): 8 lanes.
    Sse2,
    /// AVX2: 8 lanes.
    Avx2,
    /// AVX-512 (F, VL, BW, DQ): 16 lanes.
    Avx512,
}

impl Level {
    /// Every level, lowest first.
    pub const ALL: [Level; 3] = [Level::Sse2, Level::Avx2, Level::Avx512];

    /// Rays per packet at this level.
    #[must_use]
    pub fn lanes(self) -> usize {
        match self {
            Level::Sse2 | Level::Avx2 => 8,
            Level::Avx512 => 16,
        }
    }

    /// Whether this CPU runs this level's build.
    #[must_use]
    pub fn is_available(self) -> bool {
        match self {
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
            Level::Avx2 | Level::Avx512 => false,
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
        *Self::available().last().expect("SSE2 is always available")
    }

    fn from_u8(v: u8) -> Option<Level> {
        Self::ALL.get(usize::from(v)).copied()
    }
}

/// The level [`run`] uses, as `Level as u8`; `u8::MAX` until it is first needed.
static LEVEL: AtomicU8 = AtomicU8::new(u8::MAX);

/// The level the packet kernels run at: the one [`force`] set, else the best available.
#[must_use]
pub fn current() -> Level {
    if let Some(l) = Level::from_u8(LEVEL.load(Ordering::Relaxed)) {
        return l;
    }
    let best = Level::best();
    LEVEL.store(best as u8, Ordering::Relaxed);
    best
}

/// Runs the packet kernels at `level` from now on (`None`: the best available), for the whole
/// process.
///
/// # Errors
/// If this CPU does not have `level`.
pub fn force(level: Option<Level>) -> anyhow::Result<()> {
    let level = match level {
        Some(l) if !l.is_available() => anyhow::bail!(
            "--simd {}: this CPU does not support it (available: {})",
            name(l),
            Level::available()
                .into_iter()
                .map(name)
                .collect::<Vec<_>>()
                .join(", ")
        ),
        Some(l) => l,
        None => Level::best(),
    };
    LEVEL.store(level as u8, Ordering::Relaxed);
    Ok(())
}

/// The level's name as the CLI spells it.
#[must_use]
pub fn name(level: Level) -> &'static str {
    match level {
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
    match current() {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `current` returns only levels whose features this CPU was detected to have.
        Level::Avx512 => unsafe { run_avx512(kernel) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as above.
        Level::Avx2 => unsafe { run_avx2(kernel) },
        _ => run_baseline(kernel),
    }
}

#[inline(never)]
fn run_baseline<K: Kernel>(kernel: K) {
    #[cfg(target_arch = "x86_64")]
    kernel.run::<8, Sse2>();
    #[cfg(not(target_arch = "x86_64"))]
    kernel.run::<8, Portable>();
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
        assert_eq!(Level::Sse2.lanes(), 8);
        assert_eq!(Level::Avx512.lanes(), 16);
        assert!(Level::Sse2.is_available());
        assert_eq!(Level::available()[0], Level::Sse2);
    }
}
