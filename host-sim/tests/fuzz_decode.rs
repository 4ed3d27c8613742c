//! Fuzz target of `dynamocap decode`'s whole path below the command line: a byte stream
//! through the firmware's `FrameDecoder` into the host library's `LinkDecoder`, exactly as
//! `src/cli/decode.rs` joins them, on streams of frames with arbitrary joint counts, model
//! hashes, sequence numbers, times and values (NaN, infinite, huge), damaged bytes and any
//! `--joints`. The property: no panic; an error only where decode refuses (no good frame, a
//! `--joints` that does not fit the first segment or is not a valid column name); otherwise
//! every segment file reads back with exactly its frames, bit for bit, and the summary counts
//! every frame. The runner and its environment variables: `tests/fuzz/runner.rs`.

#[path = "../../tests/fuzz/runner.rs"]
mod runner;

use dynamocap_firmware::link::{encode_frame, EstimateFrame, FrameDecoder, MAX_DOF, MAX_FRAME_LEN};
use dynamocap_host::io::guard::InputFiles;
use dynamocap_host::io::EstimatesTable;
use dynamocap_host::workflow::decode::{DropKind, LinkDecoder, LinkFrame, MAX_SEGMENTS};
use proptest::prelude::*;
use runner::fuzz;

/// The drop kind of a link error (as `src/cli/decode.rs` maps it).
fn drop_kind(e: dynamocap_firmware::link::LinkError) -> DropKind {
    use dynamocap_firmware::link::LinkError;
    match e {
        LinkError::Cobs => DropKind::Cobs,
        LinkError::Crc { .. } => DropKind::Crc,
        LinkError::TooShort | LinkError::Oversize => DropKind::Length,
        LinkError::Version(_) => DropKind::Version,
        _ => DropKind::Payload,
    }
}

fn f32_any() -> impl Strategy<Value = f32> {
    prop_oneof![
        4 => -10.0f32..10.0,
        1 => any::<f32>(),
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::MAX),
        1 => any::<u32>().prop_map(f32::from_bits),
    ]
}

/// Frames of a few joint counts and hashes (so segments change), times mostly increasing.
fn frames() -> impl Strategy<Value = Vec<EstimateFrame>> {
    let one = (
        prop_oneof![Just(3usize), Just(3), Just(2), 0..=MAX_DOF],
        prop_oneof![Just(7u32), Just(7), Just(8), any::<u32>()],
        prop_oneof![3 => Just(1u32), 1 => any::<u32>()],
        prop_oneof![4 => 0.0f32..0.1, 1 => f32_any()],
        any::<u8>(),
        proptest::collection::vec(f32_any(), 3 * MAX_DOF),
        prop_oneof![8 => Just(None), 1 => (0..3usize, 0..=MAX_DOF).prop_map(Some)],
    );
    proptest::collection::vec(one, 0..40).prop_map(|v| {
        let (mut seq, mut t) = (0u32, 0.0f32);
        v.into_iter()
            .map(|(n, hash, dseq, dt, health, vals, odd)| {
                seq = seq.wrapping_add(dseq);
                t += dt;
                let field = |k: usize| {
                    let m = match odd {
                        Some((which, m)) if which == k => m,
                        _ => n,
                    };
                    vals[k * MAX_DOF..k * MAX_DOF + m].iter().copied().collect()
                };
                EstimateFrame {
                    model_hash: hash,
                    seq,
                    t: if dt.is_finite() && dt >= 0.0 { t } else { dt },
                    health,
                    filter_health: u16::from(health) << 3,
                    q: field(0),
                    qd: field(1),
                    tau: field(2),
                }
            })
            .collect()
    })
}

fn joints() -> impl Strategy<Value = Option<Vec<String>>> {
    let name = prop_oneof![
        8 => "[a-z][a-z0-9_]{0,5}",
        1 => Just(String::new()),
        1 => Just("t".to_string()),
        1 => Just("a,b".to_string()),
        1 => Just("j\u{e9}".to_string()),
    ];
    prop_oneof![2 => Just(None), 1 => proptest::collection::vec(name, 0..5).prop_map(Some)]
}

/// Byte edits: (position, xor) flips, and a position that loses its byte.
fn damage() -> impl Strategy<Value = (Vec<(usize, u8)>, Vec<usize>)> {
    (
        proptest::collection::vec((any::<usize>(), 1u8..), 0..3),
        proptest::collection::vec(any::<usize>(), 0..2),
    )
}

fn same(a: f64, b: f32) -> bool {
    (a.is_nan() && b.is_nan()) || a == b as f64
}

#[test]
fn fuzz_decode_streams() {
    let dir = tempfile::tempdir().unwrap();
    fuzz(
        "decode_streams",
        300,
        (frames(), joints(), damage(), prop::option::of(1u64..30)),
        |(frames, joints, (flips, losses), limit)| {
            let mut stream = Vec::new();
            for f in &frames {
                let mut buf = [0u8; MAX_FRAME_LEN];
                let n = encode_frame(f, &mut buf).expect("fits");
                stream.extend_from_slice(&buf[..n]);
            }
            for (i, x) in flips {
                if !stream.is_empty() {
                    let k = i % stream.len();
                    stream[k] ^= x;
                }
            }
            for i in losses {
                if !stream.is_empty() {
                    stream.remove(i % stream.len());
                }
            }
            let case = tempfile::tempdir_in(dir.path()).unwrap();
            let out = case.path().join("est.csv");
            let mut link = LinkDecoder::new(&out, joints.clone(), &InputFiles::new())
                .map_err(|e| TestCaseError::fail(e.to_string()))?;
            let mut dec = FrameDecoder::new();
            let mut offered = Vec::new();
            let mut refused = None;
            for &b in &stream {
                let r = match dec.feed(b) {
                    Some(Ok(fr)) => {
                        let r = link.frame(LinkFrame {
                            model_hash: fr.model_hash,
                            seq: fr.seq,
                            t: fr.t,
                            health: fr.health,
                            filter_health: fr.filter_health,
                            q: &fr.q,
                            qd: &fr.qd,
                            tau: &fr.tau,
                        });
                        offered.push(fr);
                        r
                    }
                    Some(Err(e)) => {
                        link.dropped(drop_kind(e));
                        Ok(())
                    }
                    None => continue,
                };
                if let Err(e) = r {
                    refused = Some(e.to_string());
                    break;
                }
                if link.is_stopped() || limit.is_some_and(|m| link.frames() >= m) {
                    break;
                }
            }
            if let Some(e) = refused {
                prop_assert!(e.contains("--joints") || e.contains("column"), "{e}");
                return Ok(());
            }
            let summary = match link.finish(dec.stats().bytes) {
                Ok(s) => s,
                Err(e) => {
                    prop_assert!(e.to_string().contains("no valid frame"), "{e}");
                    return Ok(());
                }
            };
            // the rows that decode wrote: the offered frames with a finite time and equal
            // field lengths, in order
            let rows: Vec<&EstimateFrame> = offered
                .iter()
                .filter(|f| f.t.is_finite() && !f.q.is_empty())
                .filter(|f| f.qd.len() == f.q.len() && f.tau.len() == f.q.len())
                .collect();
            prop_assert!(summary.segments.len() <= MAX_SEGMENTS);
            let written: u64 = summary.segments.iter().map(|s| s.frames).sum();
            prop_assert_eq!(written, summary.frames);
            prop_assert!(summary.frames as usize <= rows.len());
            let mut k = 0;
            for seg in &summary.segments {
                let table = EstimatesTable::read_csv(&seg.file)
                    .map_err(|e| TestCaseError::fail(e.to_string()))?;
                prop_assert_eq!(table.t.len() as u64, seg.frames);
                prop_assert_eq!(table.joint_names.len(), seg.joints);
                for i in 0..table.t.len() {
                    let f = rows[k];
                    k += 1;
                    prop_assert!(same(table.t[i], f.t));
                    for j in 0..seg.joints {
                        prop_assert!(
                            same(table.q[j][i], f.q[j]),
                            "q {} {}",
                            table.q[j][i],
                            f.q[j]
                        );
                        prop_assert!(same(table.qd[j][i], f.qd[j]));
                        prop_assert!(same(table.tau[j][i], f.tau[j]));
                    }
                }
            }
            Ok(())
        },
    );
}
