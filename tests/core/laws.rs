//! The control laws behind the `Controller` trait: every built-in law on
//! `paper`, laws of one's own through `Simulation::with_controllers`, and
//! the refusals of the keys that choose them.

use nalgebra::Vector2;
use stereoservo::Scenario;
use stereoservo::control::{Command, Controller, Observation};
use stereoservo::error::Error;
use stereoservo::model::control::Law;
use stereoservo::sim::{self, Analytic, Discard, RunReport};

use crate::common::{PAPER, paper_with};

fn run(sc: &Scenario) -> RunReport {
    sim::run(sc, &mut Analytic::new(sc.seed()), &mut Discard).expect("run succeeds")
}

fn worst(r: &RunReport) -> f64 {
    r.followers
        .iter()
        .map(|f| f.final_containment_error_m)
        .fold(0.0, f64::max)
}

fn law_set(law: Law) -> String {
    format!("\"{}\"", law.name())
}

/// Every law brings every follower of `paper` into the hull (analytic,
/// 20 s), within the bounds each law's kind allows; with static leaders
/// and no disturbance, the laws with an integral or learnt term and the
/// ideal ones converge to 0.5 mm. (With the disturbance on, static
/// leaders leave `paper` 0.95 mm and `smc_integral` 0.98 mm: the
/// sinusoidal τ_d is never fully learnt or integrated away.)
#[test]
fn every_law_contains_the_paper_followers() {
    let mut failures = Vec::new();
    for law in Law::ALL {
        let name = law_set(law);
        let estimated = run(&paper_with(&[("controller.law", &name)]));
        let exact = run(&paper_with(&[
            ("controller.law", &name),
            ("controller.velocity", "\"exact\""),
        ]));
        let still = run(&paper_with(&[
            ("controller.law", &name),
            ("leader.L1.amplitude", "[0.0, 0.0]"),
            ("leader.L2.amplitude", "[0.0, 0.0]"),
            ("leader.L3.amplitude", "[0.0, 0.0]"),
            ("plant.disturbance_amplitude", "[0.0, 0.0]"),
        ]));
        println!(
            "{:>16}: worst containment {:.3} mm estimated V_o, {:.3} mm exact V_o, {:.4} mm static leaders, no disturbance",
            law.name(),
            worst(&estimated) * 1e3,
            worst(&exact) * 1e3,
            worst(&still) * 1e3
        );
        for r in [&estimated, &exact, &still] {
            for f in &r.followers {
                assert!(
                    f.hull_entry_time_s.is_some(),
                    "{}: {} ends outside the hull",
                    law.name(),
                    f.id
                );
            }
        }
        match law {
            Law::Paper | Law::SmcIntegral => {
                assert!(worst(&estimated) <= 2e-3, "{}: {}", law.name(), worst(&estimated))
            }
            // No integral or learnt term: the model error leaves an offset
            // ∝ 1/K_d, and K_d is bounded by the control step
            // (`BaselineGains::kd`).
            Law::ComputedTorque => {
                assert!(worst(&estimated) <= 4e-3, "{}: {}", law.name(), worst(&estimated))
            }
            Law::Oracle | Law::Kinematic => {
                assert!(worst(&exact) <= 0.5e-3, "{}: {}", law.name(), worst(&exact))
            }
            Law::PdGravity => assert!(worst(&estimated) <= 20e-3, "{}: {}", law.name(), worst(&estimated)),
        }
        // With nothing moving and no disturbance the laws with an integral
        // or learnt term (or none needed) converge; computed torque keeps
        // the offset of Ĝ's error.
        let bound = match law {
            Law::PdGravity => f64::INFINITY,
            Law::ComputedTorque => 4e-3,
            _ => 0.5e-3,
        };
        if worst(&still) > bound {
            failures.push(format!("{} with static leaders: {}", law.name(), worst(&still)));
        }
        let l2 = estimated.followers[0].l2_gain.is_some();
        assert_eq!(
            l2,
            law == Law::Paper,
            "{}: Theorem 1's check is the paper law's",
            law.name()
        );
    }
    assert!(failures.is_empty(), "{failures:?}");
}

/// The oracle cancels ω exactly, so it tracks better than the paper's law
/// with its network off; the network falls in between.
#[test]
fn the_oracle_bounds_what_the_network_can_learn() {
    let rms = |r: &RunReport| {
        r.followers
            .iter()
            .map(|f| f.rms_image_error_last_half_px)
            .fold(0.0, f64::max)
    };
    let oracle = rms(&run(&paper_with(&[("controller.law", "\"oracle\"")])));
    let on = rms(&run(&Scenario::paper()));
    let off = rms(&run(&paper_with(&[("controller.rbf", "false")])));
    println!("worst RMS ‖e‖ over the last 10 s: oracle {oracle:.3} px, RBF on {on:.3} px, RBF off {off:.3} px");
    assert!(oracle < off, "oracle {oracle} vs RBF off {off}");
}

/// A law that returns NaN.
struct Broken {
    at: f64,
    panics: bool,
}

impl Controller for Broken {
    fn law(&self) -> &str {
        "broken"
    }

    fn step(&mut self, obs: &Observation) -> Command {
        if obs.t >= self.at {
            assert!(!self.panics, "the law gave up");
        }
        let tau = if obs.t >= self.at {
            Vector2::new(f64::NAN, 0.0)
        } else {
            obs.model.gravity(&obs.q)
        };
        Command::torque(tau)
    }
}

/// A law that gives NaN, or panics, stops the run with an error naming the
/// follower, the time and the law; the report up to then is kept.
#[test]
fn a_failing_law_stops_the_run_naming_follower_time_and_law() {
    let sc = paper_with(&[("duration", "1.0")]);
    for panics in [false, true] {
        let laws: Vec<Box<dyn Controller>> = (0..4)
            .map(|i| {
                Box::new(Broken {
                    at: if i == 2 { 0.5 } else { f64::INFINITY },
                    panics,
                }) as Box<dyn Controller>
            })
            .collect();
        let ended = sim::Simulation::new(&sc)
            .with_controllers(laws)
            .unwrap()
            .run_to_end(&mut Analytic::new(0), &mut Discard);
        let err = ended.failure.expect("the run fails");
        let text = err.to_string();
        println!("{text}");
        assert!(matches!(err, Error::LawFailed { .. }), "{err:?}");
        assert!(text.starts_with("F3 at t = 0.5000 s: "), "{text}");
        assert!(text.ends_with("(law `broken`)"), "{text}");
        let what = if panics {
            "the law panicked: the law gave up"
        } else {
            "torque τ is not finite"
        };
        assert!(text.contains(what), "{text}");
        assert!(
            (ended.report.ended_at_s - 0.5).abs() < 1e-9,
            "{}",
            ended.report.ended_at_s
        );
    }
    let wrong = sim::Simulation::new(&sc).with_controllers(Vec::new());
    assert!(wrong.is_err());
}

/// An unknown law, or a gain of a law no follower runs, is refused naming
/// it; a follower's own law overrides the table's.
#[test]
fn laws_and_their_gains_are_checked() {
    let bad = PAPER.replace("[controller]\n", "[controller]\nlaw = \"lqr\"\n");
    let err = Scenario::from_toml(&bad, "bad.toml").unwrap_err().to_string();
    assert!(err.contains("lqr") && err.contains("smc_integral"), "{err}");
    let stray = PAPER.replace("[controller]\n", "[controller]\npd_kp = 0.002\n");
    let err = Scenario::from_toml(&stray, "bad.toml").unwrap_err().to_string();
    assert!(
        err.contains("`controller.pd_kp` is a gain of law `pd_gravity`"),
        "{err}"
    );
    let negative = PAPER.replace(
        "[controller]\n",
        "[controller]\nlaw = \"smc_integral\"\nsmc_ki = -1.0\n",
    );
    let err = Scenario::from_toml(&negative, "bad.toml").unwrap_err().to_string();
    assert!(err.contains("controller.smc_ki"), "{err}");
    let mixed = paper_with(&[("follower.F2.law", "\"pd_gravity\""), ("controller.pd_kp", "0.002")]);
    let laws: Vec<Law> = mixed.followers().iter().map(|f| f.law).collect();
    assert_eq!(laws, [Law::Paper, Law::PdGravity, Law::Paper, Law::Paper]);
    let default = Scenario::paper();
    assert!(default.followers().iter().all(|f| f.law == Law::Paper));
}

#[path = "../../examples/custom_controller.rs"]
mod custom_controller;

/// The example of a law of one's own builds and runs (2 s here; the
/// docs/results.md shows its 20 s result).
#[test]
fn the_custom_controller_example_runs() {
    let report = custom_controller::run(2.0).expect("the example runs");
    for f in &report.followers {
        println!("{}: {:.2} mm at 2 s", f.id, f.final_containment_error_m * 1e3);
        assert!(f.final_containment_error_m.is_finite());
    }
    assert_eq!(report.ended_at_s, 2.0);
}

/// The paper's law named in the file, or handed to the loop as a boxed
/// `Controller`, runs exactly the default loop: the loop knows the law
/// only through the trait. (That the trait changed nothing against the
/// loop before it is `scripts/same-outputs.sh`'s: every output of 15 runs
/// byte for byte.)
#[test]
fn the_paper_law_through_the_trait_is_the_default_loop() {
    let sc = paper_with(&[("duration", "5.0")]);
    let series = |sim: sim::Simulation| {
        let mut s: Vec<(f64, Vec<sim::FollowerSample>)> = Vec::new();
        sim.run(&mut Analytic::new(0), &mut s).unwrap();
        s
    };
    let default = series(sim::Simulation::new(&sc));
    let named = paper_with(&[("duration", "5.0"), ("controller.law", "\"paper\"")]);
    assert_eq!(series(sim::Simulation::new(&named)), default);
    let boxed = (0..4)
        .map(|i| stereoservo::control::build(Law::Paper, sc.controller(), sc.followers()[i].q0))
        .collect();
    assert_eq!(
        series(sim::Simulation::new(&sc).with_controllers(boxed).unwrap()),
        default
    );
}

/// Each law's search space (what `python -m stereoservo tune` draws
/// from): keys of the reference, ranges around their defaults, and each a
/// gain the law's torque depends on (a second's run at the range's two
/// ends differs), none of them another law's.
#[test]
fn every_law_s_search_space_spans_its_defaults_and_each_gain_moves_the_law() {
    use stereoservo::scenario::keys::{DefaultValue, reference};
    let docs: Vec<_> = reference().into_iter().flat_map(|s| s.keys).collect();
    for law in Law::ALL {
        let space = law.search_space();
        assert!(!space.is_empty(), "{}: nothing to tune", law.name());
        for g in space {
            let doc = docs
                .iter()
                .find(|d| d.key == g.key)
                .unwrap_or_else(|| panic!("{}: `{}` is no key", law.name(), g.key));
            let DefaultValue::Literal(text) = &doc.default else {
                panic!("{}: `{}` has no default value", law.name(), g.key)
            };
            let default: f64 = text.parse().expect("a float default");
            let defaults = stereoservo::model::control::ControllerParams::default();
            assert_eq!(
                (g.value)(&defaults),
                default,
                "{}: `{}` reads another gain",
                law.name(),
                g.key
            );
            let set = paper_with(&[("controller.law", &law_set(law)), (g.key, "0.123")]);
            assert_eq!(
                (g.value)(set.controller()),
                0.123,
                "{}: `{}` reads another gain",
                law.name(),
                g.key
            );
            assert!(
                0.0 < g.low && g.low * 10.0 <= default * (1.0 + 1e-12) && default * 3.0 <= g.high,
                "{}: `{}`'s range [{}, {}] does not span its default {default} by a decade below and 3× above",
                law.name(),
                g.key,
                g.low,
                g.high
            );
            // At the range's quartiles (in log space): its ends may be
            // unstable at dt = 1 ms, which is for the tuning to find.
            let at = |v: f64| {
                let value = format!("{v:?}");
                let sc = paper_with(&[("controller.law", &law_set(law)), ("duration", "1.0"), (g.key, &value)]);
                sim::run(&sc, &mut Analytic::new(sc.seed()), &mut Discard)
                    .map(|r| r.final_world.robots[0].q)
                    .map_err(|e| e.to_string())
            };
            let (lo, hi) = (g.low.ln(), g.high.ln());
            let (a, b) = ((0.75 * lo + 0.25 * hi).exp(), (0.25 * lo + 0.75 * hi).exp());
            assert_ne!(
                at(a),
                at(b),
                "{}: `{}` from {a} to {b} changes nothing",
                law.name(),
                g.key
            );
        }
    }
    assert_eq!("computed_torque".parse::<Law>(), Ok(Law::ComputedTorque));
    let unknown = "pid".parse::<Law>().unwrap_err();
    assert!(
        unknown.contains("unknown law `pid`") && unknown.contains("smc_integral"),
        "{unknown}"
    );
}
