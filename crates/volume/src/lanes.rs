//! Eight samples of one march at once: the sampler, the transfer function's extinction and the
//! step's transmittance `e^{−σΔ}` for eight consecutive samples in AVX2 registers.
//!
//! The march (`march.rs`) takes the samples of a run of occupied cells in blocks of eight: this
//! file computes, for each sample of a block, its `t`, the interpolated raw value, the table
//! node `i` and weight `w` of the transfer function, `σ` and `e^{−σΔ}`; the march then
//! composites the block front to back one sample at a time, as before (the compositing is a
//! running product, so it stays serial and keeps the early stop exact: a block whose samples
//! reach the transmittance floor stops at the sample that reaches it).
//!
//! Every lane performs exactly the scalar operations in the same order (no FMA, whose single
//! rounding differs from `a · b + c`; the same clamps, with NaN sent to the same side), so the
//! blocked march equals the scalar one bit for bit (tested for every voxel type and both
//! interpolations).
//!
//! The corner values come from AVX2 gathers. A trilinear sample needs the voxel and its +x
//! neighbour at four (y, z) corners; for 8- and 16-bit data one 32-bit gather reads both (and
//! the bytes after them): such a read may pass the end of the voxels by [`Gather::OVERREAD`]
//! elements, so a block whose largest index is that close to the end takes its values from the
//! scalar sampler instead (the last few voxels of a volume only).
//!
//! # Safety
//!
//! Everything here is compiled for AVX2, which the baseline x86-64 target lacks: it must only be
//! reached on a CPU that has it. [`crate::Medium`] checks that once, at construction
//! (`is_x86_feature_detected!`), and the march takes this path only then; elsewhere it runs the
//! scalar loop.

use std::arch::x86_64::*;

use crate::march::{Lattice, Sample, Voxel};
use crate::tf::TABLE;

/// A voxel type the gathers can read.
///
/// # Safety
///
/// `pair` and `one` read `data` at the lane indices plus up to [`Gather::OVERREAD`] elements
/// beyond: the caller keeps every index at most `data.len() − 1 − OVERREAD` (and the CPU has
/// AVX2).
pub(crate) unsafe trait Gather: Copy {
    /// Elements a read may touch past the index it is given.
    const OVERREAD: usize;
    /// The values at `idx` and at `idx + 1` (at `idx` again when `!up`), as f32.
    unsafe fn pair(data: &[Self], idx: __m256i, up: bool) -> (__m256, __m256);
    /// The value at `idx`, as f32.
    unsafe fn one(data: &[Self], idx: __m256i) -> __m256;
}

/// One 32-bit gather at element index `idx` of `data` (bytes `idx · size ..+ 4`).
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn gather32<T, const SCALE: i32>(data: &[T], idx: __m256i) -> __m256i {
    _mm256_i32gather_epi32::<SCALE>(data.as_ptr() as *const i32, idx)
}

macro_rules! small_int {
    ($t:ty, $scale:literal, $over:literal, $bits:literal, $signed:literal) => {
        unsafe impl Gather for $t {
            const OVERREAD: usize = $over;
            #[inline]
            #[target_feature(enable = "avx2")]
            unsafe fn pair(data: &[$t], idx: __m256i, up: bool) -> (__m256, __m256) {
                let v = gather32::<$t, $scale>(data, idx);
                // The element at idx is in the low bits, the one after it just above.
                let (lo, hi) = if $signed {
                    (
                        _mm256_srai_epi32::<{ 32 - $bits }>(_mm256_slli_epi32::<{ 32 - $bits }>(v)),
                        _mm256_srai_epi32::<{ 32 - $bits }>(
                            _mm256_slli_epi32::<{ 32 - 2 * $bits }>(v),
                        ),
                    )
                } else {
                    let mask = _mm256_set1_epi32((1i32 << $bits) - 1);
                    (
                        _mm256_and_si256(v, mask),
                        _mm256_and_si256(_mm256_srli_epi32::<$bits>(v), mask),
                    )
                };
                let lo = _mm256_cvtepi32_ps(lo);
                (lo, if up { _mm256_cvtepi32_ps(hi) } else { lo })
            }
            #[inline]
            #[target_feature(enable = "avx2")]
            unsafe fn one(data: &[$t], idx: __m256i) -> __m256 {
                Self::pair(data, idx, false).0
            }
        }
    };
}

small_int!(u8, 1, 3, 8, false);
small_int!(i8, 1, 3, 8, true);
small_int!(u16, 2, 1, 16, false);
small_int!(i16, 2, 1, 16, true);

/// `u32 as f32` for eight lanes: the high and low halves are exact in f32 and their sum rounds
/// once, to nearest, as the scalar conversion does.
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn u32_to_f32(v: __m256i) -> __m256 {
    let hi = _mm256_cvtepi32_ps(_mm256_srli_epi32::<16>(v));
    let lo = _mm256_cvtepi32_ps(_mm256_and_si256(v, _mm256_set1_epi32(0xFFFF)));
    _mm256_add_ps(_mm256_mul_ps(hi, _mm256_set1_ps(65536.0)), lo)
}

macro_rules! word {
    ($t:ty, |$v:ident| $conv:expr) => {
        unsafe impl Gather for $t {
            const OVERREAD: usize = 0;
            #[inline]
            #[target_feature(enable = "avx2")]
            unsafe fn pair(data: &[$t], idx: __m256i, up: bool) -> (__m256, __m256) {
                let lo = Self::one(data, idx);
                if !up {
                    return (lo, lo);
                }
                (
                    lo,
                    Self::one(data, _mm256_add_epi32(idx, _mm256_set1_epi32(1))),
                )
            }
            #[inline]
            #[target_feature(enable = "avx2")]
            unsafe fn one(data: &[$t], idx: __m256i) -> __m256 {
                let $v = gather32::<$t, 4>(data, idx);
                $conv
            }
        }
    };
}

word!(u32, |v| u32_to_f32(v));
word!(i32, |v| _mm256_cvtepi32_ps(v));
word!(f32, |v| _mm256_castsi256_ps(v));

unsafe impl Gather for f64 {
    const OVERREAD: usize = 0;
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn pair(data: &[f64], idx: __m256i, up: bool) -> (__m256, __m256) {
        let lo = Self::one(data, idx);
        if !up {
            return (lo, lo);
        }
        (
            lo,
            Self::one(data, _mm256_add_epi32(idx, _mm256_set1_epi32(1))),
        )
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn one(data: &[f64], idx: __m256i) -> __m256 {
        // `f64 as f32` rounds to nearest, as `cvtpd_ps` does.
        let p = data.as_ptr();
        let a = _mm256_cvtpd_ps(_mm256_i32gather_pd::<8>(p, _mm256_castsi256_si128(idx)));
        let b = _mm256_cvtpd_ps(_mm256_i32gather_pd::<8>(
            p,
            _mm256_extracti128_si256::<1>(idx),
        ));
        _mm256_set_m128(b, a)
    }
}

/// The per-march constants of a block, broadcast.
#[derive(Clone, Copy)]
pub(crate) struct Consts {
    oi: [__m256; 3],
    di: [__m256; 3],
    a: __m256,
    u: __m256,
    dt: __m256,
    ka: __m256,
    kb: __m256,
    hi: [__m256; 3],
    imax: [__m256i; 3],
    stride: [__m256i; 3],
    /// `uy + uz`: the largest corner offset a pair read starts at.
    top: __m256i,
    up_y: __m256i,
    up_z: __m256i,
    up_x: bool,
    /// The largest index a read may start at (`len − 1 − OVERREAD`).
    limit: __m256i,
}

impl Consts {
    /// # Safety
    /// AVX2 (module docs).
    #[inline]
    #[target_feature(enable = "avx2")]
    #[allow(clippy::too_many_arguments)]
    pub(crate) unsafe fn new(
        l: &Lattice,
        len_minus_over: usize,
        oi: [f32; 3],
        di: [f32; 3],
        a: f32,
        u: f32,
        dt: f32,
        ka: f32,
        kb: f32,
    ) -> Consts {
        let s = |x: f32| _mm256_set1_ps(x);
        let si = |x: usize| _mm256_set1_epi32(x as i32);
        Consts {
            oi: oi.map(s),
            di: di.map(s),
            a: s(a),
            u: s(u),
            dt: s(dt),
            ka: s(ka),
            kb: s(kb),
            hi: l.hi.map(s),
            imax: l.imax.map(|x| si(x as usize)),
            stride: l.stride.map(si),
            top: si(l.up[1] + l.up[2]),
            up_y: si(l.up[1]),
            up_z: si(l.up[2]),
            up_x: l.up[0] != 0,
            limit: si(len_minus_over),
        }
    }
}

/// One block: what each of its eight samples needs for compositing.
pub(crate) struct Block {
    /// The sample's `t`.
    pub t: [f32; 8],
    /// Its extinction (0 for a NaN value: the sample adds nothing).
    pub sigma: [f32; 8],
    /// `e^{−σΔ}`.
    pub tau: [f32; 8],
    /// The transfer function's table node and weight (for the colour).
    pub node: [i32; 8],
    /// See `node`.
    pub w: [f32; 8],
}

/// The sampling rules for eight lanes, with the scalar rule of [`Sample`] as the fallback near
/// the end of the voxels.
pub(crate) trait LaneSample<T: Voxel + Gather>: Sample<T> {
    /// The raw values at index points `q` (eight lanes per axis).
    unsafe fn at8(data: &[T], l: &Lattice, c: &Consts, q: [__m256; 3]) -> __m256;
}

/// The scalar sampler lane by lane.
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn scalar8<T: Voxel, S: Sample<T>>(data: &[T], l: &Lattice, q: [__m256; 3]) -> __m256 {
    let mut x = [[0f32; 8]; 3];
    for a in 0..3 {
        _mm256_storeu_ps(x[a].as_mut_ptr(), q[a]);
    }
    let v: [f32; 8] = std::array::from_fn(|i| S::at(data, l, [x[0][i], x[1][i], x[2][i]]));
    _mm256_loadu_ps(v.as_ptr())
}

/// True when some lane of `idx` is past `limit`.
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn past(idx: __m256i, limit: __m256i) -> bool {
    _mm256_movemask_epi8(_mm256_cmpgt_epi32(idx, limit)) != 0
}

impl<T: Voxel + Gather> LaneSample<T> for crate::march::Tri {
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn at8(data: &[T], l: &Lattice, c: &Consts, q: [__m256; 3]) -> __m256 {
        let zero = _mm256_setzero_ps();
        let mut base = _mm256_setzero_si256();
        let mut f = [zero; 3];
        for a in 0..3 {
            // As `trilinear`: max with 0 first (a NaN goes to 0: `max_ps` returns its second
            // operand then), then min with n − 1, truncate, cap at n − 2.
            let x = _mm256_min_ps(_mm256_max_ps(q[a], zero), c.hi[a]);
            let i = _mm256_min_epi32(_mm256_cvttps_epi32(x), c.imax[a]);
            f[a] = _mm256_sub_ps(x, _mm256_cvtepi32_ps(i));
            base = _mm256_add_epi32(base, _mm256_mullo_epi32(i, c.stride[a]));
        }
        if past(_mm256_add_epi32(base, c.top), c.limit) {
            return scalar8::<T, Self>(data, l, q);
        }
        let (y, z) = (c.up_y, c.up_z);
        let (v000, v100) = T::pair(data, base, c.up_x);
        let (v010, v110) = T::pair(data, _mm256_add_epi32(base, y), c.up_x);
        let (v001, v101) = T::pair(data, _mm256_add_epi32(base, z), c.up_x);
        let (v011, v111) = T::pair(data, _mm256_add_epi32(base, _mm256_add_epi32(y, z)), c.up_x);
        let lerp = |a: __m256, b: __m256, t: __m256| {
            _mm256_add_ps(a, _mm256_mul_ps(_mm256_sub_ps(b, a), t))
        };
        let c00 = lerp(v000, v100, f[0]);
        let c10 = lerp(v010, v110, f[0]);
        let c01 = lerp(v001, v101, f[0]);
        let c11 = lerp(v011, v111, f[0]);
        lerp(lerp(c00, c10, f[1]), lerp(c01, c11, f[1]), f[2])
    }
}

impl<T: Voxel + Gather> LaneSample<T> for crate::march::Near {
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn at8(data: &[T], l: &Lattice, c: &Consts, q: [__m256; 3]) -> __m256 {
        let (zero, half) = (_mm256_setzero_ps(), _mm256_set1_ps(0.5));
        let mut n = _mm256_setzero_si256();
        for (a, &qa) in q.iter().enumerate() {
            // As `nearest`: ⌊max(q + ½, 0)⌋ capped at n − 1 (`hi` holds n − 1 exactly).
            let x = _mm256_max_ps(_mm256_add_ps(qa, half), zero);
            let i = _mm256_min_epi32(_mm256_cvttps_epi32(x), _mm256_cvttps_epi32(c.hi[a]));
            n = _mm256_add_epi32(n, _mm256_mullo_epi32(i, c.stride[a]));
        }
        if past(n, c.limit) {
            return scalar8::<T, Self>(data, l, q);
        }
        T::one(data, n)
    }
}

/// `exp_neg` (`march.rs`) for eight lanes, operation for operation.
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn exp_neg8(x: __m256) -> __m256 {
    let s = |x: f32| _mm256_set1_ps(x);
    let bad = _mm256_or_ps(
        _mm256_cmp_ps::<_CMP_UNORD_Q>(x, x),
        _mm256_cmp_ps::<_CMP_LT_OQ>(x, s(-87.0)),
    );
    let y = _mm256_mul_ps(x, s(std::f32::consts::LOG2_E));
    let n = _mm256_cvttps_epi32(_mm256_sub_ps(y, s(0.5)));
    let f = _mm256_mul_ps(
        _mm256_sub_ps(y, _mm256_cvtepi32_ps(n)),
        s(std::f32::consts::LN_2),
    );
    let horner = |c: f32, p: __m256| _mm256_add_ps(s(c), _mm256_mul_ps(f, p));
    let mut p = s(1.0 / 720.0);
    p = horner(1.0 / 120.0, p);
    p = horner(1.0 / 24.0, p);
    p = horner(1.0 / 6.0, p);
    p = horner(0.5, p);
    p = horner(1.0, p);
    p = horner(1.0, p);
    let scale = _mm256_castsi256_ps(_mm256_slli_epi32::<23>(_mm256_add_epi32(
        n,
        _mm256_set1_epi32(127),
    )));
    _mm256_andnot_ps(bad, _mm256_mul_ps(p, scale))
}

/// Samples `k0 .. k0 + 8` of a march: `t`, `σ`, `e^{−σΔ}` and the colour's table node.
///
/// # Safety
/// AVX2 (module docs).
#[inline]
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn block<T: Voxel + Gather, S: LaneSample<T>>(
    data: &[T],
    l: &Lattice,
    table: &[[f32; 4]],
    c: &Consts,
    k0: u32,
) -> Block {
    let k = _mm256_add_epi32(
        _mm256_set1_epi32(k0 as i32),
        _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7),
    );
    // t = a + (k + u) Δ, p = oi + di t: as the scalar loop.
    let t = _mm256_add_ps(
        c.a,
        _mm256_mul_ps(_mm256_add_ps(_mm256_cvtepi32_ps(k), c.u), c.dt),
    );
    let q = [0, 1, 2].map(|a| _mm256_add_ps(c.oi[a], _mm256_mul_ps(c.di[a], t)));
    let raw = S::at8(data, l, c, q);
    // The transfer function (`TransferFunction::at_x`): x = raw · ka + kb, clamped to [0, 1],
    // node i = min(⌊x (TABLE − 1)⌋, TABLE − 2), weight x (TABLE − 1) − i; NaN gives σ = 0.
    let x = _mm256_add_ps(_mm256_mul_ps(raw, c.ka), c.kb);
    let finite = _mm256_cmp_ps::<_CMP_ORD_Q>(x, x);
    let xc = _mm256_min_ps(_mm256_max_ps(x, _mm256_setzero_ps()), _mm256_set1_ps(1.0));
    let fx = _mm256_mul_ps(xc, _mm256_set1_ps((TABLE - 1) as f32));
    let node = _mm256_min_epi32(_mm256_cvttps_epi32(fx), _mm256_set1_epi32(TABLE as i32 - 2));
    let w = _mm256_sub_ps(fx, _mm256_cvtepi32_ps(node));
    // σ of nodes i and i + 1: the fourth float of 16-byte entries.
    let sig_ptr = (table.as_ptr() as *const f32).add(3);
    let at = _mm256_slli_epi32::<2>(node);
    let s0 = _mm256_i32gather_ps::<4>(sig_ptr, at);
    let s1 = _mm256_i32gather_ps::<4>(sig_ptr.add(4), at);
    let sigma = _mm256_and_ps(
        _mm256_add_ps(s0, _mm256_mul_ps(_mm256_sub_ps(s1, s0), w)),
        finite,
    );
    // exp_neg(−σ Δ), with −σ Δ spelled (−σ) · Δ as in the scalar loop.
    let tau = exp_neg8(_mm256_mul_ps(
        _mm256_xor_ps(sigma, _mm256_set1_ps(-0.0)),
        c.dt,
    ));
    let mut b = Block {
        t: [0.0; 8],
        sigma: [0.0; 8],
        tau: [0.0; 8],
        node: [0; 8],
        w: [0.0; 8],
    };
    _mm256_storeu_ps(b.t.as_mut_ptr(), t);
    _mm256_storeu_ps(b.sigma.as_mut_ptr(), sigma);
    _mm256_storeu_ps(b.tau.as_mut_ptr(), tau);
    _mm256_storeu_si256(b.node.as_mut_ptr() as *mut __m256i, node);
    _mm256_storeu_ps(b.w.as_mut_ptr(), w);
    b
}
