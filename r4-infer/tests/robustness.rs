//! Decoding arbitrary bytes never panics and gives the right error.

mod common;

use proptest::prelude::*;
use r4_infer::format::{CRC32, HEADER_LEN};
use r4_infer::{FORMAT_VERSION, InferError, MIN_FORMAT_VERSION, decode, encode};

fn valid() -> Vec<u8> {
    encode(&common::random_model(77, 5, 2, true, &[8, 4], 2).parts()).unwrap()
}

/// Re-seals a modified file with a correct length and checksum.
fn reseal(mut body: Vec<u8>) -> Vec<u8> {
    let n = (body.len() - HEADER_LEN) as u32;
    body[6..10].copy_from_slice(&n.to_le_bytes());
    let crc = CRC32.checksum(&body);
    body.extend_from_slice(&crc.to_le_bytes());
    body
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        let _ = decode(&bytes);
    }

    #[test]
    fn random_bytes_behind_a_valid_header_never_panic(tail in proptest::collection::vec(any::<u8>(), 0..400)) {
        let mut body = b"R4RM\x01\x00\0\0\0\0".to_vec();
        body.extend_from_slice(&tail);
        // Checksum-valid garbage reaches the payload parser.
        prop_assert!(decode(&reseal(body)).is_err());
    }

    #[test]
    fn truncations_are_reported(cut in 0usize..300) {
        let v = valid();
        let cut = cut % v.len();
        let e = decode(&v[..cut]).unwrap_err();
        prop_assert!(matches!(e, InferError::Truncated { .. }), "{e:?}");
    }
}

#[test]
fn every_single_bit_flip_is_caught_with_the_right_error() {
    let v = valid();
    let payload_end = v.len() - 4;
    for bit in 0..v.len() * 8 {
        let mut f = v.clone();
        f[bit / 8] ^= 1 << (bit % 8);
        let e = decode(&f).expect_err("a flipped bit must not decode");
        let byte = bit / 8;
        let ok = match byte {
            0..=3 => e == InferError::BadMagic,
            // A version this library reads fails on the checksum instead.
            4..=5 => {
                let version = u16::from_le_bytes([f[4], f[5]]);
                if (MIN_FORMAT_VERSION..=FORMAT_VERSION).contains(&version) {
                    matches!(e, InferError::ChecksumMismatch { .. })
                } else {
                    matches!(e, InferError::UnsupportedVersion { .. })
                }
            }
            6..=9 => matches!(
                e,
                InferError::Truncated { .. } | InferError::ChecksumMismatch { .. }
            ),
            _ => matches!(e, InferError::ChecksumMismatch { .. }),
        };
        assert!(
            ok,
            "bit {bit} (byte {byte} of {}, payload ends at {payload_end}): {e:?}",
            v.len()
        );
    }
}

#[test]
fn checksum_valid_files_with_wrong_contents_are_rejected() {
    let v = valid();
    let body = v[..v.len() - 4].to_vec();
    // Drop one float (4 bytes) from the end and fix up the byte string's
    // length prefix: the float count no longer matches the spec.
    let model = decode(&v).unwrap();
    let n = model.float_count();
    let varint_pos = body.len() - 4 * n - 2; // 2-byte varint for this size
    let mut short = body.clone();
    short.truncate(short.len() - 4);
    let new_len = (4 * (n - 1)) as u16;
    short[varint_pos] = (new_len as u8 & 0x7f) | 0x80;
    short[varint_pos + 1] = (new_len >> 7) as u8;
    assert!(matches!(
        decode(&reseal(short)),
        Err(InferError::FloatCount { .. })
    ));
    // A NaN weight behind a valid checksum.
    let mut nan = body.clone();
    let last = nan.len() - 4;
    nan[last..].copy_from_slice(&f32::NAN.to_le_bytes());
    assert!(
        matches!(decode(&reseal(nan)), Err(InferError::NonFiniteWeight { index }) if index == n - 1)
    );
    // A spec that claims a different shape (first hidden width 8 -> 9).
    let mut shape = body.clone();
    assert_eq!(shape[HEADER_LEN + 3], 2, "depth byte");
    assert_eq!(shape[HEADER_LEN + 4], 8, "first hidden width");
    shape[HEADER_LEN + 4] = 9;
    assert!(matches!(
        decode(&reseal(shape)),
        Err(InferError::FloatCount { .. })
    ));
    // Wrong version with a valid checksum.
    let mut ver = body.clone();
    ver[4..6].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
    assert!(matches!(
        decode(&reseal(ver)),
        Err(InferError::UnsupportedVersion { found, supported })
            if found == FORMAT_VERSION + 1 && supported == FORMAT_VERSION
    ));
    // Trailing bytes after the CRC are ignored (flash partitions).
    let mut padded = v.clone();
    padded.extend_from_slice(&[0xff; 64]);
    assert_eq!(decode(&padded).unwrap().encoded_len(), v.len());
}
