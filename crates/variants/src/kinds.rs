//! Which leaf slots are stumps, in 0.19 bytes per slot instead of a 4-byte index.
//!
//! The separate variants mix two kinds of primitive in one BVH. Each kind's records are stored
//! in leaf order in its own array, so a slot's record index is the number of slots of the same
//! kind before it: a rank query on a bit vector (one bit per slot, plus the running count at
//! each 64-bit word). A leaf needs one rank (a popcount) for its first slot and then counts up.

/// One bit per slot (set: stump) and the stump count before each word.
pub struct Kinds {
    bits: Vec<u64>,
    rank: Vec<u32>,
}

impl Kinds {
    /// From the kind of each slot in leaf order.
    pub fn new(is_stump: impl ExactSizeIterator<Item = bool>) -> Kinds {
        let mut bits = vec![0u64; is_stump.len().div_ceil(64)];
        for (i, s) in is_stump.enumerate() {
            bits[i / 64] |= (s as u64) << (i % 64);
        }
        let mut rank = Vec::with_capacity(bits.len());
        let mut total = 0u32;
        for w in &bits {
            rank.push(total);
            total += w.count_ones();
        }
        Kinds { bits, rank }
    }

    /// True when `slot` holds a stump.
    #[inline(always)]
    pub fn is_stump(&self, slot: usize) -> bool {
        self.bits[slot / 64] >> (slot % 64) & 1 != 0
    }

    /// Stumps in slots `0..slot`.
    #[inline(always)]
    pub fn stumps_before(&self, slot: usize) -> usize {
        let (w, b) = (slot / 64, slot % 64);
        match self.bits.get(w) {
            Some(&word) => self.rank[w] as usize + (word & ((1u64 << b) - 1)).count_ones() as usize,
            // slot == len, a multiple of 64: everything before it.
            None => self
                .rank
                .last()
                .map_or(0, |&r| r as usize + self.bits[w - 1].count_ones() as usize),
        }
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        std::mem::size_of_val(&self.bits[..]) + std::mem::size_of_val(&self.rank[..])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rank_counts_stumps() {
        let flags: Vec<bool> = (0..300).map(|i| i % 3 == 0 || i % 7 == 0).collect();
        let k = Kinds::new(flags.iter().copied());
        let mut count = 0;
        for (i, &f) in flags.iter().enumerate() {
            assert_eq!(k.stumps_before(i), count, "slot {i}");
            assert_eq!(k.is_stump(i), f);
            count += f as usize;
        }
        assert_eq!(k.stumps_before(300), count);
        assert_eq!(k.bytes(), 5 * 8 + 5 * 4);
        let k = Kinds::new((0..128).map(|_| true));
        assert_eq!(k.stumps_before(128), 128);
    }
}
