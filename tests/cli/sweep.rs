//! `stereoservo sweep`: shards that merge into the whole sweep, refused
//! requests, and `--set` on the swept scenario.

use crate::common::stereoservo;

/// Rows without the wall-time column, which differs from run to run.
fn rows_without_wall_time(path: &std::path::Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| {
            let mut f: Vec<&str> = l.split(',').collect();
            f.remove(7);
            f.join(",")
        })
        .collect()
}

#[test]
fn sharded_sweeps_merge_into_the_whole_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n);
    let base = [
        "sweep",
        "--measure",
        "analytic",
        "--noise-px",
        "0,1,2",
        "--seeds",
        "2",
        "--duration",
        "2",
        "--quiet",
    ];
    let whole = stereoservo(&[&base[..], &["--out", d("whole").to_str().unwrap()]].concat());
    assert!(whole.status.success(), "{}", String::from_utf8_lossy(&whole.stderr));
    for i in 1..=2 {
        let shard = format!("{i}/2");
        let o = stereoservo(&[&base[..], &["--shard", &shard, "--out", d("shards").to_str().unwrap()]].concat());
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let a = d("shards").join("sweep_shard_1_of_2.csv");
    let b = d("shards").join("sweep_shard_2_of_2.csv");
    assert_eq!(
        rows_without_wall_time(&a).len(),
        1 + 3,
        "shard 1 holds half of the 6 runs"
    );
    let o = stereoservo(&[
        "sweep",
        "merge",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "--out",
        d("merged").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        rows_without_wall_time(&d("merged").join("sweep.csv")),
        rows_without_wall_time(&d("whole").join("sweep.csv"))
    );
    assert!(d("merged").join("sweep.png").exists() && d("whole").join("sweep.png").exists());
    // The same shard twice is refused.
    let o = stereoservo(&[
        "sweep",
        "merge",
        a.to_str().unwrap(),
        a.to_str().unwrap(),
        "--out",
        d("bad").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("is also in"));
}

#[test]
fn bad_sweep_requests_exit_2() {
    for args in [
        vec!["sweep", "--measure", "analytic", "--noise-px", "0,-1", "--seeds", "1"],
        vec!["sweep", "--measure", "analytic", "--noise-px", "0,1", "--seeds", "0"],
        vec!["sweep", "--measure", "analytic", "--noise-px", "0,1", "--shard", "3/2"],
        vec!["sweep", "--measure", "analytic", "--pixel-sigma", "0,4"],
        vec!["sweep", "--measure", "analytic"],
    ] {
        let o = stereoservo(&args);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
}
