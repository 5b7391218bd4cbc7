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
