#!/usr/bin/env bash
# Re-measures the figures docs/results.md quotes, section by section, into
# $OUT (default /tmp/readme-numbers), and prints each table as docs/results.md
# holds it (scripts/summary-table.py over the sweep's sweep_summary.csv).
#
#   scripts/readme-numbers.sh [SECTION ...]
#   sections: main rbf paths calibration geometry encoders estimators
#             jitter latency rolling lens laws large
#             (default: all; on 2 cores about 6 minutes for the analytic
#             ones together, and for the rendered ones: main 2, paths 30,
#             calibration 4, geometry 4, jitter 5, latency 9, rolling 10,
#             lens 2, laws 18, large 3 minutes)
#
# Every study runs 62 s and is judged over [20, 62] s, the window paper.toml
# declares ([metrics] window = [20.0]): a whole period of both leaders (20.9
# and 41.9 s) after the transient. Noise-free runs are deterministic, so
# they take one seed; noisy ones three (ten for the noise paths).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
bin=target/release/stereoservo
out=${OUT:-/tmp/readme-numbers}
mkdir -p "$out"
table() { python3 scripts/summary-table.py "$@"; }
sweep() { # DIR ARGS... : a fresh 62 s sweep into $out/DIR
    local dir=$out/$1; shift
    rm -rf "$dir"
    "$bin" sweep --quiet --duration 62 --jobs 2 --out "$dir" "$@"
}
run() { # DIR ARGS... : a fresh run into $out/DIR
    local dir=$out/$1; shift
    rm -rf "$dir"
    "$bin" run --quiet --no-mcap --out "$dir" "$@"
}
steady() { # DIR : the run's steady figures per follower
    python3 - "$1" <<'PY'
import json, sys
s = json.load(open(sys.argv[1] + "/summary.json"))
mm = lambda v: "-" if v is None else f"{v * 1e3:.3f}"
print(f"window {s['metrics_window_s']} s, wall {s['timing']['wall_s']:.1f} s ({s['timing']['realtime_factor']:.2f}x)")
for f in s["followers"]:
    print(f"  {f['id']}: final {mm(f['final_containment_error_m'])} mm, steady RMS {mm(f['steady_containment_rms_m'])} "
          f"p95 {mm(f['steady_containment_p95_m'])} max {mm(f['steady_containment_max_m'])} mm, in hull "
          f"{f['steady_time_in_hull']}, true |e| {f['steady_image_error_rms_px']} px, settle {f['image_settling_time_s']} s, "
          f"hull entry {f['hull_entry_time_s']} s, peak tau {f['peak_torque_nm']:.0f}")
PY
}

main() { # the first table (`cargo run --release`), the same run over 62 s, with noise
    run main
    steady "$out/main"
    run main62 --duration 62
    steady "$out/main62"
    run noise1 --duration 62 --noise-px 1
    steady "$out/noise1"
    run pixel8 --duration 62 --pixel-sigma 8
    steady "$out/pixel8"
    # Ten simulated minutes, judged after the first: the steady state does
    # not drift.
    run long --measure analytic --duration 600 --set 'metrics.window=[60.0]'
    steady "$out/long"
}
rbf() { # centre layouts, analytic; one job at a time, for the wall times
    rm -rf "$out/rbf0" "$out/rbf1"
    "$bin" sweep --quiet --duration 62 --jobs 1 --out "$out/rbf0" --measure analytic --seeds 1 \
        --vary controller.rbf_centres=diagonal,grid --vary controller.rbf_nodes=3,4,5,7
    table "$out/rbf0" max_steady_containment_rms_m max_steady_containment_max_m max_peak_torque_nm torque_variation_nm wall_s
    "$bin" sweep --quiet --duration 62 --jobs 1 --out "$out/rbf1" --measure analytic --seeds 5 --noise-px 1 \
        --vary controller.rbf_centres=diagonal,grid --vary controller.rbf_nodes=3,4,5,7
    table "$out/rbf1" max_steady_containment_rms_m max_steady_containment_max_m max_peak_torque_nm torque_variation_nm
    sweep rbf-bounds --measure analytic --seeds 1 --vary controller.law=paper,oracle --vary controller.rbf=true,false
    table "$out/rbf-bounds" max_steady_containment_rms_m max_steady_containment_max_m
}
paths() { # the noise paths taken apart, 1 px, 10 seeds, analytic and rendered
    for measure in analytic rendered; do
        sweep paths-$measure --measure $measure --seeds 10 --noise-px 1 --vary controller.desired=taught,true \
            --vary controller.feedback=measured,true --vary controller.velocity=estimated,exact
        table "$out/paths-$measure" max_steady_containment_rms_m max_steady_containment_max_m \
            rms_steady_image_error_px rms_steady_measured_image_error_px
    done
}
calibration() {
    sweep cal-f --measure analytic --seeds 1 --vary noise.focal_scale=1,0.95,1.05 --vary controller.desired=taught,model
    table "$out/cal-f"
    sweep cal-b --measure analytic --seeds 1 --vary noise.baseline_scale=0.9,1.1 --vary controller.desired=taught,model
    table "$out/cal-b"
    sweep cal-rendered-f --seeds 1 --vary noise.focal_scale=1,0.95,1.05
    table "$out/cal-rendered-f"
    sweep cal-rendered-b --seeds 1 --vary noise.baseline_scale=0.9,1.1
    table "$out/cal-rendered-b"
}
jitter() { # centroid jitter through pixels
    sweep jitter0 --seeds 1 --noise-px 0
    sweep jitter --seeds 3 --noise-px 0.5,1,2,4
    table "$out/jitter0" max_steady_containment_rms_m max_steady_containment_max_m rms_steady_image_error_px max_peak_torque_nm
    table "$out/jitter" max_steady_containment_rms_m max_steady_containment_max_m rms_steady_image_error_px max_peak_torque_nm
}
latency() { # latency x jitter through pixels
    sweep latency0 --seeds 1 --vary noise.latency_frames=0,2,5 --vary noise.centroid_sigma_px=0
    sweep latency --seeds 3 --vary noise.latency_frames=0,2,5 --vary noise.centroid_sigma_px=1,2
    table "$out/latency0"
    table "$out/latency"
    echo "figure: $out/latency/sweep.png"
}
lens() {
    sweep lens --scenario wide_lens --seeds 1 --vary 'noise.assumed_distortion=[-0.28,0.09,0.0008,-0.0005,0.0],[0,0,0,0,0]'
    table "$out/lens"
    sweep lens-analytic --scenario wide_lens --measure analytic --seeds 1 \
        --vary 'noise.assumed_distortion=[-0.28,0.09,0.0008,-0.0005,0.0],[0,0,0,0,0]' --vary noise.principal_point_error=[0,0],[5,0]
    table "$out/lens-analytic"
    sweep lens-none --scenario wide_lens --measure analytic --seeds 1 --vary camera.distortion=[0,0,0,0,0]
    table "$out/lens-none"
}
laws() {
    local laws=paper,smc_integral,computed_torque,pd_gravity,kinematic,oracle
    sweep laws-analytic --measure analytic --seeds 1 --vary controller.law=$laws --vary controller.velocity=estimated,exact
    table "$out/laws-analytic" max_steady_containment_rms_m max_steady_containment_max_m max_peak_torque_nm control_effort
    local static=(--set 'leader.L1.amplitude=[0.0,0.0]' --set 'leader.L2.amplitude=[0.0,0.0]'
        --set 'leader.L3.amplitude=[0.0,0.0]' --set 'plant.disturbance_amplitude=[0.0,0.0]')
    sweep laws-static --measure analytic --seeds 1 --vary controller.law=$laws "${static[@]}"
    table "$out/laws-static" max_steady_containment_rms_m max_steady_containment_max_m
    sweep laws0 --seeds 1 --vary controller.law=$laws --vary noise.centroid_sigma_px=0
    sweep laws --seeds 3 --vary controller.law=$laws --vary noise.centroid_sigma_px=1,2
    for d in laws0 laws; do
        table "$out/$d" max_steady_containment_rms_m max_steady_containment_max_m min_steady_time_in_hull \
            control_effort max_peak_torque_nm
    done
    echo "figure: $out/laws/sweep.png"
}
large() {
    run large-analytic --measure analytic --scenario large --duration 62
    steady "$out/large-analytic"
    run large-rendered --scenario large --duration 62
    steady "$out/large-rendered"
}

geometry() { # kinematic and hand-eye calibration rows, analytic (taught, model) and rendered (taught)
    local geo=(--vary 'noise.link_length_scale=[1.1,1.0],[1.0,0.9],[1.0,1.0]' --vary 'noise.camera_offset_error_m=[0.0,0.0],[0.03,0.0],[0.0,0.03]')
    sweep cal-geometry --measure analytic --seeds 1 "${geo[@]}" --vary controller.desired=taught,model
    table "$out/cal-geometry"
    sweep cal-rendered-geometry --seeds 1 "${geo[@]}"
    table "$out/cal-rendered-geometry"
}
encoders() { # quantized and noisy joint encoders, analytic
    sweep enc-counts --measure analytic --seeds 1 --vary plant.encoder_counts_per_rev=4096,16384,65536,1048576
    table "$out/enc-counts" max_steady_containment_rms_m max_steady_containment_max_m max_peak_torque_nm torque_variation_nm
    sweep enc-noise --measure analytic --seeds 3 --vary plant.encoder_noise_rad=0,1e-4,1e-3
    table "$out/enc-noise" max_steady_containment_rms_m max_steady_containment_max_m max_peak_torque_nm torque_variation_nm
}
estimators() { # the neighbour estimators, analytic, 5 seeds; with latency
    sweep est --measure analytic --seeds 5 --vary controller.estimator=window,kalman,exact --noise-px 0,1,2
    table "$out/est" max_steady_containment_rms_m
    sweep est-ca --measure analytic --seeds 5 --set controller.estimator=kalman \
        --set estimator.motion=constant_acceleration --noise-px 0,1,2
    table "$out/est-ca" max_steady_containment_rms_m
    sweep est-latency0 --measure analytic --seeds 1 --set noise.latency_frames=5 --vary controller.estimator=window,kalman,exact
    table "$out/est-latency0" max_steady_containment_rms_m
    sweep est-latency --measure analytic --seeds 3 --noise-px 1 --set noise.latency_frames=5 --vary controller.estimator=window,kalman
    table "$out/est-latency" max_steady_containment_rms_m
}
rolling() { # the rolling shutter through pixels, noise-free and at 1 px (5 seeds)
    local lines=camera.line_time_s=0.0,15e-6,30e-6,60e-6
    sweep rolling0 --seeds 1 --vary $lines
    table "$out/rolling0" max_steady_containment_rms_m max_steady_containment_max_m
    sweep rolling --seeds 5 --noise-px 1 --vary $lines
    table "$out/rolling" max_steady_containment_rms_m max_steady_containment_max_m
}

sections=("$@")
[ ${#sections[@]} -eq 0 ] && sections=(main rbf paths calibration geometry encoders estimators jitter latency rolling lens laws large)
for s in "${sections[@]}"; do
    echo "== $s"
    "$s"
done
