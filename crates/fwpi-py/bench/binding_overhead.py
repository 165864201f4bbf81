"""What the Python binding costs: FleetGP.fit from Python against the same fits in Rust.

Both sides fit the GPy fixture's fleet (three members, 20/100/100 samples, three inputs, the
noise held, no restarts, seed 0) `--reps` times after two warm-up fits, each fit from its arrays
(Python) or JSON rows (Rust) to the fitted model, and report the median wall time. The Rust side
is `cargo xtask bench regression` in its own process, so both are in-process timings.

    python crates/fwpi-py/bench/binding_overhead.py --xtask target/release/xtask [--reps 20]

Build the package in release mode first (pip install ./crates/fwpi-py, or maturin develop
--release) and xtask with cargo build --release -p xtask; run on an otherwise idle machine.
"""

import argparse
import json
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

import fwpi

REPO = Path(__file__).resolve().parents[3]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--xtask", required=True, help="path to the xtask binary (release)")
    parser.add_argument("--reps", type=int, default=20)
    args = parser.parse_args()
    fixture = json.loads((REPO / "crates/fleet-coreg/tests/data/gpy_fleet_m3.json").read_text())
    doc = dict(fixture["fit"]["input"], restarts=0, seed=0)
    xs = [np.array(m["x"]) for m in doc["members"]]
    ys = [np.array(m["y"]) for m in doc["members"]]

    def fit():
        return fwpi.FleetGP.fit(xs, ys, target=doc["target"], noise_variance=doc["noise_variance"],
                                restarts=0, seed=0)

    for _ in range(2):
        fit()
    py = []
    for _ in range(args.reps):
        t = time.perf_counter()
        gp = fit()
        py.append(time.perf_counter() - t)
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        json.dump(doc, f)
    out = subprocess.run([args.xtask, "bench", "regression", f.name, "--reps", str(args.reps + 2)],
                         capture_output=True, text=True, check=True).stdout
    rust = json.loads(out)["seconds"][2:]
    mp, mr = statistics.median(py), statistics.median(rust)
    print(f"fleet fit of the GPy fixture, median of {args.reps}: Python {mp * 1e3:.2f} ms, "
          f"Rust {mr * 1e3:.2f} ms, ratio {mp / mr:.3f} (log likelihood {gp.log_marginal_likelihood:.6f})")


if __name__ == "__main__":
    main()
