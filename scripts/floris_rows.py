#!/usr/bin/env python3
"""Fleet agents on rows of turbines in FLORIS (fwpi.floris): the fraction of FLORIS's
serial-refine gain each seed's agent reaches from zero yaw.

Usage: PYTHONPATH=crates/fwpi-py/python python scripts/floris_rows.py TURBINES
           [--seeds 0 1 2] [--samples 100 200 200] [--wind-speed 8] [--spacing 5]
           [--turbulence 0.06] [--target-type fleet] [--yaw-limit 30]
The sources are the target's row with its last turbine at power factor 0.9, 0.8, ... Prints one
CSV line per seed: turbines, site, seed, learn seconds, gain, optimum gain, fraction, final yaws.
"""

import argparse
import sys
import time

import fwpi
from fwpi import floris as ffl


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("turbines", type=int)
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--samples", type=int, nargs="+", default=[100, 200, 200])
    p.add_argument("--wind-speed", type=float, default=8.0)
    p.add_argument("--spacing", type=float, default=5.0)
    p.add_argument("--turbulence", type=float, default=0.06)
    p.add_argument("--target-type", default="fleet")
    p.add_argument("--yaw-limit", type=float, default=30.0)
    a = p.parse_args()
    n = a.turbines
    site = dict(wind_speed=a.wind_speed, spacing=a.spacing, turbulence_intensity=a.turbulence)
    rows = [ffl.Row(n, **site)] + [
        ffl.Row(n, power_factors=[1.0] * (n - 1) + [1.0 - 0.1 * k], **site)
        for k in range(1, len(a.samples))
    ]
    spec = ffl.row_spec(rows[0], yaw_limit=a.yaw_limit)
    print("turbines,wind_speed,spacing,turbulence,seed,learn_seconds,gain,optimum_gain,fraction,yaws")
    for seed in a.seeds:
        data = ffl.fleet(rows, spec, a.samples, seed=seed)
        t0 = time.perf_counter()
        agent = fwpi.learn(data, spec, "target", target_type=a.target_type, seed=seed)
        seconds = time.perf_counter() - t0
        r = ffl.run_agent(agent, rows[0], spec)
        yaws = " ".join(f"{y:g}" for y in r["yaws"][-1])
        print(f"{n},{a.wind_speed},{a.spacing},{a.turbulence},{seed},{seconds:.1f},"
              f"{r['gain']:.4f},{r['optimum_gain']:.4f},{r['fraction_of_optimum']:.3f},{yaws}",
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
