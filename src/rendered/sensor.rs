//! Sensor effects on the pixels (`[noise]`): image noise (read and shot
//! noise) and motion blur (the average of sub-frames over the exposure).
//! Both alter host copies of the rendered windows, so a run with either
//! reads every frame's windows back and extracts on the CPU. The centroid
//! jitter acts on the observations instead, in the stereo matching.

use super::pipeline::FramePipeline;
use crate::error::Result;
use crate::scenario::Scenario;
use crate::vision::image::{Rect, ViewRgba, ViewWindows};
use crate::vision::noise::{ImageNoise, NoiseKey, Window};
use crate::world::WorldSnapshot;

/// The sensor's effects and the host copies they alter.
pub(super) struct SensorEffects {
    /// The image noise model (its tables).
    noise: ImageNoise,
    /// Frames whose images have been noised: the frame of the next one's
    /// [`NoiseKey`]. Counted when a frame is collected, so that views
    /// rendered again whole the same frame get the same noise.
    noised_frames: u64,
    /// Host copies of the last frame's rendered windows, per view, where
    /// image noise or motion blur alters them.
    host: Vec<ViewWindows>,
    /// Sub-frame accumulator for motion blur, per view and window.
    accumulator: Vec<Vec<Vec<u32>>>,
}

impl SensorEffects {
    pub(super) fn new() -> Self {
        Self {
            noise: ImageNoise::new(),
            noised_frames: 0,
            host: Vec::new(),
            accumulator: Vec::new(),
        }
    }

    /// Copies every rendered view's windows into the host copies.
    pub(super) fn copy(&mut self, views: &[ViewRgba<'_>]) {
        self.host.resize_with(views.len(), ViewWindows::default);
        for (h, v) in self.host.iter_mut().zip(views) {
            if !v.windows.is_empty() {
                h.copy_from(v);
            }
        }
    }

    /// Renders `windows` of a frame as the average of sub-frames over the
    /// exposure into the host copies.
    pub(super) fn render_blurred(
        &mut self,
        frames: &mut FramePipeline,
        scenario: &Scenario,
        world: &WorldSnapshot,
        windows: &[Vec<Rect>],
    ) -> Result<()> {
        let noise = scenario.noise();
        let subframes = noise.blur_subframes;
        for k in 0..subframes {
            // Sub-frame k at t − δ: followers stepped back along q̇, leaders
            // on their trajectories; the cameras move with the followers.
            let delta = noise.exposure_s * (subframes - 1 - k) as f64 / (subframes - 1) as f64;
            let shifted = world.earlier(scenario, delta);
            frames.draw(scenario, &shifted, windows)?;
            frames.start_readback(windows.len());
            let (host, accumulator) = (&mut self.host, &mut self.accumulator);
            frames.finish_readback(|views| {
                if k == 0 {
                    host.resize_with(views.len(), ViewWindows::default);
                    accumulator.resize_with(views.len(), Vec::new);
                }
                for ((view, host), acc) in views.iter().zip(host.iter_mut()).zip(accumulator.iter_mut()) {
                    if view.windows.is_empty() {
                        continue;
                    }
                    if k == 0 {
                        host.copy_from(view);
                        acc.resize_with(host.windows.len(), Vec::new);
                        for (a, (_, rgba)) in acc.iter_mut().zip(&host.windows) {
                            a.clear();
                            a.extend(rgba.iter().map(|&v| v as u32));
                        }
                    } else {
                        for (a, w) in acc.iter_mut().zip(&view.windows) {
                            for (a, &v) in a.iter_mut().zip(w.rows().flatten()) {
                                *a += v as u32;
                            }
                        }
                    }
                }
            })?;
        }
        let n = subframes;
        for ((host, acc), windows) in self.host.iter_mut().zip(&self.accumulator).zip(windows) {
            if windows.is_empty() {
                continue;
            }
            for ((_, rgba), a) in host.windows.iter_mut().zip(acc) {
                for (v, &a) in rgba.iter_mut().zip(a) {
                    *v = ((a + n / 2) / n) as u8;
                }
            }
        }
        Ok(())
    }

    /// The host copies of the views rendered as `windows` as the sensor
    /// measures them, the image noise added (views not rendered have no
    /// windows).
    pub(super) fn measured(&mut self, scenario: &Scenario, windows: &[Vec<Rect>]) -> Vec<ViewRgba<'_>> {
        let noise = scenario.noise();
        if noise.adds_image_noise() {
            for (view, host) in self.host.iter_mut().enumerate() {
                if windows[view].is_empty() {
                    continue;
                }
                let key = NoiseKey {
                    seed: scenario.seed(),
                    frame: self.noised_frames,
                    view: view as u64,
                };
                for (rect, rgba) in &mut host.windows {
                    self.noise.apply(
                        rgba,
                        Window::of(*rect, host.width),
                        noise.pixel_sigma,
                        noise.full_well,
                        key,
                    );
                }
            }
        }
        self.host
            .iter()
            .zip(windows)
            .map(|(h, w)| {
                if w.is_empty() {
                    ViewRgba {
                        width: h.width,
                        height: h.height,
                        windows: Vec::new(),
                    }
                } else {
                    h.view()
                }
            })
            .collect()
    }

    /// Counts the frame being collected: the next is keyed apart.
    pub(super) fn frame_collected(&mut self, scenario: &Scenario) {
        if scenario.noise().adds_image_noise() {
            self.noised_frames += 1;
        }
    }
}
