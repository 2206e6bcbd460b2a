"""Cost of one observer step: generated C against a plain dense C baseline, side by side.

For 1, 2 and 3 assumed modes (configs derived from ``examples/paper_section4.yaml``) and
for the shipped design (``examples/paper_table1.yaml``: 2 loaded modes, a force
disturbance state, Kalman gains, nx = 7) the benchmark generates the firmware folder and
writes a hand-written dense C implementation
of the same innovation-form predictor step,

    x[k+1] = F x[k] + G_u u[k] + G_y (y[k] - C x[k])

(with the shipped design's gain schedule, (G_y + β ΔG) in place of G_y and β computed from
x[k] as the generated ``<name>_step`` does) with the same float32 constants (``const
float`` arrays, loops, no hand optimization), the same API shape (``init``/``step``) and
exactly the same compiler flags (:mod:`tflm_codegen.firmware_sim.toolchain.toolchain`). It
then measures, per configuration and implementation:

* instructions per ``step`` call on the emulated Cortex-M4 (qemu ``-icount shift=0`` and
  the port's exact instruction counter; emulated instructions, not cycles);
* host ns per step (1e6 steps over a prerecorded input, the two programs run alternately,
  :data:`REPEATS` times, median);
* flash (``text`` of the observer objects) and worst-case stack of ``step``
  (``-fstack-usage``: its own frame plus the frames it calls);
* the predict-only step (``<name>_predict``: the model's time update of a sample without
  measurements) against the full step, both counted statically in the Cortex-M4F object
  (``<name>_predict`` + ``<name>_casadi_predict`` against ``<name>_step`` +
  ``<name>_casadi_step``: straight-line code, so each instruction runs once per call; budget:
  predict-only <= the step).

Both implementations are checked to agree within the rigorous float32 error bound of
:mod:`tflm_codegen.firmware_sim.toolchain.float_error` (each lies within its bound of the float64
reference; with the gain schedule, each within its bound of the float64 step on its own
weights, and their difference is printed). It prints a Markdown table with ratios
generated / dense, then PASS/FAIL against the targets and exits with status 1 when one is missed.

Run: ``python3 benchmarks/step_cost.py [--keep DIR]``.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from string import Template

import numpy as np
import yaml

from tflm_codegen.config.document import Config, load_config
from tflm_codegen.design.observer import ObserverDesign, design_observer
from tflm_codegen.emit.c_literals import format_float32
from tflm_codegen.emit.casadi_step import NY
from tflm_codegen.emit.pipeline import generate, output_map, without_roundoff
from tflm_codegen.emit.render import render
from tflm_codegen.firmware_sim.toolchain import programs, replay, toolchain
from tflm_codegen.firmware_sim.toolchain.float_error import reference_and_bound
from tflm_codegen.sim.scenario import simulate_truth

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "examples" / "paper_section4.yaml"
"""The paper's design, from which the 1, 2 and 3 mode variants are derived."""
SHIPPED = ROOT / "examples" / "paper_table1.yaml"
MODES = (1, 2, 3)
QEMU_STEPS = 1000
"""Records replayed on qemu (the step is branch-free, so every call costs the same; with a
gain schedule the weight's branches vary it by a few instructions, the max is quoted)."""
HOST_STEPS = 1_000_000
REPEATS = 7
DENSE = "dense"
"""C prefix of the hand-written baseline."""

SHIPPED_LABEL = "shipped"
MAX_INSTRUCTIONS = {"1": 100, "3": 350, SHIPPED_LABEL: 350}
MAX_TEXT_1_MODE = 1024
MAX_STACK_1_MODE = 64

_DENSE_HEADER = Template("""\
/* dense.h - hand-written dense baseline of the observer step (benchmark only). */
#ifndef DENSE_H
#define DENSE_H

#define DENSE_NX $nx
#define DENSE_NY $ny

#define DENSE_NPOINTS $npoints

typedef struct {
    float xhat[DENSE_NX];
} dense_state_t;

typedef struct {
    float slider_pos;
    float slider_vel;
    float tip_deflection;
    float deflection[DENSE_NPOINTS];
} dense_estimate_t;

void dense_init(dense_state_t *s, float slider_pos0);
void dense_step(dense_state_t *s, float force, float slider_pos, float tip_deflection);
void dense_estimate(const dense_state_t *s, dense_estimate_t *e);

#endif /* DENSE_H */
""")

_DENSE_SOURCE = Template("""\
/* dense.c - x[k+1] = F x + G_u u + G_y (y - C x), plain loops over dense arrays. */
#include "dense.h"

static const float F[DENSE_NX][DENSE_NX] = $F;
static const float G_u[DENSE_NX] = $G_u;
static const float G_y[DENSE_NX][DENSE_NY] = $G_y;
static const float C[DENSE_NY][DENSE_NX] = $C;
$blend_constants
void dense_init(dense_state_t *s, float slider_pos0)
{
    int i;
    s->xhat[0] = slider_pos0;
    for (i = 1; i < DENSE_NX; ++i) {
        s->xhat[i] = 0.0f;
    }
}

void dense_step(dense_state_t *s, float force, float slider_pos, float tip_deflection)
{
    float y[DENSE_NY];
    float e[DENSE_NY];
    float xnext[DENSE_NX];
    int i;
    int j;
$blend_weight
    y[0] = slider_pos;
    y[1] = tip_deflection;
    for (i = 0; i < DENSE_NY; ++i) {
        e[i] = y[i];
        for (j = 0; j < DENSE_NX; ++j) {
            e[i] -= C[i][j] * s->xhat[j];
        }
    }
    for (i = 0; i < DENSE_NX; ++i) {
        xnext[i] = 0.0f;
        for (j = 0; j < DENSE_NX; ++j) {
            xnext[i] += F[i][j] * s->xhat[j];
        }
        xnext[i] += G_u[i] * force;
        for (j = 0; j < DENSE_NY; ++j) {
            xnext[i] += $gain * e[j];
        }
    }
    for (i = 0; i < DENSE_NX; ++i) {
        s->xhat[i] = xnext[i];
    }
}
""")

_DENSE_ESTIMATE = Template("""\
/* dense_estimate.c - out = H x, for the replay main's output lines (not measured). */
#include "dense.h"

static const float H[3 + DENSE_NPOINTS][DENSE_NX] = $H;

void dense_estimate(const dense_state_t *s, dense_estimate_t *e)
{
    float out[3 + DENSE_NPOINTS];
    int i;
    int j;
    for (i = 0; i < 3 + DENSE_NPOINTS; ++i) {
        out[i] = 0.0f;
        for (j = 0; j < DENSE_NX; ++j) {
            out[i] += H[i][j] * s->xhat[j];
        }
    }
    e->slider_pos = out[0];
    e->slider_vel = out[1];
    e->tip_deflection = out[2];
    for (i = 0; i < DENSE_NPOINTS; ++i) {
        e->deflection[i] = out[3 + i];
    }
}
""")

_HOST_TIMER = Template("""\
/* ${prefix}_timer.c - host ns per ${prefix}_step over a prerecorded input (benchmark). */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "${header}"

#define STEPS ${steps}L
#define WARMUP 10000L

int main(int argc, char **argv)
{
    FILE *input;
    float slider_pos0;
    float *records;
    long n = 0;
    long capacity = 1024;
    long k;
    long index = 0;
    struct timespec t0;
    struct timespec t1;
    ${prefix}_state_t state;
    volatile float sink;
    double ns;

    if (argc != 2 || (input = fopen(argv[1], "rb")) == NULL
        || fread(&slider_pos0, sizeof slider_pos0, 1, input) != 1) {
        fprintf(stderr, "usage: timer INPUT\\n");
        return 2;
    }
    records = malloc((size_t)capacity * 3u * sizeof *records);
    while (records != NULL && fread(records + 3 * n, sizeof *records, 3, input) == 3) {
        if (++n == capacity) {
            capacity *= 2;
            records = realloc(records, (size_t)capacity * 3u * sizeof *records);
        }
    }
    fclose(input);
    if (records == NULL || n == 0) {
        fprintf(stderr, "error: no records\\n");
        return 2;
    }
    ${prefix}_init(&state, slider_pos0);
    for (k = 0; k < WARMUP + STEPS; ++k) {
        const float *r = records + 3 * index;
        if (k == WARMUP) {
            clock_gettime(CLOCK_MONOTONIC, &t0);
        }
        ${prefix}_step(&state, r[0], r[1], r[2]);
        sink = state.xhat[0];
        if (++index == n) {
            index = 0;
        }
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    (void)sink;
    ns = (double)(t1.tv_sec - t0.tv_sec) * 1e9 + (double)(t1.tv_nsec - t0.tv_nsec);
    printf("%.4f\\n", ns / (double)STEPS);
    free(records);
    return 0;
}
""")


@dataclass(frozen=True)
class Variant:
    """One configuration: its generated folder, design and scenario records."""

    label: str
    """``1``, ``2``, ``3`` (modes of the derived paper design) or ``shipped``."""
    config: Config
    design: ObserverDesign
    out: Path
    work: Path
    records: np.ndarray
    """float32 (N, 3): force, Z, w(L)."""


@dataclass(frozen=True)
class Cost:
    """Measurements of one implementation of one configuration."""

    instructions: int
    host_ns: list[float]
    text: int
    """Flash of the observer objects (text + rodata), bytes."""
    step_text: int
    """Flash of init + step and what step calls, constants included, bytes."""
    stack: int
    """Worst-case stack of one step call (own frame plus callees), bytes."""
    states: np.ndarray
    """x̂[k+1] after each qemu step, float32 (QEMU_STEPS, nx)."""
    predict_static: int = 0
    """Instructions of ``<name>_predict`` and what it calls, counted in the object (generated
    only; 0 for the baseline, which has none)."""
    step_static: int = 0
    """The same count for ``<name>_step`` (generated only)."""

    @property
    def host_median(self) -> float:
        """Median of the host samples, ns per step."""
        return statistics.median(self.host_ns)


def derive_config(modes: int, folder: Path) -> Path:
    """Write the paper's example with ``modes`` assumed modes; returns the YAML path.

    Q keeps the example's Z and dZ/dt weights and puts 1e-6 on every modal coordinate and
    rate; K_p keeps the example's values on Z, q_1, dZ/dt, dq_1/dt and is 0 elsewhere.
    """
    raw = yaml.safe_load(BASE.read_text())
    base = raw["model"]["modes"]
    q, k_p = raw["observer"]["riccati"]["Q"], raw["observer"]["K_p"]
    extra = [0.0] * (modes - 1)
    raw["model"]["modes"] = modes
    raw["observer"]["riccati"]["Q"] = [q[0], *[1e-6] * modes, q[base + 1], *[1e-6] * modes]
    raw["observer"]["K_p"] = [k_p[0], k_p[1], *extra, k_p[base + 1], k_p[base + 2], *extra]
    path = folder / f"modes{modes}.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    derived, example = load_config(path), load_config(BASE)
    if derived.plant != example.plant or derived.scenario != example.scenario:
        raise RuntimeError(f"{path}: plant or scenario differ from {BASE} after the rewrite")
    return path


def prepare(label: str, root: Path) -> Variant:
    """Derive (``1``..``3``) or take (``shipped``), design (must be usable) and generate one
    configuration."""
    work = root / f"variant_{label}"
    work.mkdir(parents=True)
    path = SHIPPED if label == SHIPPED_LABEL else derive_config(int(label), work)
    config = load_config(path)
    design = design_observer(config)
    design.require_usable()
    out = generate(path, work / "out")
    truth = simulate_truth(config)
    records = np.column_stack((truth.force, truth.measurements)).astype(np.float32)
    return Variant(label, config, design, out, work, records)


def _c_array(values: np.ndarray) -> str:
    """C initializer of a 1-D or 2-D float array with float32 literals."""
    if values.ndim == 1:
        return "{" + ", ".join(format_float32(float(v)) for v in values) + "}"
    return "{\n    " + ",\n    ".join(_c_array(row) for row in values) + "\n}"


def _blend_parts(disc) -> dict[str, str]:
    """The dense step's gain-schedule parts (empty without one): ΔG, β as ``<name>_step``
    computes it, and the gain expression."""
    blend = disc.blend
    if blend is None:
        return {"blend_constants": "", "blend_weight": "", "gain": "G_y[i][j]"}
    slow, moving = (format_float32(v) for v in blend.speeds)
    inverse = format_float32(1.0 / (blend.speeds[1] - blend.speeds[0]))
    return {
        "blend_constants": f"static const float dG[DENSE_NX][DENSE_NY] = "
                           f"{_c_array(blend.gain_step)};\n",
        "blend_weight": (f"    float speed = s->xhat[{blend.velocity_state}];\n"
                         "    float beta;\n"
                         "    if (speed < 0.0f) {\n        speed = -speed;\n    }\n"
                         f"    if (speed <= {slow}) {{\n        beta = 1.0f;\n"
                         f"    }} else if (speed >= {moving}) {{\n        beta = 0.0f;\n"
                         f"    }} else {{\n        beta = ({moving} - speed) * {inverse};\n"
                         "    }"),
        "gain": "(G_y[i][j] + beta * dG[i][j])",
    }


def write_dense(variant: Variant) -> Path:
    """Write dense.h, dense.c, dense_estimate.c and the bare-metal main; returns their folder.

    The constants are those of the generated code: the emitter's F (roundoff residues
    dropped), Γ_u, Γ_y and C, each rounded to float32 by :func:`format_float32`. The main
    is the generated folder's own template (``templates/ports/baremetal/replay.in.c``)
    rendered for the prefix ``dense``, so both implementations are measured by the same
    program; ``dense_estimate`` (the output map, outside the measured call) only feeds its
    output lines.
    """
    disc = variant.design.discrete
    folder = variant.work / DENSE
    folder.mkdir()
    nx, points = disc.F.shape[0], variant.config.observer.points
    (folder / "dense.h").write_text(_DENSE_HEADER.substitute(nx=nx, ny=NY, npoints=len(points)))
    (folder / "dense.c").write_text(_DENSE_SOURCE.substitute(
        F=_c_array(without_roundoff(disc.F)), G_u=_c_array(disc.Gamma_u),
        G_y=_c_array(disc.Gamma_y), C=_c_array(disc.C), **_blend_parts(disc)))
    (folder / "dense_estimate.c").write_text(_DENSE_ESTIMATE.substitute(
        H=_c_array(output_map(variant.design, points))))
    (folder / "dense_replay_bm.c").write_text(render(
        "ports/baremetal/replay.in.c",
        {"name": DENSE, "NAME": DENSE.upper(), "generator": "benchmarks/step_cost.py"}))
    return folder


def _sections(obj: Path) -> dict[str, int]:
    """Section name -> size of an object (``arm-none-eabi-size -A``)."""
    text = subprocess.run([toolchain.require_tool("arm-none-eabi-size"), "-A", str(obj)],
                          capture_output=True, text=True, check=True).stdout
    sizes = {}
    for line in text.splitlines():
        fields = line.split()
        if len(fields) == 3 and fields[0].startswith(".") and fields[1].isdigit():
            sizes[fields[0]] = int(fields[1])
    return sizes


def _flash(objects: Sequence[Path], skip: Sequence[str] = ()) -> int:
    """Bytes of code and read-only data in ``objects``, without the sections ``skip``."""
    return sum(size for obj in objects for name, size in _sections(obj).items()
               if name.startswith((".text", ".rodata")) and name not in skip)


def _run_qemu(elf: Path, input_path: Path, nx: int) -> tuple[int, np.ndarray]:
    """Instructions of one step call (checked constant) and the replayed states."""
    output = replay.parse_output(programs.run_arm(elf, [input_path]), nx)
    low, high = output.counts["step_min"], output.counts["step_max"]
    if low != high:
        print(f"note: {elf.name}: step costs {low}..{high} instructions; quoting the max")
    return high, output.states


def _objects(image: toolchain.ArmImage, stems: Sequence[str]) -> list[Path]:
    """The objects of ``image`` built from the sources named ``stems``."""
    found = [o for o in image.objects if o.stem in stems]
    if len(found) != len(stems):
        raise RuntimeError(f"objects {stems} not all in {image.elf}")
    return found


def _stack(objects: Sequence[Path], path: Sequence[str]) -> int:
    """Sum of the frames of the functions on the call path (gcc ``.su`` files)."""
    su_files = [o.with_suffix(".su") for o in objects]
    if toolchain.dynamic_stack_functions(su_files):
        raise RuntimeError(f"dynamic stack frames in {objects}")
    usage = toolchain.stack_usage(su_files)
    return sum(usage[f] for f in path)


def _static_instructions(objects: Sequence[Path], functions: Sequence[str]) -> int:
    """Instructions of straight-line ``functions`` in ``objects`` (each runs once per call)."""
    total = 0
    for function in functions:
        found = [o for o in objects if function in toolchain.defined_symbols(o)]
        if len(found) != 1:
            raise RuntimeError(f"{function}: defined in {len(found)} of {objects}")
        total += len(toolchain.disassemble(found[0], function))
    return total


def _self_contained(objects: Sequence[Path]) -> None:
    """Neither implementation may call into libc or libgcc (memcpy, soft double, ...)."""
    defined = set().union(*(toolchain.defined_symbols(o) for o in objects))
    for obj in objects:
        missing = toolchain.undefined_symbols(obj) - defined
        if missing:
            raise RuntimeError(f"{obj.name} calls {sorted(missing)}")


def build_host_timer(prefix: str, header: str, sources: Sequence[Path], include: Path,
                     build: Path) -> Path:
    """Host timing program of one implementation, strict host flags."""
    main = build / f"{prefix}_timer.c"
    build.mkdir(parents=True, exist_ok=True)
    main.write_text(_HOST_TIMER.substitute(prefix=prefix, header=header, steps=HOST_STEPS))
    return toolchain.host_build_executable([*sources, main], build / f"{prefix}_timer",
                                           include_dirs=[include])


def time_host(programs: Sequence[Path], input_path: Path) -> list[list[float]]:
    """ns per step of each program, run alternately :data:`REPEATS` times."""
    results: list[list[float]] = [[] for _ in programs]
    for _ in range(REPEATS):
        for program, samples in zip(programs, results, strict=True):
            out = subprocess.run([str(program), str(input_path)], capture_output=True,
                                 text=True, check=True, timeout=60).stdout
            samples.append(float(out))
    return results


def measure(variant: Variant) -> tuple[Cost, Cost]:
    """(generated, dense) costs of one configuration."""
    name, nx, work = variant.config.name, variant.config.state_dim, variant.work
    dense = write_dense(variant)
    qemu_input = replay.write_input(work / "qemu.bin", 0.0, variant.records[:QEMU_STEPS])
    host_input = replay.write_input(work / "host.bin", 0.0, variant.records)

    gen_image = programs.build_arm(programs.OBSERVER_REPLAY, variant.out, work / "arm")
    dense_image = toolchain.arm_build_semihosted(
        [dense / "dense.c", dense / "dense_estimate.c", dense / "dense_replay_bm.c"],
        work / "arm" / "dense_replay_bm.elf",
        include_dirs=[dense], port_dir=variant.out / "ports" / "baremetal")
    gen_objects = _objects(gen_image, (name, f"{name}_casadi"))
    dense_objects = _objects(dense_image, (DENSE,))
    _self_contained(gen_objects)
    _self_contained(dense_objects)
    gen_count, gen_states = _run_qemu(gen_image.elf, qemu_input, nx)
    dense_count, dense_states = _run_qemu(dense_image.elf, qemu_input, nx)

    timers = [
        build_host_timer(name, f"{name}.h", programs.core_sources(variant.out), variant.out,
                         work / "host"),
        build_host_timer(DENSE, "dense.h", [dense / "dense.c"], dense, work / "host"),
    ]
    gen_ns, dense_ns = time_host(timers, host_input)

    generated = Cost(
        instructions=gen_count, host_ns=gen_ns, text=_flash(gen_objects),
        step_text=_flash(gen_objects, skip=(f".text.{name}_estimate",
                                            f".text.{name}_casadi_output",
                                            f".text.{name}_predict",
                                            f".text.{name}_casadi_predict",
                                            f".rodata.{name}_points")),
        stack=_stack(gen_objects, (f"{name}_step", f"{name}_casadi_step")),
        states=gen_states,
        predict_static=_static_instructions(gen_objects, (f"{name}_predict",
                                                          f"{name}_casadi_predict")),
        step_static=_static_instructions(gen_objects, (f"{name}_step",
                                                       f"{name}_casadi_step")))
    baseline = Cost(
        instructions=dense_count, host_ns=dense_ns, text=_flash(dense_objects),
        step_text=_flash(dense_objects), stack=_stack(dense_objects, ("dense_step",)),
        states=dense_states)
    return generated, baseline


def agreement(variant: Variant, generated: Cost, baseline: Cost) -> tuple[bool, str]:
    """Whether the two implementations agree within their float32 error bounds.

    Each computed trajectory lies within its bound of the float64 reference
    (:func:`reference_and_bound`), so without a gain schedule, whose reference is common,
    |generated − dense| <= bound(generated) + bound(dense). With one each must lie within
    its bound of the float64 step on its own weights (the weights follow each one's state,
    so there is no common reference), and the largest difference of their estimates is
    printed.
    """
    disc = variant.design.discrete
    records = variant.records[:QEMU_STEPS]
    compared = [reference_and_bound(disc, variant.design.certificate, cost.states, records,
                                    F_emitted=without_roundoff(disc.F))
                for cost in (generated, baseline)]
    diff = np.abs(generated.states.astype(float) - baseline.states.astype(float))
    identical = float(np.mean(generated.states.view(np.uint32) == baseline.states.view(np.uint32)))
    same_shape = generated.states.shape == baseline.states.shape
    tiny = np.finfo(float).tiny
    if disc.blend is None:
        bound = compared[0][1] + compared[1][1]
        worst = float(np.max(diff / np.maximum(bound, tiny)))
        ok = bool(np.all(diff <= bound)) and same_shape
        return ok, (f"{variant.label}: generated vs dense on qemu: {identical:.1%} of "
                    f"states bit-identical, worst |diff| / float32 bound = {worst:.3g}")
    ratios = [float(np.max(np.abs(cost.states.astype(float) - reference)
                           / np.maximum(bound, tiny)))
              for cost, (reference, bound) in zip((generated, baseline), compared, strict=True)]
    H = output_map(variant.design, variant.config.observer.points)
    estimates = [cost.states.astype(float) @ H.T for cost in (generated, baseline)]
    spread = float(np.max(np.abs(estimates[0] - estimates[1]).max(axis=0)
                          / np.ptp(estimates[0], axis=0)))
    ok = max(ratios) <= 1.0 and same_shape
    return ok, (f"{variant.label}: generated vs dense on qemu: {identical:.1%} of states "
                f"bit-identical, worst |error| / float32 bound of each against the float64 "
                f"step on its own weights = {ratios[0]:.3g} / {ratios[1]:.3g}, largest "
                f"|diff| of an estimate / its range {spread:.3g}")


def _ratio(a: float, b: float) -> str:
    """a / b with two decimals."""
    return f"{a / b:.2f}"


def table(rows: Sequence[tuple[str, Cost, Cost]]) -> str:
    """Markdown table of the measurements; ratios are generated / dense."""
    head = ("| design | generated instr/step | dense instr/step | ratio | host ns generated "
            "| host ns dense | ratio | text B generated | text B dense | ratio "
            "| text B generated init+step | stack B generated | stack B dense |")
    lines = [head, "|" + "---:|" * head.count(" | ") + "---:|"]
    for modes, gen, dense in rows:
        lines.append(
            f"| {modes} | {gen.instructions} | {dense.instructions} "
            f"| {_ratio(gen.instructions, dense.instructions)} "
            f"| {gen.host_median:.2f} | {dense.host_median:.2f} "
            f"| {_ratio(gen.host_median, dense.host_median)} "
            f"| {gen.text} | {dense.text} | {_ratio(gen.text, dense.text)} "
            f"| {gen.step_text} | {gen.stack} | {dense.stack} |")
    return "\n".join(lines)


def verdicts(rows: Sequence[tuple[str, Cost, Cost]]) -> list[tuple[bool, str]]:
    """(passed, description) of every target.

    Gated: the absolute targets of the issue, and "never worse than the dense baseline"
    for the step cost (emulated instructions, exact; host ns, medians). Flash and stack
    against the baseline are reported, not gated.
    """
    checks = []
    for modes, gen, dense in rows:
        limit = MAX_INSTRUCTIONS.get(modes)
        if limit is not None:
            checks.append((gen.instructions <= limit,
                           f"{modes}: {gen.instructions} <= {limit} instructions/step"))
        checks.append((gen.instructions <= dense.instructions,
                       f"{modes}: generated {gen.instructions} <= dense "
                       f"{dense.instructions} instructions/step"))
        checks.append((gen.host_median <= dense.host_median,
                       f"{modes}: generated {gen.host_median:.2f} <= dense "
                       f"{dense.host_median:.2f} host ns/step (medians)"))
        checks.append((gen.predict_static <= gen.step_static,
                       f"{modes}: predict-only {gen.predict_static} <= step "
                       f"{gen.step_static} instructions (static, straight-line; ratio "
                       f"{_ratio(gen.predict_static, gen.step_static)})"))
        if modes == "1":
            checks.append((gen.text <= MAX_TEXT_1_MODE,
                           f"1 mode: observer text {gen.text} B <= {MAX_TEXT_1_MODE} B"))
            checks.append((gen.stack <= MAX_STACK_1_MODE,
                           f"1 mode: step stack {gen.stack} B <= {MAX_STACK_1_MODE} B"))
    return checks


def _parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--keep", type=Path, default=None,
                        help="build in this (new) folder and keep it (default: a temp dir)")
    return parser.parse_args(argv)


def run(root: Path) -> int:
    """Measure every configuration under ``root``; print the report; 0 when all pass."""
    rows, checks = [], []
    for modes in [*map(str, MODES), SHIPPED_LABEL]:
        variant = prepare(modes, root)
        generated, baseline = measure(variant)
        checks.append(agreement(variant, generated, baseline))
        rows.append((modes, generated, baseline))
    print(f"## step cost ({QEMU_STEPS} qemu steps; host: {HOST_STEPS} steps x {REPEATS} "
          "alternating runs, median)\n")
    print(table(rows))
    print()
    for modes, gen, dense in rows:
        print(f"host ns samples, {modes}: generated "
              f"{' '.join(f'{v:.2f}' for v in gen.host_ns)}; dense "
              f"{' '.join(f'{v:.2f}' for v in dense.host_ns)}")
    print()
    checks += verdicts(rows)
    for ok, text in checks:
        print(f"{'PASS' if ok else 'FAIL'}  {text}")
    return 0 if all(ok for ok, _ in checks) else 1


def main(argv: Sequence[str] | None = None) -> int:
    args = _parse_args(argv)
    if args.keep is not None:
        args.keep.mkdir(parents=True)
        return run(args.keep)
    with tempfile.TemporaryDirectory(prefix="step_cost_") as tmp:
        return run(Path(tmp))


if __name__ == "__main__":
    sys.exit(main())
