//! Plots of estimates against ground truth (PNG or SVG).
//!
//! [`plot_estimates`] draws one row per joint with two panels: the joint angle (deg) and the
//! joint torque (N m), each with the estimate, its ±2σ band and, when given, the ground truth;
//! one legend in the title strip explains the three.
//!
//! Rendering uses the `plotters` crate with only pure-Rust parts: the bitmap rasteriser (PNG via
//! the `image` crate), the SVG backend, and text through `ab_glyph` with the DejaVu Sans font
//! embedded by the `dejavu` crate (registered on first use). Plotters' default `ttf` feature is
//! deliberately off: it goes through `font-kit`, which needs fontconfig/freetype system
//! libraries and installed fonts, so it does not work on a bare headless machine or CI. (If any
//! crate in the workspace enables plotters' `ttf` feature, feature unification switches text back
//! to font-kit; keep it off.)

use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;

pub use dynamocap_host::io::truth::Truth;
use dynamocap_host::io::EstimatesTable;

/// Why a plot could not be made.
#[derive(Debug, Clone, PartialEq)]
pub enum PlotError {
    /// The output path does not end in `.png` or `.svg`.
    UnsupportedExtension(PathBuf),
    /// The table (or truth) cannot be plotted: no joints, no finite samples, bad lengths.
    InvalidInput(String),
    /// The embedded font could not be registered.
    Font,
    /// Drawing or writing the file failed.
    Draw {
        /// Output file.
        path: PathBuf,
        /// The backend's message.
        message: String,
    },
}

impl fmt::Display for PlotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlotError::UnsupportedExtension(p) => write!(
                f,
                "{}: unsupported plot format (use .png or .svg)",
                p.display()
            ),
            PlotError::InvalidInput(m) => write!(f, "cannot plot: {m}"),
            PlotError::Font => write!(f, "cannot register the embedded plot font"),
            PlotError::Draw { path, message } => write!(f, "{}: {message}", path.display()),
        }
    }
}

impl std::error::Error for PlotError {}

/// Pixel width of a plot.
const WIDTH: u32 = 1600;
/// Pixel height of one joint's row.
const ROW_HEIGHT: u32 = 300;
/// Pixel height of the title strip.
const TITLE_HEIGHT: u32 = 50;

const EST_COLOR: RGBColor = RGBColor(31, 119, 180);
const TRUTH_COLOR: RGBColor = RGBColor(20, 20, 20);

fn ensure_font() -> Result<(), PlotError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        let normal = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
        let bold =
            plotters::style::register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
        normal.is_ok() && bold.is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(PlotError::Font)
    }
}

/// Draws the estimates of every joint (angle in deg and torque in N m, ±2σ bands) with the
/// ground truth where `truth` has the joint, to `path`: PNG (1600 px wide, 300 px per joint) or
/// SVG, chosen by the extension. Samples that are NaN leave gaps. The panel captions give the
/// RMSD against the truth when the truth has the same time stamps.
#[cfg(test)]
pub fn plot_estimates(
    path: &Path,
    table: &EstimatesTable,
    truth: Option<&Truth>,
) -> Result<(), PlotError> {
    let title = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    plot_estimates_titled(path, table, truth, &title)
}

/// [`plot_estimates`] with an explicit title (for example the final file name when drawing
/// into a temporary file first).
pub fn plot_estimates_titled(
    path: &Path,
    table: &EstimatesTable,
    truth: Option<&Truth>,
    title: &str,
) -> Result<(), PlotError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let png = match ext.as_deref() {
        Some("png") => true,
        Some("svg") => false,
        _ => return Err(PlotError::UnsupportedExtension(path.to_path_buf())),
    };
    table
        .validate()
        .map_err(|e| PlotError::InvalidInput(e.message))?;
    if table.joint_names.is_empty() {
        return Err(PlotError::InvalidInput("the table has no joints".into()));
    }
    if let Some(tr) = truth {
        for j in &tr.joints {
            for (what, v) in [("q", &j.q), ("tau", &j.tau)] {
                if let Some(v) = v {
                    if v.len() != tr.t.len() {
                        return Err(PlotError::InvalidInput(format!(
                            "truth {}.{what} has {} values, truth t has {}",
                            j.name,
                            v.len(),
                            tr.t.len()
                        )));
                    }
                }
            }
        }
    }
    ensure_font()?;
    let size = (
        WIDTH,
        TITLE_HEIGHT + ROW_HEIGHT * table.joint_names.len() as u32,
    );
    let title = title.to_string();
    let draw_err = |message: String| PlotError::Draw {
        path: path.to_path_buf(),
        message,
    };
    if png {
        let root = BitMapBackend::new(path, size).into_drawing_area();
        draw_all(&root, table, truth, &title).map_err(draw_err)?;
        root.present().map_err(|e| draw_err(e.to_string()))
    } else {
        let root = SVGBackend::new(path, size).into_drawing_area();
        draw_all(&root, table, truth, &title).map_err(draw_err)?;
        root.present().map_err(|e| draw_err(e.to_string()))
    }
}

/// Finite min and max of the values.
fn finite_range<'a>(vals: impl IntoIterator<Item = &'a f64>) -> Option<(f64, f64)> {
    vals.into_iter()
        .filter(|v| v.is_finite())
        .fold(None, |acc, &v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// Runs of consecutive indices where `ok(i)` holds.
fn runs(n: usize, ok: impl Fn(usize) -> bool) -> Vec<std::ops::Range<usize>> {
    let mut out = Vec::new();
    let mut start = None;
    for i in 0..n {
        match (ok(i), start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                out.push(s..i);
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push(s..n);
    }
    out
}

/// One panel's data, already in display units.
struct Panel<'a> {
    caption: String,
    y_desc: &'static str,
    t: &'a [f64],
    est: Vec<f64>,
    std: Vec<f64>,
    truth: Option<(&'a [f64], Vec<f64>)>,
}

fn rmsd(a: &[f64], b: &[f64]) -> Option<f64> {
    let (mut s, mut n) = (0.0, 0usize);
    for (x, y) in a.iter().zip(b) {
        let d = x - y;
        if d.is_finite() {
            s += d * d;
            n += 1;
        }
    }
    (n > 0).then(|| (s / n as f64).sqrt())
}

fn same_times(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-9)
}

fn draw_all<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    table: &EstimatesTable,
    truth: Option<&Truth>,
    title: &str,
) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(e)?;
    let (top, body) = root.split_vertically(TITLE_HEIGHT);
    let heading = if truth.is_some() {
        format!("{title}: estimates vs ground truth")
    } else {
        format!("{title}: estimates")
    };
    let title_font = ("sans-serif", 26).into_font().style(FontStyle::Bold);
    top.draw(&Text::new(heading, (20, 12), title_font))
        .map_err(e)?;
    // One legend for all panels, at the right of the title strip.
    let legend_font = ("sans-serif", 17).into_font();
    let (w, _) = top.dim_in_pixel();
    let mut x = w as i32 - if truth.is_some() { 560 } else { 370 };
    let y = 25;
    top.draw(&Rectangle::new(
        [(x, y - 8), (x + 34, y + 8)],
        EST_COLOR.mix(0.22).filled(),
    ))
    .map_err(e)?;
    // a legend entry: a line sample and its label
    let entry = |x: i32, style: ShapeStyle, label: &str| -> Result<(), String> {
        top.draw(&PathElement::new(vec![(x, y), (x + 34, y)], style))
            .map_err(e)?;
        top.draw(&Text::new(label, (x + 42, y - 10), legend_font.clone()))
            .map_err(e)
    };
    entry(x, EST_COLOR.stroke_width(2), "estimate ±2σ")?;
    x += 190;
    entry(x, EST_COLOR.stroke_width(2), "estimate")?;
    if truth.is_some() {
        entry(x + 160, TRUTH_COLOR.stroke_width(1), "ground truth")?;
    }
    let cells = body.split_evenly((table.joint_names.len(), 2));
    let rad2deg = 180.0 / std::f64::consts::PI;
    for (j, name) in table.joint_names.iter().enumerate() {
        let tj = truth.and_then(|tr| tr.joint(name).map(|tj| (tr, tj)));
        let truth_of = |v: Option<&Vec<f64>>, scale: f64| {
            tj.and_then(|(tr, tj)| {
                let _ = tj;
                v.map(|v| (tr.t.as_slice(), v.iter().map(|x| x * scale).collect()))
            })
        };
        let q_truth = truth_of(tj.and_then(|(_, tj)| tj.q.as_ref()), rad2deg);
        let tau_truth = truth_of(tj.and_then(|(_, tj)| tj.tau.as_ref()), 1.0);
        let scaled = |v: &[f64], s: f64| v.iter().map(|x| x * s).collect::<Vec<f64>>();
        let caption =
            |what: &str, unit: &str, est: &[f64], tr: &Option<(&[f64], Vec<f64>)>| match tr {
                Some((tt, tv)) if same_times(tt, &table.t) => match rmsd(est, tv) {
                    Some(r) => format!("{name}: {what} (RMSD {r:.3} {unit})"),
                    None => format!("{name}: {what}"),
                },
                _ => format!("{name}: {what}"),
            };
        let q_est = scaled(&table.q[j], rad2deg);
        let tau_est = table.tau[j].clone();
        let panels = [
            Panel {
                caption: caption("joint angle", "deg", &q_est, &q_truth),
                y_desc: "angle (deg)",
                t: &table.t,
                est: q_est,
                std: scaled(&table.q_std[j], rad2deg),
                truth: q_truth,
            },
            Panel {
                caption: caption("joint torque", "N m", &tau_est, &tau_truth),
                y_desc: "torque (N m)",
                t: &table.t,
                est: tau_est,
                std: table.tau_std[j].clone(),
                truth: tau_truth,
            },
        ];
        for (k, panel) in panels.iter().enumerate() {
            draw_panel(&cells[2 * j + k], panel)?;
        }
    }
    Ok(())
}

fn draw_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, p: &Panel) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let (t0, t1) = finite_range(p.t).ok_or("no finite time stamps")?;
    let t1 = if t1 > t0 { t1 } else { t0 + 1.0 };
    let n = p.t.len();
    let lo: Vec<f64> = (0..n).map(|i| p.est[i] - 2.0 * p.std[i]).collect();
    let hi: Vec<f64> = (0..n).map(|i| p.est[i] + 2.0 * p.std[i]).collect();
    let in_window = |t: f64| t >= t0 && t <= t1;
    // y range: estimate and truth, widened by the band but by at most half their span on each
    // side, so that a huge initial covariance does not flatten the curves.
    let truth_vals = p.truth.as_ref().map(|(tt, tv)| {
        tt.iter()
            .zip(tv)
            .filter(|(t, _)| in_window(**t))
            .map(|(_, v)| v)
            .collect::<Vec<_>>()
    });
    let base = finite_range(p.est.iter().chain(truth_vals.iter().flatten().copied()));
    let (ymin, ymax) = match base {
        None => (-1.0, 1.0),
        Some((a, b)) => {
            let span = (b - a).max(1e-9 * a.abs().max(b.abs())).max(1e-12);
            let (bl, bh) = finite_range(lo.iter().chain(&hi)).unwrap_or((a, b));
            let a2 = bl.max(a - 0.5 * span).min(a);
            let b2 = bh.min(b + 0.5 * span).max(b);
            let pad = 0.05 * (b2 - a2).max(span);
            (a2 - pad, b2 + pad)
        }
    };
    let mut chart = ChartBuilder::on(area)
        .caption(&p.caption, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(70)
        .build_cartesian_2d(t0..t1, ymin..ymax)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc(p.y_desc)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 16))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(e)?;
    let clamp = |v: f64| v.clamp(ymin, ymax);

    // ±2σ band: one polygon per run of finite samples.
    let band_style = EST_COLOR.mix(0.22).filled();
    let band_runs = runs(n, |i| {
        p.t[i].is_finite() && lo[i].is_finite() && hi[i].is_finite()
    });
    for run in &band_runs {
        let mut pts: Vec<(f64, f64)> = run.clone().map(|i| (p.t[i], clamp(hi[i]))).collect();
        pts.extend(run.clone().rev().map(|i| (p.t[i], clamp(lo[i]))));
        chart
            .draw_series(std::iter::once(Polygon::new(pts, band_style)))
            .map_err(e)?;
    }

    // Estimate.
    let est_runs = runs(n, |i| p.t[i].is_finite() && p.est[i].is_finite());
    for run in &est_runs {
        chart
            .draw_series(LineSeries::new(
                run.clone().map(|i| (p.t[i], p.est[i])),
                EST_COLOR.stroke_width(2),
            ))
            .map_err(e)?;
    }

    // Truth, on top, thinner.
    if let Some((tt, tv)) = &p.truth {
        let m = tt.len().min(tv.len());
        let truth_runs = runs(m, |i| in_window(tt[i]) && tv[i].is_finite());
        for run in &truth_runs {
            chart
                .draw_series(LineSeries::new(
                    run.clone().map(|i| (tt[i], clamp(tv[i]))),
                    TRUTH_COLOR.stroke_width(1),
                ))
                .map_err(e)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use dynamocap_host::io::{truth::TruthJoint, Trial};

    /// Synthetic two-joint table with truth: the estimate lags and has noise, the band shrinks.
    fn synthetic() -> (EstimatesTable, Truth) {
        let n = 1000;
        let names = vec!["shoulder".to_string(), "elbow".to_string()];
        let mut tab = EstimatesTable::with_joints(names.clone(), n);
        let mut truth = Truth {
            t: Vec::new(),
            joints: names
                .iter()
                .map(|n| TruthJoint {
                    name: n.clone(),
                    q: Some(Vec::new()),
                    tau: Some(Vec::new()),
                })
                .collect(),
        };
        for k in 0..n {
            let t = k as f64 * 0.01;
            let noise = |s: f64| 0.02 * ((k as f64 * 12.9898 + s).sin() * 43758.5453).fract();
            let qt = [0.8 * (0.9 * t).sin(), 0.5 * (1.7 * t).cos()];
            let taut = [12.0 * (0.9 * t).cos() + 3.0, -4.0 * (1.7 * t).sin()];
            let sig = 0.005 + 0.1 * (-t).exp();
            let q = [qt[0] + noise(1.0) + 0.03 * (-t).exp(), qt[1] + noise(2.0)];
            let mut tau = [taut[0] + 20.0 * noise(3.0), taut[1] + 10.0 * noise(4.0)];
            if (400..420).contains(&k) {
                tau[1] = f64::NAN; // a gap
            }
            let tstd = [0.3 + 5.0 * (-t).exp(), 0.2 + 3.0 * (-t).exp()];
            tab.push_sample(t, [&q, &[0.0, 0.0], &tau, &[sig, sig], &[0.1, 0.1], &tstd]);
            truth.t.push(t);
            for j in 0..2 {
                truth.joints[j].q.as_mut().unwrap().push(qt[j]);
                truth.joints[j].tau.as_mut().unwrap().push(taut[j]);
            }
        }
        (tab, truth)
    }

    #[test]
    fn renders_png_and_svg() {
        let (tab, truth) = synthetic();
        let dir = tempfile::tempdir().unwrap();
        let png = dir.path().join("estimates.png");
        plot_estimates(&png, &tab, Some(&truth)).unwrap();
        let bytes = std::fs::read(&png).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        assert!(bytes.len() > 20_000, "{} bytes", bytes.len());
        let svg = dir.path().join("estimates.svg");
        plot_estimates(&svg, &tab, None).unwrap();
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(text.contains("<svg") && text.contains("shoulder: joint angle"));
        assert!(text.contains("torque (N m)"));
        // Keep a copy to look at when asked to.
        if let Ok(out) = std::env::var("DYNAMOCAP_PLOT_OUT") {
            std::fs::copy(&png, Path::new(&out).join("estimates.png")).unwrap();
            std::fs::copy(&svg, Path::new(&out).join("estimates.svg")).unwrap();
        }
    }

    /// The real KUKA trial's truth, with a perturbed copy as "estimates": a 6-joint plot.
    #[test]
    fn renders_real_trial() {
        let Some(shared) = dynamocap_host::testing::shared_dir() else {
            return;
        };
        let trial = Trial::read(shared.join("data/kuka_iiwa7/trial_1.csv")).unwrap();
        let truth = Truth::from_trial(&trial);
        let names = trial.joint_names();
        let mut tab = EstimatesTable::with_joints(names.clone(), trial.len());
        for k in 0..trial.len() {
            let t = trial.t()[k];
            let get = |f: &str| -> Vec<f64> {
                names
                    .iter()
                    .map(|n| trial.column(&format!("{n}.{f}")).unwrap()[k])
                    .collect()
            };
            let q: Vec<f64> = get("q")
                .iter()
                .map(|v| v + 0.02 * (t * 0.3).sin())
                .collect();
            let tau: Vec<f64> = get("tau").iter().map(|v| v * 0.95 + 0.3).collect();
            let qs = vec![0.004 + 0.05 * (-t).exp(); names.len()];
            let ts = vec![0.4 + 5.0 * (-t).exp(); names.len()];
            tab.push_sample(t, [&q, &get("qd"), &tau, &qs, &qs, &ts]);
        }
        let dir = tempfile::tempdir().unwrap();
        let png = dir.path().join("kuka_trial_1.png");
        plot_estimates(&png, &tab, Some(&truth)).unwrap();
        if let Ok(out) = std::env::var("DYNAMOCAP_PLOT_OUT") {
            std::fs::copy(&png, Path::new(&out).join("kuka_trial_1.png")).unwrap();
        }
    }

    #[test]
    fn plot_errors() {
        let (tab, _) = synthetic();
        let dir = tempfile::tempdir().unwrap();
        let e = plot_estimates(&dir.path().join("x.pdf"), &tab, None).unwrap_err();
        assert!(matches!(e, PlotError::UnsupportedExtension(_)));
        let empty = EstimatesTable::default();
        let e = plot_estimates(&dir.path().join("x.png"), &empty, None).unwrap_err();
        assert!(matches!(e, PlotError::InvalidInput(_)));
        let mut bad = tab.clone();
        bad.q[0].pop();
        let e = plot_estimates(&dir.path().join("x.png"), &bad, None).unwrap_err();
        assert!(matches!(e, PlotError::InvalidInput(_)));
        let truth = Truth {
            t: vec![0.0],
            joints: vec![TruthJoint {
                name: "shoulder".into(),
                q: Some(vec![]),
                tau: None,
            }],
        };
        let e = plot_estimates(&dir.path().join("x.png"), &tab, Some(&truth)).unwrap_err();
        assert!(matches!(e, PlotError::InvalidInput(_)));
        let e = plot_estimates(&dir.path().join("no/such/dir/x.png"), &tab, None).unwrap_err();
        assert!(matches!(e, PlotError::Draw { .. }), "{e}");
    }
}
