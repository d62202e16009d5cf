//! Insertion order: BRIO rounds (Amenta, Choi & Rote 2003), each sorted along a Morton curve.
//!
//! A random order keeps the expected cavity size bounded on any input; sorting each round
//! along a space-filling curve keeps successive points close, so the walk that locates the
//! next point is a few steps long and its memory accesses stay in cache.

/// SplitMix64 (Steele, Lea & Flood 2014): a small fixed generator so the order, and hence the
/// output, never depends on a library's choice of algorithm.
pub(crate) struct SplitMix64(pub u64);

impl SplitMix64 {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform integer in `0..n` (`n > 0`); the tiny modulo bias is irrelevant for shuffling.
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

/// Rounds smaller than this are not split further.
const SMALLEST_ROUND: usize = 256;

/// Insertion order of `points` (indices into it).
pub(crate) fn brio_order(points: &[[f64; 3]]) -> Vec<u32> {
    let n = points.len();
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in points {
        for i in 0..3 {
            lo[i] = lo[i].min(p[i]);
            hi[i] = hi[i].max(p[i]);
        }
    }
    let scale = [0, 1, 2].map(|i| {
        let ext = hi[i] - lo[i];
        if ext > 0.0 { MORTON_MAX / ext } else { 0.0 }
    });
    let code = |i: u32| -> u64 {
        let p = points[i as usize];
        let q = [0, 1, 2].map(|k| (((p[k] - lo[k]) * scale[k]) as u64).min(MORTON_MAX as u64));
        spread(q[0]) | (spread(q[1]) << 1) | (spread(q[2]) << 2)
    };

    let mut order: Vec<u32> = (0..n as u32).collect();
    let mut rng = SplitMix64(0x5EED_DE1A_0000_0001);
    for i in (1..n).rev() {
        let j = rng.below(i + 1);
        order.swap(i, j);
    }
    // Round boundaries from the end: the last half, the quarter before it, ...
    let mut bounds = vec![n];
    let mut start = n;
    while start > SMALLEST_ROUND {
        start /= 2;
        bounds.push(start);
    }
    bounds.push(0);
    bounds.reverse();
    bounds.dedup();
    let mut keyed: Vec<(u64, u32)> = order.iter().map(|&i| (code(i), i)).collect();
    for w in bounds.windows(2) {
        keyed[w[0]..w[1]].sort_unstable();
    }
    keyed.into_iter().map(|(_, i)| i).collect()
}

const MORTON_MAX: f64 = ((1u64 << 21) - 1) as f64;

/// Spread the low 21 bits of `x` so that bit `i` moves to bit `3i`.
fn spread(x: u64) -> u64 {
    let mut x = x & 0x1F_FFFF;
    x = (x | (x << 32)) & 0x001F_0000_0000_FFFF;
    x = (x | (x << 16)) & 0x001F_0000_FF00_00FF;
    x = (x | (x << 8)) & 0x100F_00F0_0F00_F00F;
    x = (x | (x << 4)) & 0x10C3_0C30_C30C_30C3;
    x = (x | (x << 2)) & 0x1249_2492_4924_9249;
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Spreading moves bit i to bit 3i: the closed form of the Morton interleave.
    #[test]
    fn spread_places_bits() {
        for i in 0..21 {
            assert_eq!(spread(1 << i), 1 << (3 * i));
        }
        assert_eq!(spread(0x1F_FFFF), 0x1249_2492_4924_9249);
    }

    /// The order is a permutation of all indices.
    #[test]
    fn order_is_permutation() {
        let pts: Vec<[f64; 3]> = (0..1000)
            .map(|i| [(i % 10) as f64, ((i / 10) % 10) as f64, (i / 100) as f64])
            .collect();
        let mut o = brio_order(&pts);
        o.sort_unstable();
        assert_eq!(o, (0..1000).collect::<Vec<u32>>());
    }
}
