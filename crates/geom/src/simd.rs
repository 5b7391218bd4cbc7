//! Lane types for the wide link kernel (`wide.rs`): one trait, [`Lanes`], and its
//! implementations, so the kernel is written once and compiled per lane count and ISA.
//!
//! * [`Portable<N>`]: `[f32; N]` with plain Rust arithmetic; the fallback off x86-64, and the
//!   reference the tests run the same kernel through on x86-64.
//! * [`Sse4`] (x86-64): `__m128`. SSE2 is part of the x86-64 baseline, so no detection.
//!
//! An 8-lane AVX type (`__m256`, the kernel compiled inside a `#[target_feature(enable = "avx")]`
//! function behind `is_x86_feature_detected!`) was written and measured: no faster than two
//! SSE passes on the 1M-link scenes (`wide.rs` docs), so it was removed. The trait keeps the
//! kernel generic, so it can come back as one more `impl Lanes`.
//!
//! Every operation is the IEEE-rounded operation of the scalar code (add, sub, mul, div, sqrt,
//! no fused multiply-add, no reciprocal estimates), so a lane computes bit for bit what the
//! scalar kernel computes. Masks are all-ones/all-zeros lanes for SSE and a `u32` bit set
//! for the portable type; either way [`Lanes::bits`] turns them into a `u32` with bit `i` for
//! lane `i`.

use gtubes_math::Sphere;
use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

/// `N` f32 lanes and the handful of operations the link kernel needs.
pub(crate) trait Lanes:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// Per-lane booleans.
    type Mask: Copy
        + BitAnd<Output = Self::Mask>
        + BitOr<Output = Self::Mask>
        + Not<Output = Self::Mask>;
    /// Lane count.
    const N: usize;
    fn splat(v: f32) -> Self;
    fn sqrt(self) -> Self;
    /// Magnitude of `self` with the sign of `sign`, as `f32::copysign`.
    fn copysign(self, sign: Self) -> Self;
    fn lt(self, o: Self) -> Self::Mask;
    fn le(self, o: Self) -> Self::Mask;
    fn gt(self, o: Self) -> Self::Mask;
    fn ge(self, o: Self) -> Self::Mask;
    fn eq(self, o: Self) -> Self::Mask;
    /// `m ? a : b` per lane.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// Bit `i` set when lane `i` is true; bits `>= N` clear.
    fn bits(m: Self::Mask) -> u32;
    /// The mask with lane `i` true when bit `i` of `bits` is set.
    fn from_bits(bits: u32) -> Self::Mask;
    /// Smallest lane (lanes must not be NaN).
    fn reduce_min(self) -> f32;
    /// Per-lane `f32::min`: a NaN operand yields the other one.
    fn min(self, o: Self) -> Self;
    /// Per-lane `f32::max`: a NaN operand yields the other one.
    fn max(self, o: Self) -> Self;
    /// Writes the `N` lanes to `out[..N]`.
    fn store(self, out: &mut [f32]);
    /// Gathers `N` AoS spheres (`s.len() >= N`) into centre x, y, z and radius lanes.
    fn spheres(s: &[Sphere]) -> [Self; 4];
}

/// `N` lanes as a plain array: the scalar fallback.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Portable<const N: usize>(pub [f32; N]);

macro_rules! portable_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const N: usize> $tr for Portable<N> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                Portable(std::array::from_fn(|i| self.0[i] $op o.0[i]))
            }
        }
    };
}
portable_op!(Add, add, +);
portable_op!(Sub, sub, -);
portable_op!(Mul, mul, *);
portable_op!(Div, div, /);

impl<const N: usize> Neg for Portable<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Portable(self.0.map(|v| -v))
    }
}

impl<const N: usize> Portable<N> {
    #[inline(always)]
    fn cmp(self, o: Self, f: impl Fn(f32, f32) -> bool) -> u32 {
        (0..N).fold(0, |m, i| m | (f(self.0[i], o.0[i]) as u32) << i)
    }
}

impl<const N: usize> Lanes for Portable<N> {
    type Mask = u32;
    const N: usize = N;
    #[inline(always)]
    fn splat(v: f32) -> Self {
        Portable([v; N])
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Portable(self.0.map(f32::sqrt))
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        Portable(std::array::from_fn(|i| self.0[i].copysign(sign.0[i])))
    }
    #[inline(always)]
    fn lt(self, o: Self) -> u32 {
        self.cmp(o, |a, b| a < b)
    }
    #[inline(always)]
    fn le(self, o: Self) -> u32 {
        self.cmp(o, |a, b| a <= b)
    }
    #[inline(always)]
    fn gt(self, o: Self) -> u32 {
        self.cmp(o, |a, b| a > b)
    }
    #[inline(always)]
    fn ge(self, o: Self) -> u32 {
        self.cmp(o, |a, b| a >= b)
    }
    #[inline(always)]
    fn eq(self, o: Self) -> u32 {
        self.cmp(o, |a, b| a == b)
    }
    #[inline(always)]
    fn select(m: u32, a: Self, b: Self) -> Self {
        Portable(std::array::from_fn(|i| {
            if m >> i & 1 != 0 {
                a.0[i]
            } else {
                b.0[i]
            }
        }))
    }
    #[inline(always)]
    fn bits(m: u32) -> u32 {
        m & ((1u32 << N) - 1)
    }
    #[inline(always)]
    fn from_bits(bits: u32) -> u32 {
        bits
    }
    #[inline(always)]
    fn reduce_min(self) -> f32 {
        self.0.into_iter().fold(f32::INFINITY, f32::min)
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        Portable(std::array::from_fn(|i| self.0[i].min(o.0[i])))
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        Portable(std::array::from_fn(|i| self.0[i].max(o.0[i])))
    }
    #[inline(always)]
    fn store(self, out: &mut [f32]) {
        out[..N].copy_from_slice(&self.0);
    }
    #[inline(always)]
    fn spheres(s: &[Sphere]) -> [Self; 4] {
        let s = &s[..N];
        [
            Portable(std::array::from_fn(|i| s[i].center.x)),
            Portable(std::array::from_fn(|i| s[i].center.y)),
            Portable(std::array::from_fn(|i| s[i].center.z)),
            Portable(std::array::from_fn(|i| s[i].radius)),
        ]
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) use x86::Sse4;

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::Lanes;
    use gtubes_math::Sphere;
    use std::arch::x86_64::*;
    use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

    // `Sphere` is `#[repr(C)] { Vec3, f32 }`: four packed f32, one unaligned 16-byte load.
    const _: () = assert!(std::mem::size_of::<Sphere>() == 16);

    /// Four lanes in one SSE register.
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct Sse4(__m128);
    /// An SSE comparison result: each lane all ones or all zeros.
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct M4(__m128);

    macro_rules! sse_op {
        ($ty:ident, $tr:ident, $f:ident, $intr:ident) => {
            impl $tr for $ty {
                type Output = Self;
                #[inline(always)]
                fn $f(self, o: Self) -> Self {
                    // SAFETY: SSE2 is part of the x86-64 baseline.
                    $ty(unsafe { $intr(self.0, o.0) })
                }
            }
        };
    }
    sse_op!(Sse4, Add, add, _mm_add_ps);
    sse_op!(Sse4, Sub, sub, _mm_sub_ps);
    sse_op!(Sse4, Mul, mul, _mm_mul_ps);
    sse_op!(Sse4, Div, div, _mm_div_ps);
    sse_op!(M4, BitAnd, bitand, _mm_and_ps);
    sse_op!(M4, BitOr, bitor, _mm_or_ps);

    impl Neg for Sse4 {
        type Output = Self;
        #[inline(always)]
        fn neg(self) -> Self {
            Sse4(unsafe { _mm_xor_ps(self.0, _mm_set1_ps(-0.0)) })
        }
    }
    impl Not for M4 {
        type Output = Self;
        #[inline(always)]
        fn not(self) -> Self {
            M4(unsafe { _mm_xor_ps(self.0, _mm_castsi128_ps(_mm_set1_epi32(-1))) })
        }
    }

    /// The 4x4 transpose of `_MM_TRANSPOSE4_PS`: rows x y z r in, columns out.
    ///
    /// # Safety
    /// None beyond SSE, which x86-64 always has; `unsafe` only because the intrinsics are.
    #[inline(always)]
    unsafe fn transpose(r0: __m128, r1: __m128, r2: __m128, r3: __m128) -> [__m128; 4] {
        let t0 = _mm_unpacklo_ps(r0, r1); // x0 x1 y0 y1
        let t1 = _mm_unpacklo_ps(r2, r3); // x2 x3 y2 y3
        let t2 = _mm_unpackhi_ps(r0, r1); // z0 z1 r0 r1
        let t3 = _mm_unpackhi_ps(r2, r3); // z2 z3 r2 r3
        [
            _mm_movelh_ps(t0, t1),
            _mm_movehl_ps(t1, t0),
            _mm_movelh_ps(t2, t3),
            _mm_movehl_ps(t3, t2),
        ]
    }

    // SAFETY (all `unsafe` blocks for `Sse4`/`M4`): SSE and SSE2 are part of the x86-64
    // baseline; the intrinsics are `unsafe` only because they carry `#[target_feature]`.
    impl Lanes for Sse4 {
        type Mask = M4;
        const N: usize = 4;
        #[inline(always)]
        fn splat(v: f32) -> Self {
            Sse4(unsafe { _mm_set1_ps(v) })
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            Sse4(unsafe { _mm_sqrt_ps(self.0) })
        }
        #[inline(always)]
        fn copysign(self, sign: Self) -> Self {
            unsafe {
                let m = _mm_set1_ps(-0.0);
                Sse4(_mm_or_ps(_mm_andnot_ps(m, self.0), _mm_and_ps(m, sign.0)))
            }
        }
        #[inline(always)]
        fn lt(self, o: Self) -> M4 {
            M4(unsafe { _mm_cmplt_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn le(self, o: Self) -> M4 {
            M4(unsafe { _mm_cmple_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn gt(self, o: Self) -> M4 {
            M4(unsafe { _mm_cmpgt_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn ge(self, o: Self) -> M4 {
            M4(unsafe { _mm_cmpge_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn eq(self, o: Self) -> M4 {
            M4(unsafe { _mm_cmpeq_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn select(m: M4, a: Self, b: Self) -> Self {
            // SSE4.1 `blendv` is not baseline; and/andnot/or is.
            Sse4(unsafe { _mm_or_ps(_mm_and_ps(m.0, a.0), _mm_andnot_ps(m.0, b.0)) })
        }
        #[inline(always)]
        fn bits(m: M4) -> u32 {
            unsafe { _mm_movemask_ps(m.0) as u32 }
        }
        #[inline(always)]
        fn from_bits(bits: u32) -> M4 {
            unsafe {
                let lane = _mm_setr_epi32(1, 2, 4, 8);
                let b = _mm_and_si128(_mm_set1_epi32(bits as i32), lane);
                M4(_mm_castsi128_ps(_mm_cmpeq_epi32(b, lane)))
            }
        }
        #[inline(always)]
        fn reduce_min(self) -> f32 {
            unsafe {
                let m = _mm_min_ps(self.0, _mm_shuffle_ps::<0b10_11_00_01>(self.0, self.0));
                let m = _mm_min_ps(m, _mm_shuffle_ps::<0b01_00_11_10>(m, m));
                _mm_cvtss_f32(m)
            }
        }
        #[inline(always)]
        fn min(self, o: Self) -> Self {
            // `minps(a, b)` is `a < b ? a : b`, so it yields `b` when either is NaN; a NaN `b`
            // is then replaced by `a`, which gives `f32::min`'s NaN rule. (Of `-0` and `+0`,
            // which `f32::min` leaves unspecified, this returns `o`.)
            unsafe {
                let m = _mm_min_ps(self.0, o.0);
                let nan = _mm_cmpunord_ps(o.0, o.0);
                Sse4(_mm_or_ps(_mm_and_ps(nan, self.0), _mm_andnot_ps(nan, m)))
            }
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            unsafe {
                let m = _mm_max_ps(self.0, o.0);
                let nan = _mm_cmpunord_ps(o.0, o.0);
                Sse4(_mm_or_ps(_mm_and_ps(nan, self.0), _mm_andnot_ps(nan, m)))
            }
        }
        #[inline(always)]
        fn store(self, out: &mut [f32]) {
            let out = &mut out[..4];
            // SAFETY: `out` holds 4 f32; storeu has no alignment requirement.
            unsafe { _mm_storeu_ps(out.as_mut_ptr(), self.0) }
        }
        #[inline(always)]
        fn spheres(s: &[Sphere]) -> [Self; 4] {
            let s = &s[..4];
            let p = s.as_ptr() as *const f32;
            // SAFETY: `s` holds 4 spheres of 4 f32 each (size asserted above); loadu has no
            // alignment requirement.
            unsafe {
                let r = |i: usize| _mm_loadu_ps(p.add(4 * i));
                let [x, y, z, w] = transpose(r(0), r(1), r(2), r(3));
                [Sse4(x), Sse4(y), Sse4(z), Sse4(w)]
            }
        }
    }
}
