"""Verification ladder of the generated C: L0 -> L1 (host), L2 (Cortex-M4F build), L3 (qemu).

Every rung runs in CI (the toolchain is installed by .ci/run); none is skipped.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from helpers.paper_variants import three_modes, with_tip_bias
from tflm_codegen.config.document import Config, load_config
from tflm_codegen.design.bound import design_bound
from tflm_codegen.design.observer import design_observer
from tflm_codegen.emit.pipeline import generate, output_map, without_roundoff
from tflm_codegen.firmware_sim.toolchain import programs, replay, toolchain
from tflm_codegen.firmware_sim.toolchain.float_error import (
    output_error_bound,
    reference_and_bound,
)
from tflm_codegen.sim.scenario import simulate_truth

pytestmark = pytest.mark.toolchain

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
PAPER = ROOT / "examples" / "paper_section4.yaml"


def _three_modes_four_points(tmp: Path) -> Path:
    """The paper's design with 3 cantilever modes and 4 points (its K_p on modes 1 only)."""
    text = three_modes(PAPER.read_text())
    path = tmp / "three_modes.yaml"
    path.write_text(text)
    if load_config(path).model.modes != 3:
        raise AssertionError("the rewrite of the paper's example no longer applies")
    return path


SCHEDULE_BRANCH_INSTRUCTIONS = 8
"""Largest difference in executed instructions between two calls of a gain-scheduled step:
the weight's clamp takes one of three branches (the example: 5)."""


class Built:
    """A generated folder with its host and arm replays built."""

    def __init__(self, config_path: Path, work: Path) -> None:
        self.config: Config = load_config(config_path)
        self.design = design_observer(self.config)
        self.out = generate(config_path, work / "out")
        self.host = programs.build_host(programs.OBSERVER_REPLAY, self.out, work / "host")
        self.arm = programs.build_arm(programs.OBSERVER_REPLAY, self.out, work / "arm")
        self.nx = self.config.state_dim

    def records(self, duration: float) -> np.ndarray:
        """Float32 (force, Z, w(L)) records of the scenario run for ``duration`` s."""
        cfg = replace(self.config, scenario=replace(self.config.scenario, duration=duration))
        truth = simulate_truth(cfg)
        return np.column_stack((truth.force, truth.measurements)).astype(np.float32)


def _tip_bias(tmp: Path) -> Path:
    """The shipped example with the tip-sensor bias state (nx = 8), without its schedule."""
    path = tmp / "tip_bias.yaml"
    path.write_text(with_tip_bias(EXAMPLE.read_text(), tip_offset=2e-4))
    return path


@pytest.fixture(scope="module", params=["paper_table1", "three_modes_four_points", "tip_bias"])
def built(request, tmp_path_factory) -> Built:
    work = tmp_path_factory.mktemp(request.param)
    variants = {"paper_table1": lambda: EXAMPLE,
                "three_modes_four_points": lambda: _three_modes_four_points(work),
                "tip_bias": lambda: _tip_bias(work)}
    return Built(variants[request.param](), work)


def _compared(built: Built, states: np.ndarray,
              records: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(float64 reference the C is compared with, its float32 error bound) (float_error):
    the time-invariant step and its bound, or, with a gain schedule, the float64 step on the
    weights of the C's own states and the bound in the norm of the schedule's certificate."""
    disc = built.design.discrete
    return reference_and_bound(disc, built.design.certificate, states, records,
                               F_emitted=without_roundoff(disc.F))


def test_l1_host_c_tracks_the_float64_reference_within_the_derived_bound(built: Built,
                                                                         tmp_path: Path) -> None:
    """L0 -> L1 over 10,000 steps of the scenario (10 s at 1 kHz).

    L0 is the Python float64 predictor-form observer x[k+1] = Φ x + Γ_u u + Γ_y y on the
    same float32 inputs; the bound is derived in tflm_codegen.firmware_sim.toolchain.float_error
    from float32 precision and the observer's conditioning Σ|A^m|, evaluated on this trajectory.
    With a gain schedule L0 runs on the weights of the C's states (the bound then comes from
    the schedule's certificate), and the float64 observer on its own weights is measured
    against the C as well: the weights are continuous in the state, so the two stay close.
    """
    records = built.records(10.0)
    assert len(records) >= 10_000
    path = replay.write_input(tmp_path / "in.bin", 0.0, records)
    host = replay.parse_output(programs.run_host(built.host, [path]), built.nx)
    reference, bound = _compared(built, host.states, records)
    error = np.abs(host.states.astype(float) - reference)
    assert np.all(error <= bound), f"worst error/bound {np.max(error / bound):.3g}"

    H = output_map(built.design, built.config.observer.points)
    out_bound = output_error_bound(H, bound, host.states)
    out_error = np.abs(host.estimates.astype(float) - reference @ H.T)
    assert np.all(out_error <= out_bound)
    # Not vacuous: the bound pins each estimated signal to a small fraction of its range
    # (the 3-mode paper design: <= 5.1e-2; the shipped example, whose gain schedule's slow
    # gain contracts more slowly (0.978 against 0.894 a sample): <= 0.121, where its
    # moving gain alone gave <= 4.8e-2; the tip-bias variant, whose bias error mode
    # contracts by 0.9983 a sample: <= 0.34, its error <= 3.4e-4).
    disc = built.design.discrete
    signal_range = np.ptp(reference @ H.T, axis=0)
    relative_bound = out_bound.max(axis=0) / signal_range
    relative_error = out_error.max(axis=0) / signal_range
    print("L0->L1 max error / range:", relative_error, "bound / range:", relative_bound)
    limit = 0.2 if disc.blend is not None else 0.4 if built.design.model.tip_bias else 0.1
    assert np.all(relative_bound < limit)
    if disc.blend is not None:
        own = disc.simulate(records[:, 0].astype(float), records[:, 1:].astype(float),
                            np.zeros(built.nx))[1:] @ H.T
        drift = np.abs(host.estimates.astype(float) - own).max(axis=0) / signal_range
        print("C against the float64 observer on its own weights, max error / range:", drift)
        assert np.all(drift < 1e-3)


def _edge_inputs(built: Built, segment: int, seed: int) -> np.ndarray:
    """Worst-case-like float32 records at the DBC range edges: one segment per state and per
    estimate, each the sign of that row's impulse response (the input that attains its
    bound at the segment's end), then a segment of random edge values."""
    bound = design_bound(built.config, built.design)
    disc = built.design.discrete
    H = output_map(built.design, built.config.observer.points)
    gamma = np.column_stack((disc.Gamma_u, disc.Gamma_y))
    rows = np.vstack((np.eye(built.nx), H))
    segments = []
    for row in rows:
        response = np.empty((segment, 3))
        c = row
        for m in range(segment):               # response[m] = c Φ^m Γ
            response[m] = c @ gamma
            c = c @ disc.Phi
        segments.append(np.sign(response[::-1]) * bound.inputs)
    rng = np.random.default_rng(seed)
    segments.append(rng.choice([-1.0, 1.0], size=(segment, 3)) * bound.inputs)
    return np.vstack(segments).astype(np.float32)


def test_l1_long_runs_at_the_range_edges_stay_inside_the_unlimited_operation_bound(
        built: Built, tmp_path: Path) -> None:
    """Dir 4.1 evidence: >= 10,000 steps of inputs at the DBC range edges, each segment the
    worst case of one state or estimate; the host C stays inside the a-priori bound of
    tflm_codegen.design.bound plus its own float32 error bound, and (the example) the
    worst cases come close to it: the bound is not vacuous."""
    records = _edge_inputs(built, 1200, seed=7)
    assert len(records) >= 10_000
    bound = design_bound(built.config, built.design)
    path = replay.write_input(tmp_path / "edges.bin", 0.0, records)
    host = replay.parse_output(programs.run_host(built.host, [path]), built.nx)
    disc = built.design.discrete
    reference = disc.simulate(records[:, 0].astype(float), records[:, 1:].astype(float),
                              np.zeros(built.nx))[1:]
    H = output_map(built.design, built.config.observer.points)
    assert np.all(np.abs(reference) <= bound.state)
    assert np.all(np.abs(reference @ H.T) <= bound.estimate)
    _, error = _compared(built, host.states, records)
    assert np.all(np.abs(host.states.astype(float)) <= bound.state + error)
    out_error = output_error_bound(H, error, host.states)
    assert np.all(np.abs(host.estimates.astype(float)) <= bound.estimate + out_error)
    reached = np.concatenate((np.abs(reference).max(axis=0) / bound.state,
                              np.abs(reference @ H.T).max(axis=0) / bound.estimate))
    print("largest |value| / bound, states then estimates:", np.round(reached, 3))
    if built.config.model.modes == 1:   # 1200-step segments reach the example's bound; the
        assert np.all(reached > 0.5)    # 3-mode design's slowest pole (rho 0.99994) is slower


def test_l2_cortex_m4f_objects_follow_the_embedded_rules(built: Built) -> None:
    core = [o for o in built.arm.objects
            if o.stem in (built.config.name, f"{built.config.name}_casadi")]
    assert len(core) == 2
    defined = set().union(*(toolchain.defined_symbols(o) for o in core))
    for obj in core:
        # only each other: no malloc, libm, libgcc helpers or memcpy
        assert toolchain.undefined_symbols(obj) <= defined
        assert toolchain.forbidden_double_symbols(obj) == set()
        size = toolchain.arm_size(obj)
        assert size["data"] == 0 and size["bss"] == 0      # no mutable static state
        assert size["text"] > 0
    su_files = [o.with_suffix(".su") for o in core]
    assert toolchain.dynamic_stack_functions(su_files) == []
    stacks = toolchain.stack_usage(su_files)
    name = built.config.name
    assert {f"{name}_step", f"{name}_init", f"{name}_estimate", f"{name}_casadi_step",
            f"{name}_casadi_output"} <= set(stacks)
    # the whole image (port included) carries no soft-double helper either
    assert toolchain.forbidden_double_symbols(built.arm.elf) == set()


def test_generated_sources_include_only_allowed_headers(built: Built) -> None:
    name = built.config.name
    for source in ("", "_casadi"):
        for suffix in (".c", ".h"):
            path = built.out / f"{name}{source}{suffix}"
            assert toolchain.disallowed_includes(path) == [], path.name
            assert "casadi.h\"" not in path.read_text().replace(f"{name}_casadi.h\"", "")
    port = built.out / "ports" / "baremetal"
    own = {h.name for h in [*built.out.glob("*.h"), *port.glob("*.h")]}
    for path in port.glob("*.[ch]"):
        assert toolchain.disallowed_includes(path, own_headers=own) == [], path.name


def test_l3_emulated_cortex_m4_is_bit_identical_to_the_host_build(built: Built,
                                                                  tmp_path: Path) -> None:
    records = built.records(2.0)
    path = replay.write_input(tmp_path / "in.bin", 0.0, records)
    host = replay.parse_output(programs.run_host(built.host, [path]), built.nx)
    arm = replay.parse_output(programs.run_arm(built.arm.elf, [path]), built.nx)
    assert len(arm.states) == len(records)
    assert arm.text == host.text
    # the instruction counter worked and the straight-line step costs the same every call
    # (with a gain schedule, but for the few instructions of the weight's branches)
    spread = 0 if built.design.discrete.blend is None else SCHEDULE_BRANCH_INSTRUCTIONS
    assert 0 < arm.counts["step_min"] <= arm.counts["step_max"] < 10_000
    assert arm.counts["step_max"] - arm.counts["step_min"] <= spread
