//! `dynamocap decode`: a hub's link byte stream (COBS frames of postcard-encoded
//! `EstimateFrame`s with a CRC, see `firmware/src/link.rs`) to an estimates CSV.
//!
//! The decoding stays in the binary, not in `dynamocap_host`: it is the firmware crate's
//! link decoder, and the firmware's build script depends on the host library, so the
//! library cannot depend on the firmware.

use std::io::Read;
use std::path::PathBuf;

use dynamocap_firmware::link::{EstimateFrame, FrameDecoder};
use dynamocap_host::error::{Error, Result};
use dynamocap_host::io::staged::Staged;
use dynamocap_host::io::EstimatesTable;

/// Shown at the end of `dynamocap decode --help`.
pub const AFTER_HELP: &str = "\
Example:
  dynamocap decode --input capture.bin --out est.csv --joints j1,j2,j3
  stty -F /dev/ttyACM0 raw 921600 && dynamocap decode --input /dev/ttyACM0 --out est.csv --frames 6000

Reads until end of file (or --frames good frames). Corrupt frames (bad COBS, CRC, version,
payload) are skipped and counted. The CSV has the estimates columns with NaN standard
deviations (the link does not carry them) and the diagnostics seq, health, model_hash.";

/// Flags of `dynamocap decode`.
#[derive(clap::Args, Debug, Clone)]
pub struct DecodeArgs {
    /// Byte stream: a capture file or a serial device (set its baud rate beforehand, e.g. with stty).
    #[arg(long, value_name = "FILE|SERIAL_DEVICE")]
    pub input: PathBuf,
    /// Estimates CSV to write.
    #[arg(long, value_name = "EST.csv")]
    pub out: PathBuf,
    /// Joint names, comma separated, tool order [default: joint_1, joint_2, ...].
    #[arg(long, value_name = "NAMES", value_delimiter = ',')]
    pub joints: Option<Vec<String>>,
    /// Stop after this many good frames (for a serial device that never ends).
    #[arg(long, value_name = "N")]
    pub frames: Option<u64>,
}

/// What a decode produced.
#[derive(Debug, Clone)]
pub struct Decoded {
    /// Good frames, in stream order.
    pub frames: Vec<EstimateFrame>,
    /// Frames that failed COBS, CRC, version or payload decoding (or were oversize).
    pub corrupt: u32,
    /// Good frames skipped because their joint count differs from the first frame's.
    pub inconsistent: u32,
    /// Bytes read.
    pub bytes: u64,
}

/// Decodes a byte stream until EOF or `max_frames` good frames.
pub fn decode_stream(r: &mut dyn Read, max_frames: Option<u64>) -> std::io::Result<Decoded> {
    let mut dec = FrameDecoder::new();
    let mut frames: Vec<EstimateFrame> = Vec::new();
    let mut inconsistent = 0;
    let mut buf = [0u8; 4096];
    'outer: loop {
        let k = match r.read(&mut buf) {
            Ok(0) => break,
            Ok(k) => k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        for f in dec.decode(&buf[..k]) {
            if let Some(first) = frames.first() {
                if f.q.len() != first.q.len() {
                    inconsistent += 1;
                    continue;
                }
            }
            frames.push(f);
            if max_frames.is_some_and(|m| frames.len() as u64 >= m) {
                break 'outer;
            }
        }
    }
    let s = dec.stats();
    Ok(Decoded {
        frames,
        corrupt: s.errors(),
        inconsistent,
        bytes: s.bytes,
    })
}

/// The estimates table of decoded frames.
pub fn frames_table(frames: &[EstimateFrame], joints: Vec<String>) -> EstimatesTable {
    let mut t = EstimatesTable::with_joints(joints, frames.len());
    let nan = vec![f64::NAN; t.joint_names.len()];
    for f in frames {
        let q: Vec<f64> = f.q.iter().map(|v| *v as f64).collect();
        let qd: Vec<f64> = f.qd.iter().map(|v| *v as f64).collect();
        let tau: Vec<f64> = f.tau.iter().map(|v| *v as f64).collect();
        t.push_sample(f.t as f64, [&q, &qd, &tau, &nan, &nan, &nan]);
    }
    t.diagnostics = vec![
        ("seq".into(), frames.iter().map(|f| f.seq as f64).collect()),
        (
            "health".into(),
            frames.iter().map(|f| f.health as f64).collect(),
        ),
        (
            "model_hash".into(),
            frames.iter().map(|f| f.model_hash as f64).collect(),
        ),
    ];
    t
}

/// `dynamocap decode`.
pub fn decode(a: &DecodeArgs) -> Result {
    let mut staged = Staged::new();
    let tmp = staged.stage(&a.out)?;
    let mut f = std::fs::File::open(&a.input)
        .map_err(|e| Error::bad(format!("{}: {e}", a.input.display())))?;
    let d = decode_stream(&mut f, a.frames)
        .map_err(|e| Error::bad(format!("{}: {e}", a.input.display())))?;
    let Some(first) = d.frames.first() else {
        return Err(Error::bad(format!(
            "{}: no valid frame in {} bytes ({} corrupt frames); is this a dynamocap link stream?",
            a.input.display(),
            d.bytes,
            d.corrupt
        )));
    };
    let n = first.q.len();
    let joints = match &a.joints {
        Some(j) => {
            if j.len() != n {
                return Err(Error::bad(format!(
                    "--joints names {} joints, the frames carry {n}",
                    j.len()
                )));
            }
            j.clone()
        }
        None => (1..=n).map(|i| format!("joint_{i}")).collect(),
    };
    let table = frames_table(&d.frames, joints);
    table
        .write_csv(&tmp)
        .map_err(|e| Error::bad(format!("{}: {}", a.out.display(), e.message)))?;
    staged.commit()?;
    let non_monotonic = d.frames.windows(2).filter(|w| w[1].t <= w[0].t).count();
    println!(
        "decoded {} frames ({} joints) from {} bytes; corrupt frames: {}; frames with another joint count: {}; \
         non-increasing time stamps: {non_monotonic}",
        d.frames.len(),
        n,
        d.bytes,
        d.corrupt,
        d.inconsistent
    );
    println!("wrote {}", a.out.display());
    Ok(())
}
