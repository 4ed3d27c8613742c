//! The link decoder's bookkeeping on hand-made frames: drops by kind, NaN flags, segments,
//! gaps, and a million frames in bounded memory.

use super::*;
use crate::io::EstimatesTable;
use crate::testing::file_names;

fn frame<'a>(seq: u32, t: f32, v: &'a [f32]) -> LinkFrame<'a> {
    LinkFrame {
        model_hash: 7,
        seq,
        t,
        health: 1,
        filter_health: 0,
        q: v,
        qd: v,
        tau: v,
    }
}

#[test]
fn a_bad_frame_costs_that_frame_only_and_nan_values_are_flagged() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("est.csv");
    let mut dec =
        LinkDecoder::new(&out, Some(vec!["a".into(), "b".into()]), &InputFiles::new()).unwrap();
    let v = [0.5f32, -1.0];
    let nan = [f32::NAN, 1.0];
    for k in 0..100u32 {
        match k {
            10 => dec.frame(frame(k, f32::NAN, &v)).unwrap(),
            20 => dec.frame(frame(k, k as f32 * 0.01, &nan)).unwrap(),
            30 => dec.dropped(DropKind::Crc),
            31 => {
                let mut f = frame(k, k as f32 * 0.01, &v);
                f.tau = &v[..1];
                dec.frame(f).unwrap()
            }
            _ => dec.frame(frame(k, k as f32 * 0.01, &v)).unwrap(),
        }
    }
    let s = dec.finish(1234).unwrap();
    assert_eq!(s.frames, 97);
    assert_eq!(s.dropped_total(), 3);
    let j = s.to_json();
    assert_eq!(j["dropped"]["nan_time"], 1);
    assert_eq!(j["dropped"]["crc"], 1);
    assert_eq!(j["dropped"]["field_lengths"], 1);
    assert_eq!(j["frames_with_nan"], 1);
    // the dropped frames leave gaps in the sequence: 9 -> 11, 29 -> 32
    assert_eq!((s.gaps, s.missing_frames), (2, 3));
    let t = EstimatesTable::read_csv(&out).unwrap();
    let nf = t.diagnostic("nan_fields").unwrap();
    assert_eq!(nf.iter().filter(|x| **x > 0.0).count(), 1);
    assert!(t.q[0].iter().any(|x| x.is_nan()));
    assert_eq!(t.joint_names, ["a", "b"]);
    let text = s.text();
    assert!(text.contains("dropped frames: 3"), "{text}");
    assert!(
        text.contains("nan_time 1") && text.contains("crc 1"),
        "{text}"
    );
}

#[test]
fn a_change_of_joint_count_or_model_hash_starts_a_segment_and_gaps_are_reported() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("est.csv");
    let mut dec = LinkDecoder::new(&out, None, &InputFiles::new()).unwrap();
    let two = [0.1f32, 0.2];
    let three = [0.1f32, 0.2, 0.3];
    // a first frame with another joint count: the 99 after it are not lost
    dec.frame(frame(0, 0.0, &three)).unwrap();
    for k in 1..100u32 {
        if k == 50 || k == 51 || k == 52 {
            continue; // lost on the radio
        }
        dec.frame(frame(k, k as f32 * 0.01, &two)).unwrap();
    }
    let mut other = frame(100, 1.0, &two);
    other.model_hash = 9;
    dec.frame(other).unwrap();
    let s = dec.finish(0).unwrap();
    assert_eq!(s.frames, 1 + 96 + 1);
    assert_eq!(s.segments.len(), 3);
    assert_eq!(
        s.segments.iter().map(|g| g.frames).collect::<Vec<_>>(),
        [1, 96, 1]
    );
    assert_eq!((s.gaps, s.missing_frames), (1, 3));
    assert_eq!(
        (s.first_gaps[0].after_seq, s.first_gaps[0].next_seq),
        (49, 53)
    );
    assert_eq!(
        file_names(d.path()),
        ["est.csv", "est.seg2.csv", "est.seg3.csv"]
    );
    let t = EstimatesTable::read_csv(d.path().join("est.seg2.csv")).unwrap();
    assert_eq!((t.joint_names.len(), t.len()), (2, 96));
    assert!(s.text().contains("after seq 49"), "{}", s.text());
}

#[test]
fn no_good_frame_writes_nothing_and_too_many_segments_stop_with_a_reason() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("est.csv");
    let mut dec = LinkDecoder::new(&out, None, &InputFiles::new()).unwrap();
    dec.dropped(DropKind::Cobs);
    let e = dec.finish(10).unwrap_err();
    assert!(e.message().contains("no valid frame"), "{e}");
    assert!(file_names(d.path()).is_empty());
    let mut dec = LinkDecoder::new(&out, None, &InputFiles::new()).unwrap();
    let v = [0.0f32];
    for k in 0..(MAX_SEGMENTS as u32 + 5) {
        let mut f = frame(k, k as f32, &v);
        f.model_hash = k;
        dec.frame(f).unwrap();
        if dec.is_stopped() {
            break;
        }
    }
    let s = dec.finish(0).unwrap();
    assert_eq!(s.segments.len(), MAX_SEGMENTS);
    assert!(s.stopped.as_deref().unwrap_or("").contains("segments"));
    // the output may not be an input
    let mut inputs = InputFiles::new();
    inputs.add("--input", &out);
    assert!(LinkDecoder::new(&out, None, &inputs).is_err());
}

#[test]
fn a_million_frames_stream_through() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("est.csv");
    let mut dec = LinkDecoder::new(&out, None, &InputFiles::new()).unwrap();
    let v = [0.25f32; 6];
    for k in 0..1_000_000u32 {
        dec.frame(frame(k, k as f32 * 1e-3, &v)).unwrap();
    }
    let s = dec.finish(0).unwrap();
    assert_eq!(s.frames, 1_000_000);
    // what is kept per frame is nothing: the summary's size does not grow with the stream
    assert!(s.first_gaps.is_empty() && s.segments.len() == 1);
    assert!(std::fs::metadata(&out).unwrap().len() > 10_000_000);
}
