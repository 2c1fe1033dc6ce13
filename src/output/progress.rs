//! A progress bar with ETA for long runs: one observer of the time loop.

use indicatif::{ProgressBar, ProgressStyle};

use crate::dynamics::run::{Observer, RunSummary, Sample};

pub struct ProgressObserver {
    bar: ProgressBar,
    duration_s: f64,
}

impl ProgressObserver {
    /// A bar over `duration_s` of simulated time (hidden when stderr is not a terminal).
    pub fn new(duration_s: f64) -> Self {
        let bar = ProgressBar::new(1000);
        bar.set_style(
            ProgressStyle::with_template("{bar:40} {percent:>3}% simulated {msg} [{elapsed} elapsed, ETA {eta}]")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        Self { bar, duration_s }
    }
}

impl Observer for ProgressObserver {
    fn on_sample(&mut self, sample: &Sample) {
        let done = (1000.0 * sample.t / self.duration_s).clamp(0.0, 1000.0) as u64;
        if done != self.bar.position() {
            self.bar.set_position(done);
            self.bar.set_message(format!("{:.4} s", sample.t));
        }
    }

    fn on_finish(&mut self, _summary: &RunSummary) {
        self.bar.finish_and_clear();
    }
}
