//! The wire: `seq: u64` then f64s, little-endian (a state: q, q̇; a command: τ).

/// `seq` and `xs` in a datagram of `B` bytes.
pub(crate) fn encode<const B: usize>(seq: u64, xs: &[f64]) -> [u8; B] {
    let mut b = [0u8; B];
    b[..8].copy_from_slice(&seq.to_le_bytes());
    xs.iter()
        .enumerate()
        .for_each(|(i, x)| b[8 + 8 * i..16 + 8 * i].copy_from_slice(&x.to_le_bytes()));
    b
}

/// The sequence number and the `K` f64s of a datagram.
pub(crate) fn decode<const K: usize>(b: &[u8]) -> (u64, [f64; K]) {
    let word = |i: usize| b[8 * i..8 * i + 8].try_into().unwrap();
    (
        u64::from_le_bytes(word(0)),
        core::array::from_fn(|i| f64::from_le_bytes(word(i + 1))),
    )
}
