//! Where the library's warnings and progress go: `warning: ...` lines and a progress line on
//! stderr.

use std::io::IsTerminal;
use std::time::Instant;

use dynamocap_host::observer::Observer;

/// Prints warnings to stderr and draws the progress of long tasks as a `\r`-redrawn line,
/// only when stderr is a terminal.
///
/// A plain line instead of a crate such as `indicatif`: one bar, no styling, and no extra
/// dependency for the MCU-oriented workspace.
pub struct Stderr {
    terminal: bool,
    /// The tasks being drawn and when each was last drawn (nested tasks have their own).
    drawn: Vec<(String, Instant)>,
}

impl Stderr {
    /// Progress lines only when stderr is a terminal.
    pub fn new() -> Self {
        Stderr {
            terminal: std::io::stderr().is_terminal(),
            drawn: Vec::new(),
        }
    }
}

impl Default for Stderr {
    fn default() -> Self {
        Stderr::new()
    }
}

/// Width of the bar, characters.
const WIDTH: usize = 30;

impl Observer for Stderr {
    fn warning(&mut self, message: &str) {
        eprintln!("warning: {message}");
    }

    /// Redraws the line at most 10 times per second, and clears it when the task ends.
    fn progress(&mut self, label: &str, done: usize, total: usize) {
        if !self.terminal || total == 0 {
            return;
        }
        let now = Instant::now();
        let slot = self.drawn.iter().position(|(l, _)| l == label);
        if let Some(i) = slot {
            if done < total && now.duration_since(self.drawn[i].1).as_millis() < 100 {
                return;
            }
            self.drawn[i].1 = now;
        } else {
            self.drawn.push((label.to_string(), now));
        }
        let frac = done as f64 / total as f64;
        let filled = (frac * WIDTH as f64).round() as usize;
        eprint!(
            "\r{label} [{}{}] {:>3.0}% ({done}/{total})",
            "#".repeat(filled),
            " ".repeat(WIDTH - filled.min(WIDTH)),
            frac * 100.0
        );
        if done >= total {
            eprint!("\r{}\r", " ".repeat(label.len() + WIDTH + 30));
            self.drawn.retain(|(l, _)| l != label);
        }
    }
}
