"""``tflm-codegen tune CONFIG [-o TUNED.yaml] [--seed S] [--runs R] [--workers W |
--scheduler ADDRESS]``: MPGA tuning of the observer gains.

Runs the MPGA of the config's ``tuning:`` section R times (seeds S..S+R-1; S defaults to
``tuning.seed``, R to 1) against the FE truth plant, on the config's scenario or on the
scenario set ``tuning.scenarios``, and keeps the best result of all runs: K_p with K_e
fixed (``search: K_p``, the paper's route) or the Kalman process-noise weights
(``search: kalman``). A scenario set is simulated and the populations are scored on Dask
workers: a local cluster of W single-threaded processes (default: one per CPU;
``--workers 1`` runs everything in this process) or the cluster at ``--scheduler``; a
single scenario runs in this process.
Writes, atomically:

* ``TUNED.yaml`` (default ``<CONFIG without .yaml>.tuned.yaml`` beside CONFIG): the input
  config (comments, layout and number spellings kept) with the tuned gains (``search:
  K_p``: K_p and the K_e used, explicit, in ``riccati``'s place) and a comment block with
  J, generations, seed and objective (an earlier tune's block is replaced). With a gain
  schedule (``observer.schedule``) the search tunes ``observer.kalman``'s weights alone,
  scored as a time-invariant observer, and keeps the schedule's slow weights (both say so);
  a tuned gain that has no certificate with the slow gain is refused (exit 2, nothing
  written: the tuned config would be refused by every other command).
  ``tflm-codegen check`` and ``tflm-codegen`` accept it as it is.
* ``<TUNED without .yaml>.convergence.png``: best J per generation of every run (Fig. 4).

Both are recorded in the folder's ``.tflm-codegen-manifest``: an existing file at either
path is replaced only when a previous run wrote it and it is unchanged, else refused before
the run (:mod:`tflm_codegen.emit.output`).

Progress goes to stderr (:mod:`tflm_codegen.commands.progress`: a bar on a terminal, plain
lines elsewhere): the scenario set's simulations, then per run the generations done of
``tuning.max_generations`` with an ETA for that budget (a run stops earlier when the best J
stalls; the stall counter and the best J are shown beside it) and a final line per run.
The summary (with the spread of the best J across seeds,
the distance of the optimum to each bound and a warning when it lies on one) to stdout.
Exit 0; 2 on bad input or when no stable candidate exists in the box (nothing written).

The tuner, the design and the plotting are imported inside the functions that use them, so
that ``tflm-codegen --help`` and a refused config do not pay for NumPy, SciPy and
Matplotlib.
"""

from __future__ import annotations

import argparse
import math
import sys
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from tflm_codegen import __version__
from tflm_codegen.commands.helpers import (
    add_executor_options,
    check_yaml_output,
    executor_option,
    integer_option,
)
from tflm_codegen.commands.progress import Bar, Counter, stage
from tflm_codegen.config.yaml_loader import load_yaml
from tflm_codegen.emit.output import check_output, write_files
from tflm_codegen.sim.executor import Executor, InProcess

if TYPE_CHECKING:
    from tflm_codegen.config.document import Config
    from tflm_codegen.tuning.tune import TuningResult

__all__ = ["add_subparser", "default_output", "run_tuning"]

MAX_RUNS = 100


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("tune", help="tune the gains with the MPGA and write them",
                                   description=__doc__,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("config", help="gains.yaml")
    parser.add_argument("-o", "--out", default=None,
                        help="tuned gains file (default <CONFIG stem>.tuned.yaml beside CONFIG)")
    parser.add_argument("--seed", default=None, help="first MPGA seed (default tuning.seed)")
    parser.add_argument("--runs", default="1", help=f"MPGA runs, seeds S..S+R-1 (1..{MAX_RUNS})")
    add_executor_options(parser)
    parser.set_defaults(func=_run)


def default_output(config_path: Path) -> Path:
    """``<folder>/<stem>.tuned.yaml`` beside the input config."""
    return config_path.with_name(f"{config_path.stem}.tuned.yaml")


def run_tuning(config: Config, seed: int | None, runs: int, stream: TextIO | None = None,
               executor: Executor | None = None) -> list[TuningResult]:
    """Tune ``config`` ``runs`` times with seeds from ``seed`` (default ``tuning.seed``).

    The truth plant (or scenario set) is simulated once for all runs, on ``executor``
    (default in-process); progress goes to ``stream``.

    Raises
    ------
    ConfigError
        The seeds would leave 0..2^32 - 1.
    tflm_codegen.tuning.mpga.InfeasibleError
        No candidate in the box gives a stable observer.
    """
    from tflm_codegen.tuning.tune import prepare_fitness, run_seeds, tune

    seeds = run_seeds(config, seed, runs, "--seed")
    with Counter(stream, "tune: scenario set", "simulations") as simulated:
        fitness = prepare_fitness(config, executor, simulated)
    results = []
    for i, run_seed in enumerate(seeds):
        bar = _GenerationProgress(stream, f"tune run {i + 1}/{runs} seed {run_seed}",
                                  config.tuning.mpga.max_generations,
                                  config.tuning.mpga.stall_generations)
        try:
            result = tune(config, seed=run_seed, fitness=fitness, progress=bar)
        except BaseException:
            bar.abort()
            raise
        bar.close(result)
        results.append(result)
    return results


def _run(args: argparse.Namespace) -> int:
    from tflm_codegen.config.document import parse_config
    from tflm_codegen.config.tuning import MAX_SEED

    config_path = Path(args.config)
    seed = integer_option("--seed", args.seed, (0, MAX_SEED)) if args.seed is not None else None
    runs = integer_option("--runs", args.runs, (1, MAX_RUNS))
    out = Path(args.out) if args.out is not None else default_output(config_path)
    plot = _plot_path(out)
    check_yaml_output(out, config_path)
    check_output(out.parent, [out.name, plot.name], "-o")
    raw = load_yaml(config_path)
    config = parse_config(raw)
    from tflm_codegen.report.paper_section4 import convergence_png  # heavy: after the config
    from tflm_codegen.tuning.tuned_config import tuned_yaml

    executor = executor_option(args, partial(stage, sys.stderr, "tune")) \
        if config.tuning.scenarios is not None else InProcess()
    try:
        results = run_tuning(config, seed, runs, sys.stderr, executor)
    finally:
        executor.close()
    best = min(results, key=lambda r: r.J)
    _require_certified(config, best)
    comments = _comments(_command(args, seed, runs), config_path, config, results, best)
    text = tuned_yaml(config_path.read_text(encoding="utf-8"), raw, best, comments)
    png = convergence_png([(r.seed, r.history) for r in results], best.J_conventional,
                          f"MPGA convergence (paper Fig. 4): objective {best.objective}, "
                          f"aggregate {best.aggregate}, {best.scenarios} scenario(s), "
                          f"t_f = {best.final_time:g} s", _unit(best).strip())
    write_files({out: text.encode(), plot: png}, "-o")
    print("\n".join(_summary(results, best) + _schedule_lines(config)))
    print(f"wrote {out}")
    print(f"wrote {plot}")
    return 0


def _plot_path(out: Path) -> Path:
    """``<TUNED without .yaml>.convergence.png`` beside the tuned config."""
    return out.with_name(f"{out.stem}.convergence.png")


def _command(args: argparse.Namespace, seed: int | None, runs: int) -> str:
    words = ["tflm-codegen", "tune", str(args.config)]
    if args.out is not None:
        words += ["-o", str(args.out)]
    if seed is not None:
        words += ["--seed", str(seed)]
    if runs != 1:
        words += ["--runs", str(runs)]
    if args.scheduler is not None:
        words += ["--scheduler", str(args.scheduler)]
    return " ".join(words)


def _unit(result: TuningResult) -> str:
    """Unit of J with a leading space: none for the ``relative`` aggregate, else m s."""
    return "" if result.aggregate == "relative" else " m s"


def _what(result: TuningResult) -> str:
    return "the Kalman weights" if result.search == "kalman" else "K_p"


def _gains(result: TuningResult) -> str:
    if result.kalman is not None:
        k = result.kalman
        extra = "".join(f", {name} {value:.6g}" for name, value in (
            ("force_drift", k.force_drift), ("tip_bias_drift", k.tip_bias_drift))
            if value is not None)
        return f"force {k.force:.6g}, modes {_vector(k.modes)}{extra}"
    return _vector(result.K_p)


def _comments(command: str, config_path: Path, config: Config, results: list[TuningResult],
              best: TuningResult) -> list[str]:
    from tflm_codegen.tuning.tuned_config import HEADER

    t = config.tuning
    integrand = "|w~(L, t)|" if best.objective == "tip" else "sum_l |w~(x_l, t)|"
    seeds = ", ".join(str(r.seed) for r in results)
    unit = _unit(best)
    if best.aggregate == "relative":
        criterion = ("J = geometric mean x worst of the normalized RMS error relative to "
                     f"the static estimate (soft limit {t.error_limit:g})")
    else:
        criterion = (f"J = {best.aggregate} over the scenarios of integral {integrand} dt "
                     f"(objective {best.objective}, eq. 23)")
    lines = [
        f"{HEADER} {__version__}:",
        f"  {command}",
        f"from {config_path} (config hash {config.config_hash[:16]}).",
        f"{_what(best)} minimize {criterion},",
        f"t = {config.scenario.metrics_start:g}..{best.final_time:g} s, over {best.scenarios} "
        "scenario(s) against the FE truth plant:",
        f"  J = {best.J:.6e}{unit}   (conventional observer: J = "
        f"{best.J_conventional:.6e}{unit})",
        f"MPGA: {t.mpga.populations} populations x {t.mpga.individuals} individuals, "
        f"{_box(best)};",
        f"  best run: seed {best.seed}, {best.generations} generations "
        f"(stopped by {best.stopped_by}), {best.evaluations} evaluations.",
        f"  {_what(best)}: {_gains(best)}",
        *(f"  {line}" for line in _bound_lines(best)),
        *_schedule_lines(config),
    ]
    if len(results) > 1:
        from tflm_codegen.tuning.tune import spread

        s = spread([r.J for r in results])
        lines += [f"Best J over seeds {seeds}:",
                  f"  min {s['min']:.6e}, median {s['median']:.6e}, max {s['max']:.6e} m s "
                  f"(relative spread {s['relative']:.3g})."]
    if best.search == "K_p":
        source = "observer.riccati" if config.observer.riccati is not None else "observer.K_e"
        lines += [f"K_e: the values the tuning used (from {source} of the input), explicit;",
                  "  riccati is left out (exactly one of K_e and riccati is allowed)."]
    return lines


def _require_certified(config: Config, best: TuningResult) -> None:
    """Refuse (nothing written) a tuned gain that the config's gain schedule cannot blend
    with its slow gain: the tuned config would be refused by every other command."""
    if config.observer.schedule is None or best.kalman is None:
        return
    from tflm_codegen.design.observer import design_observer
    from tflm_codegen.errors import DesignError

    reason = design_observer(config, kalman=best.kalman).refusal()
    if reason is not None:
        raise DesignError(f"tune: the tuned observer.kalman ({_gains(best)}, J {best.J:.6g}) "
                          f"is refused with observer.schedule: {reason}; nothing written "
                          "(tune without observer.schedule, then give it slow weights that "
                          "certify with the tuned ones)")


def _schedule_lines(config: Config) -> list[str]:
    """What a tuning does with a gain schedule (module doc); none without one."""
    if config.observer.schedule is None:
        return []
    return ["observer.schedule is kept as given: the search scored observer.kalman's gain",
            "  alone (time-invariant; the tuner does not simulate the blend)."]


def _bound_lines(best: TuningResult) -> list[str]:
    """Distance of each optimum element to its bounds, and a warning for those on one."""
    from tflm_codegen.tuning.tune import BOUND_MARGIN

    space = "log10 decades" if best.search == "kalman" else "1/s per m"
    distances = best.bound_distances()
    width = best.upper - best.lower
    lines = [f"distance to the bounds ({space}; share of the box): " + ", ".join(
        f"[{i}] {low * w:.3g} / {high * w:.3g} ({min(low, high):.0%})"
        for i, ((low, high), w) in enumerate(zip(distances, width, strict=True))
        if math.isfinite(low))]
    on = best.on_bounds()
    if on:
        lines.append(f"warning: the optimum lies on (within {BOUND_MARGIN:.0%} of) a bound "
                     "in " + ", ".join(f"element {i} ({side})" for i, side in on)
                     + ": the box, not the fitness, decides these elements")
    return lines


def _summary(results: list[TuningResult], best: TuningResult) -> list[str]:
    lines = []
    unit = _unit(best)
    if len(results) > 1:
        from tflm_codegen.tuning.tune import spread

        s = spread([r.J for r in results])
        verdict = "consistent" if s["relative"] < 1e-3 else "not consistent"
        lines.append(f"best J over seeds {results[0].seed}..{results[-1].seed}: "
                     f"min {s['min']:.6e}, median {s['median']:.6e}, max {s['max']:.6e}"
                     f"{unit}; relative spread {s['relative']:.3g} ({verdict})")
    label = "kalman:" if best.search == "kalman" else "K_p: "
    lines += [f"{label} {_gains(best)}  (seed {best.seed})",
              f"J:    {best.J:.6e}{unit}  (CO: {best.J_conventional:.6e}{unit}; "
              f"{best.scenarios} scenario(s))",
              *_bound_lines(best)]
    return lines


def _box(best: TuningResult) -> str:
    lower, upper = best.lower, best.upper
    if best.search == "kalman":
        lower, upper = 10.0**lower, 10.0**upper
    name = "weights" if best.search == "kalman" else "K_p"
    if len(set(lower)) == 1 and len(set(upper)) == 1:
        return f"{name} in [{lower[0]:g}, {upper[0]:g}] per element"
    return f"{name} in [{_vector(lower)}, {_vector(upper)}]"


def _vector(values: Any) -> str:
    import numpy as np

    return "[" + ", ".join(f"{v:.6g}" for v in np.asarray(values, dtype=float)) + "]"


class _GenerationProgress:
    """Progress of one MPGA run over its generation budget, ``tuning.max_generations``.

    The ETA is the budget's: the run stops earlier when the best J has not improved for
    ``tuning.stall_generations`` (the stall counter is shown as text beside the bar).
    """

    def __init__(self, stream: TextIO | None, label: str, max_generations: int,
                 stall_limit: int) -> None:
        self._bar = Bar(stream, label, max_generations, "generations")
        self._label = label
        self._max, self._limit = max_generations, stall_limit
        self._stall = 0
        self._best = float("inf")

    def __call__(self, generation: int, best: float) -> None:
        if best < self._best:
            self._stall = 0
        elif math.isfinite(best):
            self._stall += 1
        self._best = best
        self._bar.update(generation, self._status())

    def close(self, result: TuningResult) -> None:
        self._bar.close(f"{self._label}: {result.generations}/{self._max} generations in "
                        f"{self._bar.elapsed:.1f} s (stopped by {result.stopped_by}), "
                        f"{result.evaluations} evaluations, best J {result.J:.4e}")

    def abort(self) -> None:
        """End the bar without a final line (an error message follows)."""
        self._bar.abort()

    def _status(self) -> str:
        return f"stall {self._stall}/{self._limit}, best J {self._best:.4e}"
