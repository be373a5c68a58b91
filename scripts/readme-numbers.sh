#!/usr/bin/env bash
# Re-measures the figures README.md quotes, section by section, into
# $OUT (default /tmp/readme-numbers). Each section prints what the README
# table or sentence holds; compare and update by hand.
#
#   scripts/readme-numbers.sh [SECTION ...]
#   sections: main noise analytic rbf calibration torque large jitter latency
#             (default: all; `latency` and `jitter` take ~8 and ~5 minutes
#             on 2 cores, the rest about 4 together)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
bin=target/release/stereoservo
out=${OUT:-/tmp/readme-numbers}
mkdir -p "$out"
summ() { python3 scripts/summarise.py "$@"; }
run() { # DIR ARGS... : a fresh run into $out/DIR
    local dir=$out/$1; shift
    rm -rf "$dir"
    "$bin" run --quiet --out "$dir" "$@"
}
sweep_table() { # DIR : the sweep's rows, worst containment in mm
    python3 - "$1" <<'PY'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1] + "/sweep.csv")))
keys = [k for k in rows[0] if k not in ("seed",) and k.split(".")[0] in ("noise", "controller", "plant", "camera", "duration", "seed")]
for r in rows:
    head = " ".join(f"{k}={r[k]}" for k in list(r)[: list(r).index("seed")])
    mm = float(r["max_final_containment_error_m"] or "nan") * 1e3
    print(f"{head} seed={r['seed']} {r['status']}: worst {mm:.2f} mm, last hull entry {r['max_hull_entry_time_s']} s, "
          f"rms e {float(r['rms_image_error_px']):.2f} px, settle {r['max_image_settling_time_s'] or '-'} s, "
          f"peak tau {float(r['max_peak_torque_nm']):.0f}, wall {float(r['wall_s']):.1f} s")
PY
}

main() { # the first table and "Numbers": `cargo run --release`
    run main --no-mcap
    summ "paper rendered 20 s" "$out/main"
}
noise() {
    run noise1 --no-mcap --noise-px 1 --duration 10
    run pixel8 --no-mcap --pixel-sigma 8 --duration 10
    summ "rendered --noise-px 1, 10 s" "$out/noise1" "rendered --pixel-sigma 8, 10 s" "$out/pixel8"
}
vs_sweep() { # MEASURE: 1 px of jitter, 20 s, 3 seeds
    rm -rf "$out/vs-$1"
    "$bin" sweep --quiet --out "$out/vs-$1" --measure "$1" --noise-px 1 --seeds 3 --duration 20 --jobs 2
    echo "$1 at 1 px, 20 s:"
    sweep_table "$out/vs-$1"
}
analytic() {
    run analytic --no-mcap --measure analytic
    run analytic-norbf --no-mcap --measure analytic --no-rbf
    summ "analytic" "$out/analytic" "analytic --no-rbf" "$out/analytic-norbf"
    vs_sweep analytic
    vs_sweep rendered
}
rbf() {
    for c in diagonal grid; do
        run rbf-$c --no-mcap --measure analytic --set controller.rbf_centres=$c
        run rbf-$c-off --no-mcap --measure analytic --set controller.rbf_centres=$c --no-rbf
        summ "$c on" "$out/rbf-$c" "$c off" "$out/rbf-$c-off"
    done
}
calibration() {
    for v in focal_scale=0.95 focal_scale=1.05 baseline_scale=0.9 baseline_scale=1.1; do
        for d in taught model; do
            run cal-$v-$d --no-mcap --measure analytic --set noise.$v --set controller.desired=$d
            summ "analytic $v $d" "$out/cal-$v-$d"
        done
    done
    rm -rf "$out/cal-rendered"
    "$bin" sweep --quiet --out "$out/cal-rendered" --vary noise.focal_scale=0.95,1.05 --seeds 1 --duration 10 --jobs 2
    sweep_table "$out/cal-rendered"
    rm -rf "$out/cal-rendered-b"
    "$bin" sweep --quiet --out "$out/cal-rendered-b" --vary noise.baseline_scale=0.9,1.1 --seeds 1 --duration 10 --jobs 2
    sweep_table "$out/cal-rendered-b"
}
torque() { # accel_filter_s: raw (0) against the default, 0 / 1 px, dt 1 / 0.5 ms
    for dt in 0.001 0.0005; do
        for px in 0 1; do
            for f in 0 default; do
                local set=(--set dt=$dt)
                [ "$f" = 0 ] && set+=(--set controller.accel_filter_s=0)
                run tau-$dt-$px-$f --no-mcap --measure analytic --noise-px $px "${set[@]}"
                echo -n "dt $dt, $px px, accel_filter_s $f: "
                python3 scripts/tau-std.py "$out/tau-$dt-$px-$f"
                summ "  " "$out/tau-$dt-$px-$f" | sed -n 1p
            done
        done
    done
    run tau-limit --no-mcap --measure analytic --set plant.torque_limit=40
    summ "torque_limit 40" "$out/tau-limit"
    python3 -c "import json; s=json.load(open('$out/tau-limit/summary.json')); print('saturated_steps', s['saturated_steps'], [f['saturated_steps'] for f in s['followers']])"
}
large() {
    run large-analytic --no-mcap --measure analytic --scenario large
    summ "large analytic" "$out/large-analytic" | sed -n 1,3p
    run large-rendered --no-mcap --scenario large
    summ "large rendered" "$out/large-rendered" | sed -n 1,3p
}
jitter() {
    rm -rf "$out/jitter"
    "$bin" sweep --quiet --out "$out/jitter" --noise-px 0,0.5,1,2,4 --seeds 3 --duration 10 --jobs 2
    sweep_table "$out/jitter"
}
latency() {
    rm -rf "$out/latency"
    "$bin" sweep --quiet --out "$out/latency" --vary noise.latency_frames=0,2,5 --vary noise.centroid_sigma_px=0,1,2 --seeds 3 --duration 10 --jobs 2
    sweep_table "$out/latency"
    echo "figure: $out/latency/sweep.png"
}

sections=("$@")
[ ${#sections[@]} -eq 0 ] && sections=(main noise analytic rbf calibration torque large jitter latency)
for s in "${sections[@]}"; do
    echo "== $s"
    "$s"
done
