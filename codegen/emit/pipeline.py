"""Emission of the firmware folder: design in, file texts out; :func:`generate` writes them.

:func:`emit_files` is a pure function (no file is written there). One list (:data:`TEMPLATES`) maps
each template of ``templates/`` to its output path; the render context is a plain sorted dict
(:func:`render_context`), rendered with Jinja2 (:func:`tflm_codegen.emit.render.render`:
``${{ key }}``, loops over view-model objects, an unknown name is an error). The observer
step itself comes from :mod:`tflm_codegen.emit.casadi_step`, the CAN part from
:mod:`tflm_codegen.emit.app_context`. Nothing depends on the date, the machine or absolute
paths, so the same config gives byte-identical files.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from tflm_codegen import __version__
from tflm_codegen.config.document import Config, load_config
from tflm_codegen.design.bound import design_bound, output_map
from tflm_codegen.design.error_bars import error_bars, slow_with_moving_noise
from tflm_codegen.design.observer import ObserverDesign, design_observer
from tflm_codegen.emit.app_context import can_files, codec_files
from tflm_codegen.emit.c_literals import format_float32
from tflm_codegen.emit.casadi_step import CASADI_VERSION, emit_observer
from tflm_codegen.emit.misra import misra_md
from tflm_codegen.emit.output import write_folder
from tflm_codegen.emit.render import render
from tflm_codegen.emit.resources import template_dir
from tflm_codegen.emit.versions import check_generator_versions
from tflm_codegen.report.design_report import build_report

__all__ = ["TEMPLATES", "emit_files", "generate", "generate_config", "output_map", "render_context",
           "without_roundoff"]

TEMPLATES: tuple[tuple[str, str], ...] = (
    ("observer.in.h", "{name}.h"),
    ("observer.in.c", "{name}.c"),
    ("build.in.mk", "{name}.mk"),
    ("CMakeLists.in.txt", "CMakeLists.txt"),
    ("ports/host/replay.in.c", "ports/host/{name}_replay.c"),
    ("ports/baremetal/replay.in.c", "ports/baremetal/{name}_replay_bm.c"),
    ("port.in.h", "{name}_port.h"),
    ("app.in.h", "{name}_app.h"),
    ("app.in.c", "{name}_app.c"),
    ("ports/host/can_replay.in.c", "ports/host/{name}_can_replay.c"),
    ("ports/baremetal/can_replay.in.c", "ports/baremetal/{name}_can_replay_bm.c"),
    ("ports/socketcan/socketcan.in.c", "ports/socketcan/{name}_socketcan.c"),
    ("ports/fuzz/rx_fuzzer.in.c", "ports/fuzz/{name}_rx_fuzzer.c"),
    ("ports/template/port_template.in.c", "ports/template/{name}_port_template.c"),
    ("ports/pil/pil.in.c", "ports/pil/{name}_pil.c"),
)
"""(template relative to templates/, output path relative to OUT with ``{name}``)."""

_FIRST_DEFLECTION_OUTPUT = 3
"""Index of the first point deflection in the CasADi output (after slider_pos, slider_vel,
tip_deflection; :mod:`tflm_codegen.emit.casadi_step`)."""

_VERBATIM_DIRS = ("ports/baremetal", "ports/pil")
"""Folders whose non-template files are copied unchanged (the bare-metal and PIL runtimes)."""


def without_roundoff(matrix: np.ndarray) -> np.ndarray:
    """Zero the entries below 16 float64 ulps of their row's largest entry.

    F = Φ + Γ_y C carries ~1e-16 residues where the exact value is zero (e.g. the slider
    position column of the velocity rows); they are far below float32 resolution of the
    row's sum but would each cost a multiply-add on the target.
    """
    tolerance = 16 * np.finfo(float).eps * np.abs(matrix).max(axis=1, keepdims=True)
    return np.where(np.abs(matrix) <= tolerance, 0.0, matrix)


def _vector(values: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.9g}" for v in values) + "]"


def _bound_vector(values: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.4g}" for v in values) + "]"


def _complex_list(values: np.ndarray) -> str:
    return "[" + ", ".join(f"{z.real:.6g}{z.imag:+.6g}j" if z.imag else f"{z.real:.6g}"
                           for z in values) + "]"


def _lyapunov_text(design: ObserverDesign) -> str:
    value = design.lyapunov_min_eig
    if value is None:
        return "eq. 22 not evaluated (no Lyapunov matrix P)"
    if design.route == "kalman":
        return (f"{value:.6g}, discrete decrease of V = x~' P^-1 x~ (eq. 18-21) "
                f"{'holds' if value > 0 else 'does not hold'}")
    return f"eq. 22 min eig {value:.6g} ({'holds' if value >= 0 else 'does not hold'})"


def _error_bar_text(config: Config, design: ObserverDesign) -> str:
    """The header's error-bar block (:mod:`tflm_codegen.design.error_bars`)."""
    bars = error_bars(config, design)
    if bars is None:
        return (" * Error bars: none (the config states no sensor noise; observer.noise "
                "gives them).")
    sources = ("sensor and process noise" if bars.process_part is not None
               else "sensor noise only")
    encoder, tip = (f"{label} ({sigma:g} m) x" for label, sigma in
                    zip(("slider encoder", "tip sensor"), bars.sensor_sigma, strict=True))
    return "\n".join((
        f" * Error bars ({sources}; report.json \"error_bars\"): predicted steady-state",
        " * standard deviation of the estimate error (slider_pos, slider_vel, tip,",
        " * deflection[]; m, m/s), and the share of each sensor's noise per unit sigma",
        f" *   {'sigma':<28}{_bound_vector(bars.sigma)}",
        f" *   {encoder:<28}{_bound_vector(bars.noise_gain[:, 0])}",
        f" *   {tip:<28}{_bound_vector(bars.noise_gain[:, 1])}",
        *_slow_bar_lines(config, design),
        " * The bars hold no model error (an arm off the nominal plant, friction)."))


def _slow_bar_lines(config: Config, design: ObserverDesign) -> list[str]:
    """The slow gain's sigma of a gain schedule (none without one)."""
    if design.slow is None:
        return []
    bars = error_bars(config, slow_with_moving_noise(design))
    assert bars is not None, "a gain schedule has observer.noise (kalman route)"
    return [" * These are the moving gain's; the slow gain's (observer.schedule):",
            f" *   {'sigma':<28}{_bound_vector(bars.sigma)}"]


def _schedule_context(design: ObserverDesign) -> dict[str, str] | None:
    """The gain schedule's values of the templates, None without one."""
    blend, slow, certificate = design.discrete.blend, design.slow, design.certificate
    if blend is None or slow is None or certificate is None:
        return None
    v_slow, v_moving = blend.speeds
    return {"velocity_state": str(blend.velocity_state),
            "slow_speed": f"{v_slow:g}", "moving_speed": f"{v_moving:g}",
            "slow_literal": format_float32(v_slow), "moving_literal": format_float32(v_moving),
            "inverse_span_literal": format_float32(1.0 / (v_moving - v_slow)),
            "K_e": _vector(slow.K_e), "K_p": _vector(slow.K_p),
            "spectral_radius": f"{slow.spectral_radius:.12f}",
            "norms": f"{certificate.norms[0]:.6f} (moving), {certificate.norms[1]:.6f} (slow)"}


def render_context(config: Config, design: ObserverDesign) -> dict[str, object]:
    """Values the templates name (sorted keys; see :data:`TEMPLATES`).

    Strings, and the lists ``observer.in.c`` loops over: ``zeroed_states`` (the state
    indices ``<name>_init`` zeroes) and ``deflection_outputs`` ((point, output) index pairs
    ``<name>_estimate`` copies); ``schedule`` the gain schedule's strings or None.
    :func:`tflm_codegen.emit.app_context.app_context` adds the CAN application's.
    """
    name = config.name
    bound = design_bound(config, design)
    context: dict[str, object] = {
        "name": name,
        "NAME": name.upper(),
        "guard": f"{name.upper()}_H",
        "generator": f"tflm-codegen {__version__}",
        "casadi_version": CASADI_VERSION,
        "config_hash": config.config_hash,
        "modes": str(config.model.modes),
        "formulation": config.model.formulation,
        "basis": config.model.basis,
        "route": design.route,
        "state_order": design.model.state_order,
        "sample_time": f"{config.observer.sample_time:.9g}",
        "sample_time_literal": format_float32(config.observer.sample_time),
        "model_frequencies": _vector(design.model.frequencies_hz()),
        "K_e": _vector(design.K_e),
        "K_p": _vector(design.K_p),
        "error_eigenvalues": _complex_list(design.error_eigenvalues),
        "spectral_radius": f"{design.spectral_radius:.12f}",
        "lyapunov": _lyapunov_text(design),
        "points": _vector(np.array(config.observer.points)),
        "points_literals": ", ".join(format_float32(x) for x in config.observer.points),
        "nx": str(design.model.state_dim),
        "zeroed_states": list(range(1, design.model.state_dim)),
        "deflection_outputs": [(i, _FIRST_DEFLECTION_OUTPUT + i)
                               for i in range(len(config.observer.points))],
        "npoints": str(len(config.observer.points)),
        "bound_force": f"{bound.inputs[0]:g}",
        "bound_z": f"{bound.inputs[1]:g}",
        "bound_w": f"{bound.inputs[2]:g}",
        "bound_z0": f"{bound.initial:g}",
        "bound_state": _bound_vector(bound.state),
        "bound_estimate": _bound_vector(bound.estimate),
        "error_bars": _error_bar_text(config, design),
        "schedule": _schedule_context(design),
    }
    return dict(sorted(context.items()))


def emit_files(config: Config, design: ObserverDesign,
               report: dict[str, Any]) -> dict[str, bytes]:
    """Every file of the output folder: relative path -> content.

    ``design`` must be usable (:meth:`ObserverDesign.require_usable` is called here too,
    so no code can be emitted for an unstable or unobservable design).
    """
    design.require_usable()
    disc = design.discrete
    step = emit_observer(config.name, without_roundoff(disc.F), disc.Gamma_u, disc.Gamma_y,
                         disc.C, output_map(design, config.observer.points),
                         without_roundoff(disc.A_d), disc.B_d,
                         gain_step=None if disc.blend is None else disc.blend.gain_step)
    db, can, can_context = can_files(config)
    context = {**render_context(config, design), **can_context}
    root = template_dir()
    files: dict[str, bytes] = {
        **can,
        step.header_name: step.header.encode(),
        f"{config.name}_casadi.c": step.source.encode(),
        "report.json": (json.dumps(report, indent=2, sort_keys=True) + "\n").encode(),
        "MISRA.md": misra_md(config.name).encode(),
    }
    for template, target in TEMPLATES:
        files[target.format(name=config.name)] = render(template, context).encode()
    files.update(codec_files(db, config.name, files[f"{config.name}_app.c"].decode()))
    for folder in _VERBATIM_DIRS:
        for path in sorted((root / folder).iterdir()):
            if path.is_file() and ".in." not in path.name:
                files[f"{folder}/{path.name}"] = path.read_bytes()
    return dict(sorted(files.items()))


def generate(config_path: str | Path, out: Path | None = None) -> Path:
    """Validate, design, emit and write; returns the output folder.

    Default ``out`` is ``build/<name>``; the files are written atomically, beside any
    files of ``out`` that tflm-codegen did not write, and listed in its manifest
    (:func:`tflm_codegen.emit.output.write_folder`).

    Raises
    ------
    tflm_codegen.errors.TflmError
        An untested CasADi or cantools release
        (:func:`~tflm_codegen.emit.versions.check_generator_versions`), invalid config, a
        refused design, a file in the way of the output, or a folder
        that cannot be written.
    """
    return generate_config(load_config(config_path), out)


def generate_config(config: Config, out: Path | None = None) -> Path:
    """:func:`generate` of a validated config (the CLI validates it before it imports
    this module, so that a config error comes without the start-up cost of CasADi)."""
    check_generator_versions()
    design = design_observer(config)
    design.require_usable()
    files = emit_files(config, design, build_report(config, design))
    out = out if out is not None else Path("build") / config.name
    write_folder(out, files)
    return out
