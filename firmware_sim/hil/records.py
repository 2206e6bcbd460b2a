"""Records of a HIL run: CO reference, error metrics, CSV, figures and the summary table.

Given the :class:`tflm_codegen.firmware_sim.hil.plant_node.PlantLog` of a run:

* the **ILO** estimates are the firmware's, decoded from its estimate frames (row k =
  x̂[k], see :mod:`tflm_codegen.firmware_sim.hil.plant_node`);
* the baselines (:func:`tflm_codegen.report.design_report.baseline_estimates`) come from
  Python float64 on the same measurements, the values the sensor/force frames carried
  (decoded from the frames as sent, i.e. quantized like the firmware's inputs): the
  conventional observer **CO** (no tip feedback), also started at the measured position
  (**CO_measured**), and the **static** mode-shape estimate;
* error metrics (truth − estimate, :func:`tflm_codegen.report.design_report.scenario_metrics`)
  over the rows where the firmware's estimate is valid, in the window every score uses
  (:func:`tflm_codegen.sim.scenario.scored_rows`: from ``scenario.metrics_start`` on, as
  ``check`` and ``report``; from the first row when the run ends before it), every
  estimator on the same rows (``summary.json``: ``scored_rows``, ``scored_from_s``). Each
  row holds the answer to its sample (the estimate frames say which sample they answer),
  so a realtime run is scored by content, not by arrival;
* the ``samples`` the firmware updated with, predicted (missing on the bus, or late:
  delivered after their prediction), restarted at, or never answered (lost), and the
  **verdict**: the firmware's error at each point against the static estimate's and the
  CO's on the same rows (:func:`verdict`);
* ``hil.csv`` (one row per sample), ``summary.json`` and the figures of
  :func:`tflm_codegen.report.paper_section4.report_files` drawn from the HIL data
  (``fig5_slider_position.png``, ``fig6_slider_velocity.png``, ``fig7_vibration.png``: truth vs CO
  and ILO at each point, ``fig8_vibration_error.png``: their errors).
"""

from __future__ import annotations

import io
import json
import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from tflm_codegen.can.layout import STEP_CHOICES
from tflm_codegen.config.document import Config
from tflm_codegen.design.observer import ObserverDesign, conventional_design
from tflm_codegen.firmware_sim.hil.can_codec import CanCodec
from tflm_codegen.firmware_sim.hil.modes import Mode
from tflm_codegen.firmware_sim.hil.plant_node import NO_ANSWER, PlantLog
from tflm_codegen.report.design_report import ESTIMATORS, baseline_estimates, scenario_metrics
from tflm_codegen.report.paper_section4 import FIGURES, Section4, report_files
from tflm_codegen.sim.scenario import Estimates, Trajectory, scored_rows

__all__ = ["CSV_FILE", "SUMMARY_FILE", "HilRecords", "build_records", "profile_lines",
           "sample_counts", "summary_lines", "verdict", "verdict_lines"]

CSV_FILE = "hil.csv"
SUMMARY_FILE = "summary.json"


@dataclass(frozen=True)
class HilRecords:
    """Everything written about one run.

    Attributes
    ----------
    truth : Trajectory
        Truth and the measurements as sent (quantized).
    estimates : dict of str to Estimates
        ``ILO`` (firmware frames; NaN where invalid) and the Python baselines ``CO``,
        ``CO_measured``, ``static``.
    valid : ndarray of bool (N,)
        Rows with a complete, valid firmware estimate.
    metrics : dict
        Per estimator, over the scored rows (scenario_metrics layout).
    summary : dict
        JSON-ready run summary (see :func:`build_records`).
    files : dict of str to bytes
        ``hil.csv``, ``summary.json`` and the figures.
    """

    truth: Trajectory
    estimates: dict[str, Estimates]
    valid: np.ndarray
    metrics: dict[str, Any]
    summary: dict[str, Any]
    files: dict[str, bytes]


def build_records(config: Config, design: ObserverDesign, codec: CanCodec, log: PlantLog,
                  run_info: dict[str, Any], plant_frequencies_hz: np.ndarray) -> HilRecords:
    """CO reference, metrics, CSV, figures and summary of a run.

    Parameters
    ----------
    config, design : Config, ObserverDesign
        The config and its (improved) observer design.
    codec : CanCodec
        Codec of the generated folder (decodes the frames as sent).
    log : PlantLog
        The plant node's log.
    run_info : dict
        ``lane``, ``mode``, ``channel``, ``firmware`` (its stop line) and anything else to
        keep in ``summary.json``.
    plant_frequencies_hz : ndarray
        FE plant frequencies (for the figures' report context).

    Returns
    -------
    HilRecords
    """
    truth = _truth(codec, log)
    rows = log.estimates[:-1]
    estimates = {"ILO": Estimates(slider_position=rows[:, 0], slider_velocity=rows[:, 1],
                                  tip_deflection=rows[:, 2], deflection=rows[:, 3:]),
                 **baseline_estimates(config, design, truth)}
    valid = np.isfinite(rows).all(axis=1)
    scored = valid & scored_rows(truth.time, config.scenario.metrics_start, log.sample_time)
    if not scored.any():                       # the run ends before scenario.metrics_start
        scored = valid
    if scored.any():
        metrics = {name: scenario_metrics(config, truth, est, scored)
                   for name, est in estimates.items()}
        scored_from = float(truth.time[scored][0])
    else:
        metrics, scored_from = {}, None
    samples = sample_counts(log)
    summary = {**_summary(log, run_info, metrics, int(valid.sum())),
               "scored_rows": int(scored.sum()), "scored_from_s": scored_from,
               "metrics_start_s": config.scenario.metrics_start, "samples": samples,
               "verdict": verdict(metrics, config.observer.points, samples)}
    run = Section4(config=config, design=design, plant_frequencies_hz=plant_frequencies_hz,
                   conventional_radius=conventional_design(config, design).spectral_radius,
                   truth=truth, estimates=estimates, metrics=metrics)
    files = {CSV_FILE: _csv(config, truth, estimates, log).encode(),
             SUMMARY_FILE: (json.dumps(summary, indent=2, sort_keys=True) + "\n").encode()}
    files.update({name: png for name, png in report_files(run, "hil").items()
                  if name in FIGURES})
    return HilRecords(truth, estimates, valid, metrics, summary, files)


def _truth(codec: CanCodec, log: PlantLog) -> Trajectory:
    """The truth of the log with force and measurements as the frames carried them."""
    force = np.full(log.steps, np.nan)
    measured = np.full((log.steps, 2), np.nan)
    for k, frames in enumerate(log.sent):
        for msg in frames:
            signals = codec.decode(msg).signals
            force[k] = signals.get("Force", force[k])
            if "SliderPosition" in signals:
                measured[k] = signals["SliderPosition"], signals["TipDeflection"]
    return replace(log.truth, force=force, measurements=measured)


STEP_KIND = {name: value for value, name in STEP_CHOICES.items()}
"""``EstStep`` value of each step kind."""


def sample_counts(log: PlantLog) -> dict[str, int]:
    """What became of the run's samples, by the answers' ``EstStep``.

    Keys: ``total``; ``updated`` and ``restarted`` (answered with their measurements;
    RESTART after a gap past the bound or a timeout); ``predicted_missing`` (answered by a
    prediction: the sample never went on the bus) and ``predicted_late`` (it did, but after
    its prediction, or the firmware dropped it); ``lost`` (no valid answer at all).
    """
    kind = log.steps_kind
    predicted = kind == STEP_KIND["PREDICT"]
    on_bus = np.isfinite(log.send_time)
    return {"total": log.steps,
            "updated": int(np.count_nonzero(kind == STEP_KIND["UPDATE"])),
            "restarted": int(np.count_nonzero(kind == STEP_KIND["RESTART"])),
            "predicted_missing": int(np.count_nonzero(predicted & ~on_bus)),
            "predicted_late": int(np.count_nonzero(predicted & on_bus)),
            "lost": int(np.count_nonzero(kind == NO_ANSWER))}



def verdict(metrics: dict[str, Any], points: tuple[float, ...],
            samples: dict[str, int]) -> dict[str, Any]:
    """The run's verdict: the firmware beats the static estimate and the CO at every point
    (normalized RMS on the same rows) and loses no sample.

    Returns
    -------
    dict
        ``passed`` (bool), ``points`` (per point: ``x``, ``ILO``, ``static``, ``CO``
        normalized RMS and ``beats``) and ``reasons`` (one line per failure).
    """
    reasons = []
    rows = []
    for i, x in enumerate(points):
        nrms = {name: metrics[name]["points"][i]["nrms"] for name in ("ILO", "static", "CO")
                } if metrics else {}
        beats = bool(nrms) and nrms["ILO"] < min(nrms["static"], nrms["CO"])
        rows.append({"x": x, **nrms, "beats": beats})
        if not nrms:
            reasons.append(f"w({x:g} m): no valid firmware estimate")
        elif any(math.isnan(value) for value in nrms.values()):
            reasons.append(f"w({x:g} m): the truth is 0 over the scored rows, nothing to "
                           "score (a run of more samples is required)")
        elif not beats:
            worse = [f"{name} {100 * nrms[name]:.3g} %" for name in ("static", "CO")
                     if nrms["ILO"] >= nrms[name]]
            reasons.append(f"w({x:g} m): ILO {100 * nrms['ILO']:.3g} % is not better than "
                           + " and ".join(worse))
    if samples["lost"]:
        reasons.append(f"{samples['lost']} sample(s) lost: no valid answer (a gap past "
                       "can.max_counter_delta, a timeout or rejected estimate frames)")
    return {"passed": not reasons, "points": rows, "reasons": reasons}


def _stats(values: np.ndarray) -> dict[str, float] | None:
    """p50, p99, max (µs) of the finite values; None when there are none."""
    finite = values[np.isfinite(values)] * 1e6
    if finite.size == 0:
        return None
    p50, p99 = np.percentile(finite, [50, 99])
    return {"p50_us": float(p50), "p99_us": float(p99), "max_us": float(finite.max())}


def _simulated_time(lane: str, mode: Mode) -> bool:
    """The inproc lane in lockstep answers in simulated time: its latency is 0, unmeasured."""
    return lane == "inproc" and mode == "lockstep"


def _summary(log: PlantLog, run_info: dict[str, Any], metrics: dict[str, Any],
             valid_rows: int) -> dict[str, Any]:
    return {**run_info, "steps": log.steps, "sample_time_s": log.sample_time,
            "elapsed_s": log.elapsed, "plan_time_s": log.plan_time,
            "steps_per_s": log.steps / log.elapsed if log.elapsed > 0 else None,
            "counts": dict(sorted(log.counts.items())), "valid_rows": valid_rows,
            "latency": (None if _simulated_time(run_info["lane"], log.mode)
                        else _stats(log.latency)),
            "lateness": _stats(log.lateness) if log.mode == "realtime" else None,
            "metrics": metrics}


def _csv(config: Config, truth: Trajectory, estimates: dict[str, Estimates],
         log: PlantLog) -> str:
    """One row per sample k: time, truth, measurements as sent, each estimator, timing
    (an estimator's signal it does not give, e.g. the static estimate's Z, stays empty)."""
    points = [f"w({x:g})_m" for x in config.observer.points]
    signals = ["Z_m", "dZdt_mps", "wL_m", *points]
    header = ["k", "t_s", "force_N", *(f"truth_{s}" for s in signals), "meas_Z_m",
              "meas_wL_m", *(f"{name}_{s}" for name in ESTIMATORS for s in signals),
              "ILO_step", "latency_s", "lateness_s"]

    def columns(source: Trajectory | Estimates) -> list[np.ndarray]:
        return [source.slider_position, source.slider_velocity, source.tip_deflection,
                *source.deflection.T]

    table = np.column_stack([np.arange(log.steps), truth.time, truth.force, *columns(truth),
                             *truth.measurements.T,
                             *(c for name in ESTIMATORS for c in columns(estimates[name])),
                             _answer_kinds(log), log.latency, log.lateness])
    buffer = io.StringIO()
    buffer.write(",".join(header) + "\n")
    for row in table:
        buffer.write(",".join(_number(v) for v in row) + "\n")
    return buffer.getvalue()


def _answer_kinds(log: PlantLog) -> np.ndarray:
    """Per row k: the ``EstStep`` of the answer that filled it (the answer to k − 1); NaN
    for row 0 (the initial state) and rows without an answer."""
    kinds = np.full(log.steps, np.nan)
    answered = log.steps_kind[:-1] != NO_ANSWER
    kinds[1:][answered] = log.steps_kind[:-1][answered]
    return kinds


def _number(value: float) -> str:
    if not np.isfinite(value):
        return ""
    return f"{int(value)}" if float(value).is_integer() and abs(value) < 1e9 else f"{value:.9g}"


def profile_lines(profile: dict[str, Any]) -> list[str]:
    """The execution profile of a pil run (``summary["profile"]``) as summary lines."""
    def figures(kind: str) -> str:
        values = profile[kind]
        return (f"{kind} max {values['max']:,}, p99 {values['p99']:,}" if values
                else f"{kind} none")

    kinds = "; ".join(figures(kind) for kind in ("rx", "process", "sample"))
    stack = profile["stack"]
    lines = [f"profile:   {kinds} instructions (exact, -icount shift=0); stack high-water "
             f"{stack['high_water_bytes']:,} of {stack['size_bytes']:,} bytes"]
    load = profile["load"]
    if load is not None:
        lines.append(f"cpu load:  max {load['max']:.2%}, p99 {load['p99']:.2%} of T = "
                     f"{profile['sample_time_s'] * 1e3:g} ms at {profile['cpu_hz'] / 1e6:g} "
                     "MHz (1 cycle per instruction: a lower bound)")
    if profile["warning"]:
        lines.append(f"warning:   {profile['warning']}")
    return lines


def summary_lines(summary: dict[str, Any], points: tuple[float, ...]) -> list[str]:
    """The summary table printed by ``tflm-codegen hil`` (see README)."""
    counts = summary["counts"]
    rate = summary["steps_per_s"]
    plan = (f"; plant run ahead in {summary['plan_time_s']:.2f} s"
            if summary["plan_time_s"] else "; plant computed in the loop")
    lines = [f"hil run: {summary['name']}  lane {summary['lane']} ({summary['transport']}), "
             f"mode {summary['mode']}",
             f"steps:     {summary['steps']} in {summary['elapsed_s']:.3f} s = "
             f"{rate:,.0f} steps/s{plan}",
             f"frames:    sent {counts['sent']}, received {counts['received']}, rejected "
             f"{counts['rejected']}, foreign {counts['foreign']}; samples unanswered "
             f"{counts['unanswered']}, invalid {counts['invalid']}"]
    if summary["latency"] is not None:
        lat = summary["latency"]
        lines.append(f"latency:   p50 {lat['p50_us']:.0f} µs, p99 {lat['p99_us']:.0f} µs, "
                     f"max {lat['max_us']:.0f} µs (sensor frame to estimate set, bus "
                     "timestamps)")
    elif _simulated_time(summary["lane"], summary["mode"]):
        lines.append("latency:   not measured (the inproc lane in lockstep runs in simulated "
                     "time)")
    if summary["mode"] == "realtime":
        late = summary["lateness"]
        lines.append(f"bus:       {summary['bus']}; the bus model lost {counts['bus_lost']}, "
                     f"duplicated {counts['bus_duplicated']}, reordered "
                     f"{counts['bus_reordered']} frame(s)")
        lines.append(f"deadlines: {counts['deadline_misses']} missed of {summary['steps']} "
                     f"(sent ≥ T = {summary['sample_time_s'] * 1e3:g} ms late); lateness p50 "
                     f"{late['p50_us']:.0f} µs, p99 {late['p99_us']:.0f} µs, max "
                     f"{late['max_us']:.0f} µs")
    else:
        lines.append("deadlines: none (lockstep)")
    lines.append(f"firmware:  {summary['firmware']}")
    if summary.get("profile") is not None:
        lines += profile_lines(summary["profile"])
    lines.append(_samples_line(summary["samples"]))
    metrics = summary["metrics"]
    if not metrics:
        lines.append("errors:    no valid estimate from the firmware")
        return [*lines, *verdict_lines(summary["verdict"])]
    start, scored_from = summary["metrics_start_s"], summary["scored_from_s"]
    since = (f"from t = {scored_from:g} s (scenario.metrics_start)" if scored_from >= start
             else f"from t = {scored_from:g} s: the run ends before scenario.metrics_start = "
                  f"{start:g} s")
    lines.append(f"errors (truth − estimate) over the {summary['scored_rows']} rows with a "
                 f"valid firmware estimate {since}; rms and % = rms / rms(truth):")
    labels = {"ILO": "ILO", "CO": "CO", "CO_measured": "CO meas.", "static": "static"}
    lines.append(f"  {'':<16}" + "".join(f"{labels[n] + ' rms':<14}" for n in ESTIMATORS)
                 + "".join(f"{labels[n] + ' %':<11}" for n in ESTIMATORS))
    rows = [(f"w({x:g} m)", [metrics[n]["points"][i] for n in ESTIMATORS])
            for i, x in enumerate(points)]
    rows += [(label, [metrics[n][key] for n in ESTIMATORS])
             for label, key in (("w(L), tip", "tip_deflection"), ("Z, slider", "slider_position"),
                                ("dZ/dt, slider", "slider_velocity"))]
    for name, cells in rows:
        lines.append(f"  {name:<16}"
                     + "".join(f"{c['rms']:<14.4e}" if c else f"{'—':<14}" for c in cells)
                     + "".join(f"{100 * c['nrms']:<11.3g}" if c else f"{'—':<11}"
                               for c in cells))
    return [*lines, *verdict_lines(summary["verdict"])]


def _samples_line(samples: dict[str, int]) -> str:
    return (f"samples:   {samples['total']}: updated {samples['updated']}, predicted "
            f"{samples['predicted_missing'] + samples['predicted_late']} "
            f"({samples['predicted_missing']} missing on the bus, {samples['predicted_late']} "
            f"late), restarted {samples['restarted']}, lost {samples['lost']}")


def verdict_lines(result: dict[str, Any]) -> list[str]:
    """The verdict at the end of the summary: one line per point, then the outcome."""
    lines = []
    for point in result["points"]:
        if "ILO" not in point:
            continue
        lines.append(f"verdict:   w({point['x']:g} m) ILO {100 * point['ILO']:.3g} % vs static "
                     f"{100 * point['static']:.3g} %, CO {100 * point['CO']:.3g} %: "
                     + ("beats both" if point["beats"] else "DOES NOT beat both"))
    if result["passed"]:
        lines.append("verdict:   beats static and CO at every point, no sample lost")
    else:
        lines += [f"verdict:   FAILED: {reason}" for reason in result["reasons"]]
    return lines
