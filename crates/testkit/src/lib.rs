//! gtubes-testkit: the one random number generator of gtubes' tests, examples and benches.
//!
//! Test code needs reproducible, dependency-free randomness: fixed seeds, so that every run tries
//! the same inputs and a failure can be replayed. Before this crate, fifteen test modules each
//! pasted their own generator (three different ones). This is a dev-dependency only: product
//! code keeps its own generators, which are part of what it computes (the renderer's PCG32
//! sampler in `gtubes-render`'s `sampling.rs`, the scene generators' stream in `gtubes-gen`).
//!
//! The generator is the 64-bit linear congruential step of Knuth's MMIX
//! (`x <- 6364136223846793005 x + 1442695040888963407`, full period 2^64). Its upper bits are
//! good and its low bits weak (bit `k` has period `2^(k+1)`), so the floats take the upper 24
//! bits of the state, and [`Rng::next_u64`] passes the state through the splitmix64 finaliser
//! (Steele et al. 2014) before handing out all 64 bits. The float stream is the one most of the
//! pasted copies produced, so the tests that used them see the same inputs as before.
//!
//! ```
//! use gtubes_testkit::Rng;
//!
//! let mut rng = Rng::new(12111);
//! let x = rng.f();
//! assert!((0.0..1.0).contains(&x));
//! let v = rng.vec3();
//! assert!(v.abs().max_element() <= 1.0);
//! assert!(rng.below(10) < 10);
//! // Same seed, same stream.
//! assert_eq!(Rng::new(5).next_u64(), Rng::new(5).next_u64());
//! ```
#![deny(missing_docs)]

use gtubes_math::Vec3;

/// A fixed-seed pseudo-random generator for tests (see the crate docs). Not for product code:
/// it is not the renderer's sampler and makes no statistical promises beyond test inputs.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    /// A generator whose state is `seed` (every seed, 0 included, gives a full-period stream).
    pub fn new(seed: u64) -> Rng {
        Rng(seed)
    }

    /// Advances the state and returns it (upper bits good, low bits weak).
    #[inline]
    fn step(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0
    }

    /// 64 well-mixed bits (the state through the splitmix64 finaliser).
    pub fn next_u64(&mut self) -> u64 {
        let mut z = self.step();
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`: the state's upper 24 bits, so every value is a multiple of 2^-24.
    pub fn f(&mut self) -> f32 {
        (self.step() >> 40) as f32 / (1u64 << 24) as f32
    }

    /// Uniform in `[0, 1)` with 53 bits, for `f64` tests.
    pub fn f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `[-1, 1)` (exactly `2 f - 1`).
    pub fn signed(&mut self) -> f32 {
        self.f() * 2.0 - 1.0
    }

    /// Uniform in `[lo, hi)` (up to rounding, `hi` itself can come out).
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.f()
    }

    /// Uniform in `0..n` (`0` when `n` is 0), without the modulo's bias towards small values
    /// beyond `n / 2^32`.
    pub fn below(&mut self, n: usize) -> usize {
        (((self.next_u64() >> 32) * n as u64) >> 32) as usize
    }

    /// True with probability `p`.
    pub fn chance(&mut self, p: f32) -> bool {
        self.f() < p
    }

    /// A point uniform in the cube `[-1, 1)^3` (components in x, y, z order).
    pub fn vec3(&mut self) -> Vec3 {
        let x = self.signed();
        let y = self.signed();
        let z = self.signed();
        Vec3::new(x, y, z)
    }

    /// A point uniform in the box `[-h, h)^3`, each component `range(-h, h)`.
    pub fn in_box(&mut self, h: f32) -> Vec3 {
        let x = self.range(-h, h);
        let y = self.range(-h, h);
        let z = self.range(-h, h);
        Vec3::new(x, y, z)
    }

    /// A unit vector, uniform on the sphere (rejection: points of the cube inside the unit
    /// ball, away from its centre, normalised).
    pub fn unit(&mut self) -> Vec3 {
        loop {
            let v = self.in_box(1.0);
            let l = v.length_squared();
            if l > 1e-4 && l <= 1.0 {
                return v / l.sqrt();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floats_stay_in_range_and_cover_it() {
        let mut rng = Rng::new(1);
        let (mut lo, mut hi) = (1.0f32, 0.0f32);
        for _ in 0..100_000 {
            let x = rng.f();
            assert!((0.0..1.0).contains(&x));
            lo = lo.min(x);
            hi = hi.max(x);
            let s = rng.signed();
            assert!((-1.0..1.0).contains(&s));
            let r = rng.range(2.0, 3.0);
            assert!((2.0..=3.0).contains(&r));
        }
        assert!(lo < 1e-3 && hi > 0.999, "{lo} {hi}");
    }

    #[test]
    fn below_is_uniform_enough() {
        let mut rng = Rng::new(2);
        let mut count = [0u32; 7];
        for _ in 0..70_000 {
            count[rng.below(7)] += 1;
        }
        for c in count {
            assert!((9_500..10_500).contains(&c), "{count:?}");
        }
        assert_eq!(rng.below(0), 0);
        assert_eq!(rng.below(1), 0);
    }

    #[test]
    fn low_bits_of_next_u64_are_mixed() {
        // The raw LCG state alternates its lowest bit; the finalised output must not.
        let mut rng = Rng::new(3);
        let ones = (0..10_000).filter(|_| rng.next_u64() & 1 == 1).count();
        let alternations = {
            let mut r = Rng::new(3);
            let bits: Vec<u64> = (0..1000).map(|_| r.next_u64() & 1).collect();
            bits.windows(2).filter(|w| w[0] != w[1]).count()
        };
        assert!((4_700..5_300).contains(&ones), "{ones}");
        assert!((400..600).contains(&alternations), "{alternations}");
    }

    #[test]
    fn units_are_unit_and_seeds_differ() {
        let mut rng = Rng::new(4);
        let mut sum = Vec3::ZERO;
        for _ in 0..10_000 {
            let u = rng.unit();
            assert!((u.length() - 1.0).abs() < 1e-5);
            sum += u;
        }
        assert!(sum.length() < 300.0, "{sum}");
        assert_ne!(Rng::new(4).next_u64(), Rng::new(5).next_u64());
    }
}
