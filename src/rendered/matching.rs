//! Stereo matching: each follower's left and right blobs of every marker
//! it measures (its neighbours' and its own) paired into an observation
//! (x1, x2, y), each view's centroid jittered first (as a sensor's error
//! is, so the row check and the area test see it). Every loss is checked against
//! the true scene (`vision::truth`) so that a user can tell an occlusion
//! from an extractor failure.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::model::stereo::StereoObservation;
use crate::scenario::Scenario;
use crate::sim::{MeasurementSet, NeighbourMeasurement, OwnMarker};
use crate::vision::camera::{Intrinsics, NotSeen};
use crate::vision::extract::Blob;
use crate::vision::noise::{CentroidJitter, ViewJitter};
use crate::vision::stereo_match::{MatchParams, match_pair};
use crate::vision::truth::loss_cause;
use crate::world::WorldSnapshot;

/// The matcher and the centroid jitter's random streams.
pub(super) struct StereoMatching {
    /// The matcher's tolerances without jitter.
    params: MatchParams,
    jitter: CentroidJitter,
    /// Centroid jitter of the neighbours' observations.
    jitter_rng: ChaCha8Rng,
    /// Centroid jitter of the own markers, a stream of its own so that the
    /// neighbours' draws do not depend on whether the own marker is seen.
    own_jitter_rng: ChaCha8Rng,
}

impl StereoMatching {
    pub(super) fn new(scenario: &Scenario) -> Self {
        let mut jitter_rng = ChaCha8Rng::seed_from_u64(scenario.seed());
        jitter_rng.set_stream(1);
        let mut own_jitter_rng = ChaCha8Rng::seed_from_u64(scenario.seed());
        own_jitter_rng.set_stream(4);
        Self {
            params: MatchParams::default(),
            jitter: scenario.centroid_jitter(),
            jitter_rng,
            own_jitter_rng,
        }
    }

    /// The measurements of `world`'s frame from its `blobs` (per view),
    /// triangulated with the `believed` intrinsics, with the ground truth
    /// of every loss.
    pub(super) fn matched(
        &mut self,
        scenario: &Scenario,
        world: &WorldSnapshot,
        blobs: &[Vec<Blob>],
        believed: &Intrinsics,
    ) -> MeasurementSet {
        let intr = *scenario.intrinsics();
        let stereo = scenario.belief().stereo;
        let radius = scenario.marker().radius;
        let baseline = scenario.mount().baseline;
        let matcher = |left: Option<&Blob>, right: Option<&Blob>, params: &MatchParams| {
            match_pair(left, right, believed, &stereo, radius, params)
        };
        let followers = (0..scenario.followers().len())
            .map(|i| {
                let find = |view: usize, j: usize| blobs[view].iter().find(|b| b.robot == j);
                scenario
                    .graph()
                    .neighbours(i)
                    .map(|(j, _)| {
                        let observation = jittered_match(
                            [find(2 * i, j), find(2 * i + 1, j)],
                            &self.jitter,
                            &mut self.jitter_rng,
                            matcher,
                            &self.params,
                        );
                        let ground_truth = observation
                            .is_err()
                            .then(|| loss_cause(&intr, baseline, radius, &world.cameras[i], &world.markers(), j));
                        NeighbourMeasurement {
                            robot: j,
                            observation,
                            ground_truth,
                        }
                    })
                    .collect()
            })
            .collect();
        let own = (0..scenario.followers().len())
            .map(|i| {
                let find = |view: usize| blobs[view].iter().find(|b| b.robot == i);
                let (left, right) = (find(2 * i), find(2 * i + 1));
                let observation = jittered_match(
                    [left, right],
                    &self.jitter,
                    &mut self.own_jitter_rng,
                    matcher,
                    &self.params,
                )
                .ok()?;
                Some(OwnMarker {
                    observation,
                    area_px: Some([left?.area_px, right?.area_px]),
                })
            })
            .collect();
        MeasurementSet {
            t: world.t,
            followers,
            own,
        }
    }
}

/// `pair` matched by `matcher` after each view's blob centre is jittered
/// (a left and a right draw from `rng` whenever both blobs were found), the
/// row check widened to the jitter ([`MatchParams::for_jitter`]).
fn jittered_match(
    pair: [Option<&Blob>; 2],
    jitter: &CentroidJitter,
    rng: &mut ChaCha8Rng,
    matcher: impl Fn(Option<&Blob>, Option<&Blob>, &MatchParams) -> Result<StereoObservation, NotSeen>,
    params: &MatchParams,
) -> Result<StereoObservation, NotSeen> {
    let [Some(left), Some(right)] = pair else {
        return matcher(pair[0], pair[1], params);
    };
    if !jitter.is_on() {
        return matcher(Some(left), Some(right), params);
    }
    let [jl, jr] = jitter.draw([left.area_px, right.area_px], rng);
    let moved = |b: &Blob, j: ViewJitter| Blob {
        u: b.u + j.du,
        v: b.v + j.dv,
        ..*b
    };
    matcher(
        Some(&moved(left, jl)),
        Some(&moved(right, jr)),
        &params.for_jitter(jl.sigma_px, jr.sigma_px),
    )
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;

    use super::*;
    use crate::vision::camera::sphere_image;

    /// The blob the extractor gives of a marker on the left camera's axis
    /// `depth` m away, in both views of `paper`'s rig.
    fn blobs(sc: &Scenario, depth: f64) -> [Blob; 2] {
        let intr = sc.intrinsics();
        let b = sc.mount().baseline;
        [0.0, b].map(|x| {
            let centre = Vector3::new(-x, 0.0, depth);
            let img = sphere_image(intr, &centre, sc.marker().radius).unwrap();
            Blob {
                robot: 1,
                area_px: img.area(),
                u: intr.cx + intr.focal_px * centre[0] / depth,
                v: intr.cy,
                centroid_u: 0.0,
                centroid_v: 0.0,
                bbox: [0, 0, 1, 1],
                touches_border: false,
                rejected_components: 0,
            }
        })
    }

    /// The std of x1 and of y over 1000 jittered matches, and how many
    /// matched.
    fn scatter(sc: &Scenario, depth: f64) -> (f64, f64, usize) {
        let [left, right] = blobs(sc, depth);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let stereo = sc.stereo();
        let (r, intr) = (sc.marker().radius, *sc.intrinsics());
        let obs: Vec<StereoObservation> = (0..1000)
            .filter_map(|_| {
                jittered_match(
                    [Some(&left), Some(&right)],
                    &sc.centroid_jitter(),
                    &mut rng,
                    |left, right, params| match_pair(left, right, &intr, &stereo, r, params),
                    &MatchParams::default(),
                )
                .ok()
            })
            .collect();
        let std = |f: &dyn Fn(&StereoObservation) -> f64| {
            let mean = obs.iter().map(f).sum::<f64>() / obs.len() as f64;
            (obs.iter().map(|o| (f(o) - mean).powi(2)).sum::<f64>() / (obs.len() - 1) as f64).sqrt()
        };
        (std(&|o| o.x1), std(&|o| o.y), obs.len())
    }

    #[test]
    fn area_scaled_jitter_doubles_at_twice_the_reference_distance() {
        let paper = Scenario::paper();
        let sc = paper
            .with_set("noise.centroid_sigma_px", "0.5")
            .unwrap()
            .with_set("noise.centroid_sigma_model", "\"area\"")
            .unwrap();
        let d = sc.noise().centroid_sigma_distance_m;
        let (at_reference, _, n0) = scatter(&sc, d);
        let (at_twice, y_twice, n1) = scatter(&sc, 2.0 * d);
        // The row check, widened, refuses none; the area test, whose
        // expected area comes from the jittered disparity, a few at 1 m.
        assert!(n0 == 1000 && n1 >= 990, "matched {n0} and {n1} of 1000");
        assert!(
            (at_reference / 0.5 - 1.0).abs() < 0.1,
            "at the reference: σ {at_reference:.3} px"
        );
        assert!(
            (at_twice / 1.0 - 1.0).abs() < 0.1,
            "at twice the distance: σ {at_twice:.3} px"
        );
        // y is the mean of the two rows.
        let y_expected = 1.0 / std::f64::consts::SQRT_2;
        assert!((y_twice / y_expected - 1.0).abs() < 0.1, "y: σ {y_twice:.3} px");
        // The constant model ignores the distance.
        let constant = sc.with_set("noise.centroid_sigma_model", "\"constant\"").unwrap();
        let (far, _, _) = scatter(&constant, 2.0 * d);
        assert!(
            (far / 0.5 - 1.0).abs() < 0.1,
            "constant at twice the distance: σ {far:.3} px"
        );
    }

    #[test]
    fn a_bad_sigma_model_or_reference_distance_is_refused_naming_the_key() {
        let paper = Scenario::paper();
        let err = paper
            .with_set("noise.centroid_sigma_model", "\"areal\"")
            .unwrap_err()
            .to_string();
        assert!(err.contains("centroid_sigma_model") && err.contains("area"), "{err}");
        let err = paper
            .with_set("noise.centroid_sigma_distance_m", "0.001")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("noise.centroid_sigma_distance_m") && err.contains("marker.radius"),
            "{err}"
        );
    }
}
