"""``tflm-codegen identify`` on hil logs of six arms that are not the config's (issue 21).

For each arm (payload 0.12 / 0.35 kg, Young's modulus x0.9 / x1.08, Coulomb friction 0.4 N,
structural damping x3; the shipped example's noise: tip 5e-5 m, encoder 1 µm):

1. ``tflm-codegen hil`` (inproc lane) records the plan's run (``identify --plan``) against
   that arm (``scenario.truth``);
2. ``tflm-codegen identify --envelope identified`` fits it; its wall time is shown next to
   one ``tflm-codegen check`` of the same config (median of 3 each, side by side in the
   same run); ``tflm-codegen tune`` then retunes the identified config's observer weights
   over the narrowed envelope (its wall time shown);
3. observers run (float64 Python reference, the design's discrete observer) on that arm
   over two validation moves none was identified or tuned on (the example's 0.5 m at
   2 m/s², and 0.3 m at 1 m/s, 30 m/s² with an S-curve jerk of 3000 m/s³): the nominal
   config's; the identified config's with the nominal weights; the identified and retuned
   one; and, the sceptic's control, the nominal config retuned over an envelope narrowed
   to its own (data-sheet) arm, which is as confident as the retuned one but about the
   wrong arm. Normalized RMS errors at the observer points after 0.5 s, with the example's
   sensor noise and without; target: identified and retuned <= 0.7x the nominal per arm.

The configs are the shipped example without its gain schedule (``observer.schedule``):
``tune`` tunes ``observer.kalman``'s gain alone, and a gain retuned for another arm need
not keep a certificate with the example's slow gain (``tune`` refuses it then), so the
benchmark compares time-invariant observers, the nominal one being the example's moving
gain.

Then the coverage of the 95 % intervals over more noise seeds (Python closed loop, the same
plant node the hil lane runs): the share of true values outside their interval.

    python3 benchmarks/identify.py [--seeds N]      # about 8 min

Prints a table per arm and PASS/FAIL lines; exit 1 when a target is missed.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import statistics
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from tflm_codegen.cli import main as cli
from tflm_codegen.config.document import Config, load_config
from tflm_codegen.config.motion import MoveConfig
from tflm_codegen.config.yaml_splice import set_values, without_key
from tflm_codegen.design.observer import design_observer
from tflm_codegen.identify.identify import identify
from tflm_codegen.identify.record import Record
from tflm_codegen.model.fe_plant import FEPlant
from tflm_codegen.sim.scenario import estimate, scored_rows, simulate_truth

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "examples" / "paper_table1.yaml"
E = 197e9
ARMS = {"payload 0.12 kg": {"payload_mass": 0.12}, "payload 0.35 kg": {"payload_mass": 0.35},
        "E x0.9": {"youngs_modulus": 0.9 * E}, "E x1.08": {"youngs_modulus": 1.08 * E},
        "Coulomb 0.4 N": {"coulomb_friction": 0.4},
        "damping x3": {"structural_damping": 0.03}}
VALIDATION_MOVES = (MoveConfig(0.5, 0.5, 2.0), MoveConfig(0.3, 1.0, 30.0, jerk=3000.0))
ERROR_RATIO_TARGET = 0.7
TIME_TARGET_S = 10.0


def _quiet(argv: list[str]) -> tuple[int, str]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        status = cli(argv)
    return status, out.getvalue()


def _timed(argv: list[str], repeats: int = 3) -> tuple[float, str]:
    times, printed = [], ""
    for _ in range(repeats):
        start = time.perf_counter()
        _, printed = _quiet(argv)
        times.append(time.perf_counter() - start)
    return statistics.median(times), printed


def example_config(folder: Path) -> Path:
    """The shipped example without its gain schedule (module doc), written into ``folder``."""
    path = folder / "example.yaml"
    path.write_text(without_key(SHIPPED.read_text(encoding="utf-8"), "observer", "schedule"),
                    encoding="utf-8")
    return path


def plan_config(folder: Path, example: Path) -> Path:
    _, plan = _quiet(["identify", str(example), "--plan"])
    keys = plan[plan.index("\nscenario:\n") + len("\nscenario:\n"):]
    text = example.read_text(encoding="utf-8").replace("  duration: 2.0             # s\n", "")
    text = text.replace("  move: {distance: 0.5, velocity: 0.5, acceleration: 2.0}\n", keys)
    path = folder / "plan.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def observer_error(design_config: Config, base: Config, truth: dict[str, float],
                   noisy: bool) -> float:
    """Mean normalized RMS error (points, validation moves) of the observer designed from
    ``design_config`` on the arm ``truth``, with the sensor noise of ``base`` (the example)
    or without."""
    design = design_observer(design_config)
    noise = base.scenario.noise if noisy else replace(base.scenario.noise, slider_position=0.0,
                                                      tip_deflection=0.0)
    errors = []
    for move in VALIDATION_MOVES:
        scenario = replace(base.scenario, move=move, truth=replace(base.plant, **truth),
                           noise=noise)
        run_config = replace(base, scenario=scenario)
        run = simulate_truth(run_config)
        est = estimate(design, run, base.observer.points, scenario.observer_start)
        rows = scored_rows(run.time, 0.5, base.observer.sample_time)
        error = est.deflection[rows] - run.deflection[rows]
        errors.append(np.sqrt(np.mean(error**2, axis=0))
                      / np.sqrt(np.mean(run.deflection[rows] ** 2, axis=0)))
    return float(np.mean(errors))


def coverage(seeds: int, example: Path) -> tuple[int, int]:
    """(values outside their 95 % interval, values) over ``seeds`` noise seeds x arms."""
    with tempfile.TemporaryDirectory() as tmp:
        base = load_config(plan_config(Path(tmp), example))
    outside = total = 0
    for seed in range(1, seeds + 1):
        for truth in ARMS.values():
            noise = replace(base.scenario.noise, seed=seed)
            arm = replace(base.plant, **truth)
            config = replace(base, scenario=replace(base.scenario, noise=noise, truth=arm))
            run = simulate_truth(config)
            quantized = np.round(run.measurements / 2e-6) * 2e-6
            record = Record(quantized[:, 0], quantized[:, 1], np.round(run.force, 2),
                            base.observer.sample_time, f"seed {seed}")
            result = identify(base.plant, record)
            for e in result.estimates:
                total += 1
                outside += not (abs(e.value - getattr(arm, e.name)) <= e.half_width)
    return outside, total


def _nominal_narrowed(folder: Path, example: Path) -> Config:
    """The sceptic's control: the example retuned over its own arm's levels only."""
    text = set_values(example.read_text(encoding="utf-8"), "tuning.scenarios",
                      {"payload_mass": [0.2], "youngs_modulus_scale": [1.0],
                       "coulomb_friction": [0.0]})
    source, tuned = folder / "nominal_narrowed.yaml", folder / "nominal_narrowed.tuned.yaml"
    source.write_text(text, encoding="utf-8")
    _quiet(["tune", str(source), "-o", str(tuned), "--workers", "2"])
    return load_config(tuned)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3,
                        help="noise seeds of the coverage run (default 3)")
    args = parser.parse_args(argv)
    missed = 0
    print("| arm | payload kg (true) | E / E_nom (true) | f1 Hz (true) | f2 Hz (true) | "
          "identify s | check s | tune s | observer error %: nominal | identified, nominal "
          "weights | identified + retuned (ratio) | control: nominal narrowed | noise-free: "
          "nominal / identified + retuned |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        example = example_config(work)
        nominal = load_config(example)
        plan = plan_config(work, example)
        control = _nominal_narrowed(work, example)
        for label, truth in ARMS.items():
            folder = work / label.replace(" ", "_")
            folder.mkdir()
            recording = folder / "truth.yaml"
            recording.write_text(plan.read_text(encoding="utf-8").replace(
                "\nscenario:\n", "\nscenario:\n  truth: {" + ", ".join(
                    f"{k}: {v!r}" for k, v in truth.items()) + "}\n", 1), encoding="utf-8")
            _quiet(["hil", str(recording), "--lane", "inproc", "--out", str(folder / "hil"),
                    "--exit-zero"])
            out, retuned = folder / "identified.yaml", folder / "identified.tuned.yaml"
            seconds, printed = _timed(["identify", str(plan), str(folder / "hil" / "bus.log"),
                                       "-o", str(out), "--json", "--envelope", "identified"])
            check_seconds, _ = _timed(["check", str(plan)])
            start = time.perf_counter()
            _quiet(["tune", str(out), "-o", str(retuned), "--workers", "2"])
            tune_seconds = time.perf_counter() - start
            result = json.loads(printed)
            values = {e["name"]: e["value"] for e in result["estimates"]}
            arm = replace(nominal.plant, **truth)
            true_f = FEPlant(arm, 1e-3).natural_frequencies_hz(2)
            found_f = result["frequencies_hz"]["identified"]
            designs = {"nominal": nominal, "identified": load_config(out),
                       "retuned": load_config(retuned), "control": control}
            noisy = {name: observer_error(c, nominal, truth, True)
                     for name, c in designs.items()}
            clean = {name: observer_error(designs[name], nominal, truth, False)
                     for name in ("nominal", "retuned")}
            ratio = noisy["retuned"] / noisy["nominal"]
            print(f"| {label} | {values['payload_mass']:.5f} ({arm.payload_mass:g}) | "
                  f"{values['youngs_modulus'] / E:.5f} ({arm.youngs_modulus / E:g}) | "
                  f"{found_f[0]:.4f} ({true_f[0]:.4f}) | {found_f[1]:.3f} ({true_f[1]:.3f}) | "
                  f"{seconds:.2f} | {check_seconds:.2f} | {tune_seconds:.1f} | "
                  f"{100 * noisy['nominal']:.2f} | {100 * noisy['identified']:.2f} | "
                  f"{100 * noisy['retuned']:.2f} ({ratio:.3f}) | "
                  f"{100 * noisy['control']:.2f} | "
                  f"{100 * clean['nominal']:.2f} / {100 * clean['retuned']:.2f} |", flush=True)
            for name, value, limit in (("identify s", seconds, TIME_TARGET_S),
                                       ("error ratio", ratio, ERROR_RATIO_TARGET)):
                if value > limit:
                    missed += 1
                    print(f"FAIL: {label}: {name} {value:.3g} (target <= {limit:g})")
        outside, total = coverage(args.seeds, example)
    print(f"\ncoverage: {outside} of {total} true values outside their 95 % interval "
          f"({100.0 * outside / total:.1f} %; {args.seeds} seeds x {len(ARMS)} arms)")
    print("PASS" if not missed else f"FAIL: {missed} target(s) missed")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
