"""Tests of :mod:`tflm_codegen.emit.casadi_step`: the CasADi-emitted observer step as C99.

The emitted C is compiled with the strict warning set on the host and for the Cortex-M4F,
inspected (includes, static state, literals, symbols, instruction count) and run on the
host against a float64 reference with a derived float32 error bound.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

from tflm_codegen.emit import casadi_step
from tflm_codegen.emit.c_literals import format_float32
from tflm_codegen.emit.casadi_step import NY, CasadiOutputError, emit_observer, emit_observer_c
from tflm_codegen.firmware_sim.toolchain import toolchain
from tflm_codegen.firmware_sim.toolchain.float_error import output_error_bound, state_error_bound

WARNINGS = list(toolchain.COMMON_FLAGS)
ARM_FLAGS = list(toolchain.ARM_FLAGS)
ARM_GCC = "arm-none-eabi-gcc"
PREFIX = "obs"
STEPS = 1000
MODES = {4: 1, 8: 3}  # nx -> number of flexible modes n (nx = 2n + 2)
INSTRUCTION_BUDGET = {4: 100, 8: 350}
needs_arm = pytest.mark.toolchain  # CI installs the arm toolchain; never skipped

# Floating literals as C spells them (digits with a point or an exponent), optional suffix.
FLOAT_LITERAL = re.compile(
    r"(?<![\w.])(?:\d+\.\d*|\.\d+|\d+(?=[eE]))(?:[eE][+-]?\d+)?[fFlL]?(?![\w.])"
)


def observer_matrices(n_modes: int, seed: int, n_points: int = 2):
    """A realistic, seeded observer: ZOH flexible arm at 1 kHz with a Kalman predictor gain.

    Slider mass coupled to ``n_modes`` lightly damped modes (3..150 Hz), viscous guide
    friction; C and H as the product uses them (slider position, tip deflection; H adds
    slider velocity and two interior points). F has a double eigenvalue at 1 (rigid body),
    F − G_y C is stable. The predict-only step is the plant's ZOH, as in the product's
    Kalman design (A_d = F, B_d = G_u).
    """
    rng = np.random.default_rng(seed)
    nq = n_modes + 1
    nx = 2 * nq
    coupling = rng.uniform(0.2, 0.6, n_modes)
    mass = np.eye(nq)
    mass[0, 0] = 2.0 + coupling @ coupling
    mass[0, 1:] = mass[1:, 0] = coupling
    omega = 2 * np.pi * np.sort(rng.uniform(3.0, 150.0, n_modes))
    stiffness = np.diag(np.r_[0.0, omega**2])
    damping = np.diag(np.r_[2.0, 2 * 0.02 * omega])
    inverse = np.linalg.inv(mass)
    a_c = np.block([[np.zeros((nq, nq)), np.eye(nq)], [-inverse @ stiffness, -inverse @ damping]])
    b_c = np.r_[np.zeros(nq), inverse[:, 0]]
    augmented = np.zeros((nx + 1, nx + 1))
    augmented[:nx, :nx] = a_c * 1e-3
    augmented[:nx, nx] = b_c * 1e-3
    zoh = sla.expm(augmented)
    F, G_u = zoh[:nx, :nx], zoh[:nx, nx:]
    C = np.zeros((NY, nx))
    C[0, 0] = 1.0
    C[1, 1:nq] = rng.uniform(-2.0, 2.0, n_modes)
    process = np.diag(np.r_[np.full(nq, 1e-10), np.full(nq, 1e-6)])
    sensor = np.diag([1e-10, 1e-8])
    P = sla.solve_discrete_are(F.T, C.T, process, sensor)
    G_y = F @ P @ C.T @ np.linalg.inv(C @ P @ C.T + sensor)
    H = np.zeros((3 + n_points, nx))
    H[0, 0] = 1.0
    H[1, nq] = 1.0
    H[2] = C[1]
    H[3:, 1:nq] = rng.uniform(-1.5, 1.5, (n_points, n_modes))
    return F, G_u, G_y, C, H, F, G_u


def run(command: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    """Run a tool; fail the test with its output if it exits non-zero."""
    done = subprocess.run(command, cwd=cwd, capture_output=True, text=True, check=False)
    assert done.returncode == 0, f"{' '.join(command)}\n{done.stdout}\n{done.stderr}"
    return done


def write_emitted(folder: Path, emitted: casadi_step.ObserverC) -> Path:
    """Write header and source into ``folder``; return the source path."""
    (folder / emitted.header_name).write_text(emitted.header)
    source = folder / f"{emitted.prefix}_casadi.c"
    source.write_text(emitted.source)
    return source


HARNESS = r"""
#include <stdio.h>
#include <string.h>
#include "obs_casadi.h"

enum { NX = OBS_CASADI_NX, NOUT = OBS_CASADI_NOUT };

/* trajectory IN OUT: IN holds float records (u, y0, y1); x starts at 0. Writes x[k+1]
 * and H x[k+1] per record and checks that the in-place update gives the same bits.
 * evaluate IN OUT: IN holds records (x[NX], u, y0, y1); writes (step, H x) for each.
 * predict IN OUT: IN holds records (x[NX], u, y0, y1); writes (predict, H x) for each
 * (y unused), and checks that the in-place predict gives the same bits. */
int main(int argc, char **argv) {
  float x[NX + 3] = {0}, xin[NX] = {0}, xnext[NX], out[NOUT];
  const int trajectory = argc == 4 && strcmp(argv[1], "trajectory") == 0;
  const int predict = argc == 4 && strcmp(argv[1], "predict") == 0;
  const size_t width = trajectory ? 3 : NX + 3;
  float *const w = trajectory ? x + NX : x;
  FILE *in, *res;
  if (argc != 4 || (!trajectory && !predict && strcmp(argv[1], "evaluate") != 0)) return 2;
  in = fopen(argv[2], "rb");
  res = fopen(argv[3], "wb");
  if (in == NULL || res == NULL) return 2;
  while (fread(w, sizeof w[0], width, in) == width) {
    if (predict) {
      memcpy(xin, x, sizeof xin);
      obs_casadi_predict(x, x[NX], xnext);
      obs_casadi_predict(xin, x[NX], xin);
      if (memcmp(xnext, xin, sizeof xin) != 0) return 3;
    } else {
      obs_casadi_step(x, x[NX], x + NX + 1, xnext);
    }
    if (trajectory) {
      obs_casadi_step(xin, x[NX], x + NX + 1, xin);
      if (memcmp(xnext, xin, sizeof xin) != 0) return 3;
      memcpy(x, xnext, sizeof xnext);
    }
    obs_casadi_output(x, out);
    fwrite(trajectory ? x : xnext, sizeof x[0], NX, res);
    fwrite(out, sizeof out[0], NOUT, res);
  }
  fclose(in);
  return fclose(res) == 0 ? 0 : 2;
}
"""


@pytest.fixture(scope="module", params=sorted(MODES), ids=lambda nx: f"nx{nx}")
def case(request):
    """(nx, matrices, emitted C) for each tested state dimension."""
    nx = request.param
    matrices = observer_matrices(MODES[nx], seed=nx)
    return nx, matrices, emit_observer(PREFIX, *matrices)


@pytest.fixture(scope="module")
def host_program(case, tmp_path_factory) -> Path:
    """The emitted C compiled strictly (-O2) and linked into the host harness."""
    nx, _, emitted = case
    folder = tmp_path_factory.mktemp(f"host{nx}")
    source = write_emitted(folder, emitted)
    run(["gcc", *WARNINGS, "-O2", "-c", source.name, "-o", "step.o"], folder)
    (folder / "harness.c").write_text(HARNESS)
    run(["gcc", "-std=c99", "-O2", "-ffp-contract=off", "-c", "harness.c"], folder)
    run(["gcc", "harness.o", "step.o", "-o", "harness"], folder)
    return folder / "harness"


@pytest.fixture(scope="module")
def arm_object(case, tmp_path_factory) -> Path:
    """The emitted C compiled strictly for the Cortex-M4F at -Os."""
    nx, _, emitted = case
    folder = tmp_path_factory.mktemp(f"arm{nx}")
    source = write_emitted(folder, emitted)
    run([ARM_GCC, *WARNINGS, *ARM_FLAGS, "-c", source.name, "-o", "step.o"], folder)
    return folder / "step.o"


def simulate_inputs(F, G_u, C, seed: int) -> np.ndarray:
    """(STEPS, 3) float32 records (u, y0, y1): the plant under a random force plus noise."""
    rng = np.random.default_rng(seed)
    force = rng.normal(0.0, 5.0, STEPS)
    state = np.zeros(F.shape[0])
    records = np.empty((STEPS, 3))
    for k in range(STEPS):
        records[k] = [force[k], *(C @ state + rng.normal(0.0, 1e-5, NY))]
        state = F @ state + G_u[:, 0] * force[k]
    return records.astype(np.float32)


def reference(F, G_u, G_y, C, inputs: np.ndarray) -> np.ndarray:
    """Float64 observer states x[1..K] from x[0] = 0 for float32 input records."""
    records = inputs.astype(np.float64)
    state = np.zeros(F.shape[0])
    states = np.empty((len(records), F.shape[0]))
    for k, (u, *y) in enumerate(records):
        state = F @ state + G_u[:, 0] * u + G_y @ (np.array(y) - C @ state)
        states[k] = state
    return states


def step_instructions(obj: Path, function: str) -> list[str]:
    """Mnemonics of ``function`` in ``obj``, without literal-pool words and alignment nops.

    The function is straight-line, so this static count is also the count executed per
    call (for nx >= 10 GCC places a pool mid-function behind one ``b.n``, counted).
    """
    listing = run(
        ["arm-none-eabi-objdump", "-d", "--no-show-raw-insn", obj.name], obj.parent
    ).stdout
    body = listing.split(f"<{function}>:\n", 1)[1].split("\n\n", 1)[0]
    mnemonics = [line.split("\t")[1] for line in body.splitlines() if "\t" in line]
    return [m for m in mnemonics if m not in (".word", ".short", "nop")]


def test_host_object_compiles_strictly(host_program):
    assert host_program.exists()


def test_matches_float64_reference_within_derived_bound(case, host_program, tmp_path):
    nx, (F, G_u, G_y, C, H, _, _), emitted = case
    inputs = simulate_inputs(F, G_u, C, seed=100 + nx)
    (tmp_path / "in.bin").write_bytes(inputs.tobytes())
    run([str(host_program), "trajectory", "in.bin", "out.bin"], tmp_path)
    record = np.fromfile(tmp_path / "out.bin", dtype=np.float32).reshape(STEPS, nx + emitted.n_out)
    computed, outputs = record[:, :nx].astype(np.float64), record[:, nx:].astype(np.float64)

    expected = reference(F, G_u, G_y, C, inputs)
    bound = state_error_bound(F, G_u[:, 0], G_y, C, computed, inputs)
    error = np.abs(computed - expected)
    assert np.all(error <= bound), f"worst error/bound {np.max(error / bound):.3g}"
    # Not vacuous: it pins every component to a small fraction of its range.
    assert np.all(np.max(bound, axis=0) < 0.1 * np.max(np.abs(expected), axis=0))

    out_bound = output_error_bound(H, bound, computed)
    assert np.all(np.abs(outputs - expected @ H.T) <= out_bound)


def test_unit_probes_reproduce_float32_matrices_exactly(case, host_program, tmp_path):
    """Probes whose every rounding is exact, so the result is the float32 constant itself.

    x = 0, u = 1, y = 0 gives G_u; x = 0, y = e_k gives column k of G_y; x = e_j with
    y = C e_j (so the innovation is exactly 0) gives column j of F, and H e_j column j of H.
    """
    nx, (F, G_u, G_y, C, H, _, _), _ = case
    single = [m.astype(np.float32) for m in (F, G_u, G_y, C, H)]
    probes = [np.r_[np.zeros(nx), 1.0, 0.0, 0.0]]
    probes += [np.r_[np.zeros(nx), 0.0, np.eye(NY)[k]] for k in range(NY)]
    probes += [np.r_[np.eye(nx)[j], 0.0, single[3][:, j]] for j in range(nx)]
    (tmp_path / "in.bin").write_bytes(np.array(probes, dtype=np.float32).tobytes())
    run([str(host_program), "evaluate", "in.bin", "out.bin"], tmp_path)
    record = np.fromfile(tmp_path / "out.bin", dtype=np.float32).reshape(len(probes), -1)
    steps, outputs = record[:, :nx], record[1 + NY :, nx:]
    np.testing.assert_array_equal(steps[0], single[1][:, 0])
    np.testing.assert_array_equal(steps[1 : 1 + NY], single[2].T)
    np.testing.assert_array_equal(steps[1 + NY :], single[0].T)
    np.testing.assert_array_equal(outputs, single[4].T)


def test_predict_only_probes_reproduce_its_own_matrices_exactly(tmp_path):
    """The predict-only step is A_d x + B_d u with its own matrices (here deliberately not
    F and G_u): x = e_j, u = 0 gives column j of A_d, x = 0, u = 1 gives B_d, exactly; a
    random state and force agree with float64 to the float32 rounding of ~2 nx terms."""
    F, G_u, G_y, C, H, _, _ = observer_matrices(2, seed=11)
    rng = np.random.default_rng(12)
    nx = F.shape[0]
    A_d = F + rng.uniform(-1e-3, 1e-3, F.shape) * (F != 0)
    B_d = G_u * rng.uniform(0.5, 1.5, G_u.shape)
    emitted = emit_observer(PREFIX, F, G_u, G_y, C, H, A_d, B_d)
    source = write_emitted(tmp_path, emitted)
    run(["gcc", *WARNINGS, "-O2", "-c", source.name, "-o", "step.o"], tmp_path)
    (tmp_path / "harness.c").write_text(HARNESS)
    run(["gcc", "-std=c99", "-O2", "-ffp-contract=off", "-c", "harness.c"], tmp_path)
    run(["gcc", "harness.o", "step.o", "-o", "harness"], tmp_path)
    state, force = rng.uniform(-1.0, 1.0, nx), rng.uniform(-5.0, 5.0)
    probes = [np.r_[np.zeros(nx), 1.0, 0.0, 0.0]]
    probes += [np.r_[np.eye(nx)[j], 0.0, 7.0, -7.0] for j in range(nx)]   # y is not read
    probes += [np.r_[state, force, 0.0, 0.0]]
    (tmp_path / "in.bin").write_bytes(np.array(probes, dtype=np.float32).tobytes())
    run([str(tmp_path / "harness"), "predict", "in.bin", "out.bin"], tmp_path)
    predicted = np.fromfile(tmp_path / "out.bin", dtype=np.float32).reshape(len(probes), -1)
    predicted = predicted[:, :nx]
    np.testing.assert_array_equal(predicted[0], B_d[:, 0].astype(np.float32))
    np.testing.assert_array_equal(predicted[1:-1], A_d.T.astype(np.float32))
    x32, u32 = state.astype(np.float32).astype(float), float(np.float32(force))
    expected = A_d.astype(np.float32).astype(float) @ x32 + B_d[:, 0].astype(np.float32) * u32
    scale = np.abs(A_d) @ np.abs(x32) + np.abs(B_d[:, 0] * u32)
    assert np.all(np.abs(predicted[-1] - expected) <= 2 * nx * 2**-24 * scale)


@needs_arm
def test_predict_only_step_costs_no_more_than_the_step(case, arm_object):
    nx, _, emitted = case
    predict = step_instructions(arm_object, emitted.predict_function)
    step = step_instructions(arm_object, emitted.step_function)
    print(f"nx={nx}: {len(predict)} instructions in {emitted.predict_function}, "
          f"{len(step)} in {emitted.step_function}")
    assert len(predict) <= len(step)
    assert predict[-1] == "bx"
    assert not any(m in ("push", "vpush", "sub") for m in predict)


@needs_arm
def test_arm_object_has_no_double_no_externals_no_mutable_data(arm_object):
    symbols = run(["arm-none-eabi-nm", arm_object.name], arm_object.parent).stdout
    assert "__aeabi_d" not in symbols
    assert "__aeabi_f2d" not in symbols
    undefined = run(["arm-none-eabi-nm", "-u", arm_object.name], arm_object.parent).stdout
    assert undefined.strip() == ""  # no libm, no libgcc helpers, no memcpy
    sizes = run(["arm-none-eabi-size", "-A", arm_object.name], arm_object.parent).stdout
    sections = dict(re.findall(r"^(\.\w+)\s+(\d+)", sizes, re.MULTILINE))
    assert int(sections.get(".data", 0)) == 0
    assert int(sections.get(".bss", 0)) == 0


@needs_arm
def test_step_instruction_count_within_budget(case, arm_object):
    nx, _, emitted = case
    mnemonics = step_instructions(arm_object, emitted.step_function)
    print(f"nx={nx}: {len(mnemonics)} instructions in {emitted.step_function}")
    assert len(mnemonics) <= INSTRUCTION_BUDGET[nx]
    assert mnemonics[-1] == "bx"
    conditional = re.compile(r"cbn?z|bl.*|b(eq|ne|cs|hs|cc|lo|mi|pl|vs|vc|hi|ls|ge|lt|gt|le)\b.*")
    assert not any(conditional.fullmatch(m) for m in mnemonics)  # no calls, no loops
    assert not any(m in ("push", "vpush", "sub") for m in mnemonics)  # no stack frame


def test_includes_only_its_own_header(case):
    _, _, emitted = case
    includes = re.findall(r"^\s*#\s*include\s*(\S+)", emitted.source, re.MULTILINE)
    assert includes == [f'"{emitted.header_name}"']
    header_includes = re.findall(r"^\s*#\s*include\s*(\S+)", emitted.header, re.MULTILINE)
    assert set(header_includes) <= {"<stdint.h>", "<stddef.h>", "<stdbool.h>"}
    for text in (emitted.source, emitted.header):
        assert "math.h" not in text
        assert "casadi_" not in text.replace(f"{PREFIX}_casadi_", "")


def test_no_mutable_static_state_or_heap(case):
    _, _, emitted = case
    assert not re.search(r"\bstatic\b(?!\s+const\b)", emitted.source)
    assert not re.search(r"\b(malloc|calloc|realloc|free|double)\b", emitted.source)
    # At file scope there is nothing but the include and the three function definitions.
    code = re.sub(r"/\*.*?\*/", "", emitted.source, flags=re.DOTALL)
    file_scope = re.sub(r"\{\n.*?\n\}", "{}", code, flags=re.DOTALL)
    lines = [line for line in file_scope.splitlines() if line.strip()]
    assert lines == [
        f'#include "{emitted.header_name}"',
        f"void {emitted.step_function}(const float *x, float u, const float *y, float *xnext) {{}}",
        f"void {emitted.predict_function}(const float *x, float u, float *xnext) {{}}",
        f"void {emitted.output_function}(const float *x, float *out) {{}}",
    ]


def test_literals_are_float_and_correctly_rounded(case):
    _, matrices, emitted = case
    literals = FLOAT_LITERAL.findall(emitted.source)
    assert literals
    assert all(literal.endswith("f") for literal in literals)
    entries = {np.float32(v) for m in matrices for v in np.abs(m).ravel()}
    for literal in literals:
        assert np.float32(abs(float(literal[:-1]))) in entries, literal


def test_structural_zeros_and_ones_cost_nothing(case):
    _, (F, G_u, G_y, C, H, A_d, B_d), emitted = case
    rest, output_text = emitted.source.split(f"void {emitted.output_function}(")
    step_text, predict_text = rest.split(f"void {emitted.predict_function}(")
    product = re.compile(r"=\(a\d+\*a\d+\);")

    def scaled(*matrices):
        return sum(int(np.sum((m != 0) & (np.abs(m) != 1))) for m in matrices)

    assert len(product.findall(step_text)) == scaled(F, G_u, G_y, C)
    assert len(product.findall(predict_text)) == scaled(A_d, B_d)
    assert len(product.findall(output_text)) == scaled(H)
    for literal in FLOAT_LITERAL.findall(emitted.source):
        assert abs(float(literal[:-1])) not in (0.0, 1.0)


def test_emission_is_deterministic(case):
    _, matrices, emitted = case
    again = emit_observer_c(PREFIX, *(m.tolist() for m in matrices))
    assert again == (emitted.header, emitted.source)
    assert emit_observer(PREFIX, *matrices) == emitted


def test_unused_parameters_still_compile(tmp_path):
    F, _, G_y, C, H, A_d, _ = observer_matrices(1, seed=7)
    emitted = emit_observer(PREFIX, F, np.zeros(4), np.zeros_like(G_y), C, np.zeros_like(H),
                            A_d, np.zeros(4))
    assert "(void)u;" in emitted.source and "(void)y;" in emitted.source
    predict = emitted.source.split(f"void {emitted.predict_function}(")[1]
    assert "(void)u;" in predict.split(f"void {emitted.output_function}(")[0]
    source = write_emitted(tmp_path, emitted)
    run(["gcc", *WARNINGS, "-O2", "-c", source.name], tmp_path)


def _good(nx: int = 4):
    return {
        "F": np.eye(nx),
        "G_u": np.zeros((nx, 1)),
        "G_y": np.zeros((nx, NY)),
        "C": np.zeros((NY, nx)),
        "H": np.zeros((3, nx)),
        "A_d": np.eye(nx),
        "B_d": np.zeros((nx, 1)),
    }


@pytest.mark.parametrize(
    ("name", "value", "message"),
    [
        ("F", np.zeros((3, 4)), "F: expected (4, 4) but found (3, 4)"),
        ("F", np.zeros((3, 3)), "F: expected (nx, nx) with nx = 2n+2"),
        ("F", np.zeros(4), "F: expected (nx, nx) with nx = 2n+2"),
        ("G_u", np.zeros(3), "G_u: expected (4, 1) but found (3,)"),
        ("G_u", np.zeros((4, 2)), "G_u: expected (4, 1) but found (4, 2)"),
        ("G_y", np.zeros((4, 3)), "G_y: expected (4, 2) but found (4, 3)"),
        ("C", np.zeros((4, 2)), "C: expected (2, 4) but found (4, 2)"),
        ("H", np.zeros((2, 5)), "H: expected (n_out, 4) but found (2, 5)"),
        ("H", np.zeros((0, 4)), "H: expected (n_out, 4) but found (0, 4)"),
        ("F", np.diag([1.0, np.nan, 1.0, 1.0]), "F: expected finite entries"),
        ("G_y", np.full((4, 2), np.inf), "G_y: expected finite entries"),
        ("C", np.full((2, 4), 1e39), "C: expected finite entries within float32 range"),
        ("H", np.full((1, 4), 1j), "H: expected real numbers"),
        ("G_u", [[1.0], [2.0, 3.0], [4.0], [5.0]], "G_u: expected a rectangular matrix"),
        ("A_d", np.zeros((4, 3)), "A_d: expected (4, 4) but found (4, 3)"),
        ("B_d", np.zeros((4, 2)), "B_d: expected (4, 1) but found (4, 2)"),
        ("A_d", np.diag([1.0, np.inf, 1.0, 1.0]), "A_d: expected finite entries"),
    ],
)
def test_bad_matrices_raise_value_error_naming_them(name, value, message):
    matrices = _good() | {name: value}
    with pytest.raises(ValueError, match=re.escape(message)):
        emit_observer_c(PREFIX, **matrices)


@pytest.mark.parametrize("prefix", ["", "Obs", "1obs", "obs-1", "obs x"])
def test_bad_prefix_raises(prefix):
    with pytest.raises(ValueError, match="is not a C identifier prefix"):
        emit_observer_c(prefix, **_good())


def _bump_digit(match: re.Match[str]) -> str:
    return match.group(1) + str((int(match.group(2)) + 1) % 10)


@pytest.mark.parametrize(
    "mangle",
    [
        lambda text: text.replace("=(", "=casadi_sq(", 1),  # an operation outside the grammar
        lambda text: re.sub(r"=\((a\d+)\+", r"=(\1*", text, count=1),  # a product of inputs
        lambda text: text.replace("  return 0;\n}", "  return 1;\n}"),  # body end moved
        lambda text: text.replace("return casadi_f0(", "return casadi_f9("),  # entry renamed
        lambda text: re.sub(r"\[1\]=(a\d+);", r"[0]=\1;", text, count=1),  # output index
        lambda text: re.sub(r"(=-?\d\.\d{5})(\d)", _bump_digit, text, count=1),  # constant
    ],
    ids=["unknown-op", "non-linear", "no-return", "entry", "output-index", "constant"],
)
def test_unexpected_casadi_output_fails_loudly(monkeypatch, mangle):
    original = casadi_step._casadi_text
    monkeypatch.setattr(casadi_step, "_casadi_text", lambda *a: mangle(original(*a)))
    with pytest.raises(CasadiOutputError):
        emit_observer_c(PREFIX, *observer_matrices(1, seed=3))


@pytest.mark.parametrize(
    ("value", "text"),
    [(0.1, "0.1f"), (-2.0, "-2.0f"), (0.0, "0.0f"), (1e-8, "1e-08f"), (137.37733, "137.37733f")],
)
def test_format_float32_examples(value, text):
    assert format_float32(value) == text


def test_format_float32_round_trips_correctly_rounded():
    rng = np.random.default_rng(5)
    values = np.concatenate(
        [
            rng.normal(size=400) * 10.0 ** rng.integers(-30, 30, 400),
            # float64 values just beside float32 rounding midpoints
            (np.float32(1.0) + np.float32(2**-23) * np.arange(1, 50)).astype(np.float64)
            + 2.0**-24 * np.array([1.0 - 2.0**-20, 1.0 + 2.0**-20] * 24 + [1.0]),
            [float(np.finfo(np.float32).max), float(np.finfo(np.float32).tiny), 2.0**-140],
        ]
    )
    for value in values:
        text = format_float32(float(value))
        assert text.endswith("f") and ("." in text or "e" in text)
        assert len(text) <= 16
        assert np.float32(text[:-1]) == np.float32(value), (value, text)
    with pytest.raises(ValueError, match="constant"):
        format_float32(float("inf"))


SCHEDULED_HARNESS = r"""
#include <stdio.h>
#include <string.h>
#include "obs_casadi.h"

enum { NX = OBS_CASADI_NX };

/* IN holds records (x[NX], u, y0, y1, beta); writes the step of each, and checks that the
 * in-place step gives the same bits. */
int main(int argc, char **argv) {
  float r[NX + 4], xnext[NX], xin[NX];
  FILE *in, *res;
  if (argc != 3) return 2;
  in = fopen(argv[1], "rb");
  res = fopen(argv[2], "wb");
  if (in == NULL || res == NULL) return 2;
  while (fread(r, sizeof r[0], NX + 4, in) == NX + 4) {
    obs_casadi_step(r, r[NX], r + NX + 1, r[NX + 3], xnext);
    memcpy(xin, r, sizeof xin);
    obs_casadi_step(xin, r[NX], r + NX + 1, r[NX + 3], xin);
    if (memcmp(xnext, xin, sizeof xin) != 0) return 3;
    fwrite(xnext, sizeof xnext[0], NX, res);
  }
  fclose(in);
  return fclose(res) == 0 ? 0 : 2;
}
"""


def _scheduled(n_modes: int, seed: int):
    """observer_matrices with a gain schedule: ΔG of the size of G_y's rows, a few rows 0."""
    matrices = observer_matrices(n_modes, seed=seed)
    G_y = matrices[2]
    rng = np.random.default_rng(seed + 1)
    gain_step = rng.uniform(-0.5, 0.5, G_y.shape) * np.abs(G_y).max(axis=1, keepdims=True)
    gain_step[1] = 0.0
    return matrices, gain_step


def test_scheduled_step_is_the_blended_gain_at_every_weight(tmp_path):
    """With ``gain_step`` the step takes β: xnext = F x + G_u u + (G_y + β ΔG)(y − C x).
    β = 0 and 1 with unit innovations give G_y and G_y + ΔG exactly (to the float32 sum);
    random states, inputs and weights agree with float64 to the rounding of ~2 nx terms."""
    (F, G_u, G_y, C, H, A_d, B_d), gain_step = _scheduled(2, seed=21)
    nx = F.shape[0]
    emitted = emit_observer(PREFIX, F, G_u, G_y, C, H, A_d, B_d, gain_step=gain_step)
    assert emitted.scheduled and "float beta, float *xnext" in emitted.header
    assert "beta" in emitted.source
    source = write_emitted(tmp_path, emitted)
    run(["gcc", *WARNINGS, "-O2", "-c", source.name, "-o", "step.o"], tmp_path)
    (tmp_path / "harness.c").write_text(SCHEDULED_HARNESS)
    run(["gcc", "-std=c99", "-O2", "-ffp-contract=off", "-c", "harness.c"], tmp_path)
    run(["gcc", "harness.o", "step.o", "-o", "harness"], tmp_path)
    rng = np.random.default_rng(22)
    probes = [np.r_[np.zeros(nx), 0.0, np.eye(NY)[k], beta] for beta in (0.0, 1.0)
              for k in range(NY)]
    randoms = [np.r_[rng.uniform(-1, 1, nx), rng.uniform(-5, 5), rng.uniform(-1e-3, 1e-3, NY),
                     rng.uniform()] for _ in range(50)]
    records = np.array(probes + randoms, dtype=np.float32)
    (tmp_path / "in.bin").write_bytes(records.tobytes())
    run([str(tmp_path / "harness"), "in.bin", "out.bin"], tmp_path)
    got = np.fromfile(tmp_path / "out.bin", dtype=np.float32).reshape(len(records), nx)
    single = [m.astype(np.float32) for m in (G_y, gain_step)]
    np.testing.assert_array_equal(got[:NY], single[0].T)
    np.testing.assert_array_equal(got[NY:2 * NY], (single[0] + single[1]).T)
    for record, value in zip(records[len(probes):].astype(float), got[len(probes):],
                             strict=True):
        x, u, y, beta = record[:nx], record[nx], record[nx + 1:nx + 3], record[nx + 3]
        gain = G_y + beta * gain_step
        expected = F @ x + G_u[:, 0] * u + gain @ (y - C @ x)
        scale = (np.abs(F) @ np.abs(x) + np.abs(G_u[:, 0] * u)
                 + (np.abs(G_y) + np.abs(gain_step)) @ (np.abs(y) + np.abs(C) @ np.abs(x)))
        assert np.all(np.abs(value - expected) <= 4 * nx * 2**-24 * scale + 1e-30)
    # not vacuous: the weight moves the result well beyond that rounding
    assert np.max(np.abs(got[NY:2 * NY] - got[:NY])) > 1e-3


@needs_arm
def test_scheduled_step_costs_the_gain_step_and_stays_straight_line(tmp_path):
    """The schedule adds at most 5 instructions per non-zero row of ΔG (two constant
    loads, two multiply-adds of the innovations, one of β) and no branch, call or stack
    frame."""
    (F, G_u, G_y, C, H, A_d, B_d), gain_step = _scheduled(3, seed=31)
    plain = emit_observer(PREFIX, F, G_u, G_y, C, H, A_d, B_d)
    scheduled = emit_observer(PREFIX, F, G_u, G_y, C, H, A_d, B_d, gain_step=gain_step)
    counts = []
    for folder, emitted in (("plain", plain), ("scheduled", scheduled)):
        (tmp_path / folder).mkdir()
        source = write_emitted(tmp_path / folder, emitted)
        run([ARM_GCC, *WARNINGS, *ARM_FLAGS, "-c", source.name, "-o", "step.o"],
            tmp_path / folder)
        mnemonics = step_instructions(tmp_path / folder / "step.o", emitted.step_function)
        assert mnemonics[-1] == "bx"
        assert not any(m.startswith(("bl", "cbz", "cbnz", "push", "vpush")) for m in mnemonics)
        counts.append(len(mnemonics))
    rows = int(np.count_nonzero(np.any(gain_step != 0, axis=1)))
    print(f"nx=8: {counts[0]} instructions plain, {counts[1]} scheduled ({rows} rows of dG)")
    assert counts[0] < counts[1] <= counts[0] + 5 * rows + 4
