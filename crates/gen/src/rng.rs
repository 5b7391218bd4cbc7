/// PCG32 (O'Neill 2014, "PCG: A Family of Simple Fast Space-Efficient Statistically Good
/// Algorithms for Random Number Generation"), XSH-RR output. Ours so that scenes stay bit-identical
/// across dependency versions.
#[derive(Clone, Debug)]
pub struct Pcg32 {
    state: u64,
    inc: u64,
}

impl Pcg32 {
    const MUL: u64 = 6364136223846793005;

    /// Generator for `seed` on the default stream.
    pub fn new(seed: u64) -> Self {
        let mut r = Pcg32 {
            state: 0,
            inc: (0xda3e39cb94b95bdb << 1) | 1,
        };
        r.next_u32();
        r.state = r.state.wrapping_add(seed);
        r.next_u32();
        r
    }

    /// Generator number `index` of a family keyed by `seed`: one independent stream per line or
    /// per copy, so a parallel generator gives the same output for any thread count.
    ///
    /// PCG selects a stream by its (odd) increment, as in O'Neill's `pcg32_srandom_r(initstate,
    /// initseq)` with `initseq = index`; the initial state is `seed` and `index` mixed by
    /// SplitMix64 (Steele et al. 2014), so neighbouring indices do not start from neighbouring
    /// states.
    pub fn stream(seed: u64, index: u64) -> Self {
        let mut r = Pcg32 {
            state: 0,
            inc: (index << 1) | 1,
        };
        r.next_u32();
        r.state = r.state.wrapping_add(splitmix64(seed ^ splitmix64(index)));
        r.next_u32();
        r
    }

    /// Next 32 random bits.
    pub fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old.wrapping_mul(Self::MUL).wrapping_add(self.inc);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        let rot = (old >> 59) as u32;
        xorshifted.rotate_right(rot)
    }

    /// Uniform in `[0, 1)`, 24 bits so every value is exact in f32.
    pub fn f32(&mut self) -> f32 {
        (self.next_u32() >> 8) as f32 * (1.0 / (1u32 << 24) as f32)
    }

    /// Uniform in `[lo, hi)`.
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.f32()
    }

    /// Uniform integer in `0..n` (n > 0), by rejection so small `n` is unbiased.
    pub fn below(&mut self, n: u32) -> u32 {
        let zone = u32::MAX - u32::MAX % n;
        loop {
            let v = self.next_u32();
            if v < zone {
                return v % n;
            }
        }
    }

    /// A uniformly distributed unit vector (Marsaglia's rejection from the cube).
    pub fn unit_vector(&mut self) -> gtubes_math::Vec3 {
        loop {
            let v = gtubes_math::Vec3::new(
                self.range(-1.0, 1.0),
                self.range(-1.0, 1.0),
                self.range(-1.0, 1.0),
            );
            let l2 = v.length_squared();
            if l2 > 1e-4 && l2 <= 1.0 {
                return v / l2.sqrt();
            }
        }
    }
}

/// SplitMix64's output function (Steele, Lea, Flood 2014): a bijective 64-bit mixer.
fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9e3779b97f4a7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58476d1ce4e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d049bb133111eb);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_differ_and_repeat() {
        let draw = |mut r: Pcg32| (0..8).map(|_| r.next_u32()).collect::<Vec<_>>();
        assert_eq!(draw(Pcg32::stream(1, 5)), draw(Pcg32::stream(1, 5)));
        assert_ne!(draw(Pcg32::stream(1, 5)), draw(Pcg32::stream(1, 6)));
        assert_ne!(draw(Pcg32::stream(1, 5)), draw(Pcg32::stream(2, 5)));
    }
}
