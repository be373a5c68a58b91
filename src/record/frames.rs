//! Image sequences: `frames/F1_left_000000.png`, …, `overview_000000.png`,
//! numbered consecutively (ffmpeg's `%06d`), every Nth camera frame. PNG
//! encoding runs on a background thread so the loop does not wait on it.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

use crate::error::{Error, Result};
use crate::render::{GpuContext, Renderer, Scene, overview_camera};
use crate::scenario::Scenario;
use crate::vision::image::Image;
use crate::world::WorldSnapshot;

/// A PNG to write: where, and what.
type Job = (PathBuf, Image);

/// Writes the frames of a run.
pub struct FrameWriter {
    dir: PathBuf,
    every: usize,
    written: usize,
    names: Vec<String>,
    /// The process's GPU context (the measurement's), and the overview's
    /// own renderer: the measurement's is sized for the cameras.
    ctx: Arc<GpuContext>,
    overview: Renderer,
    queue: Option<SyncSender<Job>>,
    worker: Option<JoinHandle<Result<()>>>,
}

impl FrameWriter {
    /// Frames go to `dir` (created), one in `every` camera frames; the
    /// overviews are drawn on `ctx`.
    pub fn new(ctx: Arc<GpuContext>, dir: &Path, scenario: &Scenario, every: usize) -> Result<Self> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let opts = scenario.render();
        let overview = Renderer::new(&ctx, opts.overview_width, opts.overview_height, 1, opts)?;
        let names = scenario
            .followers()
            .iter()
            .flat_map(|f| [format!("{}_left", f.id), format!("{}_right", f.id)])
            .collect();
        // A few frames in flight at most: memory stays bounded if the disk
        // is slower than the loop.
        let (tx, rx): (SyncSender<Job>, Receiver<Job>) = sync_channel(32);
        let worker = std::thread::spawn(move || {
            for (path, image) in rx {
                super::png::write_png(&path, &image)?;
            }
            Ok(())
        });
        Ok(Self {
            dir: dir.to_path_buf(),
            every: every.max(1),
            written: 0,
            names,
            ctx,
            overview,
            queue: Some(tx),
            worker: Some(worker),
        })
    }

    /// Queues this camera frame's views and an overview, if it is due.
    pub fn frame(&mut self, index: usize, scenario: &Scenario, world: &WorldSnapshot, images: &[Image]) -> Result<()> {
        if !index.is_multiple_of(self.every) {
            return Ok(());
        }
        let k = self.written;
        self.written += 1;
        let scene = Scene::from_world(scenario, world);
        let camera = overview_camera(scenario, world);
        let scene = scene.with_overview_overlay(scenario, world, camera.pixel_size() * 2.0);
        let top = self.overview.render(&self.ctx, &scene, &[camera.view_spec()])?[0].clone();
        let mut items: Vec<(PathBuf, Image)> = images
            .iter()
            .zip(&self.names)
            .map(|(img, name)| (self.dir.join(format!("{name}_{k:06}.png")), img.clone()))
            .collect();
        items.push((self.dir.join(format!("overview_{k:06}.png")), top));
        for item in items {
            let sent = self.queue.as_ref().map(|q| q.send(item));
            if !matches!(sent, Some(Ok(()))) {
                // The writer stopped: its error says why.
                return self.finish();
            }
        }
        Ok(())
    }

    /// Waits for every queued PNG; returns the first write error.
    pub fn finish(&mut self) -> Result<()> {
        self.queue.take();
        match self.worker.take().map(|w| w.join()) {
            Some(Ok(result)) => result,
            Some(Err(_)) => Err(Error::Gpu("the frame writer thread panicked".into())),
            None => Ok(()),
        }
    }
}

impl Drop for FrameWriter {
    fn drop(&mut self) {
        let _ = self.finish();
    }
}
