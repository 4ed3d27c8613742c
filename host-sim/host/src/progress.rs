//! A progress line on stderr for long runs.

use std::io::IsTerminal;

/// A progress line on stderr, drawn only when stderr is a terminal and the work is long.
///
/// A plain `\r`-redrawn line instead of a crate such as `indicatif`: one bar, no styling,
/// and no extra dependency for the MCU-oriented workspace.
pub struct Progress {
    label: String,
    active: bool,
    last_drawn: Option<std::time::Instant>,
}

impl Progress {
    /// A progress line for `total` steps, shown when stderr is a terminal and `total >=
    /// min_total`.
    pub fn new(label: impl Into<String>, total: usize, min_total: usize) -> Self {
        Progress {
            label: label.into(),
            active: std::io::stderr().is_terminal() && total >= min_total,
            last_drawn: None,
        }
    }

    /// Updates the line (at most 10 times per second).
    pub fn update(&mut self, done: usize, total: usize) {
        if !self.active || total == 0 {
            return;
        }
        let now = std::time::Instant::now();
        if done < total
            && self
                .last_drawn
                .is_some_and(|t| now.duration_since(t).as_millis() < 100)
        {
            return;
        }
        self.last_drawn = Some(now);
        let frac = done as f64 / total as f64;
        let width = 30;
        let filled = (frac * width as f64).round() as usize;
        eprint!(
            "\r{} [{}{}] {:>3.0}% ({done}/{total})",
            self.label,
            "#".repeat(filled),
            " ".repeat(width - filled.min(width)),
            frac * 100.0
        );
        if done >= total {
            // clear the line
            eprint!("\r{}\r", " ".repeat(self.label.len() + width + 30));
        }
    }
}
