"""CasADi-emitted C99 for one step of the discrete observer and its output map.

A pure function layer: float64 matrices in, C text out (no file is written here).

The observer is in innovation (predictor) form,

.. math::

    e[k] = y[k] - C \\hat x[k], \\qquad
    \\hat x[k+1] = F \\hat x[k] + G_u u[k] + G_y e[k], \\qquad
    \\hat z[k] = H \\hat x[k],

and a sample whose measurements are missing gets the model's time update alone, the
predict-only step :math:`\\hat x[k+1] = A_d \\hat x[k] + B_d u[k]`. A gain schedule
(``observer.schedule``) adds :math:`\\beta\\,\\Delta G\\, e[k]` to the step, with the
weight β in [0, 1] an argument (the caller computes it from the estimate),

with ``nx = 2 n + 2`` states ``[Z, q_1..q_n, Ż, q̇_1..q̇_n]`` (m and modal coordinates,
their rates), one input ``u`` (slider force, N) and ``NY = 2`` measurements
``y = [Z, w(L)]`` (m). The numbers are baked into CasADi ``SX`` expressions as constants,
so exact zeros vanish and ±1 coefficients become plain additions or subtractions.

CasADi's ``CodeGenerator`` prints each function as a ``static int casadi_fK(const
casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem)`` body
plus an entry point and run-time metadata (sparsity tables, names, work sizes). Only the
body is kept: it is cut out with an anchored pattern, every line is matched against the
closed grammar of straight-line SX code (:data:`_LINE_PATTERNS`) and rewritten into a
function with the plain signature

.. code-block:: c

    void <prefix>_casadi_step(const float *x, float u, const float *y, float *xnext);
    /* with a gain schedule: */
    void <prefix>_casadi_step(const float *x, float u, const float *y, float beta,
                              float *xnext);
    void <prefix>_casadi_predict(const float *x, float u, float *xnext);
    void <prefix>_casadi_output(const float *x, float *out);

Any line outside that grammar raises :class:`CasadiOutputError` instead of being passed
through. The rewritten program is then interpreted in Python and compared with the
matrices before the text is returned, so a mistranslation can never be emitted silently.
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from tflm_codegen.config.name import check_name
from tflm_codegen.config.plant import MAX_MODES
from tflm_codegen.emit.c_literals import FLOAT32_MAX, format_float32

__all__ = [
    "CASADI_VERSION",
    "NY",
    "CasadiOutputError",
    "ObserverC",
    "emit_observer",
    "emit_observer_c",
]

NY = 2
"""Number of measurements: slider position and tip deflection (m)."""

CASADI_VERSION: str = ca.__version__  # type: ignore[attr-defined]  # the stubs lack it
"""The release of the CasADi code generator, as the generated files name it."""


# Options of casadi.CodeGenerator. Everything outside the function bodies is discarded,
# so the options only need to make the bodies predictable: float temporaries declared as
# locals (avoid_stack=False keeps them off any work array), no math.h, no main/mex, no
# export macros, no memory objects (with_mem=True would include casadi's own headers).
# casadi_int only appears in the discarded parts; int32_t is the Cortex-M4 native width.
_CODEGEN_OPTIONS: dict[str, bool | int | str] = {
    "casadi_real": "float",
    "casadi_int": "int32_t",
    "main": False,
    "mex": False,
    "cpp": False,
    "with_header": False,
    "with_mem": False,
    "with_export": False,
    "include_math": False,
    "avoid_stack": False,
    "verbose": False,
    "indent": 2,
}

# One temporary per SX node (no register-style reuse): every value stays valid until the
# end of the body, which lets the output stores be moved after all input loads.
_FUNCTION_OPTIONS: dict[str, bool] = {"live_variables": False}

_ENTRY_SIGNATURE = (
    r"\(const casadi_real\*\* arg, casadi_real\*\* res, casadi_int\* iw, "
    r"casadi_real\* w, int mem\)"
)
# CasADi prints constants as integers with a trailing dot ("2.") or with "%.16e".
_CASADI_LITERAL = r"-?\d+\.(?:\d+e[+-]\d+)?"
_TEMP = r"a\d+"

StatementKind = Literal["declare", "const", "input", "binary", "negate", "output"]
"""The statement kinds of a CasADi body (:data:`_LINE_PATTERNS`)."""

_LINE_PATTERNS: dict[StatementKind, re.Pattern[str]] = {
    "declare": re.compile(rf"  casadi_real ((?:{_TEMP}, )*{_TEMP});"),
    "const": re.compile(rf"  ({_TEMP})=({_CASADI_LITERAL});"),
    "input": re.compile(rf"  ({_TEMP})=arg\[(\d+)\]\? arg\[\2\]\[(\d+)\] : 0;"),
    "binary": re.compile(rf"  ({_TEMP})=\(({_TEMP})([-+*])({_TEMP})\);"),
    "negate": re.compile(rf"  ({_TEMP})=\(-({_TEMP})\);"),
    "output": re.compile(rf"  if \(res\[0\]!=0\) res\[0\]\[(\d+)\]=({_TEMP});"),
}
"""Closed grammar of the body CasADi 3.8 prints for an SX function built from constants,
inputs, ``+ - *`` and negation; one full-line pattern per statement kind."""


class CasadiOutputError(RuntimeError):
    """CasADi printed code this module does not recognise, or its meaning changed.

    Raised instead of emitting C whose correctness cannot be established, e.g. after a
    CasADi upgrade that changes the layout of generated functions.
    """


@dataclass(frozen=True)
class ObserverC:
    """Emitted C of one observer: the view-model handed to the template layer.

    Attributes
    ----------
    prefix : str
        C identifier prefix of every emitted symbol.
    header_name : str
        File name the source includes for its prototypes, e.g. ``obs_casadi.h``.
    header : str
        Header text: include guard, dimension macros, the three prototypes.
    source : str
        Source text: the three functions, including only ``header_name``.
    step_function : str
        ``<prefix>_casadi_step``.
    predict_function : str
        ``<prefix>_casadi_predict``.
    output_function : str
        ``<prefix>_casadi_output``.
    nx : int
        Number of states, ``2 n + 2``.
    n_out : int
        Number of estimated outputs (rows of H).
    scheduled : bool
        The step takes the schedule's weight β (``float beta`` after ``y``).
    """

    prefix: str
    header_name: str
    header: str
    source: str
    step_function: str
    predict_function: str
    output_function: str
    nx: int
    n_out: int
    scheduled: bool = False


@dataclass(frozen=True)
class _Statement:
    """One parsed body line: ``kind`` is a key of :data:`_LINE_PATTERNS`."""

    kind: StatementKind
    fields: tuple[str, ...]


def _as_real_array(name: str, value: object) -> np.ndarray:
    """``value`` as a numpy array of real numbers, or a ValueError naming the matrix."""
    try:
        array = np.asarray(value)
    except ValueError as error:  # ragged nested sequences
        raise ValueError(f"{name}: expected a rectangular matrix but found {error}") from None
    if array.dtype.kind not in "iuf":
        raise ValueError(f"{name}: expected real numbers but found dtype {array.dtype}")
    return array


def _checked_matrix(name: str, value: object, rows: int | None, cols: int) -> np.ndarray:
    """Coerce ``value`` to a float64 (rows, cols) matrix or raise a ValueError naming it.

    ``rows=None`` accepts any positive row count. A 1-D value is taken as a column when
    ``cols == 1``.
    """
    expected = f"({'n_out' if rows is None else rows}, {cols})"
    array = _as_real_array(name, value)
    found = tuple(array.shape)
    array = array.astype(np.float64)
    if array.ndim == 1 and cols == 1:
        array = array.reshape(-1, 1)
    row_ok = array.ndim == 2 and (array.shape[0] == rows or (rows is None and array.shape[0]))
    if not row_ok or array.shape[1] != cols:
        raise ValueError(f"{name}: expected {expected} but found {found}")
    bad = np.argwhere(~np.isfinite(array) | (np.abs(array) > FLOAT32_MAX))
    if bad.size:
        i, j = (int(k) for k in bad[0])
        raise ValueError(
            f"{name}: expected finite entries within float32 range but found "
            f"{float(array[i, j])!r} at [{i}, {j}]"
        )
    return array


def _validated(
    F: ArrayLike, G_u: ArrayLike, G_y: ArrayLike, C: ArrayLike, H: ArrayLike, A_d: ArrayLike,
    B_d: ArrayLike
) -> tuple[np.ndarray, ...]:
    """All seven matrices as float64 arrays; nx is read from the columns of F."""
    allowed = tuple(sorted({2 * n + 2 + d for n in range(1, MAX_MODES + 1) for d in (0, 1, 2)}))
    f_shape = _as_real_array("F", F).shape
    if len(f_shape) != 2 or f_shape[1] not in allowed:
        raise ValueError(
            f"F: expected (nx, nx) with nx = 2n+2 (+1 with the force disturbance, +1 with "
            f"the tip-sensor bias) in "
            f"{allowed} but found {tuple(f_shape)}"
        )
    nx = int(f_shape[1])
    F = _checked_matrix("F", F, nx, nx)
    G_u = _checked_matrix("G_u", G_u, nx, 1)
    G_y = _checked_matrix("G_y", G_y, nx, NY)
    C = _checked_matrix("C", C, NY, nx)
    H = _checked_matrix("H", H, None, nx)
    A_d = _checked_matrix("A_d", A_d, nx, nx)
    B_d = _checked_matrix("B_d", B_d, nx, 1)
    return F, G_u, G_y, C, H, A_d, B_d


def _linear_combination(coefficients: Sequence[float], terms: Sequence[ca.SX]) -> ca.SX:
    """Σ c_j t_j as SX, left to right, skipping zero coefficients and not scaling by ±1."""
    total = None
    for coefficient, term in zip(coefficients, terms, strict=True):
        if coefficient == 0.0:
            continue
        if coefficient == 1.0:
            scaled = term
        elif coefficient == -1.0:
            scaled = -term
        else:
            scaled = float(coefficient) * term
        total = scaled if total is None else total + scaled
    return ca.SX(0.0) if total is None else total


def _build_functions(
    prefix: str, F: np.ndarray, G_u: np.ndarray, G_y: np.ndarray, C: np.ndarray, H: np.ndarray,
    A_d: np.ndarray, B_d: np.ndarray, gain_step: np.ndarray | None
) -> tuple[ca.Function, ca.Function, ca.Function]:
    """The step, predict and output maps as SX functions with the numbers as constants
    (the step with the weight ``beta`` of ``gain_step`` when that is given)."""
    nx = F.shape[0]
    x = ca.SX.sym("x", nx)
    u = ca.SX.sym("u")
    y = ca.SX.sym("y", NY)
    beta = ca.SX.sym("beta")
    states = [x[j] for j in range(nx)]
    innovation = [y[k] - _linear_combination(C[k], states) for k in range(NY)]
    drivers = [*states, u, *innovation]
    gains = np.hstack([F, G_u, G_y])
    rows = [_linear_combination(row, drivers) for row in gains]
    if gain_step is not None:
        rows = [row if not np.any(step) else row + beta * _linear_combination(step, innovation)
                for row, step in zip(rows, gain_step, strict=True)]
    xnext = ca.densify(ca.vertcat(*rows))
    out = ca.densify(ca.vertcat(*(_linear_combination(row, states) for row in H)))
    predicted = ca.densify(ca.vertcat(*(_linear_combination(row, [*states, u])
                                        for row in np.hstack([A_d, B_d]))))
    arguments, names = ([x, u, y], ["x", "u", "y"]) if gain_step is None else (
        [x, u, y, beta], ["x", "u", "y", "beta"])
    step = ca.Function(f"{prefix}_casadi_step", arguments, [xnext], names, ["xnext"],
                       _FUNCTION_OPTIONS)
    predict = ca.Function(f"{prefix}_casadi_predict", [x, u], [predicted], ["x", "u"],
                          ["xnext"], _FUNCTION_OPTIONS)
    output = ca.Function(f"{prefix}_casadi_output", [x], [out], ["x"], ["out"], _FUNCTION_OPTIONS)
    return step, predict, output


def _casadi_text(prefix: str, functions: Sequence[ca.Function]) -> str:
    """CasADi's generated C for ``functions`` (in memory; nothing is written)."""
    generator = ca.CodeGenerator(f"{prefix}_casadi", _CODEGEN_OPTIONS)
    for function in functions:
        generator.add(function)
    return generator.dump()


def _extract_body(text: str, name: str) -> tuple[str, list[str]]:
    """The signature comment and body lines of function ``name`` in CasADi's text.

    The entry point ``int name(...){ return casadi_fK(...); }`` names the static worker;
    the worker is then cut out between its signature and its final ``return 0;``.
    Each pattern must match exactly once.
    """
    entry = re.compile(
        rf"^int {re.escape(name)}{_ENTRY_SIGNATURE}\{{\n"
        r"  return (casadi_f\d+)\(arg, res, iw, w, mem\);\n\}$",
        re.MULTILINE,
    )
    workers = entry.findall(text)
    if len(workers) != 1:
        raise CasadiOutputError(f"{name}: expected one CasADi entry point, found {len(workers)}")
    worker = re.compile(
        rf"^(/\* {re.escape(name)}:\(.*\)->\(.*\) \*/)\n"
        rf"static int {workers[0]}{_ENTRY_SIGNATURE} \{{\n"
        r"(.*?)\n  return 0;\n\}$",
        re.MULTILINE | re.DOTALL,
    )
    bodies = worker.findall(text)
    if len(bodies) != 1:
        raise CasadiOutputError(f"{name}: expected one CasADi worker body, found {len(bodies)}")
    comment, body = bodies[0]
    return comment, body.split("\n")


def _parse_body(name: str, lines: Sequence[str]) -> list[_Statement]:
    """Match every body line against :data:`_LINE_PATTERNS`; anything else is an error."""
    statements = []
    for number, line in enumerate(lines, start=1):
        for kind, pattern in _LINE_PATTERNS.items():
            match = pattern.fullmatch(line)
            if match:
                statements.append(_Statement(kind, match.groups()))
                break
        else:
            raise CasadiOutputError(f"{name}: unrecognised CasADi line {number}: {line!r}")
    return statements


def _operands(statement: _Statement) -> tuple[str | None, list[str]]:
    """The temporary a statement assigns (None for a store) and the ones it reads."""
    fields = statement.fields
    if statement.kind == "binary":
        return fields[0], [fields[1], fields[3]]
    if statement.kind == "negate":
        return fields[0], [fields[1]]
    if statement.kind == "output":
        return None, [fields[1]]
    return fields[0], []


def _check_program(name: str, statements: Sequence[_Statement], n_out: int) -> None:
    """Raise unless the body is single-assignment, defines before use, writes each output once.

    Single assignment (one temporary per SX node, ``live_variables=False``) is what makes
    moving the output stores to the end of the function safe.
    """
    declared: set[str] = set()
    assigned: set[str] = set()
    written: list[int] = []
    for statement in statements:
        fields = statement.fields
        if statement.kind == "declare":
            declared.update(fields[0].split(", "))
            continue
        target, used = _operands(statement)
        if statement.kind == "output":
            written.append(int(fields[0]))
        for temporary in used:
            if temporary not in assigned:
                raise CasadiOutputError(f"{name}: {temporary} used before it is assigned")
        if target is not None:
            if target in assigned:
                raise CasadiOutputError(f"{name}: {target} assigned twice")
            assigned.add(target)
    if assigned != declared:
        raise CasadiOutputError(f"{name}: declared temporaries differ from assigned ones")
    if sorted(written) != list(range(n_out)):
        raise CasadiOutputError(
            f"{name}: outputs written {sorted(written)}, expected each of 0..{n_out - 1} once"
        )


def _render_body(
    statements: Sequence[_Statement], inputs: Sequence[tuple[str, int]], output: str
) -> list[str]:
    """C lines for the parsed body with the plain signature.

    ``inputs[i]`` is ``(parameter name, length)`` for ``arg[i]``; a length-1 input is a
    scalar passed by value. A parameter the body never reads (e.g. ``u`` when G_u = 0) is
    cast to void so ``-Wunused-parameter`` stays quiet. Output stores are moved after every
    other statement: the body is single-assignment (:func:`_check_program`), so all values
    are still live there, and the function then reads all of ``x``, ``u``, ``y`` before
    writing, so ``xnext`` may alias ``x`` (in-place update).
    """
    read = {int(s.fields[1]) for s in statements if s.kind == "input"}
    unused = [f"  (void){name};" for i, (name, _) in enumerate(inputs) if i not in read]
    declarations = [s for s in statements if s.kind == "declare"]
    body = [f"  float {s.fields[0]};" for s in declarations] + unused
    stores = []
    for statement in statements:
        fields = statement.fields
        if statement.kind == "declare":
            continue
        if statement.kind == "const":
            body.append(f"  {fields[0]}={format_float32(float(fields[1]))};")
        elif statement.kind == "input":
            parameter, length = inputs[int(fields[1])]
            index = int(fields[2])
            if index >= length:
                raise CasadiOutputError(f"arg[{fields[1]}][{index}] beyond {parameter}[{length}]")
            value = parameter if length == 1 else f"{parameter}[{index}]"
            body.append(f"  {fields[0]}={value};")
        elif statement.kind == "binary":
            body.append(f"  {fields[0]}=({fields[1]}{fields[2]}{fields[3]});")
        elif statement.kind == "negate":
            body.append(f"  {fields[0]}=(-{fields[1]});")
        else:
            stores.append(f"  {output}[{fields[0]}]={fields[1]};")
    return body + stores


def _interpret(
    statements: Sequence[_Statement], arguments: Sequence[np.ndarray], n_out: int
) -> np.ndarray:
    """Evaluate the parsed body in float64 with float32-rounded constants."""
    values: dict[str, float] = {}
    result = np.full(n_out, np.nan)
    for statement in statements:
        fields = statement.fields
        if statement.kind == "const":
            values[fields[0]] = float(np.float32(float(fields[1])))
        elif statement.kind == "input":
            values[fields[0]] = float(arguments[int(fields[1])][int(fields[2])])
        elif statement.kind == "binary":
            left, right = values[fields[1]], values[fields[3]]
            values[fields[0]] = {"+": left + right, "-": left - right, "*": left * right}[fields[2]]
        elif statement.kind == "negate":
            values[fields[0]] = -values[fields[1]]
        elif statement.kind == "output":
            result[int(fields[0])] = values[fields[1]]
    return result


def _step_probes(
    F: np.ndarray, G_u: np.ndarray, G_y: np.ndarray, C: np.ndarray,
    gain_step: np.ndarray | None
) -> Iterator[tuple[list, np.ndarray]]:
    """(arguments, exact result) pairs of the step that pin down all its coefficients.

    Every rounding on these probes is exact (products with 0 and 1, sums with zeros, an
    innovation y - C e_j that is exactly 0), so the result is the float32 constant itself.
    With a schedule every probe runs at β = 0, and the unit innovations again at β = 1,
    whose result is G_y + ΔG (one float64 addition, as the interpreter does it).
    """
    nx = F.shape[0]
    zero_x, zero_y = np.zeros(nx), np.zeros(NY)
    weight = [] if gain_step is None else [[0.0]]
    yield [zero_x, [0.0], zero_y, *weight], np.zeros(nx)
    yield [zero_x, [1.0], zero_y, *weight], G_u[:, 0]
    for k in range(NY):
        yield [zero_x, [0.0], np.eye(NY)[k], *weight], G_y[:, k]
        if gain_step is not None:
            yield [zero_x, [0.0], np.eye(NY)[k], [1.0]], G_y[:, k] + gain_step[:, k]
    for j in range(nx):
        yield [np.eye(nx)[j], [0.0], C[:, j], *weight], F[:, j]


def _predict_probes(A_d: np.ndarray, B_d: np.ndarray) -> Iterator[tuple[list, np.ndarray]]:
    """(arguments, exact result) pairs of the predict-only step (see :func:`_step_probes`)."""
    nx = A_d.shape[0]
    yield [np.zeros(nx), [0.0]], np.zeros(nx)
    yield [np.zeros(nx), [1.0]], B_d[:, 0]
    for j in range(nx):
        yield [np.eye(nx)[j], [0.0]], A_d[:, j]


def _verify(
    prefix: str,
    bodies: Mapping[str, Sequence[_Statement]],
    F: np.ndarray,
    G_u: np.ndarray,
    G_y: np.ndarray,
    C: np.ndarray,
    H: np.ndarray,
    A_d: np.ndarray,
    B_d: np.ndarray,
    gain_step: np.ndarray | None,
) -> None:
    """Interpret the bodies (``step``, ``predict``, ``output``) and compare them with the
    float32-rounded matrices (and the schedule's ΔG).

    Unit probes must reproduce every coefficient exactly (an affine map is determined by
    them); one random probe must agree to float64 rounding, which rules out any product
    of two inputs or other non-linear term the unit probes would not see.
    """
    F, G_u, G_y, C, H, A_d, B_d = (m.astype(np.float32).astype(np.float64)
                                   for m in (F, G_u, G_y, C, H, A_d, B_d))
    if gain_step is not None:
        gain_step = gain_step.astype(np.float32).astype(np.float64)
    nx: int = F.shape[0]
    checks = [("step", arguments, expected)
              for arguments, expected in _step_probes(F, G_u, G_y, C, gain_step)]
    checks.extend(("predict", arguments, expected)
                  for arguments, expected in _predict_probes(A_d, B_d))
    checks.append(("output", [np.zeros(nx)], np.zeros(H.shape[0])))
    checks.extend(("output", [np.eye(nx)[j]], H[:, j]) for j in range(nx))
    for kind, arguments, expected in checks:
        if not np.array_equal(_interpret(bodies[kind], arguments, expected.size), expected):
            raise CasadiOutputError(f"{prefix}_casadi_{kind}: translated body disagrees with "
                                    "the matrices")

    probe = np.random.default_rng(20240611)
    x, u, y = probe.uniform(-1.0, 1.0, nx), probe.uniform(-1.0, 1.0, 1), probe.uniform(-1, 1, NY)
    weight = probe.uniform(0.0, 1.0, 1)
    gain, step_arguments = (G_y, [x, u, y]) if gain_step is None else (
        G_y + weight[0] * gain_step, [x, u, y, weight])
    random_checks: list[tuple[str, list[np.ndarray], np.ndarray, np.ndarray]] = [
        (
            "step",
            step_arguments,
            F @ x + G_u[:, 0] * u[0] + gain @ (y - C @ x),
            np.abs(F) @ np.abs(x) + np.abs(G_u[:, 0])
            + (np.abs(G_y) + (0.0 if gain_step is None else np.abs(gain_step)))
            @ (1 + np.abs(C) @ np.abs(x)),
        ),
        ("predict", [x, u], A_d @ x + B_d[:, 0] * u[0],
         np.abs(A_d) @ np.abs(x) + np.abs(B_d[:, 0])),
        ("output", [x], H @ x, np.abs(H) @ np.abs(x)),
    ]
    for kind, arguments, expected, scale in random_checks:
        got = _interpret(bodies[kind], arguments, expected.size)
        if not np.all(np.abs(got - expected) <= 1e-12 * (scale + 1.0)):
            raise CasadiOutputError(f"{prefix}: translated body is not the linear map")


def _render_header(prefix: str, guard: str, nx: int, n_out: int, scheduled: bool) -> str:
    """Header text: guard, dimensions, prototypes with their contract."""
    upper = prefix.upper()
    if scheduled:
        step = ("/* xnext = F x + G_u u + (G_y + beta dG) (y - C x): the gain schedule's "
                "weight beta\n * (0 moving .. 1 slow) blends the two gains. x[NX], y[NY] are "
                "read completely before\n * xnext[NX] is written, so xnext may be the same "
                "array as x (in-place update). */\n"
                f"void {prefix}_casadi_step(const float *x, float u, const float *y, "
                "float beta, float *xnext);")
    else:
        step = ("/* xnext = F x + G_u u + G_y (y - C x). x[NX], y[NY] are read completely "
                "before\n * xnext[NX] is written, so xnext may be the same array as x "
                "(in-place update). */\n"
                f"void {prefix}_casadi_step(const float *x, float u, const float *y, "
                "float *xnext);")
    return f"""\
/* {prefix}_casadi: observer step, predict-only step and output map, emitted by
 * tflm-codegen through the CasADi {CASADI_VERSION} code generator. Do not edit.
 *
 * All values are SI float32. States x = [Z, q_1..q_n, dZ/dt, dq_1/dt..dq_n/dt],
 * input u = slider force (N), measurements y = [Z, tip deflection] (m).
 */
#ifndef {guard}
#define {guard}

#define {upper}_CASADI_NX {nx}
#define {upper}_CASADI_NY {NY}
#define {upper}_CASADI_NOUT {n_out}

#ifdef __cplusplus
extern "C" {{
#endif

{step}

/* xnext = A_d x + B_d u: the model's time update alone (a sample without measurements).
 * x[NX] is read completely before xnext[NX] is written (in-place update allowed). */
void {prefix}_casadi_predict(const float *x, float u, float *xnext);

/* out = H x: slider position, slider velocity, tip deflection, deflection at each
 * configured point. x[NX] is read completely before out[NOUT] is written. */
void {prefix}_casadi_output(const float *x, float *out);

#ifdef __cplusplus
}}
#endif

#endif /* {guard} */
"""


def _render_source(header_name: str, functions: Sequence[tuple[str, str, list[str]]]) -> str:
    """Source text from ``(signature comment, C signature, body lines)`` per function."""
    parts = [
        "/* Emitted by tflm-codegen from CasADi-generated code; see the header. Do not edit. */",
        f'#include "{header_name}"',
    ]
    for comment, signature, lines in functions:
        parts.append("")
        parts.append(comment)
        parts.append(f"{signature} {{")
        parts.extend(lines)
        parts.append("}")
    return "\n".join(parts) + "\n"


def emit_observer(
    prefix: str,
    F: ArrayLike,
    G_u: ArrayLike,
    G_y: ArrayLike,
    C: ArrayLike,
    H: ArrayLike,
    A_d: ArrayLike,
    B_d: ArrayLike,
    *,
    header_name: str | None = None,
    gain_step: ArrayLike | None = None,
) -> ObserverC:
    """Emit the observer step, the predict-only step and the output map as dependency-free
    C99 (float32).

    Parameters
    ----------
    prefix : str
        C identifier prefix, ``[a-z][a-z0-9_]*``; functions are ``<prefix>_casadi_step``,
        ``<prefix>_casadi_predict`` and ``<prefix>_casadi_output``.
    F : array_like, shape (nx, nx)
        Discrete state transition Φ (dimensionless per sample), ``nx = 2 n + 2``,
        ``n = 1..MAX_MODES``.
    G_u : array_like, shape (nx, 1) or (nx,)
        Input matrix Γ_u for the slider force (state units per N).
    G_y : array_like, shape (nx, 2)
        Observer gain on the innovation (state units per m).
    C : array_like, shape (2, nx)
        Measurement matrix: row 0 slider position, row 1 tip deflection.
    H : array_like, shape (n_out, nx)
        Output map of the estimate (slider position, slider velocity, tip deflection,
        deflection at each configured point).
    A_d : array_like, shape (nx, nx)
        The model's transition over one sample (the predict-only step).
    B_d : array_like, shape (nx, 1) or (nx,)
        The model's force column over one sample (state units per N).
    header_name : str, optional
        File name the source includes; default ``<prefix>_casadi.h``.
    gain_step : array_like, shape (nx, 2), optional
        A gain schedule's ΔG (state units per m): the step then takes a weight β and its
        gain is G_y + β ΔG.

    Returns
    -------
    ObserverC
        Header and source text with the symbol names and dimensions.

    Raises
    ------
    ValueError
        If ``prefix`` is not a name :func:`tflm_codegen.config.name.check_name` allows
        (its :class:`~tflm_codegen.errors.ConfigError` is a ValueError), a matrix has the
        wrong shape (the message names it and the expected shape, e.g. ``F: expected
        (4, 4) but found (3, 4)``) or holds a non-finite entry or one beyond float32 range.
    CasadiOutputError
        If CasADi's output does not have the expected form.

    Notes
    -----
    Every constant is printed as the float literal of the correctly rounded float32 of the
    float64 entry. The functions are straight-line code without static state, library
    calls or double arithmetic; the same inputs give byte-identical text.
    """
    if not isinstance(prefix, str):
        raise ValueError(f"prefix: expected a str but found {prefix!r}")
    check_name(prefix)                  # the rule of the config's name (a ConfigError)
    header_name = header_name or f"{prefix}_casadi.h"
    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*\.h", header_name):
        raise ValueError(
            f"header_name: expected a file name [A-Za-z][A-Za-z0-9_]*.h but found {header_name!r}"
        )
    F, G_u, G_y, C, H, A_d, B_d = _validated(F, G_u, G_y, C, H, A_d, B_d)
    nx, n_out = F.shape[0], H.shape[0]
    step_gain = None if gain_step is None else _checked_matrix("gain_step", gain_step, nx, NY)
    functions = _build_functions(prefix, F, G_u, G_y, C, H, A_d, B_d, step_gain)
    text = _casadi_text(prefix, functions)
    kinds = ("step", "predict", "output")
    sizes = {"step": nx, "predict": nx, "output": n_out}
    weight = [] if step_gain is None else [("beta", 1)]
    inputs = {"step": [("x", nx), ("u", 1), ("y", NY), *weight],
              "predict": [("x", nx), ("u", 1)], "output": [("x", nx)]}
    signatures = {"step": "(const float *x, float u, const float *y, float *xnext)"
                  if step_gain is None else
                  "(const float *x, float u, const float *y, float beta, float *xnext)",
                  "predict": "(const float *x, float u, float *xnext)",
                  "output": "(const float *x, float *out)"}
    parsed = {}
    rendered = []
    for kind, function in zip(kinds, functions, strict=True):
        comment, lines = _extract_body(text, function.name())
        parsed[kind] = _parse_body(function.name(), lines)
        _check_program(function.name(), parsed[kind], sizes[kind])
        rendered.append((comment, f"void {function.name()}{signatures[kind]}",
                         _render_body(parsed[kind], inputs[kind],
                                      "out" if kind == "output" else "xnext")))
    _verify(prefix, parsed, F, G_u, G_y, C, H, A_d, B_d, step_gain)
    source = _render_source(header_name, rendered)
    guard = re.sub(r"[^A-Z0-9]", "_", header_name.upper())
    header = _render_header(prefix, guard, nx, n_out, step_gain is not None)
    step, predict, output = functions
    return ObserverC(
        prefix=prefix,
        header_name=header_name,
        header=header,
        source=source,
        step_function=step.name(),
        predict_function=predict.name(),
        output_function=output.name(),
        nx=nx,
        n_out=n_out,
        scheduled=step_gain is not None,
    )


def emit_observer_c(
    prefix: str, F: ArrayLike, G_u: ArrayLike, G_y: ArrayLike, C: ArrayLike, H: ArrayLike,
    A_d: ArrayLike, B_d: ArrayLike
) -> tuple[str, str]:
    """Header and source text of :func:`emit_observer` (header ``<prefix>_casadi.h``).

    Parameters
    ----------
    prefix, F, G_u, G_y, C, H, A_d, B_d
        As for :func:`emit_observer`.

    Returns
    -------
    tuple of str
        ``(header text, source text)``.
    """
    emitted = emit_observer(prefix, F, G_u, G_y, C, H, A_d, B_d)
    return emitted.header, emitted.source
