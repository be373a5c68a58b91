//! The sink of a run: everything it writes as it goes (timeseries.csv,
//! run.mcap, frames/; none of them for a caller that wants no files), the
//! time series in memory, the progress bar, the memory record and the
//! interruption check.

use super::csv::{Timeseries, TimeseriesCsv};
use super::frames::FrameWriter;
use super::mcap::McapRecorder;
use super::memory::{MemoryUse, memory_use};
use crate::error::{Error, Result};
use crate::scenario::Scenario;
use crate::sim::{self, MeasurementSet};
use crate::vision::image::Image;
use crate::world::WorldSnapshot;

/// Keeps the first failure of a run; later ones only warn.
pub fn keep(failure: &mut Option<Error>, result: Result<()>) {
    if let Err(e) = result {
        match failure {
            None => *failure = Some(e),
            Some(_) => eprintln!("warning: {e}"),
        }
    }
}

/// Everything a run writes as it goes.
pub struct Outputs<'a> {
    scenario: &'a Scenario,
    csv: Option<TimeseriesCsv>,
    table: Timeseries,
    frames: Option<FrameWriter>,
    mcap: Option<McapRecorder>,
    progress: Option<indicatif::ProgressBar>,
    started: std::time::Instant,
    /// Memory use every simulated minute (a long run must stay flat).
    memory: Vec<(f64, MemoryUse)>,
    next_memory_t: f64,
    interrupted: fn() -> bool,
    /// Hold each sample until the wall clock reaches its simulated time.
    realtime: bool,
}

impl<'a> Outputs<'a> {
    /// A progress bar with `progress` on a terminal; `interrupted` says
    /// when the user asked the run to stop.
    pub fn new(
        scenario: &'a Scenario,
        csv: Option<TimeseriesCsv>,
        frames: Option<FrameWriter>,
        mcap: Option<McapRecorder>,
        progress: bool,
        interrupted: fn() -> bool,
    ) -> Self {
        let progress = (progress && std::io::IsTerminal::is_terminal(&std::io::stderr())).then(|| {
            let bar = indicatif::ProgressBar::new((scenario.duration() * 1000.0) as u64);
            bar.set_style(
                indicatif::ProgressStyle::with_template("{bar:40} t = {pos} / {len} ms simulated  {msg}  ETA {eta}")
                    .expect("a valid template"),
            );
            bar
        });
        Self {
            scenario,
            csv,
            table: Timeseries::new(scenario),
            frames,
            mcap,
            progress,
            started: std::time::Instant::now(),
            memory: Vec::new(),
            next_memory_t: 0.0,
            interrupted,
            realtime: false,
        }
    }

    /// Paced to the wall clock (`--realtime`): the run goes no faster than
    /// real time (a live view of an analytic run, far faster otherwise).
    pub fn paced(mut self, realtime: bool) -> Self {
        self.realtime = realtime;
        self
    }

    /// Finishes every file (the first failure kept in `failure`) and
    /// returns the time series and the memory record, its last entry at
    /// `ended_at_s`.
    pub fn finish(self, failure: &mut Option<Error>, ended_at_s: f64) -> (Timeseries, Vec<(f64, MemoryUse)>) {
        let Self {
            csv,
            table,
            frames,
            mcap,
            progress,
            mut memory,
            ..
        } = self;
        if let Some(bar) = progress {
            bar.finish_and_clear();
        }
        if let Some(csv) = csv {
            keep(failure, csv.finish());
        }
        if let Some(mut f) = frames {
            keep(failure, f.finish());
        }
        if let Some(m) = mcap {
            keep(failure, m.finish());
        }
        if let Some(m) = memory_use() {
            memory.push((ended_at_s, m));
        }
        (table, memory)
    }
}

impl sim::SampleSink for Outputs<'_> {
    fn sample(&mut self, sample: &sim::Sample) -> Result<()> {
        if self.realtime {
            let ahead = sample.t - self.started.elapsed().as_secs_f64();
            if ahead > 0.0 {
                std::thread::sleep(std::time::Duration::from_secs_f64(ahead));
            }
        }
        if sample.t >= self.next_memory_t {
            self.next_memory_t += 60.0;
            if let Some(m) = memory_use() {
                self.memory.push((sample.t, m));
            }
        }
        if let Some(m) = &mut self.mcap {
            m.sample(sample);
        }
        if let Some(bar) = &self.progress {
            let wall = self.started.elapsed().as_secs_f64();
            bar.set_position((sample.t * 1000.0) as u64);
            if wall > 0.0 {
                bar.set_message(format!("{:.2}× real time", sample.t / wall));
            }
        }
        self.table.sample(sample)?;
        match &mut self.csv {
            Some(csv) => csv.sample(sample),
            None => Ok(()),
        }
    }

    fn interrupted(&self) -> bool {
        (self.interrupted)()
    }

    fn event(&mut self, event: &sim::Event) -> Result<()> {
        log::info!(
            "t = {:.3} s {}: {:?} {}",
            event.t,
            event.follower,
            event.kind,
            event.detail
        );
        if let Some(m) = &mut self.mcap {
            m.event(event);
        }
        Ok(())
    }

    fn camera_frame(
        &mut self,
        index: usize,
        world: &WorldSnapshot,
        set: &MeasurementSet,
        images: &[Image],
    ) -> Result<()> {
        if let Some(m) = &mut self.mcap {
            m.camera_frame(index, self.scenario, world, set, images);
        }
        match &mut self.frames {
            Some(f) => f.frame(index, self.scenario, world, images),
            None => Ok(()),
        }
    }
}
