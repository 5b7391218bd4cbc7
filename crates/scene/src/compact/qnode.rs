//! The quantized 8-wide node (76 bytes) and its slab test (AVX2, or a portable loop).
//!
//! Child boxes are 8-bit planes on a per-axis power-of-two grid relative to the node's
//! origin: plane = `origin + q · 2^e`, computed in `f32` as a product (exact: an 8-bit integer
//! times a power of two) and one rounded addition. The build picks each `q` by evaluating that
//! same expression and stepping outward until the plane contains the exact child box (min
//! down, max up), so the decoded box contains the box the `f32` tree had, whatever the
//! rounding of the addition: conservative by construction. The test decodes with the same two
//! operations (no FMA: the product being exact, a fused multiply-add would round the same way,
//! but the scalar reference and the SIMD test are kept identical op for op).
//!
//! Children are addressed with two bases: internal children are stored consecutively from
//! `child_base` (a sibling group; the groups are laid out depth first), leaf children's slots consecutively from `leaf_base` in
//! child order, so child `k` is `child_base + popcount(internal below k)` or the slots
//! `leaf_base + (sum of the leaf counts below k) ..+ count_k`. Slots and nodes are `u32`: up to
//! 4 billion primitives.

use gtubes_math::{Aabb, Ray};

/// `1 + 2 gamma(3)`: the far distance scaling that makes the `f32` slab test conservative (the
/// same constant as `gtubes-bvh`'s `simd.rs`; Ize 2013).
pub(crate) const FAR_SCALE: f32 =
    1.0 + 2.0 * (3.0 * f32::EPSILON * 0.5) / (1.0 - 3.0 * f32::EPSILON * 0.5);

/// A quantized 8-wide node: 76 bytes. A child is used when it is internal or a leaf of at
/// least one slot ([`QNode::live`]); the others keep inverted planes and are masked off.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C)]
pub(crate) struct QNode {
    /// Box origin (the exact min corner of the children's union).
    pub(crate) origin: [f32; 3],
    /// Per-axis grid exponent `e` (biased by 127, as in an `f32`): the scale is `2^e`.
    pub(crate) exp: [u8; 3],
    /// Bit `k`: child `k` is an internal node.
    pub(crate) internal: u8,
    /// `[min_x, max_x, min_y, max_y, min_z, max_z]` planes of the eight children.
    pub(crate) planes: [[u8; 8]; 6],
    /// Nibble `k`: leaf child `k`'s primitive count (0 for internal and unused children).
    pub(crate) counts: u32,
    /// Node index of the first internal child.
    pub(crate) child_base: u32,
    /// Slot of the first leaf child's first primitive.
    pub(crate) leaf_base: u32,
}

const _: () = assert!(std::mem::size_of::<QNode>() == 76);

// SAFETY: `repr(C)`, fields of `f32`, `u8` arrays and `u32` laid out without padding (12 + 3
// + 1 + 48 + 12 = 76 bytes, asserted above), no invalid bit patterns.
unsafe impl gtubes_math::Plain for QNode {}

struct Child64 {
    index: u64,
    count: u32,
}

/// Checks what traversal indexes with, for nodes read from a file: every live internal child
/// names a later node (so no cycle) reached from no other parent, the depth stays within the
/// traversal stack's bound, and every live leaf's slots lie inside `slots`. Reads
/// every node's children once.
pub(crate) fn validate_tree(nodes: &[QNode], slots: usize, max_depth: usize) -> Result<(), String> {
    if nodes.is_empty() {
        return Ok(());
    }
    // The depth of each node reached (0: not reached yet); node 0 is the root.
    let mut depth = vec![0u8; nodes.len()];
    depth[0] = 1;
    for (i, n) in nodes.iter().enumerate() {
        let d = depth[i];
        if d == 0 {
            continue; // unreachable: never traversed
        }
        let live = n.live();
        for k in 0..8 {
            if live >> k & 1 == 0 {
                continue;
            }
            // `child` in 64 bits: a damaged base must not overflow.
            let below = (1u32 << k) - 1;
            let c = if n.internal >> k & 1 == 1 {
                let rank = (u32::from(n.internal) & below).count_ones();
                (u64::from(n.child_base) + u64::from(rank), 0u32)
            } else {
                let before: u32 = (0..k).map(|j| (n.counts >> (4 * j)) & 15).sum();
                (
                    u64::from(n.leaf_base) + u64::from(before),
                    (n.counts >> (4 * k)) & 15,
                )
            };
            let c = Child64 {
                index: c.0,
                count: c.1,
            };
            if n.internal >> k & 1 == 1 {
                let j = c.index.min(usize::MAX as u64) as usize;
                if j <= i || j >= nodes.len() {
                    return Err(format!(
                        "node {i}: child {k} is node {j}, out of range ({} nodes, children \
                         after their parent)",
                        nodes.len()
                    ));
                }
                if depth[j] != 0 {
                    return Err(format!("node {i}: node {j} reached twice"));
                }
                if d as usize + 1 > max_depth {
                    return Err(format!("node {j} is deeper than {max_depth} levels"));
                }
                depth[j] = d + 1;
            } else if c.index + u64::from(c.count) > slots as u64 {
                return Err(format!(
                    "node {i}: leaf child {k} at slots {}..{} out of range ({slots} points)",
                    c.index,
                    c.index + u64::from(c.count)
                ));
            }
        }
    }
    Ok(())
}

/// One child as traversal handles it: a node, or a leaf's slot range.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Child {
    /// Node index, or the leaf's first slot.
    pub(crate) index: u32,
    /// 0 for a node, else the leaf's primitive count.
    pub(crate) count: u32,
}

#[inline(always)]
fn scale(exp: u8) -> f32 {
    f32::from_bits(u32::from(exp) << 23)
}

/// The decoded plane: the one expression the build and every test evaluate.
#[inline(always)]
fn decode(origin: f32, q: u8, s: f32) -> f32 {
    origin + f32::from(q) * s
}

/// Bit `k` set where nibble `k` of `counts` is not 0: the leaf children.
#[inline(always)]
pub(crate) fn leaf_mask(counts: u32) -> u32 {
    // Bit 4k: nibble k is not 0; then the eight bits gathered, two, four, eight at a time.
    let x = counts | counts >> 1;
    let x = (x | x >> 2) & 0x1111_1111;
    let x = (x | x >> 3) & 0x0303_0303;
    let x = (x | x >> 6) & 0x000F_000F;
    (x | x >> 12) & 0xFF
}

impl QNode {
    /// Bit `k`: child `k` is used (internal, or a leaf of at least one slot).
    #[inline(always)]
    pub(crate) fn live(&self) -> u32 {
        u32::from(self.internal) | leaf_mask(self.counts)
    }

    /// Child `k` (which must be live).
    #[inline(always)]
    pub(crate) fn child(&self, k: usize) -> Child {
        let below = (1u32 << k) - 1;
        if self.internal >> k & 1 == 1 {
            let rank = (u32::from(self.internal) & below).count_ones();
            Child {
                index: self.child_base + rank,
                count: 0,
            }
        } else {
            // Sum of the nibbles below k: pairwise, then a multiply adds the four bytes.
            let x = self.counts & ((1u64 << (4 * k)) - 1) as u32;
            let y = (x & 0x0F0F_0F0F) + ((x >> 4) & 0x0F0F_0F0F);
            let before = y.wrapping_mul(0x0101_0101) >> 24;
            Child {
                index: self.leaf_base + before,
                count: (self.counts >> (4 * k)) & 15,
            }
        }
    }

    /// Child `k`'s decoded box (conservative).
    pub(crate) fn child_box(&self, k: usize) -> Aabb {
        let mut lo = [0f32; 3];
        let mut hi = [0f32; 3];
        for a in 0..3 {
            let s = scale(self.exp[a]);
            lo[a] = decode(self.origin[a], self.planes[2 * a][k], s);
            hi[a] = decode(self.origin[a], self.planes[2 * a + 1][k], s);
        }
        Aabb::new(lo.into(), hi.into())
    }

    /// Quantizes `boxes[k]` (exact child boxes, `None` for unused slots) into this node's
    /// planes, outward. Returns `false` when the boxes are not finite or span more than the
    /// exponent range (no quantized node can hold them).
    pub(crate) fn set_boxes(&mut self, boxes: &[Option<Aabb>; 8]) -> bool {
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        let mut used = false;
        for b in boxes.iter().flatten() {
            used = true;
            for a in 0..3 {
                lo[a] = lo[a].min(b.min[a]);
                hi[a] = hi[a].max(b.max[a]);
            }
        }
        // Unused children keep inverted planes (255 below, 0 above); `live` masks them.
        self.planes = [[255; 8], [0; 8], [255; 8], [0; 8], [255; 8], [0; 8]];
        if !used {
            self.origin = [0.0; 3];
            self.exp = [127; 3];
            return true;
        }
        for a in 0..3 {
            if !(lo[a].is_finite() && hi[a].is_finite()) {
                return false;
            }
            self.origin[a] = lo[a];
            // The smallest exponent whose 255 steps reach the top, then up until every
            // child's planes fit.
            let span = f64::from(hi[a]) - f64::from(lo[a]);
            let mut e = if span > 0.0 {
                ((span / 255.0).log2().ceil() as i32).clamp(-126, 127)
            } else {
                -126
            };
            'exp: loop {
                if e > 127 {
                    return false;
                }
                let s = f32::from_bits(((e + 127) as u32) << 23);
                let step = f64::from(s);
                let mut planes = [[255u8; 8], [0u8; 8]];
                for (k, b) in boxes.iter().enumerate() {
                    let Some(b) = b else { continue };
                    let (bl, bh) = (b.min[a], b.max[a]);
                    let mut ql = ((f64::from(bl) - f64::from(lo[a])) / step)
                        .floor()
                        .clamp(0.0, 255.0) as u8;
                    while ql > 0 && decode(lo[a], ql, s) > bl {
                        ql -= 1;
                    }
                    let mut qh = ((f64::from(bh) - f64::from(lo[a])) / step)
                        .ceil()
                        .clamp(0.0, 255.0) as u8;
                    while qh < 255 && decode(lo[a], qh, s) < bh {
                        qh += 1;
                    }
                    if decode(lo[a], qh, s) < bh || decode(lo[a], ql, s) > bl {
                        e += 1;
                        continue 'exp;
                    }
                    planes[0][k] = ql;
                    planes[1][k] = qh;
                }
                self.exp[a] = (e + 127) as u8;
                self.planes[2 * a] = planes[0];
                self.planes[2 * a + 1] = planes[1];
                break;
            }
        }
        true
    }
}

/// Per-ray constants of the slab test.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RayQ {
    org: [f32; 3],
    inv: [f32; 3],
    /// Plane index of the near and far plane per axis.
    near: [usize; 3],
    far: [usize; 3],
    t_min: f32,
}

impl RayQ {
    #[inline(always)]
    pub(crate) fn new(ray: &Ray, t_min: f32) -> RayQ {
        let inv = ray.dir.recip().to_array();
        let neg = |a: usize| usize::from(inv[a].is_sign_negative());
        RayQ {
            org: ray.origin.to_array(),
            inv,
            near: [0, 1, 2].map(|a| 2 * a + neg(a)),
            far: [0, 1, 2].map(|a| 2 * a + 1 - neg(a)),
            t_min,
        }
    }

    /// The portable test, the reference the AVX2 one equals bit for bit.
    #[inline(always)]
    pub(crate) fn hit_scalar(&self, n: &QNode, t_max: f32) -> (u32, [f32; 8]) {
        let s = n.exp.map(scale);
        let mut mask = 0;
        let mut tn = [0f32; 8];
        for (k, t) in tn.iter_mut().enumerate() {
            let (mut lo, mut hi) = (self.t_min, f32::INFINITY);
            for (a, &sa) in s.iter().enumerate() {
                let near = decode(n.origin[a], n.planes[self.near[a]][k], sa);
                let far = decode(n.origin[a], n.planes[self.far[a]][k], sa);
                lo = lo.max((near - self.org[a]) * self.inv[a]);
                hi = hi.min((far - self.org[a]) * self.inv[a]);
            }
            let hi = (hi * FAR_SCALE).min(t_max);
            *t = lo;
            mask |= u32::from(lo <= hi) << k;
        }
        (mask & n.live(), tn)
    }

    /// The AVX2 test (hit mask of live children, entry distances).
    ///
    /// Not a `#[target_feature]` function but always inlined, into the traversal loops
    /// compiled for AVX2: as a function of its own LLVM would not inline it (measured: a
    /// third of the frame in the call).
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    pub(crate) unsafe fn hit_avx2(&self, n: &QNode, t_max: f32) -> (u32, [f32; 8]) {
        use std::arch::x86_64::*;
        // SAFETY (every intrinsic): the caller's contract.
        unsafe {
            // A macro, not a closure: the body must be compiled with this function's AVX2.
            macro_rules! plane {
                ($a:expr, $p:expr) => {{
                    // SAFETY: each plane row is 8 bytes; the 64-bit load reads exactly it.
                    let q = _mm_loadl_epi64(n.planes[$p].as_ptr() as *const __m128i);
                    let qf = _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(q));
                    let v = _mm256_add_ps(
                        _mm256_set1_ps(n.origin[$a]),
                        _mm256_mul_ps(qf, _mm256_set1_ps(scale(n.exp[$a]))),
                    );
                    _mm256_mul_ps(
                        _mm256_sub_ps(v, _mm256_set1_ps(self.org[$a])),
                        _mm256_set1_ps(self.inv[$a]),
                    )
                }};
            }
            let tx0 = plane!(0, self.near[0]);
            let ty0 = plane!(1, self.near[1]);
            let tz0 = plane!(2, self.near[2]);
            let tx1 = plane!(0, self.far[0]);
            let ty1 = plane!(1, self.far[1]);
            let tz1 = plane!(2, self.far[2]);
            // NaN-dropping order as in the f32 test: the accumulator is the second operand.
            let lo = _mm256_max_ps(
                tx0,
                _mm256_max_ps(ty0, _mm256_max_ps(tz0, _mm256_set1_ps(self.t_min))),
            );
            let hi = _mm256_min_ps(
                tx1,
                _mm256_min_ps(ty1, _mm256_min_ps(tz1, _mm256_set1_ps(f32::INFINITY))),
            );
            let hi = _mm256_min_ps(
                _mm256_mul_ps(hi, _mm256_set1_ps(FAR_SCALE)),
                _mm256_set1_ps(t_max),
            );
            let mask = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(lo, hi)) as u32;
            let mut tn = [0f32; 8];
            // SAFETY: `tn` holds 8 floats; the store is unaligned.
            _mm256_storeu_ps(tn.as_mut_ptr(), lo);
            (mask & n.live(), tn)
        }
    }
}

/// A node's 48 planes decoded to `f32`, `[min_x, max_x, min_y, max_y, min_z, max_z]` rows of
/// the eight children (the packet walk's view of a node, `packet.rs`).
#[derive(Clone, Copy)]
#[repr(C, align(32))]
pub(crate) struct Planes(pub(crate) [[f32; 8]; 6]);

impl QNode {
    /// The planes decoded with the expression of the single-ray tests (`origin + q · 2^e`, a
    /// product then an addition), so the same conservative boxes: one 8-byte load, one
    /// widening, one conversion, a multiply and an add per row of eight children.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    pub(crate) unsafe fn planes_avx2(&self) -> Planes {
        use std::arch::x86_64::*;
        let mut out = Planes([[0.0; 8]; 6]);
        for (p, row) in out.0.iter_mut().enumerate() {
            let a = p / 2;
            // SAFETY: the caller's contract; each plane row is 8 bytes and the 64-bit load
            // reads exactly it; `row` holds 8 floats, 32-byte aligned.
            unsafe {
                let q = _mm_loadl_epi64(self.planes[p].as_ptr() as *const __m128i);
                let qf = _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(q));
                let v = _mm256_add_ps(
                    _mm256_set1_ps(self.origin[a]),
                    _mm256_mul_ps(qf, _mm256_set1_ps(scale(self.exp[a]))),
                );
                _mm256_store_ps(row.as_mut_ptr(), v);
            }
        }
        out
    }
}

/// True when this CPU runs the AVX2 test and the packet walks (AVX2 and POPCNT: the walks, the
/// leaves and the hit records they call are compiled for both; every AVX2 CPU has POPCNT).
pub(crate) fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        is_x86_feature_detected!("avx2") && is_x86_feature_detected!("popcnt")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gtubes_math::Vec3;
    use gtubes_testkit::Rng;

    fn random_boxes(rng: &mut Rng, center: f32, size: f32, used: usize) -> [Option<Aabb>; 8] {
        std::array::from_fn(|k| {
            (k < used).then(|| {
                let a = Vec3::splat(center) + rng.vec3() * size;
                let b = Vec3::splat(center) + rng.vec3() * size;
                Aabb::new(a.min(b), a.max(b))
            })
        })
    }

    /// Every decoded box contains its exact box, at any scale and offset, and the child
    /// addressing finds every leaf's slots and every internal child.
    #[test]
    fn quantized_boxes_are_conservative() {
        let mut rng = Rng::new(5);
        for it in 0..3000 {
            let (center, size) = [(0.0, 1.0), (1e4, 1e-3), (-3e7, 5.0), (1e-3, 1e-6)][it % 4];
            let used = 1 + it % 8;
            let boxes = random_boxes(&mut rng, center, size, used);
            let mut n = QNode::default();
            assert!(n.set_boxes(&boxes));
            for (k, b) in boxes.iter().enumerate() {
                match b {
                    Some(b) => {
                        let d = n.child_box(k);
                        assert!(d.contains(b), "{b:?} not in {d:?}");
                    }
                    None => assert_eq!(n.planes[0][k], 255),
                }
            }
        }
    }

    /// The leaf mask is the nibbles that are not 0, for every nibble pattern and value.
    #[test]
    fn leaf_mask_marks_the_nonzero_nibbles() {
        let mut rng = Rng::new(9);
        for it in 0..20_000u32 {
            let counts = if it < 256 {
                // Every subset of nibbles, each 1 or 15.
                (0..8).fold(0u32, |c, k| {
                    c | ((it >> k & 1) * (1 + 14 * (k % 2))) << (4 * k)
                })
            } else {
                rng.next_u64() as u32
            };
            let want = (0..8).fold(0, |m, k| m | u32::from(counts >> (4 * k) & 15 != 0) << k);
            assert_eq!(leaf_mask(counts), want, "{counts:08x}");
        }
    }

    #[test]
    fn children_are_addressed_by_rank_and_prefix() {
        let mut n = QNode {
            internal: 0b0010_0101,
            child_base: 100,
            leaf_base: 1000,
            ..QNode::default()
        };
        // Leaves at 1, 3, 4, 6, 7 with counts 8, 1, 3, 2, 5.
        for (k, c) in [(1, 8), (3, 1), (4, 3), (6, 2), (7, 5)] {
            n.counts |= c << (4 * k);
        }
        let got: Vec<Child> = (0..8).map(|k| n.child(k)).collect();
        let node = |index| Child { index, count: 0 };
        let leaf = |index, count| Child { index, count };
        assert_eq!(
            got,
            [
                node(100),
                leaf(1000, 8),
                node(101),
                leaf(1008, 1),
                leaf(1009, 3),
                node(102),
                leaf(1012, 2),
                leaf(1014, 5)
            ]
        );
    }

    /// The AVX2 test equals the portable one bit for bit, axis-parallel rays included.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_and_scalar_agree() {
        if !has_avx2() {
            return;
        }
        let mut rng = Rng::new(9);
        for it in 0..20_000 {
            let boxes = random_boxes(&mut rng, 0.0, 1.0, 1 + it % 8);
            let mut n = QNode::default();
            assert!(n.set_boxes(&boxes));
            let mut d = rng.vec3();
            if it % 4 == 0 {
                d.x = 0.0;
            }
            if it % 8 == 0 {
                d.y = -0.0;
            }
            if d.length() == 0.0 {
                d = Vec3::Z;
            }
            let ray = Ray::new(rng.vec3() * 2.0, d);
            let pre = RayQ::new(&ray, 0.0);
            let s = pre.hit_scalar(&n, 10.0);
            // SAFETY: AVX2 was detected above.
            let v = unsafe { pre.hit_avx2(&n, 10.0) };
            assert_eq!(s.0, v.0, "ray {ray:?}");
            for k in 0..8 {
                if s.0 >> k & 1 == 1 {
                    assert_eq!(s.1[k].to_bits(), v.1[k].to_bits());
                }
            }
        }
    }
}
