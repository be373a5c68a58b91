"""Load the paper's scenario, run it, and plot each follower's image error
against time (matplotlib if it is installed; the final numbers either way).

    python python/examples/quickstart.py [--rendered] [--duration 10]
"""

import argparse

import numpy as np

import stereoservo as ss

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
parser.add_argument("--rendered", action="store_true", help="measure through rendered pixels (default: analytic)")
parser.add_argument("--duration", type=float, default=10.0, help="simulated seconds")
args = parser.parse_args()

sc = ss.Scenario.load("paper")
result = ss.run(sc, measure="rendered" if args.rendered else "analytic", duration=args.duration)
ts = result.timeseries
for f in result.summary["followers"]:
    print(f"{f['id']}: containment {1e3 * f['final_containment_error_m']:.3f} mm, hull entry {f['hull_entry_time_s']} s")

try:
    import matplotlib.pyplot as plt
except ImportError:
    print("(matplotlib is not installed: no plot)")
else:
    for fid in sc.followers:
        e = np.stack([ts[f"{fid}_e_x1"], ts[f"{fid}_e_y"], ts[f"{fid}_e_sigma"]])
        plt.semilogy(ts["t"], np.linalg.norm(e, axis=0), label=fid)
    plt.xlabel("t (s)")
    plt.ylabel("‖e‖ (px)")
    plt.legend()
    plt.title(f"{sc.name}: image error")
    plt.savefig("quickstart.png", dpi=120)
    print("plot: quickstart.png")
