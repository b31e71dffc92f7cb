//! Progress of a learning run on the terminal: a bar with the rollouts done and the current
//! cost when stderr is a terminal, one line every few updates otherwise (logs), nothing under
//! `--json`.

use crate::session::CurvePoint;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;

/// The progress display.
pub struct Progress {
    bar: Option<ProgressBar>,
    lines: bool,
}

impl Progress {
    /// A display for `total` rollouts; `quiet` shows nothing.
    pub fn new(total: u64, quiet: bool) -> Self {
        if quiet {
            return Self {
                bar: None,
                lines: false,
            };
        }
        if std::io::stderr().is_terminal() {
            let bar = ProgressBar::new(total);
            if let Ok(style) = ProgressStyle::with_template(
                "{elapsed_precise} [{bar:32}] {pos:>5}/{len} rollouts  {msg}",
            ) {
                bar.set_style(style.progress_chars("=> "));
            }
            Self {
                bar: Some(bar),
                lines: false,
            }
        } else {
            Self {
                bar: None,
                lines: true,
            }
        }
    }

    fn show(&mut self, position: usize, text: String, update: usize) {
        if let Some(b) = &self.bar {
            b.set_position(position as u64);
            b.set_message(text);
        } else if self.lines && update.is_multiple_of(5) {
            eprintln!("{text}");
        }
    }

    /// A curve point of session `k` of `sessions` (its rollouts start at `offset`).
    pub fn point(&mut self, k: usize, sessions: usize, offset: usize, p: &CurvePoint) {
        let text = format!(
            "session {}/{sessions}  update {:>3}  cost {:+.4}",
            k + 1,
            p.update,
            p.cost
        );
        self.show(offset + p.rollouts, text, p.update);
    }

    /// A curve point of the long-jump target `target` (its rollouts start at `offset`).
    pub fn target(&mut self, target: f64, offset: usize, p: &CurvePoint) {
        let text = format!(
            "target {target:+.2} m  update {}  cost {:.5}",
            p.update, p.cost
        );
        self.show(offset + p.rollouts, text, if p.update == 3 { 0 } else { 1 });
    }

    /// Clears the bar.
    pub fn finish(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
    }
}
