//! Progress reporting on stderr: a bar when stderr is a terminal, otherwise
//! a line every 10 %.

use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressStyle};

/// A progress sink for a long job, driven by fractions in 0..=1.
pub struct Progress {
    bar: Option<ProgressBar>,
    label: &'static str,
    last_decile: i64,
}

impl Progress {
    pub fn new(label: &'static str) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = ProgressBar::new(1000);
            if let Ok(style) = ProgressStyle::with_template("{prefix} [{bar:40}] {percent:>3}% {elapsed} (eta {eta}) {msg}") {
                bar.set_style(style.progress_chars("=> "));
            }
            bar.set_prefix(label);
            bar
        });
        Self { bar, label, last_decile: -1 }
    }

    /// Reports the fraction done and an optional stage message.
    pub fn update(&mut self, fraction: f64, message: &str) {
        let fraction = fraction.clamp(0.0, 1.0);
        match &self.bar {
            Some(bar) => {
                bar.set_position((fraction * 1000.0) as u64);
                if !message.is_empty() {
                    bar.set_message(message.to_string());
                }
            }
            None => {
                let decile = (fraction * 10.0).floor() as i64;
                if decile > self.last_decile {
                    self.last_decile = decile;
                    eprintln!("{}: {:>3}% {}", self.label, decile * 10, message);
                }
            }
        }
    }

    pub fn finish(self) {
        if let Some(bar) = self.bar {
            bar.finish_and_clear();
        }
    }
}
