#!/usr/bin/env bash
# Proves that a restructuring changed no behaviour: runs the same cases with
# the binary of BASE_REV and with the working tree's, and compares every
# output byte for byte (summary.json without its wall-clock timing and
# memory figures and the region-of-interest counts new in issue 15,
# sweep.csv without its wall_s and signal (new in issue 28) columns,
# sweep_summary.csv without the wall
# time's statistics; a sweep's sweep_spec.json, new in issue 28, only where
# both sides wrote one; run.mcap by its messages, examples/mcap_messages.rs).
#
#   scripts/same-outputs.sh BASE_REV            # e.g. 0e4ba42
#   BASE_BIN=/path/to/old/stereoservo scripts/same-outputs.sh   # skip the base build
#   KEEP=1 ...                                  # keep the outputs (printed at the end)
#
# Cases: paper rendered (2 s, --frames --image-every 50); paper analytic
# (20 s); large rendered (1 s); latency 2 with pixel noise, centroid jitter
# and frame drops; motion blur with latency 1; GPU extraction with latency
# 1; `render` at t = 0 and t = 5 s; `check` of both built-ins; an analytic
# sweep; every control law (an analytic sweep over `controller.law`) and
# `smc_integral` rendered with its diagnostics in timeseries.csv and
# run.mcap (bases before 6fd1597 know no `controller.law`); area-scaled
# centroid jitter, analytic and rendered, and a first teaching made up
# from covered frames (`camera_offset_error_m` 3 cm in ẑ_L; bases before
# d0d4137 know no `centroid_sigma_model`, before 132a1c9 no teaching
# patience); and the messages
# and exit codes of refused scenario files (a bad value, an unknown robot,
# an unknown key, a leader out of reach mid-run).
# Exit 0 when everything matched, 1 otherwise.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

work=$(mktemp -d "${TMPDIR:-/tmp}/same-outputs.XXXXXX")
cleanup() { [[ -n "${KEEP:-}" ]] || rm -rf "$work"; }
trap cleanup EXIT

if [[ -n "${BASE_BIN:-}" ]]; then
  base_bin=$BASE_BIN
else
  rev=${1:?usage: scripts/same-outputs.sh BASE_REV (or BASE_BIN=path)}
  git worktree add --detach -q "$work/base-src" "$rev"
  trap 'git worktree remove --force "$work/base-src" 2>/dev/null; cleanup' EXIT
  echo "building $rev …" >&2
  (cd "$work/base-src" && CARGO_TARGET_DIR="${BASE_TARGET:-$root/target/same-outputs-base}" \
    cargo build --release --quiet --bin stereoservo)
  base_bin="${BASE_TARGET:-$root/target/same-outputs-base}/release/stereoservo"
fi
echo "building the working tree …" >&2
cargo build --release --quiet --bin stereoservo --example mcap_messages
new_bin="$root/target/release/stereoservo"
# run.mcap is compared by its messages: how the recorder cuts its chunks
# (one a simulated second since issue 28) changes the bytes, not them.
mcap_messages="$root/target/release/examples/mcap_messages"

# Scenario files: paper.toml with some lines replaced.
edit() { # name, then pairs of (line prefix, replacement line)
  local name=$1; shift
  python3 - "$root/scenarios/paper.toml" "$work/$name.toml" "$@" <<'PY'
import sys
src, dst, *pairs = sys.argv[1:]
lines = open(src, encoding="utf-8").read().split("\n")
for prefix, new in zip(pairs[::2], pairs[1::2]):
    # The first line that starts with the prefix (L1's, for a leader key).
    hits = [i for i, l in enumerate(lines) if l.startswith(prefix)]
    assert hits, f"no line of paper.toml starts with {prefix!r}"
    lines[hits[0]] = new
open(dst, "w", encoding="utf-8").write("\n".join(lines))
PY
}
edit noisy "pixel_sigma =" "pixel_sigma = 3.0" "centroid_sigma_px =" "centroid_sigma_px = 0.2" \
  "drop_prob =" "drop_prob = 0.1" "latency_frames =" "latency_frames = 2"
edit blur "latency_frames =" "latency_frames = 1
exposure_s = 0.008
blur_subframes = 4"
edit gpu "extract =" 'extract = "gpu"' "latency_frames =" "latency_frames = 1"
edit bad_noise "drop_prob =" "drop_prob = 1.5"
edit bad_edge 'from = "L3"' 'from = "L9"'
edit bad_key "latency_frames =" "latency_frames = 0
jitter = 1"
edit bad_reach "amplitude =" "amplitude = [0.7, 0.04]"

# Each case: a name and the arguments after the binary; `OUT` is replaced by
# the case's output directory.
cases=(
  "paper_rendered|run --duration 2 --frames --image-every 50 --quiet --out OUT"
  "paper_analytic|run --measure analytic --duration 20 --quiet --out OUT"
  "large_rendered|run --scenario large --duration 1 --quiet --out OUT"
  "noisy_latency2|run --scenario $work/noisy.toml --duration 1.5 --frames --image-every 50 --quiet --out OUT"
  "blur_latency1|run --scenario $work/blur.toml --duration 1 --frames --image-every 50 --quiet --out OUT"
  "gpu_extraction|run --scenario $work/gpu.toml --duration 1.5 --frames --image-every 50 --quiet --out OUT"
  "render_t0|render --quiet --out OUT"
  "render_t5|render --t 5 --quiet --out OUT"
  "check_paper|check"
  "check_large|check --scenario large"
  "sweep|sweep --noise-px 0,1 --seeds 2 --measure analytic --duration 2 --jobs 2 --quiet --out OUT"
  "laws|sweep --vary controller.law=paper,smc_integral,computed_torque,pd_gravity,kinematic,oracle --seeds 1 --measure analytic --duration 20 --jobs 2 --quiet --out OUT"
  "smc_rendered|run --duration 1 --set follower.F2.law=smc_integral --quiet --out OUT"
  "area_jitter_analytic|run --measure analytic --duration 5 --noise-px 1 --set noise.centroid_sigma_model=\"area\" --quiet --out OUT"
  "area_jitter_rendered|run --duration 2 --noise-px 1 --set noise.centroid_sigma_model=\"area\" --quiet --out OUT"
  "covered_teaching|run --duration 4 --set noise.camera_offset_error_m=[0.0,0.03] --quiet --out OUT"
  "bad_noise|check --scenario $work/bad_noise.toml"
  "bad_edge|check --scenario $work/bad_edge.toml"
  "bad_key|check --scenario $work/bad_key.toml"
  "bad_reach|check --scenario $work/bad_reach.toml"
)

normalise() { # canonical form of a file for comparison, on stdout
  case "$1" in
    *summary.json) python3 -c '
import json, sys
s = json.load(open(sys.argv[1]))
s.pop("timing", None); s.pop("memory", None); s.pop("roi", None)
print(json.dumps(s, indent=1, sort_keys=True))' "$1" ;;
    *sweep.csv) python3 -c '
import csv, sys
rows = list(csv.reader(open(sys.argv[1])))
drop = [rows[0].index(c) for c in ("wall_s", "signal") if c in rows[0]]
for r in rows: print(",".join(c for i, c in enumerate(r) if i not in drop))' "$1" ;;
    *sweep_summary.csv) python3 -c '
import csv, sys
rows = list(csv.reader(open(sys.argv[1])))
keep = [i for i, c in enumerate(rows[0]) if not c.startswith("wall_s_")]
for r in rows: print(",".join(r[i] for i in keep))' "$1" ;;
    *.mcap) "$mcap_messages" "$1" ;;
    *) cat "$1" ;;
  esac
}

failed=0
for c in "${cases[@]}"; do
  name=${c%%|*}; args=${c#*|}
  for side in base new; do
    bin=$base_bin; [[ $side == new ]] && bin=$new_bin
    dir="$work/$side/$name"; mkdir -p "$dir"
    # shellcheck disable=SC2086
    set +e
    "$bin" ${args//OUT/$dir/out} >"$dir/stdout" 2>"$dir/stderr"
    echo $? >"$dir/exit"
    set -e
    # stderr names the scenario files by their path, which is the same for
    # both; wall-clock figures are not compared.
    sed -i -E 's/[0-9.]+ s wall \([0-9.]+× real time\)/W s wall/' "$dir/stdout"
  done
  b="$work/base/$name"; n="$work/new/$name"
  diffs=()
  for f in exit stdout stderr; do
    cmp -s "$b/$f" "$n/$f" || diffs+=("$f")
  done
  if [[ -d $b/out || -d $n/out ]]; then
    files=$( (cd "$b/out" 2>/dev/null && find . -type f; cd "$n/out" 2>/dev/null && find . -type f) | sort -u)
    count=0
    for f in $files; do
      count=$((count + 1))
      if [[ $f == *_spec.json && ( ! -f $b/out/$f || ! -f $n/out/$f ) ]]; then
        count=$((count - 1))
      elif [[ ! -f $b/out/$f || ! -f $n/out/$f ]]; then
        diffs+=("$f (only in one)")
      elif ! cmp -s <(normalise "$b/out/$f") <(normalise "$n/out/$f"); then
        diffs+=("$f")
      fi
    done
  else
    count=0
  fi
  if ((${#diffs[@]})); then
    failed=1
    echo "DIFFER  $name: ${diffs[*]}"
  else
    echo "same    $name ($count files, exit $(cat "$b/exit"))"
  fi
done
[[ -n "${KEEP:-}" ]] && echo "outputs kept in $work"
exit $failed
