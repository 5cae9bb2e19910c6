//! Progress on stderr: a bar on a terminal, plain lines otherwise, for the run and for long
//! library work (building the exemplar set).

use std::io::IsTerminal as _;
use std::sync::atomic::{AtomicBool, Ordering};

use ecpf::run::{FrameRecord, FrameSink, RunSummary};

/// How often plain progress lines are printed when stderr is not a terminal, s.
pub(super) const PROGRESS_LINE_EVERY_S: f64 = 5.0;

/// The run's progress on stderr: a bar with frame, fps and the running error on a terminal;
/// otherwise a line after the first frame and then every [`PROGRESS_LINE_EVERY_S`].
pub(super) struct RunProgress {
    pub(super) bar: Option<indicatif::ProgressBar>,
    pub(super) total: usize,
    pub(super) done: usize,
    pub(super) start: std::time::Instant,
    pub(super) last_line: Option<std::time::Instant>,
    pub(super) error_sum: f64,
    pub(super) error_count: usize,
}

impl RunProgress {
    pub(super) fn new(frames: usize, terminal: bool) -> Self {
        let bar = terminal.then(|| {
            let bar = indicatif::ProgressBar::new(frames as u64);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:32} {pos}/{len} frames  {msg}  [{elapsed_precise}, {eta} left]",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            bar
        });
        if bar.is_none() {
            eprintln!("tracking {frames} frames");
        }
        Self {
            bar,
            total: frames,
            done: 0,
            start: std::time::Instant::now(),
            last_line: None,
            error_sum: 0.0,
            error_count: 0,
        }
    }
}

impl FrameSink for RunProgress {
    fn frame(&mut self, record: &FrameRecord<'_>) -> ecpf::Result<()> {
        if let Some(e) = record.error.and_then(|e| e.error_mm) {
            self.error_sum += e;
            self.error_count += 1;
        }
        if self.done == 0 {
            // The clock starts with the first frame, after the exemplars have loaded.
            self.start = std::time::Instant::now();
        }
        self.done += 1;
        let fps = (self.done - 1) as f64 / self.start.elapsed().as_secs_f64().max(1e-9);
        let error = if self.error_count > 0 {
            format!(
                ", mean error {:.0} mm",
                self.error_sum / self.error_count as f64
            )
        } else {
            String::new()
        };
        match &self.bar {
            Some(bar) => {
                bar.set_message(format!("frame {}  {fps:.1} fps{error}", record.number));
                bar.inc(1);
            }
            None => {
                let due = self
                    .last_line
                    .is_none_or(|t| t.elapsed().as_secs_f64() >= PROGRESS_LINE_EVERY_S);
                if due {
                    let left = if self.done > 1 {
                        let left_s = (self.total - self.done) as f64 / fps.max(1e-9);
                        format!(", about {left_s:.0} s left")
                    } else {
                        String::new()
                    };
                    eprintln!(
                        "frame {} ({} of {}){}{error}{left}",
                        record.number,
                        self.done,
                        self.total,
                        if self.done > 1 {
                            format!(", {fps:.1} frames/s")
                        } else {
                            String::new()
                        }
                    );
                    self.last_line = Some(std::time::Instant::now());
                }
            }
        }
        Ok(())
    }

    fn finish(&mut self, _summary: &RunSummary) -> ecpf::Result<()> {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
        Ok(())
    }
}

/// Long library work (building the exemplar set) on stderr: a bar per stage on a terminal,
/// otherwise a line when a stage starts and every [`PROGRESS_LINE_EVERY_S`] with the share
/// done and about how long is left. Stops the work when Ctrl-C sets `stop`.
pub(super) struct WorkProgress {
    pub(super) stop: &'static AtomicBool,
    pub(super) quiet: bool,
    pub(super) state: std::sync::Mutex<WorkState>,
}

pub(super) struct WorkState {
    pub(super) bar: Option<indicatif::ProgressBar>,
    pub(super) what: String,
    pub(super) total: usize,
    pub(super) done: usize,
    pub(super) started: std::time::Instant,
    pub(super) last_line: std::time::Instant,
}

impl WorkProgress {
    pub(super) fn new(stop: &'static AtomicBool, quiet: bool) -> Self {
        let now = std::time::Instant::now();
        Self {
            stop,
            quiet,
            state: std::sync::Mutex::new(WorkState {
                bar: None,
                what: String::new(),
                total: 0,
                done: 0,
                started: now,
                last_line: now,
            }),
        }
    }

    pub(super) fn state(&self) -> std::sync::MutexGuard<'_, WorkState> {
        self.state
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Clears the last bar.
    pub(super) fn done(&self) {
        if let Some(bar) = self.state().bar.take() {
            bar.finish_and_clear();
        }
    }
}

impl ecpf::Progress for WorkProgress {
    fn stage(&self, what: &str, total: usize) {
        if self.quiet {
            return;
        }
        let mut st = self.state();
        if let Some(bar) = st.bar.take() {
            bar.finish_and_clear();
        }
        let now = std::time::Instant::now();
        st.what = what.to_string();
        st.total = total;
        st.done = 0;
        st.started = now;
        st.last_line = now;
        if std::io::stderr().is_terminal() {
            let bar = indicatif::ProgressBar::new(total as u64);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{msg} {bar:32} {percent:>3} %  [{elapsed_precise}, {eta} left]",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            bar.set_message(what.to_string());
            st.bar = Some(bar);
        } else {
            eprintln!("  {what}");
        }
    }

    fn advance(&self, steps: usize) {
        if self.quiet {
            return;
        }
        let mut st = self.state();
        st.done += steps;
        if let Some(bar) = &st.bar {
            bar.inc(steps as u64);
            return;
        }
        if st.last_line.elapsed().as_secs_f64() >= PROGRESS_LINE_EVERY_S && st.total > 0 {
            let share = st.done as f64 / st.total as f64;
            let elapsed = st.started.elapsed().as_secs_f64();
            let left = if share > 0.0 {
                format!(", about {:.0} s left", elapsed * (1.0 - share) / share)
            } else {
                String::new()
            };
            eprintln!(
                "  {}: {:.0} % ({elapsed:.0} s{left})",
                st.what,
                100.0 * share.min(1.0)
            );
            st.last_line = std::time::Instant::now();
        }
    }

    fn cancelled(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
}
