//! The trial reader and writer on small texts and on the shared trials.

use super::*;
use crate::io::CSV_LINE_LIMIT;
use crate::testing::{assert_mentions, shared_dir, write};

fn read_str(text: &str) -> (tempfile::TempDir, Result<Trial, TrialError>) {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "trial.csv", text);
    let r = Trial::read(&p);
    (dir, r)
}

/// The error reading `text`, checked to be a `kind` at `line`:`column`.
fn err_at(text: &str, kind: ErrorKind, line: usize, column: usize) -> TrialError {
    let e = err_of(text, kind);
    assert_eq!((e.line, e.column), (Some(line), Some(column)), "{e}");
    e
}

/// The error reading `text`, checked to be a `kind`.
fn err_of(text: &str, kind: ErrorKind) -> TrialError {
    let (_d, r) = read_str(text);
    let e = r.expect_err("expected an error");
    assert_eq!(e.kind, kind, "{e}");
    e
}

const GOOD: &str = "t,imu_1.gyr_x,imu_1.gyr_y,imu_1.gyr_z,imu_1.acc_x,imu_1.acc_y,imu_1.acc_z,j1.q,j1.qd,j1.tau,m.x,m.y,m.z,free_swing,extra\n\
    0,0.1,0.2,0.3,1,2,9.81,0.5,0,1.5,1,2,3,0,7\n\
    0.01,0.1,0.2,0.3,1,2,9.81,0.5,0,1.5,NaN,nan,,1,7\n";

#[test]
fn reads_good_file() {
    let (_d, r) = read_str(GOOD);
    let tr = r.unwrap();
    assert_eq!(tr.len(), 2);
    assert_eq!(tr.t(), &[0.0, 0.01]);
    assert_eq!(tr.column("imu_1.acc_z"), Some(&[9.81, 9.81][..]));
    assert_eq!(tr.column("t"), Some(&[0.0, 0.01][..]));
    assert!(tr.column("nope").is_none());
    assert_eq!(tr.nan_count("m.x"), Some(1));
    assert_eq!(tr.nan_count("m.z"), Some(1));
    assert_eq!(tr.nan_count("imu_1.gyr_x"), Some(0));
    assert_eq!(tr.total_nan_count(), 3);
    assert_eq!(tr.imu_names(), vec!["imu_1"]);
    assert_eq!(tr.marker_names(), vec!["m"]);
    assert_eq!(tr.joint_names(), vec!["j1"]);
    let imu = tr.imu_block("imu_1").unwrap().unwrap();
    assert_eq!(imu.name, "imu_1");
    assert_eq!(imu.gyr_at(1), [0.1, 0.2, 0.3]);
    assert_eq!(imu.acc_at(0), [1.0, 2.0, 9.81]);
    assert!(!imu.missing_at(0));
    assert!(tr.imu_block("imu_2").unwrap().is_none());
    let m = tr.marker("m").unwrap().unwrap();
    assert_eq!(m.at(0), Some([1.0, 2.0, 3.0]));
    assert_eq!(m.at(1), None);
    let j = tr.joint_truth("j1").unwrap().unwrap();
    assert_eq!((j.name, j.q[0], j.tau[1], j.qdd), ("j1", 0.5, 1.5, None));
    assert_eq!(tr.flag("free_swing").unwrap(), Some(vec![false, true]));
    assert_eq!(tr.flag("absent").unwrap(), None);
    assert!(tr.check_time().is_empty());
    tr.require_monotonic_time().unwrap();
    assert_eq!(tr.line_of_row(1), Some(3));
    assert_eq!(tr.require_imus(&["imu_1"]).unwrap().len(), 1);
}

#[test]
fn tolerates_crlf_bom_blank_lines_and_spaces() {
    let (_d, r) = read_str("\u{feff}t, a\r\n\r\n0, 1\r\n\n1 ,2\r\n\n");
    let tr = r.unwrap();
    assert_eq!(tr.t(), &[0.0, 1.0]);
    assert_eq!(tr.column("a"), Some(&[1.0, 2.0][..]));
    assert_eq!(tr.line_of_row(0), Some(3));
    assert_eq!(tr.line_of_row(1), Some(5));
}

#[test]
fn error_missing_file() {
    let e = Trial::read("/nonexistent/dir/trial.csv").unwrap_err();
    assert_eq!(e.kind, ErrorKind::Io);
    assert!(e
        .to_string()
        .starts_with("/nonexistent/dir/trial.csv: cannot open"));
}

#[test]
fn devices_directories_cr_only_and_long_lines_are_refused_naming_the_problem() {
    #[cfg(unix)]
    {
        let e = Trial::read("/dev/zero").unwrap_err();
        assert_eq!(e.kind, ErrorKind::TooLarge, "{e}");
        assert!(e.to_string().contains("character device"), "{e}");
    }
    let d = tempfile::tempdir().unwrap();
    let e = Trial::read(d.path()).unwrap_err();
    assert!(e.to_string().contains("directory"), "{e}");
    // CR-only line ends: the whole file is one line with carriage returns in it
    let e = err_of("t,a\r0,1\r0.01,2\r", ErrorKind::CrLineEnds);
    assert_eq!(e.line, Some(1));
    assert!(e.to_string().contains("CR-only"), "{e}");
    // also when the first line is fine and the rest is CR-only
    let e = err_of("t,a\n0,1\r0.01,2\r", ErrorKind::CrLineEnds);
    assert_eq!(e.line, Some(2), "{e}");
    // CRLF stays fine
    assert_eq!(read_str("t,a\r\n0,1\r\n").1.unwrap().len(), 1);
    let long = format!("t,a\n0,{}\n", "1".repeat(CSV_LINE_LIMIT as usize + 10));
    let e = err_of(&long, ErrorKind::TooLarge);
    assert_eq!(e.line, Some(2), "{e}");
    assert!(e.to_string().contains("1 MiB"), "{e}");
}

#[cfg(unix)]
#[test]
fn a_pipe_is_read_up_to_the_limit() {
    // a FIFO is not a regular file but is read (e.g. `--trial <(zcat trial.csv.gz)`)
    let d = tempfile::tempdir().unwrap();
    let fifo = d.path().join("trial.fifo");
    let ok = std::process::Command::new("mkfifo").arg(&fifo).status();
    if !ok.map(|s| s.success()).unwrap_or(false) {
        println!("SKIPPED: mkfifo not available");
        return;
    }
    let w = fifo.clone();
    let writer = std::thread::spawn(move || std::fs::write(w, "t,a\n0,1\n0.01,2\n").unwrap());
    let tr = Trial::read(&fifo).unwrap();
    writer.join().unwrap();
    assert_eq!(tr.len(), 2);
}

#[test]
fn error_empty_and_header_only() {
    err_of("", ErrorKind::EmptyFile);
    err_of("\n\n", ErrorKind::EmptyFile);
    let e = err_of("t,a\n", ErrorKind::NoRows);
    assert!(
        e.to_string()
            .ends_with("trial.csv: header only: no data rows"),
        "{e}"
    );
}

#[test]
fn error_missing_t() {
    let e = err_of("time,a\n0,1\n", ErrorKind::MissingTimeColumn);
    assert_eq!(e.line, Some(1));
}

#[test]
fn error_duplicate_and_empty_names() {
    let e = err_at("t,a,b,a\n0,1,2,3\n", ErrorKind::DuplicateColumn, 1, 4);
    assert_eq!(e.column_name.as_deref(), Some("a"));
    assert!(
        e.to_string()
            .ends_with(":1:4: column 4 \"a\": duplicate column name (also column 2)"),
        "{e}"
    );
    err_at("t,a,\n0,1,2\n", ErrorKind::EmptyColumnName, 1, 3);
}

#[test]
fn error_truncated_row() {
    let e = err_at("t,a,b\n0,1,2\n0.1,1\n", ErrorKind::TruncatedRow, 3, 3);
    assert_eq!(e.column_name.as_deref(), Some("b"));
    assert_mentions(
        &e,
        &[
            "trial.csv:3:3: truncated row: 2 cells, the header has 3",
            "\"b\"",
        ],
    );
}

#[test]
fn error_too_many_cells() {
    let e = err_at("t,a\n0,1\n0.1,1,5\n", ErrorKind::TooManyCells, 3, 3);
    assert!(e
        .to_string()
        .contains(":3:3: too many cells: 3, the header has 2"));
}

#[test]
fn error_non_numeric() {
    let e = err_at("t,a,b\n0,1,2\n0.1,1,abc\n", ErrorKind::NonNumeric, 3, 3);
    assert_eq!(
        e.to_string().rsplit_once("trial.csv").unwrap().1,
        ":3:3: column 3 \"b\": non-numeric cell \"abc\""
    );
    let e = err_of("t,a\n0,\"1\"\n", ErrorKind::NonNumeric);
    assert!(e.message.contains("\"\\\"1\\\"\""), "{}", e.message);
}

#[test]
fn error_non_finite_time() {
    for cell in ["NaN", "", "inf"] {
        err_at(
            &format!("a,t\n1,0\n2,{cell}\n"),
            ErrorKind::NonFiniteTime,
            3,
            2,
        );
    }
}

#[test]
fn error_infinite_value() {
    err_at("t,a\n0,1\n1,-inf\n", ErrorKind::InfiniteValue, 3, 2);
}

#[test]
fn time_problems_listed_not_fatal() {
    let (_d, r) = read_str("t,a\n0,1\n0.1,1\n\n0.1,1\n0.05,1\n0.2,1\n");
    let tr = r.unwrap();
    let p = tr.check_time();
    assert_eq!(p.len(), 2);
    assert_eq!(p[0].kind, TimeProblemKind::Repeated);
    assert_eq!((p[0].row, p[0].line, p[0].prev_line), (2, 5, 3));
    assert_eq!(p[1].kind, TimeProblemKind::Backwards);
    assert_eq!((p[1].line, p[1].prev_line), (6, 5));
    assert_eq!(
        p[1].to_string(),
        "line 6: time goes backwards: t = 0.05 s is not after t = 0.1 s on line 5"
    );
    let e = tr.require_monotonic_time().unwrap_err();
    assert_eq!(e.kind, ErrorKind::NonMonotonicTime);
    assert_eq!((e.line, e.column), (Some(5), Some(1)));
    assert_mentions(
        &e,
        &[
            ":5:1: column 1 \"t\": repeated time stamp",
            "on line 3 (2 such time stamps in all)",
        ],
    );
}

#[test]
fn error_partial_blocks_and_missing_imu() {
    let (_d, r) = read_str(
        "t,imu_1.gyr_x,imu_1.gyr_y,imu_1.acc_x,imu_1.acc_y,imu_1.acc_z,m.x,m.y,j.q,j.tau,flag\n\
         0,1,1,1,1,1,1,1,1,1,0\n0.1,1,1,1,1,1,1,1,1,1,0.5\n",
    );
    let tr = r.unwrap();
    let e = tr.imu_block("imu_1").unwrap_err();
    assert_eq!(e.kind, ErrorKind::PartialBlock);
    assert_eq!(e.column_name.as_deref(), Some("imu_1.gyr_z"));
    assert!(e.to_string().contains("missing column imu_1.gyr_z"), "{e}");
    let e = tr.require_imus(&["imu_1"]).unwrap_err();
    assert_eq!(e.kind, ErrorKind::PartialBlock);
    let e = tr.require_imus(&["imu_9"]).unwrap_err();
    assert_eq!(e.kind, ErrorKind::MissingColumn);
    assert_eq!(e.column_name.as_deref(), Some("imu_9.gyr_x"));
    assert!(e.to_string().contains("\"imu_9.gyr_x\""), "{e}");
    let e = tr.marker("m").unwrap_err();
    assert_eq!(e.kind, ErrorKind::PartialBlock);
    assert!(e.message.contains("m.z"));
    let e = tr.joint_truth("j").unwrap_err();
    assert_eq!(e.kind, ErrorKind::PartialBlock);
    assert!(e.message.contains("j.qd"));
    let e = tr.flag("flag").unwrap_err();
    assert_eq!(e.kind, ErrorKind::NotAFlag);
    assert_eq!((e.line, e.column), (Some(3), Some(11)));
    assert!(
        e.to_string()
            .contains(":3:11: column 11 \"flag\": flag value 0.5"),
        "{e}"
    );
}

#[test]
fn write_read_round_trip_bit_exact() {
    let n = 257;
    let t: Vec<f64> = (0..n)
        .map(|k| k as f64 / 128.0 + 1e-9 * (k as f64).sin())
        .collect();
    let mut cols = Vec::new();
    for c in 0..7 {
        let v: Vec<f64> = (0..n)
            .map(|k| {
                let x = ((k * 7 + c * 13) as f64 * 0.37).sin() * 10f64.powi(c * 40 - 120);
                if (k + c) % 31 == 0 {
                    f64::NAN
                } else if k % 17 == 0 {
                    -0.0
                } else {
                    x
                }
            })
            .collect();
        cols.push((format!("imu_{c}.gyr_x"), v));
    }
    cols.push(("flag".into(), (0..n).map(|k| (k % 2) as f64).collect()));
    let tr = Trial::from_columns(t, cols).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("rt.csv");
    tr.write_csv(&p).unwrap();
    let back = Trial::read(&p).unwrap();
    assert_eq!(back.columns(), tr.columns());
    assert_eq!(back.len(), tr.len());
    let bits = |v: &[f64]| {
        v.iter()
            .map(|x| if x.is_nan() { u64::MAX } else { x.to_bits() })
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(back.t()), bits(tr.t()));
    for (a, b) in back.data().iter().zip(tr.data()) {
        assert_eq!(bits(a), bits(b));
    }
    assert_eq!(
        back.nan_counts().collect::<Vec<_>>(),
        tr.nan_counts().collect::<Vec<_>>()
    );
    let text = std::fs::read_to_string(&p).unwrap();
    assert!(text.starts_with("t,imu_0.gyr_x,"));
}

#[test]
fn from_columns_errors() {
    let e = Trial::from_columns(vec![0.0, 1.0], vec![("a".into(), vec![1.0])]).unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidTable);
    let e = Trial::from_columns(
        vec![0.0],
        vec![("a".into(), vec![1.0]), ("a".into(), vec![1.0])],
    )
    .unwrap_err();
    assert_eq!(e.kind, ErrorKind::DuplicateColumn);
    let e = Trial::from_columns(vec![0.0], vec![("a,b".into(), vec![1.0])]).unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidTable);
    let e = Trial::from_columns(vec![f64::NAN], vec![]).unwrap_err();
    assert_eq!(e.kind, ErrorKind::NonFiniteTime);
    let e = Trial::from_columns(vec![0.0], vec![("a".into(), vec![f64::INFINITY])]).unwrap_err();
    assert_eq!(e.kind, ErrorKind::InfiniteValue);
}

/// `../shared` and its trial `rel`, read; `None` (a visible skip) without `../shared`.
fn shared_trial(rel: &str) -> Option<(std::path::PathBuf, Trial)> {
    let shared = shared_dir()?;
    let tr = Trial::read(shared.join(rel)).unwrap();
    Some((shared, tr))
}

#[test]
fn real_kuka_trial() {
    let Some((_, tr)) = shared_trial("data/kuka_iiwa7/trial_1.csv") else {
        return;
    };
    assert_eq!(tr.len(), 5541);
    assert!((tr.t()[5540] - 55.4).abs() < 1e-9);
    let names: Vec<String> = (1..=6).map(|k| format!("imu_{k}")).collect();
    let imus = tr.require_imus(&names).unwrap();
    assert_eq!(imus.len(), 6);
    assert_eq!(tr.imu_names(), names);
    for k in 1..=6 {
        let j = tr.joint_truth(&format!("joint_{k}")).unwrap().unwrap();
        assert_eq!(j.q.len(), 5541);
        assert!(j.qdd.is_none());
    }
    assert_eq!(tr.total_nan_count(), 0);
    assert!(tr.check_time().is_empty());
    // Gravity: the accelerometer norm of a sensor at rest is about 9.81 m/s^2.
    let a = imus[0].acc_at(0);
    let norm = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    assert!((norm - 9.81).abs() < 0.3, "{norm}");
}

#[test]
fn real_pendulum_trial() {
    let Some((shared, tr)) = shared_trial("data/pendulum3/trial_1.csv") else {
        return;
    };
    assert_eq!(tr.len(), 1023);
    assert_eq!(
        tr.imu_names(),
        ["imu_upper", "imu_middle", "imu_lower", "imu_static"]
    );
    tr.require_imus(&["imu_upper", "imu_middle", "imu_lower"])
        .unwrap();
    assert_eq!(tr.joint_names(), ["j1", "j2", "j3"]);
    let j = tr.joint_truth("j2").unwrap().unwrap();
    assert!(j.qdd.is_some());
    let free = tr.flag("free_swing").unwrap().unwrap();
    let edge = tr.flag("ref_edge").unwrap().unwrap();
    assert!(free.iter().any(|&b| b) && free.iter().any(|&b| !b));
    assert!(edge.iter().any(|&b| b));
    for imu in ["imu_upper", "imu_middle", "imu_lower", "imu_static"] {
        tr.flag(&format!("{imu}.gapfill")).unwrap().unwrap();
    }
    // Marker cells are NaN where occluded: counted, and NaN only in marker columns.
    assert!(tr.total_nan_count() > 0);
    let markers = tr.marker_names();
    assert!(markers.len() >= 10, "{markers:?}");
    for (col, n) in tr.nan_counts() {
        if n > 0 {
            let prefix = col.rsplit_once('.').map(|p| p.0).unwrap_or("");
            assert!(markers.iter().any(|m| m == prefix), "NaN in {col}");
        }
    }
    for m in &markers {
        tr.marker(m).unwrap().unwrap();
    }
    // Also every simulated trial parses.
    let sim = shared.join("sim");
    let mut n = 0;
    for entry in std::fs::read_dir(&sim).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "csv") {
            let tr = Trial::read(&p).unwrap_or_else(|e| panic!("{e}"));
            assert!(!tr.imu_names().is_empty(), "{}", p.display());
            n += 1;
        }
    }
    assert!(n >= 3);
}
