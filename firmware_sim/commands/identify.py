"""``tflm-codegen identify CONFIG LOG [-o IDENTIFIED.yaml] [--free NAMES] [--validate LOG2]
[--envelope kept|identified] [--channel NAME] [--json]`` and ``tflm-codegen identify CONFIG
--plan``: fit the arm's physical values to a recorded run.

LOG: a bus log in any format python-can reads (candump ``-L`` ``.log``, ``.asc``, ``.blf``,
``.trc``, ``.mf4`` with asammdf, ``.log.gz`` ...), decoded with CONFIG's own CAN map (the
Sensor frames: Z, w(L), force; a Status frame of firmware from another config is refused;
``--channel`` keeps the frames of one channel of a log of several buses), or a ``.csv`` file
with the columns ``t_s, slider_position_m, tip_deflection_m, force_N`` (SI; the force held
from each sample to the next) for data that never went over CAN. The run must start with the
arm at rest and hold no gap; ``--plan`` prints a run that excites what is fitted (record it
with ``tflm-codegen hil`` against a ``scenario.truth`` arm, or on the bench).

``--free`` (comma-separated; default payload_mass, youngs_modulus, structural_damping,
guide_friction, coulomb_friction; slider_mass may be added) chooses the values fitted,
starting from CONFIG's and bounded to physical ones: the beam's by least squares on w(L)
driven by the measured slider motion, then the guide's by the slider's balance of forces
(docs/identify.md). Prints each value with its 95 % interval, the correlations, the first
two frequencies (slider free) before and after, and the fit % of w(L) and of the force
impulses (also on LOG2 with ``--validate``); ``--json`` prints all of it as JSON instead.

Writes, atomically: IDENTIFIED.yaml (default ``<CONFIG stem>.identified.yaml`` beside
CONFIG): CONFIG with the fitted plant values (comments, layout and other numbers kept) and
a comment block stating the fit, which ``tflm-codegen IDENTIFIED.yaml`` generates the
observer from; ``<IDENTIFIED stem>.fit.png`` (measured and simulated w(L)) and
``<IDENTIFIED stem>.residual.png`` (residual spectrum).

``--envelope identified`` also sets the ``tuning.scenarios`` levels of the fitted values
(payload, Young's modulus as a scale, damping, Coulomb friction) to the ends of their 95 %
intervals: ``tflm-codegen tune IDENTIFIED.yaml`` then tunes the observer's weights for this
arm instead of the data sheet's envelope (docs/identify.md: 0.35-0.45x the nominal
observer's error on the identified arm, with sensor noise). Default ``kept``: a payload that
changes in service belongs in the envelope whatever one log says.

Exit 0; 1 when a freed value is not identified (its 95 % interval wider than 25 % of it and
than its floor: the log does not excite it; nothing written); 2 on bad input (nothing
written).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from tflm_codegen import __version__
from tflm_codegen.commands.helpers import check_yaml_output, choice_option
from tflm_codegen.commands.progress import stage
from tflm_codegen.config.yaml_loader import load_yaml
from tflm_codegen.emit.output import check_output, write_files
from tflm_codegen.errors import ConfigError

if TYPE_CHECKING:
    from tflm_codegen.config.document import Config
    from tflm_codegen.identify.identify import Estimate, Identification
    from tflm_codegen.identify.record import Record

__all__ = ["add_subparser", "default_output"]

_ENVELOPES: tuple[Literal["kept", "identified"], ...] = ("kept", "identified")


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("identify", help="fit the arm's physical values to a "
                                   "recorded run", description=__doc__,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("config", help="gains.yaml")
    parser.add_argument("log", nargs="?", default=None,
                        help="bus log (python-can formats) or .csv of the run")
    parser.add_argument("-o", "--out", default=None, help="identified config (default "
                        "<CONFIG stem>.identified.yaml beside CONFIG)")
    parser.add_argument("--free", default=None,
                        help="comma-separated values to fit (default: see above)")
    parser.add_argument("--validate", default=None, metavar="LOG2",
                        help="a second run to score the identified model on")
    parser.add_argument("--envelope", default="kept",
                        help="kept (default): tuning.scenarios as in CONFIG; identified: its "
                             "levels of the fitted values narrowed to their 95 %% intervals, "
                             "to retune the observer for this arm (tflm-codegen tune)")
    parser.add_argument("--channel", default=None,
                        help="only the frames of this channel of a bus log, as the log names "
                             "it (e.g. vcan0; ASC, TRC and MF4 number them: 0, 1 ...)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    parser.add_argument("--plan", action="store_true",
                        help="print the run to record for a good fit, and exit")
    parser.set_defaults(func=_run)


def default_output(config_path: Path) -> Path:
    """``<folder>/<stem>.identified.yaml`` beside the input config."""
    return config_path.with_name(f"{config_path.stem}.identified.yaml")


def _run(args: argparse.Namespace) -> int:
    from tflm_codegen.config.document import parse_config

    config_path = Path(args.config)
    raw = load_yaml(config_path)
    config = parse_config(raw)
    # the fit's machinery (SciPy's signal and optimize) only once the config is valid
    from tflm_codegen.identify.identify import DEFAULT_FREE, FREE_PARAMETERS

    if args.plan:
        from tflm_codegen.identify.plan import plan_text

        print(plan_text(config), end="")
        return 0
    if args.log is None:
        raise ConfigError("LOG", "is missing", "a recorded run (bus log or .csv) is "
                          "required, or --plan")
    free = DEFAULT_FREE if args.free is None else tuple(
        n.strip() for n in args.free.split(",") if n.strip())
    unknown = [n for n in free if n not in FREE_PARAMETERS]
    if unknown or not free:
        raise ConfigError("--free", f"{unknown[0] if unknown else args.free!r} is not a "
                          "value identify fits", f"one or more of {', '.join(FREE_PARAMETERS)}"
                          " (comma-separated) is allowed")
    narrow = choice_option("--envelope", args.envelope, _ENVELOPES) == "identified"
    if narrow and not isinstance(_scenario_set(raw), dict):
        raise ConfigError("--envelope", f"identified: {config_path} has no tuning.scenarios "
                          "to narrow", "kept, or a config with a tuning.scenarios mapping, is "
                          "allowed")
    out = Path(args.out) if args.out is not None else default_output(config_path)
    check_yaml_output(out, config_path)
    pictures = _figure_paths(out)
    check_output(out.parent, [out.name, *(p.name for p in pictures)], "-o")
    record = _record(config, Path(args.log), "LOG", args.channel)
    validation = _record(config, Path(args.validate), "--validate", args.channel) \
        if args.validate is not None else None

    from tflm_codegen.identify.identified_config import (
        HEADER,
        identified_envelope,
        identified_yaml,
    )
    from tflm_codegen.identify.identify import identify
    from tflm_codegen.report.identify_figures import fit_png, residual_png

    result = identify(config.plant, record, free, validation,
                      lambda step: stage(sys.stderr, "identify", f"fitting the beam on {step}"))
    envelope = identified_envelope(result, _scenario_set(raw)) if narrow else None
    envelope_line = _envelope_line(out, raw, envelope)
    if args.json:
        print(json.dumps({**result.to_json(), "envelope": envelope}, indent=2))
    else:
        print("\n".join([*_table(config, result), envelope_line]))
    sys.stdout.flush()
    if result.unidentified:
        names = ", ".join(f"{e.name} (±{_share(e)})" for e in result.unidentified)
        print(f"error: identify: {names} not identified: the run does not excite "
              f"{'it' if len(result.unidentified) == 1 else 'them'} enough (95 % interval "
              "wider than 25 % and its floor); record the run of identify --plan, or free "
              "fewer values (--free); nothing written", file=sys.stderr)
        return 1
    comments = [f"{HEADER} {__version__}:", f"  {_command(args)}",
                f"from {config_path} (config hash {config.config_hash[:16]}) and "
                f"{record.source} ({record.duration:g} s); 95 % intervals:",
                *(f"  {e.name}: {e.value:.6g} ± {e.half_width:.2g} {e.unit} (was "
                  f"{e.nominal:g})" for e in result.estimates),
                f"fit: w(L) {result.fit['tip_deflection']:.2f} %, force impulses "
                f"{result.fit['force_impulse']:.2f} %; frequencies (slider free) "
                + ", ".join(f"{f:.4g} Hz" for f in result.frequencies["identified"]) + ".",
                envelope_line]
    text = identified_yaml(config_path.read_text(encoding="utf-8"), raw, result, comments,
                           envelope)
    write_files({out: text.encode(), pictures[0]: fit_png(result),
                 pictures[1]: residual_png(result)}, "-o")
    for path in (out, *pictures):
        print(f"wrote {path}", file=sys.stderr if args.json else sys.stdout)
    return 0


def _record(config: Config, path: Path, option: str, channel: str | None) -> Record:
    from tflm_codegen.identify.record import read_csv

    if not path.is_file():
        raise ConfigError(option, f"{path} is not a file", "a bus log or a .csv of the run "
                          "is allowed")
    if path.suffix.lower() == ".csv" and _is_table(path):
        return read_csv(path, config.observer.sample_time)
    from tflm_codegen.firmware_sim.hil.sensor_log import sensor_record

    return sensor_record(config, path, channel)


def _is_table(path: Path) -> bool:
    """A .csv of samples (its header names :data:`CSV_COLUMNS`), not python-can's CSV log."""
    from tflm_codegen.identify.record import CSV_COLUMNS

    with open(path, encoding="utf-8", errors="replace") as handle:
        header = handle.readline()
    return CSV_COLUMNS[0] in header.split(",")[0]


def _figure_paths(out: Path) -> tuple[Path, Path]:
    return out.with_name(f"{out.stem}.fit.png"), out.with_name(f"{out.stem}.residual.png")


def _command(args: argparse.Namespace) -> str:
    words = ["tflm-codegen", "identify", str(args.config), str(args.log)]
    for option, value in (("-o", args.out), ("--free", args.free),
                          ("--validate", args.validate), ("--channel", args.channel),
                          ("--envelope", args.envelope if args.envelope != "kept" else None)):
        if value is not None:
            words += [option, str(value)]
    return " ".join(words)


def _envelope_line(out: Path, raw: dict, envelope: dict[str, list[float]] | None) -> str:
    """What became of ``tuning.scenarios`` (and of the weights tuned over it)."""
    scenarios = _scenario_set(raw)
    if envelope is None:
        return ("envelope: tuning.scenarios " + ("kept as in the config (--envelope identified "
                "narrows it to this arm, to retune)" if isinstance(scenarios, dict) else
                "absent (the weights are tuned on the scenario)"))
    levels = "; ".join(f"{key} [{', '.join(f'{v:.6g}' for v in values)}]"
                       for key, values in envelope.items())
    what = (f"narrowed to the 95 % intervals ({levels})" if envelope else "has no levels of "
            "the fitted values: its arm is the identified plant")
    return (f"envelope: tuning.scenarios {what}; the observer weights are still those tuned "
            f"for the config's envelope: retune them with tflm-codegen tune {out}")


def _scenario_set(raw: dict) -> Any:
    """The ``tuning.scenarios`` of the (valid) config document ``raw`` as written, None
    when absent, at the schema's key paths (:func:`~tflm_codegen.schema.key_path`, as the
    writers of ``tune`` and ``identify`` find theirs)."""
    from tflm_codegen.config.document import Config
    from tflm_codegen.config.tuning import TuningConfig
    from tflm_codegen.schema import key_path

    tuning = raw.get(key_path(Config, "tuning")) or {}
    return tuning.get(key_path(TuningConfig, "scenarios"))


def _share(estimate: Estimate) -> str:
    """The 95 % half-width as a share of the value (in its unit when the value is below
    the half-width: a share of almost 0 says nothing)."""
    value, half = estimate.value, estimate.half_width
    return f"{100.0 * half / abs(value):.3g} %" if abs(value) > half else \
        f"{half:.3g} {estimate.unit}"


def _table(config: Config, result: Identification) -> list[str]:
    record = result.record
    lines = [f"identify {config.name} from {record.source}: {record.duration:g} s, "
             f"{record.slider_position.size} samples; tip residual RMS "
             f"{result.tip_residual_rms:.3g} m, encoder noise {result.encoder_noise:.3g} m",
             f"{'value':<20} {'unit':<8} {'config':>12} {'identified':>14} "
             f"{'95 % interval':>22}  identified"]
    for e in result.estimates:
        lines.append(f"{e.name:<20} {e.unit:<8} {e.nominal:>12.6g} {e.value:>14.7g} "
                     f"{'± ' + format(e.half_width, '.3g') + ' (' + _share(e) + ')':>22}  "
                     f"{'yes' if e.identified else 'NO'}")
    f = result.frequencies
    lines.append("frequencies (slider free): " + ", ".join(
        f"f{i + 1} {c:.5g} -> {v:.5g} ± {h:.2g} Hz" for i, (c, v, h) in enumerate(
            zip(f["config"], f["identified"], f["half_width"], strict=True))))
    names = [e.name for e in result.estimates]
    pairs = [f"{names[i]}/{names[j]} {result.correlation[i, j]:+.3f}"
             for i in range(len(names)) for j in range(i + 1, len(names))
             if abs(result.correlation[i, j]) >= 0.5]
    lines.append("correlation (|r| >= 0.5): " + (", ".join(pairs) if pairs else "none"))
    lines.append(f"fit: w(L) {result.fit['tip_deflection']:.3f} %, force impulses "
                 f"{result.fit['force_impulse']:.3f} %")
    if result.validation is not None:
        lines.append(f"validation: w(L) {result.validation['tip_deflection']:.3f} %, force "
                     f"impulses {result.validation['force_impulse']:.3f} %")
    return lines
