//! Framed messages from the hub to the host.
//!
//! Wire format of one frame:
//!
//! ```text
//! COBS( version:u8 | postcard(EstimateFrame) | crc32:u32 little-endian ) | 0x00
//! ```
//!
//! The CRC is CRC-32/ISO-HDLC (the zlib/Ethernet CRC) over the version byte and the
//! postcard bytes. COBS removes every 0x00 from the frame so 0x00 delimits frames; a
//! receiver that starts mid-stream, or sees a corrupted byte, resynchronizes at the next
//! 0x00. The module is `no_std` and allocation-free, and works the same from a std host
//! crate (the `dynamocap decode` CLI).

use crc::{Crc, CRC_32_ISO_HDLC};
use heapless::Vec;
use serde::{Deserialize, Serialize};

/// Version byte at the start of every frame; bump on any change of [`EstimateFrame`].
pub const PROTOCOL_VERSION: u8 = 2;
/// Capacity of the per-joint vectors.
pub const MAX_DOF: usize = 16;
/// Longest unframed payload: version, worst-case postcard size of [`EstimateFrame`]
/// (varint u32 up to 5 bytes, u16 up to 3, 3 vectors of 1 length byte + 16 f32), CRC.
pub const MAX_PAYLOAD_LEN: usize = 1 + (5 + 5 + 4 + 1 + 3 + 3 * (1 + 4 * MAX_DOF)) + 4;
/// Longest frame on the wire, including the 0x00 delimiter.
pub const MAX_FRAME_LEN: usize = cobs::max_encoding_length(MAX_PAYLOAD_LEN) + 1;

const CRC32: Crc<u32> = Crc::<u32>::new(&CRC_32_ISO_HDLC);

/// One estimator output, sent per filter step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EstimateFrame {
    /// Hash of the model the estimator runs (lets the host reject a stream from a hub
    /// flashed with a different model).
    pub model_hash: u32,
    /// Step sequence number.
    pub seq: u32,
    /// Time of the estimate, s.
    pub t: f32,
    /// Health bits (application-defined; the firmware puts the mask of online IMUs here).
    pub health: u8,
    /// The filter's health flags of this step (`dynamocap_estimator::filter::health`: a
    /// rejected or stuck block, lost or re-acquired motion, a divergence, a time gap).
    pub filter_health: u16,
    /// Joint positions (rad or m).
    pub q: Vec<f32, MAX_DOF>,
    /// Joint velocities.
    pub qd: Vec<f32, MAX_DOF>,
    /// Joint torques (N m or N).
    pub tau: Vec<f32, MAX_DOF>,
}

/// Why encoding or decoding a frame failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LinkError {
    /// The output buffer cannot hold the frame (needs up to [`MAX_FRAME_LEN`]).
    BufferTooSmall,
    /// postcard could not serialize the frame.
    Serialize,
    /// The bytes between two delimiters are not valid COBS.
    Cobs,
    /// The CRC did not match.
    Crc {
        /// CRC carried by the frame.
        received: u32,
        /// CRC computed over the frame.
        computed: u32,
    },
    /// The frame is shorter than a version byte plus CRC.
    TooShort,
    /// Unknown protocol version.
    Version(u8),
    /// The payload passed the CRC but is not a valid [`EstimateFrame`].
    Deserialize,
    /// More than [`MAX_FRAME_LEN`] bytes without a delimiter.
    Oversize,
}

impl core::fmt::Display for LinkError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            LinkError::BufferTooSmall => write!(f, "output buffer too small"),
            LinkError::Serialize => write!(f, "serialization failed"),
            LinkError::Cobs => write!(f, "invalid COBS encoding"),
            LinkError::Crc { received, computed } => {
                write!(
                    f,
                    "CRC mismatch: frame {received:#010x}, computed {computed:#010x}"
                )
            }
            LinkError::TooShort => write!(f, "frame too short"),
            LinkError::Version(v) => write!(f, "unknown protocol version {v}"),
            LinkError::Deserialize => write!(f, "payload is not an EstimateFrame"),
            LinkError::Oversize => write!(f, "frame longer than {MAX_FRAME_LEN} bytes"),
        }
    }
}

/// Encodes `frame` into `out` (COBS, with the trailing 0x00 delimiter); returns the number
/// of bytes written. `out` should hold [`MAX_FRAME_LEN`] bytes.
pub fn encode_frame(frame: &EstimateFrame, out: &mut [u8]) -> Result<usize, LinkError> {
    let mut raw = [0u8; MAX_PAYLOAD_LEN];
    raw[0] = PROTOCOL_VERSION;
    let n = postcard::to_slice(frame, &mut raw[1..MAX_PAYLOAD_LEN - 4])
        .map_err(|_| LinkError::Serialize)?
        .len();
    let end = 1 + n;
    let crc = CRC32.checksum(&raw[..end]);
    raw[end..end + 4].copy_from_slice(&crc.to_le_bytes());
    let payload = &raw[..end + 4];
    let k = cobs::try_encode(payload, out).map_err(|_| LinkError::BufferTooSmall)?;
    *out.get_mut(k).ok_or(LinkError::BufferTooSmall)? = 0;
    Ok(k + 1)
}

/// Decodes one frame given the bytes between two delimiters (without the 0x00), in place.
pub fn decode_frame_in_place(encoded: &mut [u8]) -> Result<EstimateFrame, LinkError> {
    let n = cobs::decode_in_place(encoded).map_err(|_| LinkError::Cobs)?;
    let raw = encoded.get(..n).ok_or(LinkError::Cobs)?;
    if raw.len() < 5 {
        return Err(LinkError::TooShort);
    }
    let (body, crc_bytes) = raw.split_at(raw.len() - 4);
    let received = u32::from_le_bytes([crc_bytes[0], crc_bytes[1], crc_bytes[2], crc_bytes[3]]);
    let computed = CRC32.checksum(body);
    if received != computed {
        return Err(LinkError::Crc { received, computed });
    }
    if body[0] != PROTOCOL_VERSION {
        return Err(LinkError::Version(body[0]));
    }
    match postcard::take_from_bytes::<EstimateFrame>(&body[1..]) {
        Ok((f, [])) => Ok(f),
        _ => Err(LinkError::Deserialize),
    }
}

/// Counters of a [`FrameDecoder`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DecoderStats {
    /// Bytes fed.
    pub bytes: u64,
    /// Good frames.
    pub frames: u32,
    /// Frames skipped for invalid COBS or too short.
    pub cobs_errors: u32,
    /// Frames skipped for a CRC mismatch.
    pub crc_errors: u32,
    /// Frames skipped for an unknown version.
    pub version_errors: u32,
    /// Frames skipped that passed the CRC but did not deserialize.
    pub decode_errors: u32,
    /// Runs of more than [`MAX_FRAME_LEN`] bytes without a delimiter (dropped up to the
    /// next delimiter).
    pub oversize: u32,
}

impl DecoderStats {
    /// All skipped frames.
    pub fn errors(&self) -> u32 {
        self.cobs_errors
            + self.crc_errors
            + self.version_errors
            + self.decode_errors
            + self.oversize
    }
}

/// Streaming frame decoder: feed bytes in chunks of any size; it yields complete frames
/// and counts (and skips) corrupt ones. Empty frames (consecutive delimiters) are ignored.
pub struct FrameDecoder {
    buf: [u8; MAX_FRAME_LEN],
    len: usize,
    overflow: bool,
    stats: DecoderStats,
}

impl Default for FrameDecoder {
    fn default() -> Self {
        Self::new()
    }
}

impl FrameDecoder {
    /// An idle decoder (the first frame is accepted after the first delimiter or from the
    /// very first byte, whichever comes first).
    pub const fn new() -> Self {
        FrameDecoder {
            buf: [0; MAX_FRAME_LEN],
            len: 0,
            overflow: false,
            stats: DecoderStats {
                bytes: 0,
                frames: 0,
                cobs_errors: 0,
                crc_errors: 0,
                version_errors: 0,
                decode_errors: 0,
                oversize: 0,
            },
        }
    }

    /// The counters.
    pub fn stats(&self) -> &DecoderStats {
        &self.stats
    }

    /// Feeds one byte; returns a result when it completes a (non-empty) frame.
    pub fn feed(&mut self, byte: u8) -> Option<Result<EstimateFrame, LinkError>> {
        self.stats.bytes += 1;
        if byte != 0 {
            if self.len < self.buf.len() {
                self.buf[self.len] = byte;
                self.len += 1;
            } else if !self.overflow {
                self.overflow = true;
                self.stats.oversize += 1;
            }
            return None;
        }
        let len = core::mem::replace(&mut self.len, 0);
        if core::mem::replace(&mut self.overflow, false) {
            return Some(Err(LinkError::Oversize));
        }
        if len == 0 {
            return None;
        }
        let r = decode_frame_in_place(&mut self.buf[..len]);
        match &r {
            Ok(_) => self.stats.frames += 1,
            Err(LinkError::Cobs | LinkError::TooShort) => self.stats.cobs_errors += 1,
            Err(LinkError::Crc { .. }) => self.stats.crc_errors += 1,
            Err(LinkError::Version(_)) => self.stats.version_errors += 1,
            Err(_) => self.stats.decode_errors += 1,
        }
        Some(r)
    }

    /// Iterates over the good frames completed by `chunk`, skipping (and counting) bad ones.
    /// Bytes of an unfinished frame are kept for the next chunk.
    pub fn decode<'d, 'c>(&'d mut self, chunk: &'c [u8]) -> Frames<'d, 'c> {
        Frames {
            decoder: self,
            rest: chunk,
        }
    }
}

/// Iterator returned by [`FrameDecoder::decode`].
pub struct Frames<'d, 'c> {
    decoder: &'d mut FrameDecoder,
    rest: &'c [u8],
}

impl Iterator for Frames<'_, '_> {
    type Item = EstimateFrame;
    fn next(&mut self) -> Option<EstimateFrame> {
        while let Some((&b, rest)) = self.rest.split_first() {
            self.rest = rest;
            if let Some(Ok(f)) = self.decoder.feed(b) {
                return Some(f);
            }
        }
        None
    }
}
