//! Stable seeds: the same graph seed and node id give the same node seed on every
//! machine, build and thread count (std's hashers promise none of that).

/// FNV-1a over bytes: a small, fixed, portable hash.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// SplitMix64 finaliser: spreads nearby inputs over the whole range.
pub fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The seed of node `id` in a graph seeded with `graph_seed`.
pub fn node_seed(graph_seed: u64, id: &str) -> u64 {
    mix(graph_seed ^ mix(fnv1a(id.as_bytes())))
}

/// The seed of item `index` (a frame, a pair …) within a node seeded with `node_seed`.
pub fn item_seed(node_seed: u64, index: u64) -> u64 {
    mix(node_seed ^ mix(index.wrapping_add(0x5851_f42d_4c95_7f2d)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_are_fixed_and_distinct() {
        // Pinned: a change here changes every seeded result of every graph.
        assert_eq!(fnv1a(b"flow"), 0xd5c3_d079_0864_9a55);
        assert_ne!(node_seed(7, "a"), node_seed(7, "b"));
        assert_ne!(node_seed(7, "a"), node_seed(8, "a"));
        assert_ne!(item_seed(1, 0), item_seed(1, 1));
    }
}
