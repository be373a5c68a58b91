//! `stereoservo check`: validates a scenario and prints the graph
//! analysis (Lemma 1), the containment weights, m_d and what each
//! follower sees at t = 0.

use anyhow::Result;
use clap::Args;

use stereoservo::model::kinematics;
use stereoservo::vision::camera::project_stereo;

use super::ScenarioArgs;

#[derive(Debug, Args)]
pub(super) struct CheckArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
}

pub(super) fn check(args: CheckArgs) -> Result<()> {
    let sc = args.scenario.load(Vec::new())?;
    let m = sc.followers().len();
    let graph = sc.graph();
    println!(
        "scenario `{}` is valid: {} followers, {} leaders, {} edges",
        sc.name(),
        m,
        sc.leaders().len(),
        (0..m).map(|i| graph.neighbours(i).count()).sum::<usize>()
    );
    println!("\ninteraction graph (follower ← what it observes, weight a_ij):");
    for (i, f) in sc.followers().iter().enumerate() {
        let seen: Vec<String> = graph
            .neighbours(i)
            .map(|(j, w)| format!("{} ({w})", sc.robot_id(j)))
            .collect();
        println!("  {:<6} ← {}", f.id, seen.join(", "));
    }
    let (l1, _) = graph.partition();
    let eig = l1.complex_eigenvalues();
    let min_re = eig.iter().map(|c| c.re).fold(f64::INFINITY, f64::min);
    println!(
        "\nL1 ({m}×{m}) eigenvalue real parts ≥ {min_re:.4} > 0: every follower has a leader path (Lemma 1){}",
        if l1 == l1.transpose() {
            "; L1 is symmetric positive definite"
        } else {
            ""
        }
    );
    let w = graph.containment_weights();
    let leader_ids: Vec<&str> = sc.leaders().iter().map(|l| l.id.as_str()).collect();
    println!("\ncontainment weights −L1⁻¹L2 (rows sum to 1):");
    println!(
        "  {:<6} {}",
        "",
        leader_ids.iter().map(|id| format!("{id:>9}")).collect::<String>()
    );
    for (i, f) in sc.followers().iter().enumerate() {
        let row: String = (0..sc.leaders().len()).map(|j| format!("{:>9.5}", w[(i, j)])).collect();
        println!("  {:<6} {row}", f.id);
    }
    let md = sc.desired_features(&sc.stereo());
    println!(
        "\ndesired features m_d = (x1, y, σ) = ({:.3}, {:.3}, {:.3}) px",
        md[0], md[1], md[2]
    );
    println!("\nat t = 0 (exact projection of the marker centres):");
    let stereo = sc.stereo();
    let (arm, intr) = (sc.arm(), sc.intrinsics());
    for (i, f) in sc.followers().iter().enumerate() {
        let cam = kinematics::left_camera_pose(arm, sc.mount(), &f.base, &f.q0);
        for (j, _) in graph.neighbours(i) {
            let p = if j < m {
                kinematics::tip(arm, &sc.followers()[j].base, &sc.followers()[j].q0)
            } else {
                sc.leaders()[j - m].trajectory.tip(0.0)
            };
            let p = nalgebra::Vector3::new(p[0], p[1], sc.marker().height);
            let status = match project_stereo(intr, &stereo, &cam, &p) {
                Ok(o) => format!(
                    "u_L = {:7.2}, u_R = {:7.2}, v = {:7.2}, σ = {:6.2} px",
                    o.x1 + intr.cx,
                    o.x2 + intr.cx,
                    o.y + intr.cy,
                    o.sigma()
                ),
                Err(why) => format!("NOT SEEN: {why}"),
            };
            println!("  {:<6} sees {:<6} {status}", f.id, sc.robot_id(j));
        }
    }
    Ok(())
}
