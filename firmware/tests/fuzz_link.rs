//! Fuzz targets of the host link's decoder (`firmware::link`), the frame parsing of
//! `dynamocap decode`: arbitrary byte streams in arbitrary chunks, CRC-valid frames around
//! arbitrary payloads, and valid frame streams with bytes flipped, inserted and deleted. The
//! property: no panic, every byte and every frame accounted for in the counters, a good frame
//! re-encodes to one that decodes to the same bits, and damage costs only the frames it
//! touches. The runner and its environment variables: `tests/fuzz/runner.rs`.

#[path = "../../tests/fuzz/runner.rs"]
mod runner;

use dynamocap_firmware::link::{
    decode_frame_in_place, encode_frame, EstimateFrame, FrameDecoder, LinkError, MAX_DOF,
    MAX_FRAME_LEN, PROTOCOL_VERSION,
};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use runner::fuzz;

/// A frame's fields as bit patterns (f32 compare NaN unequal to itself).
fn bits(f: &EstimateFrame) -> (u32, u32, u32, u8, [Vec<u32>; 3]) {
    let v = |x: &heapless::Vec<f32, MAX_DOF>| x.iter().map(|y| y.to_bits()).collect();
    (
        f.model_hash,
        f.seq,
        f.t.to_bits(),
        f.health,
        [v(&f.q), v(&f.qd), v(&f.tau)],
    )
}

fn encode(f: &EstimateFrame) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode_frame(f, &mut buf).expect("every frame fits MAX_FRAME_LEN");
    buf[..n].to_vec()
}

/// A good frame must survive a second trip through the encoder and decoder unchanged.
fn reencodes(f: &EstimateFrame) -> Result<(), TestCaseError> {
    let bytes = encode(f);
    prop_assert!(bytes.len() <= MAX_FRAME_LEN);
    let mut body = bytes[..bytes.len() - 1].to_vec();
    let again = decode_frame_in_place(&mut body).map_err(|e| TestCaseError::fail(e.to_string()))?;
    prop_assert_eq!(bits(&again), bits(f));
    Ok(())
}

/// Feeds `stream` in pieces of the given lengths (cycled), then one delimiter to close
/// an unfinished frame; the good frames in order.
fn feed(
    d: &mut FrameDecoder,
    stream: &[u8],
    pieces: &[usize],
) -> Result<Vec<EstimateFrame>, TestCaseError> {
    let (mut out, mut rest, mut k) = (Vec::new(), stream, 0);
    let mut results = 0u64;
    let mut take = |r: Option<Result<EstimateFrame, LinkError>>| match r {
        Some(Ok(f)) => {
            results += 1;
            out.push(f)
        }
        Some(Err(_)) => results += 1,
        None => {}
    };
    while !rest.is_empty() {
        let n = pieces[k % pieces.len()].clamp(1, rest.len());
        k += 1;
        let (chunk, tail) = rest.split_at(n);
        rest = tail;
        for &b in chunk {
            take(d.feed(b));
        }
    }
    take(d.feed(0));
    let s = *d.stats();
    prop_assert_eq!(s.bytes, stream.len() as u64 + 1);
    prop_assert_eq!(s.frames as usize, out.len());
    prop_assert_eq!(
        u64::from(s.frames) + u64::from(s.errors()),
        results,
        "{:?}",
        s
    );
    Ok(out)
}

/// Arbitrary f32 bit patterns weighted towards the awkward ones.
fn f32_any() -> impl Strategy<Value = f32> {
    prop_oneof![
        4 => any::<f32>(),
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::NEG_INFINITY),
        1 => Just(0.0f32),
        1 => any::<u32>().prop_map(f32::from_bits),
    ]
}

fn frame_strategy() -> impl Strategy<Value = EstimateFrame> {
    let v = || {
        proptest::collection::vec(f32_any(), 0..=MAX_DOF)
            .prop_map(|x| x.into_iter().collect::<heapless::Vec<f32, MAX_DOF>>())
    };
    (
        any::<u32>(),
        any::<u32>(),
        f32_any(),
        (any::<u8>(), any::<u16>()),
        v(),
        v(),
        v(),
    )
        .prop_map(
            |(model_hash, seq, t, (health, filter_health), q, qd, tau)| EstimateFrame {
                model_hash,
                seq,
                t,
                health,
                filter_health,
                q,
                qd,
                tau,
            },
        )
}

/// Bytes with many delimiters and COBS code bytes, and runs longer than a frame.
fn stream_strategy() -> impl Strategy<Value = Vec<u8>> {
    let byte = prop_oneof![6 => any::<u8>(), 2 => Just(0u8), 1 => Just(1u8), 1 => Just(0xFFu8)];
    prop_oneof![
        3 => proptest::collection::vec(byte, 0..600),
        1 => (any::<u8>(), MAX_FRAME_LEN - 4..MAX_FRAME_LEN + 400, proptest::collection::vec(any::<u8>(), 0..20))
            .prop_map(|(b, n, tail)| {
                let mut v = vec![b | 1; n];
                v.extend(tail);
                v
            }),
    ]
}

#[test]
fn fuzz_link_arbitrary_bytes() {
    let pieces = proptest::collection::vec(1usize..300, 1..6);
    fuzz(
        "link_arbitrary_bytes",
        3000,
        (stream_strategy(), pieces),
        |(stream, pieces)| {
            let mut d = FrameDecoder::new();
            for f in feed(&mut d, &stream, &pieces)? {
                reencodes(&f)?;
            }
            // the same bytes in place, one frame at a time
            for part in stream.split(|b| *b == 0) {
                let mut part = part.to_vec();
                if let Ok(f) = decode_frame_in_place(&mut part) {
                    reencodes(&f)?;
                }
            }
            Ok(())
        },
    );
}

#[test]
fn fuzz_link_crc_valid_payloads() {
    // arbitrary bytes, or a frame's postcard bytes with a few edited
    let edited = (
        frame_strategy(),
        proptest::collection::vec(edit_strategy(), 0..3),
    )
        .prop_map(|(f, edits)| {
            let mut buf = [0u8; MAX_FRAME_LEN];
            let mut v = postcard::to_slice(&f, &mut buf).expect("fits").to_vec();
            apply(&mut v, &edits);
            v
        });
    let payload = prop_oneof![
        proptest::collection::vec(any::<u8>(), 0..MAX_FRAME_LEN + 8),
        edited
    ];
    fuzz(
        "link_crc_valid_payloads",
        3000,
        (payload, any::<bool>()),
        |(payload, right_version)| {
            let mut raw = vec![if right_version {
                PROTOCOL_VERSION
            } else {
                PROTOCOL_VERSION.wrapping_add(1)
            }];
            raw.extend_from_slice(&payload);
            let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(&raw);
            raw.extend_from_slice(&crc.to_le_bytes());
            let mut enc = vec![0u8; cobs::max_encoding_length(raw.len())];
            let k = cobs::encode(&raw, &mut enc);
            match decode_frame_in_place(&mut enc[..k].to_vec()) {
                Ok(f) => reencodes(&f)?,
                Err(LinkError::Version(v)) => prop_assert!(!right_version && v != PROTOCOL_VERSION),
                Err(LinkError::Deserialize) => prop_assert!(right_version),
                Err(e) => prop_assert!(false, "a CRC-valid frame failed with {e}"),
            }
            // and through the streaming decoder, oversize frames included
            enc.truncate(k);
            enc.push(0);
            let mut d = FrameDecoder::new();
            let got = feed(&mut d, &enc, &[usize::MAX])?;
            prop_assert!(got.len() <= 1);
            if k > MAX_FRAME_LEN {
                prop_assert_eq!(d.stats().oversize, 1);
                prop_assert!(got.is_empty());
            }
            Ok(())
        },
    );
}

/// One edit of a byte stream.
#[derive(Clone, Debug)]
enum Edit {
    Flip(usize, u8),
    Insert(usize, u8),
    Delete(usize),
}

/// Applies `edits` to `bytes` (positions modulo the length).
fn apply(bytes: &mut Vec<u8>, edits: &[Edit]) {
    for e in edits {
        let n = bytes.len();
        match *e {
            Edit::Flip(i, x) if n > 0 => bytes[i % n] ^= x,
            Edit::Insert(i, b) => bytes.insert(i % (n + 1), b),
            Edit::Delete(i) if n > 0 => {
                bytes.remove(i % n);
            }
            _ => {}
        }
    }
}

fn edit_strategy() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<usize>(), 1u8..).prop_map(|(i, x)| Edit::Flip(i, x)),
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Edit::Insert(i, b)),
        any::<usize>().prop_map(Edit::Delete),
    ]
}

#[test]
fn fuzz_link_damaged_streams() {
    let frames = proptest::collection::vec(frame_strategy(), 1..8);
    let edits = proptest::collection::vec(edit_strategy(), 0..4);
    let pieces = proptest::collection::vec(1usize..100, 1..4);
    fuzz(
        "link_damaged_streams",
        2000,
        (frames, edits, pieces),
        |(frames, edits, pieces)| {
            let mut stream: Vec<u8> = frames.iter().flat_map(encode).collect();
            apply(&mut stream, &edits);
            let mut d = FrameDecoder::new();
            let got = feed(&mut d, &stream, &pieces)?;
            let sent: Vec<_> = frames.iter().map(bits).collect();
            if edits.is_empty() {
                prop_assert_eq!(got.iter().map(bits).collect::<Vec<_>>(), sent);
                prop_assert_eq!(d.stats().errors(), 0);
            } else {
                // each edit touches at most two frames (a lost or added delimiter joins or
                // splits them); every good frame is one that was sent
                prop_assert!(got.len() + 2 * edits.len() >= frames.len());
                for f in &got {
                    prop_assert!(sent.contains(&bits(f)), "a frame that was not sent: {f:?}");
                }
            }
            Ok(())
        },
    );
}
