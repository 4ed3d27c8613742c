//! Link round trips, corruption and chunked input.

use dynamocap_firmware::link::{
    decode_frame_in_place, encode_frame, EstimateFrame, FrameDecoder, LinkError, MAX_DOF,
    MAX_FRAME_LEN,
};

fn frame(seq: u32, n: usize) -> EstimateFrame {
    let v = |k: f32| {
        (0..n)
            .map(|i| k * i as f32 - 0.5)
            .collect::<heapless::Vec<f32, MAX_DOF>>()
    };
    EstimateFrame {
        model_hash: 0xDEAD_BEEF,
        seq,
        t: seq as f32 * 0.005,
        health: 0x07,
        filter_health: 0,
        q: v(0.1),
        qd: v(-2.0),
        tau: v(30.0),
    }
}

fn encode(f: &EstimateFrame) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode_frame(f, &mut buf).unwrap();
    buf[..n].to_vec()
}

#[test]
fn round_trip_and_framing() {
    for n in [0, 3, MAX_DOF] {
        let f = frame(7, n);
        let bytes = encode(&f);
        assert_eq!(*bytes.last().unwrap(), 0);
        assert!(!bytes[..bytes.len() - 1].contains(&0));
        assert!(bytes.len() <= MAX_FRAME_LEN);
        let mut body = bytes[..bytes.len() - 1].to_vec();
        assert_eq!(decode_frame_in_place(&mut body), Ok(f.clone()));
        let mut d = FrameDecoder::new();
        assert_eq!(d.decode(&bytes).collect::<Vec<_>>(), vec![f]);
    }
    // Worst case: large seq, all 16 joints with bytes that need COBS stuffing.
    let mut f = frame(u32::MAX, MAX_DOF);
    f.model_hash = u32::MAX;
    assert!(encode(&f).len() <= MAX_FRAME_LEN);
}

#[test]
fn buffer_too_small() {
    let mut buf = [0u8; 20];
    assert_eq!(
        encode_frame(&frame(1, 6), &mut buf),
        Err(LinkError::BufferTooSmall)
    );
}

#[test]
fn chunked_input_in_any_split() {
    let frames: Vec<EstimateFrame> = (0..5).map(|i| frame(i, 6)).collect();
    let stream: Vec<u8> = frames.iter().flat_map(encode).collect();
    for chunk in [1, 2, 3, 7, 64, stream.len()] {
        let mut d = FrameDecoder::new();
        let got: Vec<EstimateFrame> = stream
            .chunks(chunk)
            .flat_map(|c| d.decode(c).collect::<Vec<_>>())
            .collect();
        assert_eq!(got, frames, "chunk {chunk}");
        assert_eq!(d.stats().frames, 5);
        assert_eq!(d.stats().errors(), 0);
    }
}

#[test]
fn corrupt_frames_are_counted_and_skipped() {
    let good: Vec<Vec<u8>> = (0..6).map(|i| encode(&frame(i, 4))).collect();
    let mut stream = Vec::new();
    // mid-stream start: the tail of a frame without its beginning
    stream.extend_from_slice(&good[0][10..]);
    stream.extend_from_slice(&good[1]);
    // bit flip in the payload -> CRC error
    let mut bad = good[2].clone();
    bad[8] ^= 0x10;
    if bad[8] == 0 {
        bad[8] = 0x55;
    }
    stream.extend_from_slice(&bad);
    stream.extend_from_slice(&good[3]);
    // truncated frame (lost bytes) followed directly by a delimiter
    stream.extend_from_slice(&good[4][..5]);
    stream.push(0);
    // an invalid COBS code byte pointing past the end
    stream.extend_from_slice(&[0xF0, 1, 2, 0]);
    // noise longer than any frame
    stream.extend(std::iter::repeat_n(0x5Au8, MAX_FRAME_LEN + 10));
    stream.push(0);
    stream.extend_from_slice(&[0, 0]); // empty frames are ignored
    stream.extend_from_slice(&good[5]);

    let mut d = FrameDecoder::new();
    let got: Vec<u32> = stream
        .chunks(5)
        .flat_map(|c| d.decode(c).map(|f| f.seq).collect::<Vec<_>>())
        .collect();
    assert_eq!(got, [1, 3, 5]);
    let s = *d.stats();
    assert_eq!(s.frames, 3);
    assert_eq!(s.oversize, 1);
    assert_eq!(s.crc_errors + s.cobs_errors + s.decode_errors, 4, "{s:?}");
    assert_eq!(s.errors(), 5);
    assert_eq!(s.bytes, stream.len() as u64);
}

#[test]
fn wrong_version_is_rejected() {
    // Re-frame a valid payload with another version byte and a matching CRC.
    let bytes = encode(&frame(1, 2));
    let mut body = bytes[..bytes.len() - 1].to_vec();
    let n = cobs::decode_in_place(&mut body).unwrap();
    let mut raw = body[..n - 4].to_vec();
    raw[0] = 9;
    let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(&raw);
    raw.extend_from_slice(&crc.to_le_bytes());
    let mut enc = vec![0u8; cobs::max_encoding_length(raw.len())];
    let k = cobs::encode(&raw, &mut enc);
    assert_eq!(
        decode_frame_in_place(&mut enc[..k]),
        Err(LinkError::Version(9))
    );
}
