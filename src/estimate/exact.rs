//! `exact`: the neighbour's true velocity when the frame was taken (an
//! oracle, for studies of the law; `[controller] velocity = "exact"` is
//! the same), with the measured point as taken, held while the neighbour
//! is lost (velocity zero, as `window`'s).

use super::{Estimate, Estimator, Fix, Truth};
use crate::model::kinematics::CameraPose;

/// The `exact` estimator of one neighbour.
#[derive(Debug, Clone, Default)]
pub struct Exact {
    held: Option<Estimate>,
}

impl Estimator for Exact {
    fn name(&self) -> &str {
        "exact"
    }

    fn needs_truth(&self) -> bool {
        true
    }

    fn measured(&mut self, fix: &Fix, truth: Option<&Truth>) {
        let v = truth.expect("the loop hands `exact` the truth").velocity;
        self.held = Some(Estimate::held(fix, v));
    }

    fn missed(&mut self, _t: f64) {
        if let Some(held) = &mut self.held {
            held.standing_still();
        }
    }

    fn estimate(&mut self, _t: f64, _pose: &CameraPose) -> Option<Estimate> {
        self.held
    }
}
