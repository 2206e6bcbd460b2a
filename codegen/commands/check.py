"""``tflm-codegen check CONFIG [--json]``: validate, design and print the design report.

The report gives every error mode's frequency and damping ratio (a nearly undamped one,
damping ratio < 0.02, is also warned about on stderr), the error bar of every estimate
(its predicted steady-state standard deviation and the noise gain of each sensor; needs
``observer.noise``) and the scenario errors of the
design (ILO) next to the conventional observer (CO, started as the scenario says and at
the measured position) and the static mode-shape estimate.
Exit status 0 when the design is usable, 2 when it is refused (reason on stderr).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from typing import Any

from tflm_codegen.errors import DesignError

__all__ = ["add_subparser", "format_report"]


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("check", help="validate a config and print the design report",
                                   description=__doc__)
    parser.add_argument("config", help="gains.yaml")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from tflm_codegen.config.document import load_config

    config = load_config(args.config)
    from tflm_codegen.report.design_report import build_report  # heavy: after the config

    report = build_report(config)
    if args.json:
        print(json.dumps(report, indent=2, sort_keys=True))
    else:
        print(format_report(report))
    if report["usable"]:
        for mode in report["undamped_error_modes"]:
            print(f"warning: error mode at {mode['frequency_hz']:.4g} Hz has damping ratio "
                  f"{mode['damping_ratio']:.3g} (< 0.02): its estimate rings", file=sys.stderr)
    else:
        raise DesignError(f"observer design refused: {report['verdict']}")
    return 0


def _eq22_text(report: dict[str, Any]) -> str:
    if report["lyapunov_min_eig"] is None:
        return "not evaluated (A - K_e C_1 is not Hurwitz, no Lyapunov matrix P)"
    verdict = "holds" if report["eq22_satisfied"] else "does not hold"
    return f"{report['lyapunov_min_eig']:.6g} ({verdict}; P from {report['P_source']})"


_LABELS = {"ILO": "ILO", "CO": "CO", "CO_measured": "CO meas.", "static": "static"}


def _error_table(report: dict[str, Any]) -> list[str]:
    metrics = report["metrics"]
    names = [n for n in _LABELS if n in metrics]
    head = "".join(f"{_LABELS[n] + ' rms':<14}" for n in names)
    head += "".join(f"{_LABELS[n] + ' %':<11}" for n in names)
    lines = ["scenario errors (rms; % = rms / rms(truth)):", f"  {'signal':<17} {head}"]
    rows = [(name, [metrics[n][name] for n in names])
            for name in ("slider_position", "slider_velocity", "tip_deflection")]
    rows += [(f"w({point['x']:g} m)", [metrics[n]["points"][i] for n in names])
             for i, point in enumerate(metrics["ILO"]["points"])]
    for name, cells in rows:
        rms = "".join(f"{c['rms']:<14.4e}" if c else f"{'-':<14}" for c in cells)
        pct = "".join(f"{100 * c['nrms']:<11.3g}" if c else f"{'-':<11}" for c in cells)
        lines.append(f"  {name:<17} {rms}{pct}")
    return lines


def format_report(report: dict[str, Any]) -> str:
    """Human-readable rendering of :func:`tflm_codegen.report.design_report.build_report`."""
    def vec(values: list[float]) -> str:
        return "[" + ", ".join(f"{v:.6g}" for v in values) + "]"

    obs = report["observability"]
    lines = [
        f"design report: {report['name']}  (config {report['config_hash'][:16]}, "
        f"{report['generator']})",
        f"model:            {report['model']['modes']} mode(s), {report['model']['basis']} "
        f"basis, {report['model']['formulation']} formulation, state "
        f"{report['model']['state_order']}",
        f"model freq (Hz):  {vec(report['model_frequencies_hz'])}",
        f"plant freq (Hz):  {vec(report['plant_frequencies_hz'])}  (FE truth plant)",
        f"observable:       {report['observable']} (rank {obs['rank']}, condition "
        f"{obs['condition']:.3g}, weakest mode margin {obs['margin']:.3g})",
        f"design route:     {report['route']} (gains: {report['gain_units']})",
        f"K_e:              {vec(report['K_e'])}",
        f"K_p:              {vec(report['K_p'])}",
        "error modes:      eigenvalue (1/s)                frequency (Hz)  damping ratio",
        *(f"    {re:+14.6g} {im:+14.6g}j  {m['frequency_hz']:<15.6g} {m['damping_ratio']:.4g}"
          + ("  (nearly undamped)" if m["damping_ratio"] < 0.02 else "")
          for (re, im), m in zip(report["error_eigenvalues"], report["error_modes"],
                                 strict=True)),
        f"spectral radius:  {report['spectral_radius']:.12f}",
        (f"Lyapunov:         {report['lyapunov_min_eig']:.6g} (discrete decrease of "
         f"V = x~' P^-1 x~, eq. 18-21: {'holds' if report['eq22_satisfied'] else 'fails'})"
         if report["route"] == "kalman" else f"eq. 22 min eig:   {_eq22_text(report)}"),
        *_schedule_lines(report["schedule"], vec),
        f"verdict:          {report['verdict']}",
    ]
    if report["error_bars"]:
        lines += _error_bar_table(report["error_bars"])
    schedule = report["schedule"]
    if schedule and schedule["slow_error_bars"]:
        lines += _error_bar_table(schedule["slow_error_bars"], "slow gain's error bars",
                                  legend=False)
    if report["metrics"]:
        lines += _error_table(report)
    return "\n".join(lines)


def _schedule_lines(schedule: dict[str, Any] | None,
                    vec: Callable[[list[float]], str]) -> list[str]:
    """The gain schedule's lines of the report (none without one)."""
    if not schedule:
        return []
    slow, moving = schedule["speeds_m_s"]
    certificate = schedule["certificate"]
    found = ("not searched (a gain is not stable)" if certificate is None else
             f"||Phi||_P = {certificate['norms'][0]:.6f} (moving), "
             f"{certificate['norms'][1]:.6f} (slow): "
             + ("every blend converges" if certificate["certified"] else "NOT certified"))
    return [f"gain schedule:    the gain above at |dZ/dt| >= {moving:g} m/s, the slow gain at "
            f"<= {slow:g} m/s, blended between",
            f"  slow K_e:       {vec(schedule['slow']['K_e'])}",
            f"  slow K_p:       {vec(schedule['slow']['K_p'])}",
            f"  slow spectral radius: {schedule['slow']['spectral_radius']:.12f}",
            f"  certificate:    common Lyapunov function P of both gains, {found}"]


def _error_bar_table(bars: dict[str, Any], title: str = "error bars",
                     legend: bool = True) -> list[str]:
    """The predicted σ of every estimate, its parts and the noise gain of each sensor
    (``legend``: the line on units and gains after it)."""
    process = "from_process_noise" in next(iter(bars["estimates"].values()))
    lines = [f"{title} (predicted steady-state sigma of the estimate error; "
             f"{bars['sources']}):",
             f"  {'estimate':<17} {'sigma':<12}{'from Z':<12}{'from w(L)':<12}"
             + (f"{'process':<12}" if process else "")
             + f"{'gain Z':<11}gain w(L)"]
    for name, bar in bars["estimates"].items():
        parts = [bar["sigma"], *bar["from_sensor"].values()]
        if process:
            parts.append(bar["from_process_noise"])
        lines.append((f"  {name:<17} " + "".join(f"{v:<12.4g}" for v in parts)
                      + "".join(f"{g:<11.4g}" for g in bar["noise_gain"].values())).rstrip())
    if legend:
        lines.append("  (units of the estimate: m, slider_velocity m/s; gain = part per unit "
                     "sensor sigma; model errors are not in the bars)")
    return lines
