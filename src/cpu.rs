//! The vector widths the hot loops are compiled for, and the one place a
//! loop is compiled for each of them and chosen at run time.
//!
//! A loop written once as an `#[inline(always)]` function of plain Rust
//! (its lanes independent, so that it vectorises) is compiled three times
//! by [`multiversion!`]: for AVX-512F, for AVX2 and for the baseline
//! target. Every copy does the same operations in the same order (no
//! fused multiply-adds are enabled), so every copy gives the same bits:
//! the wider one is only faster. The unsafe call into a copy compiled for
//! a feature is here alone, with its proof: a [`Level`] is made only by
//! detecting what the CPU runs.

/// A vector width this CPU runs: made only by [`Level::best`] and
/// [`Level::available`], which detect it, so that holding one proves the
/// CPU has its features.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Level(Width);

/// The widths, narrowest first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum Width {
    /// The baseline target's (SSE2 on x86-64).
    Plain,
    /// AVX2: four doubles.
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    Avx2,
    /// AVX-512F: eight doubles.
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    Avx512,
}

impl Level {
    /// The widest this CPU runs.
    pub(crate) fn best() -> Level {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return Level(Width::Avx512);
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return Level(Width::Avx2);
            }
        }
        Level(Width::Plain)
    }

    /// Every width this CPU runs, narrowest first: the tests run a loop
    /// on each and compare the bits.
    #[cfg(test)]
    pub(crate) fn available() -> Vec<Level> {
        let best = Level::best().0;
        [Width::Plain, Width::Avx2, Width::Avx512]
            .into_iter()
            .filter(|&w| w <= best)
            .map(Level)
            .collect()
    }

    /// Its width.
    pub(crate) fn width(self) -> Width {
        self.0
    }
}

/// Compiles the `#[inline(always)]` function `$body` for each [`Level`]
/// and defines `$name`, which takes the level to run first and then
/// `$body`'s arguments (const generics pass through):
///
/// ```text
/// multiversion! {
///     /// Docs of the dispatched function.
///     fn forward_rows<const D: usize>(theta: &[f64], x: [&[f64]; D]) -> f64 = forward_rows_inline;
/// }
/// forward_rows(Level::best(), theta, x);
/// ```
macro_rules! multiversion {
    (
        $(#[$attr:meta])*
        $vis:vis fn $name:ident $(<$(const $g:ident: $gt:ty),+>)?
            ($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? = $body:ident;
    ) => {
        $(#[$attr])*
        $vis fn $name $(<$(const $g: $gt),+>)? (
            level: $crate::cpu::Level,
            $($arg: $ty),*
        ) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            {
                /// The body compiled for AVX-512F.
                ///
                /// # Safety
                /// The CPU must have AVX-512F.
                #[target_feature(enable = "avx512f")]
                unsafe fn avx512 $(<$(const $g: $gt),+>)? ($($arg: $ty),*) $(-> $ret)? {
                    $body $(::<$($g),+>)? ($($arg),*)
                }

                /// The body compiled for AVX2.
                ///
                /// # Safety
                /// The CPU must have AVX2.
                #[target_feature(enable = "avx2")]
                unsafe fn avx2 $(<$(const $g: $gt),+>)? ($($arg: $ty),*) $(-> $ret)? {
                    $body $(::<$($g),+>)? ($($arg),*)
                }

                match level.width() {
                    $crate::cpu::Width::Avx512 => {
                        // SAFETY: a `Level` of this width is made only
                        // once `is_x86_feature_detected!("avx512f")` said
                        // yes (`cpu::Level`); the copy enables no more.
                        return unsafe { avx512 $(::<$($g),+>)? ($($arg),*) };
                    }
                    $crate::cpu::Width::Avx2 => {
                        // SAFETY: likewise, after `"avx2"` was detected.
                        return unsafe { avx2 $(::<$($g),+>)? ($($arg),*) };
                    }
                    $crate::cpu::Width::Plain => {}
                }
            }
            #[cfg(not(target_arch = "x86_64"))]
            let _ = level;
            $body $(::<$($g),+>)? ($($arg),*)
        }
    };
}

pub(crate) use multiversion;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn available_widths_end_at_the_best() {
        let all = Level::available();
        assert_eq!(all[0].width(), Width::Plain);
        assert_eq!(*all.last().unwrap(), Level::best());
        #[cfg(target_arch = "x86_64")]
        assert_eq!(
            all.iter().any(|l| l.width() == Width::Avx2),
            std::arch::is_x86_feature_detected!("avx2")
        );
    }
}
