"""The tip-sensor bias state (``model.tip_bias``) against a tip sensor with an offset.

The shipped example's observer and the same observer with the bias state (its gain
schedule left out: a schedule's slow weights would need a bias weight of their own), for
two random-walk weights σ_b of the bias, on the 68 truth runs of ``benchmarks/accuracy.py``
(float64 reference, which gives the generated C's figures to the printed digits) with the
tip sensor offset by 0, 0.1 and 0.3 mm (added to every tip reading: the sensor reads
ω(L) + offset + noise). Printed per design and offset: geometric mean and worst ILO/static
and the largest ILO error over the cases and points, and the conventional observer's
geometric mean ILO/CO (the CO reads no tip sensor, so an offset cannot reach it).

The static estimate reads the offset sensor too, so ILO/static alone would flatter every
design as the offset grows: the largest ILO error and ILO/CO are the absolute measures.

Run: ``python3 benchmarks/tip_bias.py [--workers W]`` (~1-2 min on 2 cores).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import accuracy
from stick_slip_designs import Estimator, accuracy_truths, fixed, nrms, summary

from tflm_codegen.config.document import Config, load_config
from tflm_codegen.design.observer import conventional_design, design_observer
from tflm_codegen.sim.baselines import static_deflection
from tflm_codegen.sim.scenario import Trajectory

BIAS_DRIFTS = (3e-4, 1e-3)
"""σ_b of the bias state's random walk, m/s/√Hz."""
OFFSETS = (0.0, 1e-4, 3e-4)
"""Offsets of the tip sensor, m (the shipped scenario's RMS tip deflection is 1.7 mm)."""


def with_bias_state(config: Config, drift: float) -> Config:
    """``config`` with the tip-sensor bias state of weight ``drift``, without a schedule."""
    observer = replace(config.observer, schedule=None,
                       kalman=replace(config.observer.kalman, tip_bias_drift=drift))
    return replace(config, model=replace(config.model, tip_bias=True), observer=observer)


def offset(truth: Trajectory, tip_offset: float) -> Trajectory:
    """``truth`` read by a tip sensor offset by ``tip_offset`` m."""
    return replace(truth, measurements=truth.measurements + np.array([0.0, tip_offset]))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=None,
                        help="Dask workers for the truth runs (default one per CPU)")
    args = parser.parse_args(argv)
    config = load_config(accuracy.EXAMPLE)
    shipped = design_observer(config)
    alone = replace(config, observer=replace(config.observer, schedule=None))
    designs: dict[str, Estimator] = {
        "shipped (gain schedule, no bias state)": fixed(config, shipped),
        "its moving gain alone (no bias state)": fixed(alone, design_observer(alone)),
        **{f"bias state, sigma_b {drift:g} m/s/sqrt(Hz)": fixed(c, design_observer(c))
           for drift in BIAS_DRIFTS for c in [with_bias_state(config, drift)]},
    }
    conventional = fixed(config, conventional_design(config, shipped))
    cases, truths = accuracy_truths(config, args.workers)
    rows = [t.time >= config.scenario.metrics_start for t in truths]
    co = [nrms(conventional(t), t, r) for t, r in zip(truths, rows, strict=True)]
    print(f"{len(cases)} cases x {len(config.observer.points)} points; per tip offset: "
          "geometric mean ILO/static / worst ILO/static / largest ILO % / geometric mean "
          "ILO/CO")
    print("| design | " + " | ".join(f"offset {1e3 * o:g} mm" for o in OFFSETS) + " |\n|---|"
          + "---|" * len(OFFSETS))
    for name, run in designs.items():
        cells = []
        for tip_offset in OFFSETS:
            seen = [offset(t, tip_offset) for t in truths]
            ilo = [nrms(run(t), t, r) for t, r in zip(seen, rows, strict=True)]
            static = [nrms(static_deflection(config, t), t, r)
                      for t, r in zip(seen, rows, strict=True)]
            gmean, worst, largest = summary(ilo, static)
            over_co = np.exp(np.mean(np.log(np.concatenate(ilo) / np.concatenate(co))))
            cells.append(f"{gmean:.3f} / {worst:.2f} / {100 * largest:.1f} % / {over_co:.3f}")
        print(f"| {name} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
