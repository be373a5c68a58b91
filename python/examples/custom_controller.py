"""The paper's law without its RBF network, written in Python, run on the
paper's scenario beside the built-in law with ``controller.rbf = false``.

    python python/examples/custom_controller.py [--duration 5]

(18) with Ŵᵀ Ψ = 0: τ = M̂ q̈_r + Ĉ q̇_r + Ĝ − (K_v + 1/(2γ²)) s, on the
servo reference (11)–(12) the Observation carries.
"""

import argparse
from typing import Callable

import numpy as np
from numpy.typing import NDArray

import stereoservo as ss


def paper_without_rbf(kv: float, gamma: float) -> Callable[[ss.Observation], NDArray[np.float64]]:
    gain = kv + 0.5 / gamma**2

    def law(o: ss.Observation) -> NDArray[np.float64]:
        return o.M @ o.qddot_r + o.C @ o.qdot_r + o.G - gain * o.s

    return law


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--duration", type=float, default=5.0)
    args = parser.parse_args()
    sc = ss.Scenario.load("paper")
    mine = ss.run(sc, measure="analytic", duration=args.duration, controller=paper_without_rbf(kv=50.0, gamma=0.2))
    theirs = ss.run(sc.with_set({"controller.rbf": False}), measure="analytic", duration=args.duration)
    worst = max(np.nanmax(np.abs(mine.timeseries[k] - theirs.timeseries[k])) for k in mine.timeseries)
    for f in mine.summary["followers"]:
        print(f"{f['id']}: containment {1e3 * f['final_containment_error_m']:.3f} mm")
    print(f"largest difference from the built-in law (rbf = false) over every column: {worst:.2e}")
