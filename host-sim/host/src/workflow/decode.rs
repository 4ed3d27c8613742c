//! `dynamocap decode`'s bookkeeping: a hub's link frames, already parsed (the frame format
//! is the firmware crate's `link` module, which this library cannot depend on: the binary
//! parses and hands each frame, or the kind of a bad one, to a [`LinkDecoder`]), streamed into
//! estimates CSVs in bounded memory.
//!
//! A bad frame costs that frame only and is counted by [`DropKind`]; a frame whose time is
//! not finite is dropped as [`DropKind::NanTime`]; NaN or infinite values in a good frame are
//! written as they are and flagged (the `nan_fields` column and the summary). A change of
//! joint count or model hash starts a new segment, written to its own file (`est.csv`, then
//! `est.seg2.csv`, ..); sequence gaps are counted and the first ones listed. Every output is
//! staged and committed only by [`LinkDecoder::finish`].

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::{Error, Result};
use crate::io::guard::InputFiles;
use crate::io::staged::Staged;
use crate::io::EstimatesWriter;

/// One good frame of the link, as the firmware's `EstimateFrame` carries it.
#[derive(Debug, Clone, Copy)]
pub struct LinkFrame<'a> {
    /// Hash of the model the hub runs.
    pub model_hash: u32,
    /// Step sequence number.
    pub seq: u32,
    /// Time, s.
    pub t: f32,
    /// Health bits (the hub's mask of online IMUs).
    pub health: u8,
    /// The filter's health flags of the step (`dynamocap_estimator::filter::health`).
    pub filter_health: u16,
    /// Joint positions.
    pub q: &'a [f32],
    /// Joint velocities.
    pub qd: &'a [f32],
    /// Joint torques.
    pub tau: &'a [f32],
}

/// Why a frame was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum DropKind {
    /// The bytes between two delimiters are not valid COBS.
    Cobs,
    /// The CRC did not match.
    Crc,
    /// Too short for a version byte and a CRC, or longer than the longest frame.
    Length,
    /// An unknown protocol version.
    Version,
    /// The payload passed the CRC but is not an estimate frame.
    Payload,
    /// The frame's time is NaN or infinite.
    NanTime,
    /// The frame's q, qd and tau have different lengths (or none).
    FieldLengths,
}

impl DropKind {
    /// Every kind, in the order of the summary.
    pub const ALL: [DropKind; 7] = [
        DropKind::Cobs,
        DropKind::Crc,
        DropKind::Length,
        DropKind::Version,
        DropKind::Payload,
        DropKind::NanTime,
        DropKind::FieldLengths,
    ];

    /// The name in the summary and its JSON.
    pub fn name(self) -> &'static str {
        match self {
            DropKind::Cobs => "cobs",
            DropKind::Crc => "crc",
            DropKind::Length => "length",
            DropKind::Version => "version",
            DropKind::Payload => "payload",
            DropKind::NanTime => "nan_time",
            DropKind::FieldLengths => "field_lengths",
        }
    }
}

/// Most segments one decode writes; a stream that changes joint count or model hash more
/// often stops there (the segments written so far are kept, the summary says why).
pub const MAX_SEGMENTS: usize = 64;
/// Sequence gaps listed in the summary (all are counted).
pub const GAPS_LISTED: usize = 10;

/// One output file: a run of frames with one joint count and model hash.
#[derive(Debug, Clone, Serialize)]
pub struct Segment {
    /// The file.
    pub file: PathBuf,
    /// Joints per frame.
    pub joints: usize,
    /// The model hash.
    pub model_hash: u32,
    /// Frames written.
    pub frames: u64,
    /// Sequence numbers of the first and last frame.
    pub seq: [u32; 2],
    /// Times of the first and last frame, s.
    pub t: [f32; 2],
}

/// A jump of the sequence number between two consecutive good frames of a segment.
#[derive(Debug, Clone, Serialize)]
pub struct Gap {
    /// The sequence number before the gap.
    pub after_seq: u32,
    /// The one after it.
    pub next_seq: u32,
    /// The time before the gap, s.
    pub after_t: f32,
    /// Frames missing (`next_seq - after_seq - 1`; 0 when the number went back).
    pub missing: u64,
}

/// What a decode read, wrote and dropped.
#[derive(Debug, Clone, Default, Serialize)]
pub struct DecodeSummary {
    /// Bytes read.
    pub bytes: u64,
    /// Good frames written.
    pub frames: u64,
    /// Frames dropped, by kind (every kind listed, zeros included).
    pub dropped: Vec<(String, u64)>,
    /// Good frames with a NaN or infinite value (written, flagged in `nan_fields`).
    pub frames_with_nan: u64,
    /// Sequence gaps (including the number going back).
    pub gaps: u64,
    /// Frames missing in the gaps.
    pub missing_frames: u64,
    /// The first [`GAPS_LISTED`] gaps.
    pub first_gaps: Vec<Gap>,
    /// Consecutive frames whose time does not increase.
    pub non_increasing_time: u64,
    /// The output files.
    pub segments: Vec<Segment>,
    /// Why the decode stopped before the end of the stream, if it did (the frames before
    /// are written).
    pub stopped: Option<String>,
}

impl DecodeSummary {
    /// All dropped frames.
    pub fn dropped_total(&self) -> u64 {
        self.dropped.iter().map(|(_, n)| n).sum()
    }

    /// The summary as JSON: `{"bytes", "frames", "dropped": {"<kind>": n}, "frames_with_nan",
    /// "gaps", "missing_frames", "first_gaps": [{"after_seq", "next_seq", "after_t",
    /// "missing"}], "non_increasing_time", "segments": [{"file", "joints", "model_hash",
    /// "frames", "seq", "t"}]}`.
    pub fn to_json(&self) -> serde_json::Value {
        let mut v = serde_json::to_value(self).unwrap_or_default();
        let dropped: serde_json::Map<String, serde_json::Value> = self
            .dropped
            .iter()
            .map(|(k, n)| (k.clone(), (*n).into()))
            .collect();
        v["dropped"] = dropped.into();
        v
    }

    /// The summary in words, one fact a line.
    pub fn text(&self) -> String {
        let mut s = format!(
            "decoded {} frames from {} bytes into {} segment{}\n",
            self.frames,
            self.bytes,
            self.segments.len(),
            if self.segments.len() == 1 { "" } else { "s" }
        );
        for g in &self.segments {
            s += &format!(
                "  {}: {} frames, {} joints, model hash {:#010x}, seq {}..{}, t {}..{} s\n",
                g.file.display(),
                g.frames,
                g.joints,
                g.model_hash,
                g.seq[0],
                g.seq[1],
                g.t[0],
                g.t[1]
            );
        }
        let kinds: Vec<String> = self
            .dropped
            .iter()
            .filter(|(_, n)| *n > 0)
            .map(|(k, n)| format!("{k} {n}"))
            .collect();
        s += &format!(
            "dropped frames: {}{}\n",
            self.dropped_total(),
            if kinds.is_empty() {
                String::new()
            } else {
                format!(" ({})", kinds.join(", "))
            }
        );
        s += &format!(
            "frames with NaN or infinite values (written, flagged in nan_fields): {}\n",
            self.frames_with_nan
        );
        s += &format!(
            "sequence gaps: {} ({} frames missing)",
            self.gaps, self.missing_frames
        );
        for g in &self.first_gaps {
            s += &format!(
                "; after seq {} (t {} s) next {}",
                g.after_seq, g.after_t, g.next_seq
            );
        }
        if self.gaps > self.first_gaps.len() as u64 {
            s += "; ..";
        }
        s += &format!(
            "\nnon-increasing time stamps: {}\n",
            self.non_increasing_time
        );
        if let Some(why) = &self.stopped {
            s += &format!("stopped early: {why}\n");
        }
        s
    }
}

/// The diagnostics columns of a decoded CSV.
const DIAGNOSTICS: [&str; 5] = ["seq", "health", "filter_health", "model_hash", "nan_fields"];

/// Link frames to estimates CSVs, one segment per joint count and model hash.
pub struct LinkDecoder {
    out: PathBuf,
    joints: Option<Vec<String>>,
    staged: Staged,
    writer: Option<EstimatesWriter>,
    summary: DecodeSummary,
    dropped: [u64; 7],
    last: Option<(u32, f32)>,
    buf: [Vec<f64>; 3],
}

impl LinkDecoder {
    /// A decoder writing to `out` (and, for further segments, files beside it); `joints`
    /// names the joints of segments with that many joints (others are `joint_1`, ..).
    /// `out` must not be one of `inputs`.
    pub fn new(out: &Path, joints: Option<Vec<String>>, inputs: &InputFiles) -> Result<Self> {
        crate::io::guard::check_outputs(inputs, &[("--out", out)])?;
        Ok(LinkDecoder {
            out: out.to_path_buf(),
            joints,
            staged: Staged::guarded(inputs),
            writer: None,
            summary: DecodeSummary::default(),
            dropped: [0; 7],
            last: None,
            buf: Default::default(),
        })
    }

    /// Counts a dropped frame.
    pub fn dropped(&mut self, kind: DropKind) {
        self.dropped[kind as usize] += 1;
    }

    /// Good frames written so far.
    pub fn frames(&self) -> u64 {
        self.summary.frames
    }

    /// Whether the decode has stopped (see [`DecodeSummary::stopped`]): read no further.
    pub fn is_stopped(&self) -> bool {
        self.summary.stopped.is_some()
    }

    /// The file of segment `k` (0-based): `out`, then `<stem>.seg<k+1>.<ext>` beside it.
    fn segment_path(&self, k: usize) -> PathBuf {
        if k == 0 {
            return self.out.clone();
        }
        let stem = self.out.file_stem().unwrap_or_default().to_string_lossy();
        let name = match self.out.extension() {
            Some(e) => format!("{stem}.seg{}.{}", k + 1, e.to_string_lossy()),
            None => format!("{stem}.seg{}", k + 1),
        };
        self.out.with_file_name(name)
    }

    /// Writes one good frame: dropped as [`DropKind::NanTime`] or
    /// [`DropKind::FieldLengths`] when it cannot be a row; a new segment when its joint count
    /// or model hash differs from the last frame's.
    pub fn frame(&mut self, f: LinkFrame) -> Result {
        if !f.t.is_finite() {
            self.dropped(DropKind::NanTime);
            return Ok(());
        }
        let n = f.q.len();
        if n == 0 || f.qd.len() != n || f.tau.len() != n {
            self.dropped(DropKind::FieldLengths);
            return Ok(());
        }
        let same = self
            .summary
            .segments
            .last()
            .is_some_and(|s| s.joints == n && s.model_hash == f.model_hash);
        if !same {
            self.start_segment(n, &f)?;
            if self.summary.stopped.is_some() {
                return Ok(());
            }
        } else if let Some((seq, t)) = self.last {
            if f.seq != seq.wrapping_add(1) {
                let d = f.seq.wrapping_sub(seq);
                let missing = if d < 1 << 31 { d as u64 - 1 } else { 0 };
                self.summary.gaps += 1;
                self.summary.missing_frames += missing;
                if self.summary.first_gaps.len() < GAPS_LISTED {
                    self.summary.first_gaps.push(Gap {
                        after_seq: seq,
                        next_seq: f.seq,
                        after_t: t,
                        missing,
                    });
                }
            }
            if f.t <= t {
                self.summary.non_increasing_time += 1;
            }
        }
        self.last = Some((f.seq, f.t));
        for (b, v) in self.buf.iter_mut().zip([f.q, f.qd, f.tau]) {
            b.clear();
            b.extend(v.iter().map(|x| *x as f64));
        }
        let bad = self.buf.iter().flatten().filter(|x| !x.is_finite()).count();
        if bad > 0 {
            self.summary.frames_with_nan += 1;
        }
        let nan = vec![f64::NAN; n];
        let diag = [
            f.seq as f64,
            f.health as f64,
            f.filter_health as f64,
            f.model_hash as f64,
            bad as f64,
        ];
        let [q, qd, tau] = &self.buf;
        let w = self
            .writer
            .as_mut()
            .ok_or_else(|| Error::internal("no segment"))?;
        w.row(f.t as f64, [q, qd, tau, &nan, &nan, &nan], &diag)
            .map_err(|e| Error::bad(e.to_string()))?;
        self.summary.frames += 1;
        if let Some(s) = self.summary.segments.last_mut() {
            s.frames += 1;
            s.seq[1] = f.seq;
            s.t[1] = f.t;
        }
        Ok(())
    }

    fn start_segment(&mut self, n: usize, f: &LinkFrame) -> Result {
        let k = self.summary.segments.len();
        if k == MAX_SEGMENTS {
            self.summary.stopped = Some(format!(
                "more than {MAX_SEGMENTS} segments (the joint count or model hash changed {k} \
                 times); stopped at seq {} (t {} s): is this one hub's stream?",
                f.seq, f.t
            ));
            return Ok(());
        }
        let joints = match &self.joints {
            Some(j) if j.len() == n => j.clone(),
            Some(j) if k == 0 => {
                return Err(Error::bad(format!(
                    "--joints names {} joints, the frames carry {n}",
                    j.len()
                )))
            }
            _ => (1..=n).map(|i| format!("joint_{i}")).collect(),
        };
        if let Some(w) = self.writer.take() {
            w.finish().map_err(|e| Error::bad(e.to_string()))?;
        }
        let dest = self.segment_path(k);
        let tmp = self.staged.stage(&dest)?;
        let w = EstimatesWriter::create(&tmp, &joints, &DIAGNOSTICS)
            .map_err(|e| Error::bad(format!("{}: {}", dest.display(), e.message)))?;
        self.writer = Some(w);
        self.last = None;
        self.summary.segments.push(Segment {
            file: dest,
            joints: n,
            model_hash: f.model_hash,
            frames: 0,
            seq: [f.seq; 2],
            t: [f.t; 2],
        });
        Ok(())
    }

    /// Flushes and commits every segment's file; the summary (`bytes` read in all). No good
    /// frame at all is an error naming what was dropped (and nothing is written).
    pub fn finish(mut self, bytes: u64) -> Result<DecodeSummary> {
        self.summary.bytes = bytes;
        self.summary.dropped = DropKind::ALL
            .iter()
            .map(|k| (k.name().to_string(), self.dropped[*k as usize]))
            .collect();
        if self.summary.frames == 0 {
            return Err(Error::bad(format!(
                "no valid frame in {bytes} bytes ({} dropped frames); is this a dynamocap link \
                 stream?",
                self.summary.dropped_total()
            )));
        }
        if let Some(w) = self.writer.take() {
            w.finish().map_err(|e| Error::bad(e.to_string()))?;
        }
        let staged = std::mem::take(&mut self.staged);
        staged.commit()?;
        Ok(self.summary)
    }
}

#[cfg(test)]
mod tests;
