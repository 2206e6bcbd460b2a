"""``tflm-codegen check CONFIG [--json]``: validate, design and print the design report.

Exit status 0 when the design is usable, 2 when it is refused (reason on stderr).
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from tflm_codegen.config.document import load_config
from tflm_codegen.errors import DesignError
from tflm_codegen.report.design_report import build_report

__all__ = ["add_subparser", "format_report"]


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("check", help="validate a config and print the design report",
                                   description=__doc__)
    parser.add_argument("config", help="gains.yaml")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    report = build_report(load_config(args.config))
    if args.json:
        print(json.dumps(report, indent=2, sort_keys=True))
    else:
        print(format_report(report))
    if not report["usable"]:
        raise DesignError(f"observer design refused: {report['verdict']}")
    return 0


def _eq22_text(report: dict[str, Any]) -> str:
    if report["lyapunov_min_eig"] is None:
        return "not evaluated (A - K_e C_1 is not Hurwitz, no Lyapunov matrix P)"
    verdict = "holds" if report["eq22_satisfied"] else "does not hold"
    return f"{report['lyapunov_min_eig']:.6g} ({verdict}; P from {report['P_source']})"


def format_report(report: dict[str, Any]) -> str:
    """Human-readable rendering of :func:`tflm_codegen.report.design_report.build_report`."""
    def vec(values: list[float]) -> str:
        return "[" + ", ".join(f"{v:.6g}" for v in values) + "]"

    obs = report["observability"]
    lines = [
        f"design report: {report['name']}  (config {report['config_hash'][:16]}, "
        f"{report['generator']})",
        f"model:            {report['model']['modes']} mode(s), "
        f"{report['model']['formulation']} formulation, state {report['model']['state_order']}",
        f"model freq (Hz):  {vec(report['model_frequencies_hz'])}",
        f"plant freq (Hz):  {vec(report['plant_frequencies_hz'])}  (FE truth plant)",
        f"observable:       {report['observable']} (rank {obs['rank']}, condition "
        f"{obs['condition']:.3g}, weakest mode margin {obs['margin']:.3g})",
        f"K_e:              {vec(report['K_e'])}",
        f"K_p:              {vec(report['K_p'])}",
        "error eigenvalues (1/s):",
        *(f"    {re:+.6g} {im:+.6g}j" for re, im in report["error_eigenvalues"]),
        f"spectral radius:  {report['spectral_radius']:.12f}",
        f"eq. 22 min eig:   {_eq22_text(report)}",
        f"verdict:          {report['verdict']}",
    ]
    if report["metrics"]:
        lines.append("scenario errors     CO rms       CO max       ILO rms      ILO max      "
                     "CO iae       ILO iae")
        co, ilo = report["metrics"]["CO"], report["metrics"]["ILO"]
        rows = [(name, co[name], ilo[name])
                for name in ("slider_position", "slider_velocity", "tip_deflection")]
        rows += [(f"w({c['x']:g} m)", c, i) for c, i in zip(co["points"], ilo["points"],
                                                            strict=True)]
        lines += [f"  {name:<17} {c['rms']:<12.4e} {c['max']:<12.4e} {i['rms']:<12.4e} "
                  f"{i['max']:<12.4e} {c['iae']:<12.4e} {i['iae']:<12.4e}"
                  for name, c, i in rows]
    return "\n".join(lines)
