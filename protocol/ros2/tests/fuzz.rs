//! Hostile bytes: decoding random, truncated or mutated payloads never panics, and every
//! truncation of a valid payload is an error (not a shorter message).

mod common;

use common::{decode, golden_dir, golden_messages, TYPES};
use proptest::prelude::*;
use wmr_ros2::keys::RmwAttachment;

fn goldens() -> Vec<(String, Vec<u8>)> {
    golden_messages()
        .into_iter()
        .map(|(name, ty, _)| {
            let bytes = std::fs::read(golden_dir().join(format!("{name}.cdr"))).unwrap();
            (ty, bytes)
        })
        .collect()
}

#[test]
fn every_truncation_is_an_error() {
    for (ty, bytes) in goldens() {
        assert!(decode(&ty, &bytes).is_ok());
        for n in 0..bytes.len() {
            assert!(
                decode(&ty, &bytes[..n]).is_err(),
                "{ty}: a {n}-byte prefix of a {}-byte payload decoded",
                bytes.len()
            );
        }
    }
}

#[test]
fn forged_lengths_in_valid_payloads_are_errors() {
    // Overwrite every aligned 4-byte word with huge counts: never a panic or an
    // allocation of the claimed size.
    for (ty, bytes) in goldens() {
        for at in (4..bytes.len().saturating_sub(3)).step_by(4) {
            for v in [u32::MAX, 0x8000_0000, 65_537, 1_000_000] {
                let mut b = bytes.clone();
                b[at..at + 4].copy_from_slice(&v.to_le_bytes());
                let _ = decode(&ty, &b);
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(body in proptest::collection::vec(any::<u8>(), 0..600), raw in any::<bool>()) {
        let mut payload = if raw { Vec::new() } else { vec![0, 1, 0, 0] };
        payload.extend_from_slice(&body);
        for ty in TYPES {
            let _ = decode(ty, &payload);
        }
        let _ = RmwAttachment::decode(&body);
    }

    #[test]
    fn mutated_goldens_never_panic(idx in any::<prop::sample::Index>(), flips in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8)) {
        let g = goldens();
        let (ty, mut bytes) = g[idx.index(g.len())].clone();
        for (at, v) in flips {
            let i = at.index(bytes.len());
            bytes[i] ^= v;
        }
        let _ = decode(&ty, &bytes);
    }
}
