//! `dynamocap decode`: a hub's link byte stream (COBS frames of postcard-encoded
//! `EstimateFrame`s with a CRC, see `firmware/src/link.rs`) to estimates CSVs.
//!
//! The frame parsing is the firmware crate's link decoder, which the library cannot depend
//! on (the firmware's build script depends on the library); the bookkeeping (drops by kind,
//! segments, gaps, the streamed CSVs) is `dynamocap_host::workflow::decode`.

use std::io::Read;
use std::path::PathBuf;

use super::{to_json_pretty, Format};
use dynamocap_firmware::link::{FrameDecoder, LinkError};
use dynamocap_host::error::{Error, Result};
use dynamocap_host::io::guard::InputFiles;
use dynamocap_host::workflow::decode::{DropKind, LinkDecoder, LinkFrame};

/// Shown at the end of `dynamocap decode --help`.
pub const AFTER_HELP: &str = "\
Example:
  dynamocap decode --input host-sim/tests/data/link_capture.bin --out /tmp/est.csv --joints j1,j2,j3
  stty -F /dev/ttyACM0 raw 921600 && dynamocap decode --input /dev/ttyACM0 --out /tmp/est.csv --frames 6000

Reads until end of file (or --frames good frames), streaming (any length in bounded memory).
A bad frame costs that frame only; dropped frames are counted by kind: cobs, crc, length (too
short or too long), version, payload, nan_time (a time that is not finite), field_lengths.
NaN values of a good frame are written and flagged in the nan_fields column. A change of
joint count or model hash starts a new segment in its own file (est.csv, est.seg2.csv, ..;
at most 64). The summary (segments, drops by kind, NaN frames, sequence gaps and where)
goes to stderr, and with --format json as JSON to stdout: {\"bytes\", \"frames\", \"dropped\":
{\"<kind>\": n}, \"frames_with_nan\", \"gaps\", \"missing_frames\", \"first_gaps\",
\"non_increasing_time\", \"segments\": [{\"file\", \"joints\", \"model_hash\", \"frames\", \"seq\", \"t\"}],
\"stopped\"}. The CSV has the estimates columns with NaN standard deviations (the link does
not carry them) and the diagnostics seq, health (online IMUs), filter_health, model_hash, nan_fields.";

/// Flags of `dynamocap decode`.
#[derive(clap::Args, Debug, Clone)]
pub struct DecodeArgs {
    /// Byte stream: a capture file or a serial device (set its baud rate beforehand, e.g. with stty).
    #[arg(long, value_name = "FILE|SERIAL_DEVICE")]
    pub input: PathBuf,
    /// Estimates CSV to write (further segments beside it).
    #[arg(long, value_name = "EST.csv")]
    pub out: PathBuf,
    /// Joint names, comma separated, tool order [default: joint_1, joint_2, ...].
    #[arg(long, value_name = "NAMES", value_delimiter = ',')]
    pub joints: Option<Vec<String>>,
    /// Stop after this many good frames (for a serial device that never ends).
    #[arg(long, value_name = "N")]
    pub frames: Option<u64>,
    /// Also print the summary as JSON on stdout.
    #[arg(long, value_enum, default_value_t = Format::Table)]
    pub format: Format,
}

/// The drop kind of a link error.
pub fn drop_kind(e: LinkError) -> DropKind {
    match e {
        LinkError::Cobs => DropKind::Cobs,
        LinkError::Crc { .. } => DropKind::Crc,
        LinkError::TooShort | LinkError::Oversize => DropKind::Length,
        LinkError::Version(_) => DropKind::Version,
        _ => DropKind::Payload,
    }
}

/// `dynamocap decode`.
pub fn decode(a: &DecodeArgs) -> Result {
    let mut inputs = InputFiles::new();
    inputs.add("the link stream --input", &a.input);
    let mut out = LinkDecoder::new(&a.out, a.joints.clone(), &inputs)?;
    let mut f = std::fs::File::open(&a.input)
        .map_err(|e| Error::bad(format!("{}: {e}", a.input.display())))?;
    let (mut dec, mut buf) = (FrameDecoder::new(), vec![0u8; 1 << 16]);
    'read: loop {
        let k = match f.read(&mut buf) {
            Ok(0) => break,
            Ok(k) => k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(Error::bad(format!("{}: {e}", a.input.display()))),
        };
        for &b in &buf[..k] {
            match dec.feed(b) {
                Some(Ok(fr)) => out.frame(LinkFrame {
                    model_hash: fr.model_hash,
                    seq: fr.seq,
                    t: fr.t,
                    health: fr.health,
                    filter_health: fr.filter_health,
                    q: &fr.q,
                    qd: &fr.qd,
                    tau: &fr.tau,
                })?,
                Some(Err(e)) => out.dropped(drop_kind(e)),
                None => continue,
            }
            if out.is_stopped() || a.frames.is_some_and(|m| out.frames() >= m) {
                break 'read;
            }
        }
    }
    let s = out.finish(dec.stats().bytes)?;
    eprint!("{}", s.text());
    if a.format == Format::Json {
        println!("{}", to_json_pretty(&s.to_json()));
    }
    match &s.stopped {
        Some(why) => Err(Error::bad(format!("{}: {why}", a.input.display()))),
        None => Ok(()),
    }
}
