//! A small progress bar on stderr for long runs, drawn only when asked (the CLI asks when stdout
//! and stderr are terminals and `--json` is not set).

use std::io::Write;
use std::time::{Duration, Instant};

/// Width of the bar in characters.
const WIDTH: usize = 30;
/// Shortest time between two redraws.
const REDRAW: Duration = Duration::from_millis(50);

/// A progress bar, or nothing when disabled.
#[derive(Debug)]
pub struct Progress {
    enabled: bool,
    last: Option<Instant>,
    drawn: bool,
}

impl Progress {
    /// A bar that draws when `enabled`.
    pub fn new(enabled: bool) -> Self {
        Self {
            enabled,
            last: None,
            drawn: false,
        }
    }

    /// Whether it draws.
    pub fn enabled(&self) -> bool {
        self.enabled
    }

    /// Shows `label` at `done` of `total` (redrawn at most every 50 ms, and always at the end).
    pub fn update(&mut self, label: &str, done: usize, total: usize) {
        if !self.enabled {
            return;
        }
        let now = Instant::now();
        let finished = done >= total;
        if !finished && self.last.is_some_and(|t| now - t < REDRAW) {
            return;
        }
        self.last = Some(now);
        let frac = if total == 0 {
            1.0
        } else {
            done as f64 / total as f64
        };
        let filled = ((frac * WIDTH as f64).round() as usize).min(WIDTH);
        let mut e = std::io::stderr().lock();
        let _ = write!(
            e,
            "\r\x1b[2K{label} [{}{}] {done}/{total}",
            "#".repeat(filled),
            "-".repeat(WIDTH - filled)
        );
        let _ = e.flush();
        self.drawn = true;
    }

    /// Clears the bar's line.
    pub fn finish(&mut self) {
        if self.enabled && self.drawn {
            let mut e = std::io::stderr().lock();
            let _ = write!(e, "\r\x1b[2K");
            let _ = e.flush();
            self.drawn = false;
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.finish();
    }
}
