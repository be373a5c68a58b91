#!/usr/bin/env python3
"""One line per run directory: what README.md quotes from its summary.json.

usage: scripts/summarise.py LABEL DIR [LABEL DIR ...]
Prints, per run: worst final containment error (mm), per follower the final
containment error (mm), hull entry (s), RMS ‖e‖ over the last half (px),
final ‖Ŵ‖, peak |τ| (N·m), set-point teachings and own-marker hidden frames.
"""
import json
import sys


def line(label, path):
    s = json.load(open(f"{path}/summary.json"))
    fs = s["followers"]
    j = lambda key, fmt: " / ".join(fmt(f.get(key)) for f in fs)
    mm = lambda v: "-" if v is None else f"{v * 1e3:.2f}"
    num = lambda d: (lambda v: "-" if v is None else f"{v:.{d}f}")
    worst = s.get("max_final_containment_error_m")
    print(f"{label}: worst {mm(worst)} mm, wall {s['timing'].get('wall_s', float('nan')):.1f} s")
    print(f"  containment mm   {j('final_containment_error_m', mm)}")
    print(f"  hull entry s     {j('hull_entry_time_s', num(2))}")
    print(f"  rms e last half  {j('rms_image_error_last_half_px', num(2))}")
    print(f"  settle s         {j('image_settling_time_s', num(2))}")
    print(f"  |W| final        {j('final_rbf_weight_norm', num(2))}")
    print(f"  peak tau N m     {j('peak_torque_nm', lambda v: '-' if v is None else str(round(max(v) if isinstance(v, list) else v)))}")
    print(f"  teachings        {j('set_point_teachings', str)}; hidden {j('own_marker_hidden_frames', str)}")


args = sys.argv[1:]
for label, path in zip(args[::2], args[1::2]):
    line(label, path)
