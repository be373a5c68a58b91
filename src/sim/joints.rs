//! Stage 0 of a control step: every follower's joints read through its
//! encoders ([`crate::model::encoder`]), so that its controller, its
//! camera's pose and its prediction between frames use what it can know
//! of its own arm, while the plant, the metrics and the oracle's ω keep
//! the truth.

use nalgebra::Vector2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::model::encoder::{EncoderParams, filtered_rate, read_angle};

/// One follower's encoders and the rate differentiated from them.
#[derive(Debug, Clone)]
pub(super) struct JointSensor {
    params: EncoderParams,
    /// Draws the angle noise (where there is any): its own stream, so
    /// that encoders leave every other draw of the run as it was.
    noise: Option<(ChaCha8Rng, Normal<f64>)>,
    /// The latest reading and the rate estimate after it.
    reading: Option<Vector2<f64>>,
    rate: Vector2<f64>,
}

/// The first random stream of the encoders' noise (follower i draws from
/// this + i); the lower ones are the measurement's and the frame drops'.
const NOISE_STREAM: u64 = 16;

impl JointSensor {
    /// Follower `index`'s encoders in a run seeded `seed`.
    pub fn new(params: EncoderParams, seed: u64, index: usize) -> Self {
        let noise = (params.noise_rad > 0.0).then(|| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(NOISE_STREAM + index as u64);
            (
                rng,
                Normal::new(0.0, params.noise_rad).expect("validated: a finite std ≥ 0"),
            )
        });
        Self {
            params,
            noise,
            reading: None,
            rate: Vector2::zeros(),
        }
    }

    /// Reads the joints at their true angles `q`, `dt` after the previous
    /// reading (the first finds the arm at rest, as every run starts).
    pub fn read(&mut self, q: &Vector2<f64>, dt: f64) {
        if self.params.exact() {
            return;
        }
        let mut noise = || self.noise.as_mut().map_or(0.0, |(rng, n)| n.sample(rng));
        let reading = Vector2::from_fn(|j, _| read_angle(&self.params, q[j], noise()));
        if let Some(last) = self.reading {
            self.rate = Vector2::from_fn(|j, _| filtered_rate(self.rate[j], last[j], reading[j], dt));
        }
        self.reading = Some(reading);
    }

    /// (q, q̇) as the follower knows them, given the truth: the readings
    /// and their rate, or the truth where the encoders are exact.
    pub fn sensed(&self, q: &Vector2<f64>, qdot: &Vector2<f64>) -> (Vector2<f64>, Vector2<f64>) {
        match self.reading {
            Some(reading) => (reading, self.rate),
            None => (*q, *qdot),
        }
    }
}
