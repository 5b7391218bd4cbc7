//! Progress on stderr for the slow stages (loading, building, rendering big scenes). Drawn only
//! when stderr is a terminal, so scripts, pipes and tests see nothing.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::time::Duration;

/// A spinner with a message and the elapsed time; cleared when dropped.
pub struct Stage(ProgressBar);

impl Stage {
    pub fn new(msg: impl Into<String>) -> Stage {
        let pb = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr());
        if let Ok(style) = ProgressStyle::with_template("{spinner} {msg} ({elapsed})") {
            pb.set_style(style);
        }
        pb.set_message(msg.into());
        pb.enable_steady_tick(Duration::from_millis(120));
        Stage(pb)
    }

    /// Replaces the message.
    pub fn set_message(&self, msg: String) {
        self.0.set_message(msg);
    }
}

impl Drop for Stage {
    fn drop(&mut self) {
        self.0.finish_and_clear();
    }
}

/// A bar with a count, a rate and the time left; cleared when dropped.
pub struct Bar(ProgressBar);

impl Bar {
    pub fn new(msg: impl Into<String>, total: u64) -> Bar {
        let pb = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
        if let Ok(style) = ProgressStyle::with_template(
            "{msg} [{bar:30}] {percent}% {human_pos}/{human_len} ({elapsed}, eta {eta})",
        ) {
            pb.set_style(style.progress_chars("=> "));
        }
        pb.set_message(msg.into());
        pb.enable_steady_tick(Duration::from_millis(250));
        Bar(pb)
    }

    /// Moves to `done` of `total` under `msg`; a new message or total restarts the ETA.
    pub fn set(&self, msg: &str, done: u64, total: u64) {
        if self.0.length() != Some(total) || self.0.message() != msg {
            self.0.set_length(total);
            self.0.set_message(msg.to_string());
            self.0.reset_eta();
        }
        self.0.set_position(done);
    }
}

impl Drop for Bar {
    fn drop(&mut self) {
        self.0.finish_and_clear();
    }
}
