//! Deterministic derivation of independent random streams from one user seed.
//!
//! Every random quantity in rfx (start states, observation noise, parameter draws, planner
//! samples) comes from its own stream, so that turning one feature on does not shift the random
//! numbers another feature sees.

/// Mixes `seed` and a stream identifier into a new well-spread seed (SplitMix64 finaliser).
pub fn derive(seed: u64, stream: u64) -> u64 {
    let mut z = seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Named streams, so that two modules never draw from the same one by accident.
pub mod stream {
    /// Initial states drawn at `reset`.
    pub const START: u64 = 1;
    /// Observation noise.
    pub const OBSERVATION_NOISE: u64 = 2;
    /// Parameter randomisation at `reset`.
    pub const PARAMETERS: u64 = 3;
    /// Random policies.
    pub const POLICY: u64 = 4;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_differ_and_repeat() {
        assert_eq!(derive(7, stream::START), derive(7, stream::START));
        assert_ne!(
            derive(7, stream::START),
            derive(7, stream::OBSERVATION_NOISE)
        );
        assert_ne!(derive(7, stream::START), derive(8, stream::START));
    }
}
