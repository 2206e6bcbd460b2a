"""The paper's section 4 for a config: Figs. 4–8 as PNG, the error table, robustness.

``tflm-codegen report`` writes :func:`report_files` (``report.md``, Figs. 5–8 and the
robustness figure of :mod:`.robustness`); ``tflm-codegen tune`` writes
:func:`convergence_png` (Fig. 4). Every table and figure shows the improved observer (ILO)
next to the sceptic's alternatives: the conventional observer (CO, no tip feedback;
started as the scenario says and at the measured position) and the static mode-shape
estimate. Figures come from :mod:`.figures` (byte-identical for the same config;
matplotlib is imported only when a figure is drawn).

Paper figures and their files:

* Fig. 4 — best J per generation of each MPGA run (``<tuned>.convergence.png``);
* Fig. 5 — slider displacement Z: truth, CO, ILO, and their errors
  (``fig5_slider_position.png``);
* Fig. 6 — slider speed dZ/dt, likewise (``fig6_slider_velocity.png``);
* Fig. 7 — vibration w(x_l) at each configured point: truth (VS), CO, ILO
  (``fig7_vibration.png``);
* Fig. 8 — their tracking errors (``fig8_vibration_error.png``);
* robustness — error against payload, stiffness, tip noise and move acceleration (and the
  scan amplitude and tap impulse of a scenario set that has them; ``robustness.png``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import partial
from typing import Any

import numpy as np

from tflm_codegen import __version__
from tflm_codegen.config.document import Config
from tflm_codegen.design.observer import ObserverDesign, conventional_design, design_observer
from tflm_codegen.model.fe_plant import FEPlant
from tflm_codegen.report.design_report import scenario_estimates, scenario_metrics
from tflm_codegen.report.figures import figure, png
from tflm_codegen.report.robustness import Sweep, robustness_markdown, robustness_png, run_sweeps
from tflm_codegen.sim.executor import Executor
from tflm_codegen.sim.scenario import Estimates, Trajectory

__all__ = ["FIGURES", "ROBUSTNESS_FIGURE", "Section4", "convergence_png", "markdown",
           "report_files", "run_section4"]

FIGURES = {
    "fig5_slider_position.png": "Fig. 5: slider displacement",
    "fig6_slider_velocity.png": "Fig. 6: slider speed",
    "fig7_vibration.png": "Fig. 7: vibration at the observed points",
    "fig8_vibration_error.png": "Fig. 8: tracking error of the vibration",
}
"""Figure file names and captions of a scenario run (the report's and the HIL's)."""

ROBUSTNESS_FIGURE = "robustness.png"

_STYLE = {"truth": {"color": "black", "linewidth": 1.6, "label": "truth (VS)"},
          "CO": {"color": "tab:orange", "linestyle": "--", "linewidth": 1.2, "label": "CO"},
          "CO_measured": {"color": "tab:red", "linestyle": "-.", "linewidth": 1.0,
                          "label": "CO, measured start"},
          "static": {"color": "tab:green", "linestyle": ":", "linewidth": 1.2,
                     "label": "static"},
          "ILO": {"color": "tab:blue", "linewidth": 1.0, "label": "ILO"}}


@dataclass(frozen=True)
class Section4:
    """One run of the config's scenario with everything the report shows.

    Attributes
    ----------
    config : Config
    design : ObserverDesign
        The improved observer (ILO) of the config; usable.
    plant_frequencies_hz : ndarray (3,)
        First flexible frequencies of the FE truth plant, slider free.
    conventional_radius : float
        Spectral radius of the CO's Φ.
    truth : Trajectory
    estimates : dict of str to Estimates
        ``ILO`` and the baselines (:data:`~.design_report.ESTIMATORS`).
    metrics : dict
        Per estimator, :func:`tflm_codegen.report.design_report.scenario_metrics`.
    sweeps : list of Sweep
        Robustness sweeps (empty: no robustness section).
    """

    config: Config
    design: ObserverDesign
    plant_frequencies_hz: np.ndarray
    conventional_radius: float
    truth: Trajectory
    estimates: dict[str, Estimates]
    metrics: dict[str, Any]
    sweeps: list[Sweep] = field(default_factory=list)


def run_section4(config: Config, executor: Executor | None = None,
                 stage: Callable[[str], None] | None = None,
                 progress: Callable[[str, int, int], None] | None = None) -> Section4:
    """Design the observer, run the scenario for ILO and the baselines, and the
    robustness sweeps (on ``executor``).

    ``stage(text)`` announces the scenario run once the design is accepted;
    ``progress(what, done, total)`` counts the sweeps' levels simulated, then scored
    (:func:`.robustness.run_sweeps`).

    Raises
    ------
    tflm_codegen.errors.DesignError
        The design is refused (unstable or unobservable).
    """
    design = design_observer(config)
    design.require_usable()
    if stage is not None:
        stage("the scenario for ILO, CO and the static estimate against the FE truth plant")
    plant = FEPlant(config.truth_plant, config.observer.sample_time)
    truth, estimates = scenario_estimates(config, design, plant)
    return Section4(
        config=config, design=design, plant_frequencies_hz=plant.natural_frequencies_hz(3),
        conventional_radius=conventional_design(config, design).spectral_radius, truth=truth,
        estimates=estimates,
        metrics={label: scenario_metrics(config, truth, est) for label, est in estimates.items()},
        sweeps=run_sweeps(config, design, executor, progress),
    )


def report_files(run: Section4, config_label: str,
                 progress: Callable[[int, int], None] | None = None) -> dict[str, bytes]:
    """``report.md``, the four figure PNGs and the robustness figure (with sweeps);
    ``progress(drawn, total)`` before the first figure and after each one."""
    total = len(FIGURES) + bool(run.sweeps)
    if progress is not None:
        progress(0, total)
    files = {"report.md": markdown(run, config_label).encode()}
    for drawn, (name, caption) in enumerate(FIGURES.items(), start=1):
        files[name] = _FIGURE_MAKERS[name](run, caption=caption)
        if progress is not None:
            progress(drawn, total)
    if run.sweeps:
        files[ROBUSTNESS_FIGURE] = robustness_png(
            run.sweeps, "Robustness: error off the nominal arm (ILO vs CO vs static)")
        if progress is not None:
            progress(total, total)
    return files


def markdown(run: Section4, config_label: str) -> str:
    """The report text: what was run, the error table, robustness and the figures."""
    cfg, design = run.config, run.design
    sc, noise = cfg.scenario, cfg.scenario.noise
    lines = [
        f"# Section 4 reproduced: `{cfg.name}`",
        "",
        f"Generated by `tflm-codegen report {config_label}` (tflm-codegen {__version__}).",
        "The FE truth plant stands in for the paper's ADAMS model. ILO is the config's",
        "observer; CO the conventional observer (no tip feedback: "
        + ("the same K_e with K_p = 0" if design.route == "paper" else
           "the Kalman filter of the same noise model that measures the slider only")
        + "), also started at the measured slider position (CO meas.); static the",
        "measured tip deflection times the loaded first mode's ratio φ₁(x)/φ₁(L).",
        "",
        "## What was run",
        "",
        f"- config `{config_label}`, hash `{cfg.config_hash}`",
        f"- truth plant: FE beam with {cfg.truth_plant.fe_elements} Hermite elements, flexible "
        f"frequencies {_hz(run.plant_frequencies_hz)} Hz (slider free)",
        f"- observer model: {cfg.model.modes} assumed mode(s), `{cfg.model.basis}` basis, "
        f"`{cfg.model.formulation}` formulation"
        + (", force-disturbance state" if cfg.model.force_disturbance else "")
        + f", frequencies {_hz(design.model.frequencies_hz())} Hz; sample time "
        f"T = {cfg.observer.sample_time:g} s, exact ZOH",
        f"- scenario: {sc.duration:g} s; plant Z(0) = {sc.initial_offset:g} m, observer "
        f"started at {'the measured Z' if sc.observer_start == 'measured' else '0'}; "
        f"{_move(cfg)}; PD control {sc.controller_stiffness:g} N/m, "
        f"{sc.controller_damping:g} N s/m; sensor noise σ_Z = {noise.slider_position:g} m, "
        f"σ_ω = {noise.tip_deflection:g} m (seed {noise.seed}); errors from "
        f"t = {sc.metrics_start:g} s",
        f"- gains ({design.route} route): K_e = {_vector(design.K_e)} ({_ke_source(cfg)})",
        f"- K_p = {_vector(design.K_p)}",
        f"- spectral radius of Φ: ILO {design.spectral_radius:.12f}, "
        f"CO {run.conventional_radius:.12f}",
        "",
        "## Errors (truth − estimate)",
        "",
        *_error_table(run.metrics),
        "",
    ]
    if run.sweeps:
        lines += ["## Robustness", "", *robustness_markdown(run.sweeps), "",
                  f"![Robustness]({ROBUSTNESS_FIGURE})", ""]
    lines += ["## Figures", "", *(f"![{caption}]({name})" for name, caption in FIGURES.items()),
              ""]
    return "\n".join(lines)


def _move(cfg: Config) -> str:
    sc = cfg.scenario
    if sc.move is not None:
        return sc.move.label()
    return (f"move at {sc.acceleration:g} m/s² for {sc.acceleration_time:g} s, then constant "
            "velocity")


_TABLE_LABELS = {"ILO": "ILO", "CO": "CO", "CO_measured": "CO meas.", "static": "static"}


def _error_table(metrics: dict[str, Any]) -> list[str]:
    """Markdown table: RMS and normalized RMS of every estimator per point, tip, slider.

    Numbers are formatted ``.4e`` like ``tflm-codegen check``; ``—`` where an estimator
    has no value (the static estimate of the slider).
    """
    names = [n for n in _TABLE_LABELS if n in metrics]
    rows = [(f"w({p['x']:g} m)", "m", [metrics[n]["points"][i] for n in names])
            for i, p in enumerate(metrics["ILO"]["points"])]
    rows += [(label, unit, [metrics[n][key] for n in names])
             for label, unit, key in (("w(L), tip", "m", "tip_deflection"),
                                      ("Z, slider", "m", "slider_position"),
                                      ("dZ/dt, slider", "m/s", "slider_velocity"))]
    head = " | ".join(f"{_TABLE_LABELS[n]} rms" for n in names)
    pct = " | ".join(f"{_TABLE_LABELS[n]} %" for n in names)
    lines = [f"| signal | unit | {head} | {pct} |",
             "|---|---|" + "---:|" * (2 * len(names))]
    for label, unit, cells in rows:
        rms = " | ".join(f"{c['rms']:.4e}" if c else "—" for c in cells)
        rel = " | ".join(f"{100 * c['nrms']:.3g}" if c else "—" for c in cells)
        lines.append(f"| {label} | {unit} | {rms} | {rel} |")
    lines += ["", "% = RMS(error) / RMS(signal), from `scenario.metrics_start` on."]
    return lines


def convergence_png(histories: Sequence[tuple[int, np.ndarray]], conventional: float,
                    title: str, unit: str = "m s") -> bytes:
    """Fig. 4: best J per generation of each MPGA run.

    Parameters
    ----------
    histories : sequence of (seed, history)
        ``history[g]`` is the best J after generation g (inf until a feasible candidate
        is found; not drawn).
    conventional : float
        J of the conventional observer (no tip feedback), quoted in the legend.
    title : str
    unit : str
        Unit of J (empty: dimensionless).
    """
    from matplotlib.ticker import MaxNLocator

    fig, ax = figure(1, title)
    for seed, history in histories:
        ax[0].plot(np.arange(history.size), history, marker="o", markersize=3,
                   label=f"seed {seed}")
    ax[0].plot([], [], " ", label=f"CO (no tip feedback): J = {conventional:.4g} {unit}".rstrip())
    ax[0].xaxis.set_major_locator(MaxNLocator(integer=True))
    ax[0].set_xlabel("generation")
    ax[0].set_ylabel(f"best J ({unit})" if unit else "best J")
    ax[0].legend(fontsize="small")
    return png(fig)


def _slider_figure(run: Section4, signal: str, unit: str, label: str, caption: str) -> bytes:
    truth = getattr(run.truth, signal)
    fig, ax = figure(2, caption)
    ax[0].plot(run.truth.time, truth, **_STYLE["truth"])
    for name, est in run.estimates.items():
        if np.isnan(getattr(est, signal)).all():
            continue
        ax[0].plot(run.truth.time, getattr(est, signal), **_STYLE[name])
        ax[1].plot(run.truth.time, truth - getattr(est, signal), **_STYLE[name])
    ax[0].set_ylabel(f"{label} ({unit})")
    ax[1].set_ylabel(f"error ({unit})")
    ax[1].set_xlabel("t (s)")
    ax[0].legend(fontsize="small")
    ax[1].legend(fontsize="small")
    return png(fig)


def _vibration_figure(run: Section4, errors: bool, caption: str) -> bytes:
    points = run.config.observer.points
    fig, ax = figure(len(points), caption)
    t = run.truth.time
    for i, x in enumerate(points):
        truth = run.truth.deflection[:, i] * 1e3
        if not errors:
            ax[i].plot(t, truth, **_STYLE["truth"])
        for name, est in run.estimates.items():
            value = est.deflection[:, i] * 1e3
            ax[i].plot(t, truth - value if errors else value, **_STYLE[name])
        ax[i].set_ylabel(f"{'error of ' if errors else ''}w({x:g} m) (mm)")
        ax[i].legend(fontsize="small", loc="upper right")
    ax[-1].set_xlabel("t (s)")
    return png(fig)


_FIGURE_MAKERS = {
    "fig5_slider_position.png": partial(_slider_figure, signal="slider_position", unit="m",
                                        label="Z"),
    "fig6_slider_velocity.png": partial(_slider_figure, signal="slider_velocity", unit="m/s",
                                        label="dZ/dt"),
    "fig7_vibration.png": partial(_vibration_figure, errors=False),
    "fig8_vibration_error.png": partial(_vibration_figure, errors=True),
}


def _hz(values: np.ndarray) -> str:
    return ", ".join(f"{v:.4g}" for v in values)


def _vector(values: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.6g}" for v in values) + "]"


def _ke_source(cfg: Config) -> str:
    if cfg.observer.kalman is not None:
        return "the steady-state discrete Kalman filter of observer.noise and observer.kalman"
    return "the Riccati equation, eq. 16–17" if cfg.observer.riccati is not None else \
        "the config"
