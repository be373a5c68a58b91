//! Pass planning: what each view's pass draws, where, and which of the
//! scene's instances may touch it (by their footprints and the markers'
//! reaches), so that a view rendered as windows costs what its windows
//! hold, not what the scene does.

use nalgebra::Matrix4;

use super::footprint::{self, Footprint};
use super::gpu_types::Instance;
use super::scene::{Mesh, Scene};
use super::{MarkerReach, Renderer, ViewSpec, WindowFidelity, marker_reach, rolling_marker_reach};
use crate::vision::image::{Rect, merge_touching};

impl Renderer {
    /// What each view's pass draws (`None`: the view is not rendered): the
    /// rectangles where the scene is drawn and, in a camera view, the
    /// instances that may touch each (by their [`footprint`]s; the
    /// markers, those that may touch a window, in a pinhole view by their
    /// [`marker_reach`], the bound the tracker renders full views by).
    /// Leaving out an instance that touches no pixel of a rectangle
    /// changes no pixel of it; what is saved is the work of the instances
    /// elsewhere (behind the camera, out of the rectangle), which, repeated
    /// for every rectangle, costs more than the rectangles' pixels on
    /// llvmpipe (and ~7 % of a whole view's rendering). The overview draws
    /// every instance.
    pub(super) fn passes(
        &self,
        scene: &Scene,
        views: &[ViewSpec],
        windows: &[Vec<Rect>],
        fidelity: WindowFidelity,
    ) -> Vec<Option<ViewPass>> {
        let full = Rect::full(self.width, self.height);
        views
            .iter()
            .zip(windows)
            .map(|(spec, rects)| {
                if rects.is_empty() {
                    return None;
                }
                let whole = *rects == [full];
                let everything = |instances| ViewPass {
                    whole,
                    drawn: rects.clone(),
                    markers_only: false,
                    instances,
                    coloured: vec![full],
                };
                let Some(intr) = spec.pinhole else {
                    return Some(everything(None));
                };
                if spec.lens.is_some() {
                    // Where a marker may colour the target is not bounded
                    // here: the whole view.
                    return Some(everything(Some(self.culled(scene, spec, &intr, rects, rects, None))));
                }
                let reaches: Vec<MarkerReach> = scene
                    .spheres
                    .iter()
                    .map(|m| {
                        let (centre, radius) = marker_in_camera(&spec.view, m);
                        match &spec.rolling {
                            None => marker_reach(&centre, radius, &intr),
                            Some(rolling) => rolling_marker_reach(
                                &footprint::moving_point(&spec.view, rolling, m, [0.0; 3]),
                                radius,
                                &intr,
                                &rolling.shutter,
                            ),
                        }
                    })
                    .collect();
                let touching: Vec<bool> = reaches.iter().map(|r| rects.iter().any(|w| r.touches(w))).collect();
                let coloured = reaches
                    .iter()
                    .zip(&touching)
                    .filter(|(_, t)| **t)
                    .filter_map(|(r, _)| r.pixels_in(&full))
                    .collect();
                let markers_only = !whole && fidelity == WindowFidelity::Markers;
                let (drawn, coloured) = if markers_only {
                    let at_markers = rects.iter().flat_map(|w| reaches.iter().filter_map(|r| r.pixels_in(w)));
                    (merge_touching(at_markers.collect()), coloured)
                } else if whole {
                    (rects.clone(), coloured)
                } else {
                    // Every pixel of its windows is drawn, and what its
                    // markers colour outside them is not tracked.
                    (rects.clone(), vec![full])
                };
                let instances = self.culled(scene, spec, &intr, rects, &drawn, Some(touching));
                Some(ViewPass {
                    whole,
                    drawn,
                    markers_only,
                    instances: Some(instances),
                    coloured,
                })
            })
            .collect()
    }

    /// The instances of a camera view with `intr` that may touch each
    /// rectangle of `drawn`, and the markers that may touch a window
    /// (given: `markers`, by their reach; else, through a lens or read by a
    /// rolling shutter, by the footprint of the box around the ball).
    fn culled(
        &self,
        scene: &Scene,
        spec: &ViewSpec,
        intr: &crate::vision::camera::Intrinsics,
        windows: &[Rect],
        drawn: &[Rect],
        markers: Option<Vec<bool>>,
    ) -> ViewInstances {
        let bounds_of = |kind: Mesh| {
            self.meshes
                .iter()
                .find(|m| m.kind == kind)
                .expect("every unit mesh is uploaded")
                .bounds
        };
        // What is drawn lies in this box; an instance whose ball is apart
        // from it needs no footprint (in a pinhole view).
        let around = drawn.iter().copied().reduce(|a, b| a.union(&b));
        let bounds = |instances: &[Instance], b: [[f64; 3]; 2], rects: &[Rect]| -> Vec<Footprint> {
            instances
                .iter()
                .map(|i| match (&spec.rolling, around) {
                    (Some(rolling), _) => {
                        footprint::swept_footprint(&spec.view, intr, spec.lens.as_ref(), rolling, i, b, rects)
                    }
                    (None, Some(r)) if spec.lens.is_none() && footprint::surely_apart(&spec.view, intr, i, b, &r) => {
                        Footprint::nothing()
                    }
                    (None, _) => footprint::footprint(&spec.view, intr, spec.lens.as_ref(), i, b, rects),
                })
                .collect()
        };
        let markers = markers.unwrap_or_else(|| {
            bounds(&scene.spheres, [[-1.0; 3], [1.0; 3]], windows)
                .iter()
                .map(|m| windows.iter().any(|r| m.touches(r)))
                .collect()
        });
        let cubes = bounds(&scene.cubes, bounds_of(Mesh::Cube), drawn);
        let cylinders = bounds(&scene.cylinders, bounds_of(Mesh::CylinderCoarse), drawn);
        ViewInstances {
            rects: drawn
                .iter()
                .map(|rect| RectInstances {
                    cubes: footprint::touching(&cubes, rect),
                    cylinders: footprint::touching(&cylinders, rect),
                })
                .collect(),
            markers,
        }
    }
}

/// A marker instance's centre in the camera frame of `view` (world →
/// camera) and its radius, as `vs_marker` takes them (the unit ball scaled
/// by the radius, in f32 as uploaded).
pub(super) fn marker_in_camera(view: &Matrix4<f64>, marker: &Instance) -> (nalgebra::Vector3<f64>, f64) {
    let centre = (view * marker.to_world([0.0; 3]).push(1.0)).xyz();
    let radius = nalgebra::Vector3::from_fn(|k, _| marker.model[0][k] as f64).norm();
    (centre, radius)
}

/// What one view's pass draws.
pub(super) struct ViewPass {
    /// Rendered whole: cleared, not given a background.
    pub whole: bool,
    /// Where the scene is drawn as in the whole view, each rectangle
    /// scissored: the whole view, its windows, or, where only the markers'
    /// pixels matter, the pixels its markers may cover in them.
    pub drawn: Vec<Rect>,
    /// Drawn to [`WindowFidelity::Markers`]: the rest of its windows is
    /// left grey.
    pub markers_only: bool,
    /// The instances that may touch `drawn` (`None`: every instance, the
    /// overview).
    pub instances: Option<ViewInstances>,
    /// Where the pass may leave a colour that is not grey (boxes of
    /// pixels): the reaches of the markers it draws, or the whole view.
    pub coloured: Vec<Rect>,
}

/// The scene's instances that may touch what a view draws.
pub(super) struct ViewInstances {
    /// Per rectangle drawn.
    pub rects: Vec<RectInstances>,
    /// Whether each marker (index in `Scene::spheres`) may touch a window.
    pub markers: Vec<bool>,
}

/// The scene's cubes and cylinders that may touch one rectangle.
pub(super) struct RectInstances {
    pub cubes: Vec<usize>,
    pub cylinders: Vec<usize>,
}
