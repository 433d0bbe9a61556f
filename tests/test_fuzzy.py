"""Mamdani inference: scikit-fuzzy agreement, MATLAB-style sampled centroid, properties, errors."""

from __future__ import annotations

import numpy as np
import pytest
import skfuzzy as fuzz
from skfuzzy import control as ctrl

from armfuzzy import InputError
from armfuzzy.control.fuzzy import FuzzyVariable, MamdaniSystem
from armfuzzy.control.rules import (
    FSMC_RULES,
    LABELS,
    afsmc_rule_indices,
    afsmc_supervisor,
    fsmc_system,
)

SYSTEMS = {"fsmc": (fsmc_system, 1.3), "afsmc": (afsmc_supervisor, 0.013)}


def _skfuzzy_simulation(system: MamdaniSystem, n_points: int):
    """The same system in skfuzzy.control: triangular sets on an n_points universe."""
    variables = []
    for var in (*system.inputs, system.output):
        lo, hi = var.universe
        universe = np.linspace(lo, hi, n_points)
        if var is system.output:
            sk = ctrl.Consequent(universe, var.name, defuzzify_method="centroid")
        else:
            sk = ctrl.Antecedent(universe, var.name)
        c = np.asarray(var.centres)
        for k, label in enumerate(var.labels):
            left = c[k - 1] if k > 0 else 2 * c[0] - c[1]
            right = c[k + 1] if k < c.size - 1 else 2 * c[-1] - c[-2]
            sk[label] = fuzz.trimf(universe, [left, c[k], right])
        variables.append(sk)
    a, b, out = variables
    v1, v2 = system.inputs
    rules = [
        ctrl.Rule(a[v1.labels[i]] & b[v2.labels[j]], out[system.output.labels[system.table[i, j]]])
        for i in range(v1.n_sets)
        for j in range(v2.n_sets)
    ]
    return ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules)), out.label


@pytest.mark.slow
@pytest.mark.parametrize("name", SYSTEMS)
def test_exact_centroid_agrees_with_scikit_fuzzy(name):
    """scikit-fuzzy integrates its *sampled* aggregate, so it approaches the exact centroid as its
    universe is refined (O(h^2) once the set peaks lie on grid points: 6m + 1 points for 7 sets).
    Measured: ~3e-5 of the output range on 241 points, ~3e-7 on 2,401. The tolerances below are
    about 3x those, and the error must shrink by more than 30x with the 10x finer universe.
    Inputs are drawn inside and outside the universe (skfuzzy is fed them clipped, as armfuzzy
    clips internally)."""
    factory, span = SYSTEMS[name]
    system = factory()
    rng = np.random.default_rng(2024)
    x = rng.uniform(-span, span, 2000)
    y = rng.uniform(-span, span, 2000)
    ours = system(x, y)
    out_range = np.ptp(system.output.universe)
    errors = {}
    for n_points, tol in ((241, 1e-4), (2401, 1e-6)):
        sim, label = _skfuzzy_simulation(system, n_points)
        sim.input[system.inputs[0].name] = np.clip(x, *system.inputs[0].universe)
        sim.input[system.inputs[1].name] = np.clip(y, *system.inputs[1].universe)
        sim.compute()
        errors[n_points] = np.abs(sim.output[label] - ours).max() / out_range
        assert errors[n_points] < tol, (n_points, errors[n_points])
    assert errors[241] / errors[2401] > 30, errors


def _matlab_centroid(x, y, scale=(1.0, 1.0), n=101):
    """MATLAB evalfis-style FSMC inference written out independently: trimf memberships, 49 rules,
    min/min/max and the discrete centroid over n output samples."""
    c = np.linspace(-1, 1, 7)
    h = c[1] - c[0]

    def trimf(v, k):
        return np.maximum(np.minimum((v - (c[k] - h)) / h, ((c[k] + h) - v) / h), 0.0)

    u = np.linspace(-1, 1, n)
    xs = np.clip(x * scale[0], -1, 1)
    ys = np.clip(y * scale[1], -1, 1)
    agg = np.zeros(n)
    for i in range(7):
        for j in range(7):
            w = min(trimf(xs, i), trimf(ys, j))
            out = LABELS.index(FSMC_RULES[i][j])
            agg = np.maximum(agg, np.minimum(w, trimf(u, out)))
    return (agg * u).sum() / agg.sum()


def test_sampled_centroid_matches_independent_matlab_style():
    system = fsmc_system(2.0, 0.5, defuzzifier="sampled", n_samples=101)
    rng = np.random.default_rng(7)
    x = rng.uniform(-1, 1, 300)
    y = rng.uniform(-3, 3, 300)
    expected = np.array([_matlab_centroid(a, b, (2.0, 0.5)) for a, b in zip(x, y)])
    np.testing.assert_allclose(system(x, y), expected, rtol=0, atol=1e-12)


def test_sampled_converges_to_exact():
    rng = np.random.default_rng(8)
    x = rng.uniform(-1.2, 1.2, 500)
    y = rng.uniform(-1.2, 1.2, 500)
    exact = fsmc_system()(x, y)
    errors = [
        np.abs(fsmc_system(defuzzifier="sampled", n_samples=n)(x, y) - exact).max()
        for n in (101, 1001, 10001)
    ]
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 2e-4 and errors[0] / errors[2] > 50, errors


def test_numba_kernel_equals_numpy_reference():
    rng = np.random.default_rng(9)
    for system, span in ((fsmc_system(1.5, 0.7), 1.5), (afsmc_supervisor(), 0.015)):
        x = rng.uniform(-span, span, 5000)
        y = rng.uniform(-span, span, 5000)
        fast = system.replace(backend="numba")(x, y)
        ref = system.replace(backend="numpy")(x, y)
        np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-12 * np.ptp(system.output.universe))


def test_fsmc_surface_properties():
    system = fsmc_system()
    g = np.linspace(-1.2, 1.2, 121)
    s, sd = np.meshgrid(g, g, indexing="ij")
    u = system(s, sd)
    np.testing.assert_allclose(system(-s, -sd), -u, atol=1e-14)  # odd
    # Monotone non-decreasing along both axes exactly ...
    axis = np.linspace(-1.2, 1.2, 2401)
    assert np.diff(system(axis, 0.0)).min() >= -1e-14
    assert np.diff(system(0.0, axis)).min() >= -1e-14
    # ... but max-min Mamdani with a centroid is not exactly monotone off the axes: where two
    # rules share the saturated PB consequent, raising s can lower PB's aggregated strength (e.g.
    # s = 0.48 -> 0.50 at sdot = 0.6: PB 0.56 -> 0.50, u_f 0.7610 -> 0.7531; the sampled
    # centroid agrees, so it is the system, not the defuzzifier). The dips stay small:
    assert np.diff(u, axis=0).min() < -1e-3  # the effect is real on this grid
    fine = np.linspace(-1.2, 1.2, 481)
    fs, fsd = np.meshgrid(fine, fine, indexing="ij")
    uf = system(fs, fsd)
    worst = min(np.diff(uf, axis=0).min(), np.diff(uf, axis=1).min())
    assert worst > -0.01, worst  # < 0.5 % of the output range [-1, 1]
    sampled = fsmc_system(defuzzifier="sampled", n_samples=20001)
    assert sampled(0.50, 0.6) < sampled(0.48, 0.6)
    assert abs(system(0.0, 0.0)) < 1e-15
    # saturation: everything beyond the universe equals the value on its edge
    np.testing.assert_allclose(system(np.array([1.0, 7.0, 1e9, np.inf]), 0.3), system(1.0, 0.3))
    assert system(5.0, 5.0) == pytest.approx(8 / 9)  # the PB half-triangle's centroid
    assert np.all(np.abs(u) <= 8 / 9 + 1e-12)


@pytest.mark.parametrize("preset", ["amer2011", "symmetric"])
def test_gain_supervisor_properties(preset):
    system = afsmc_supervisor(preset)
    g = np.linspace(-0.012, 0.012, 97)
    e, ed = np.meshgrid(g, g, indexing="ij")
    k = system(e, ed)
    np.testing.assert_allclose(system(-e, -ed), k, rtol=1e-14)  # even
    np.testing.assert_allclose(system(-e, ed), k, rtol=1e-14)
    assert k.min() >= 4000 and k.max() <= 7500


def test_amer2011_gain_ordering():
    """Largest for large |e| and small ė, smallest for small e moving fast, mid at the origin."""
    k = afsmc_supervisor()
    push, ease, origin = k(0.01, 0.0), k(0.0, 0.01), k(0.0, 0.0)
    assert push > origin > ease
    assert origin == pytest.approx(5750.0)
    np.testing.assert_array_equal(afsmc_rule_indices()[0], [3, 4, 5, 6, 5, 4, 3])


def test_batched_equals_elementwise_and_preserves_shape_and_dtype():
    system = fsmc_system(1.0, 0.5)
    rng = np.random.default_rng(10)
    x = rng.uniform(-1.5, 1.5, (4, 5, 3))
    y = rng.uniform(-1.5, 1.5, (4, 5, 3))
    batch = system(x, y)
    assert batch.shape == (4, 5, 3) and batch.dtype == np.float64
    loop = np.array([system(a, b) for a, b in zip(x.ravel(), y.ravel())]).reshape(x.shape)
    np.testing.assert_array_equal(batch, loop)
    out32 = system(x.astype(np.float32), y.astype(np.float32))
    assert out32.dtype == np.float32 and out32.shape == x.shape
    assert system(0.2, 0.1).shape == ()
    assert system(x, 0.0).shape == x.shape  # broadcasting
    assert system(np.array([1, 0]), np.array([0, 0])).dtype == np.float64


def test_rule_table_is_printed_exactly_as_used():
    text = fsmc_system().rule_table_text().splitlines()
    assert text[0] == "| S \\ Sdot | NB | NM | NS | Z | PS | PM | PB |"
    for i, row in enumerate(FSMC_RULES):
        assert text[2 + i] == f"| {LABELS[i]} | " + " | ".join(row) + " |"


def test_nan_input_raises():
    for system in (
        fsmc_system(),
        fsmc_system(defuzzifier="sampled"),
        fsmc_system().replace(backend="numpy"),
    ):
        with pytest.raises(InputError, match="'Sdot' contains NaN at index \\[1\\]"):
            system(np.zeros(3), np.array([0.0, np.nan, 0.0]))


def test_bad_definitions():
    s = FuzzyVariable.uniform("S", -1, 1, LABELS)
    with pytest.raises(InputError, match="shape \\(7, 7\\)"):
        MamdaniSystem((s, s), s, np.full((7, 6), "Z"))
    table = np.array(FSMC_RULES, dtype=object)
    table[2, 3] = "HUGE"
    with pytest.raises(InputError, match="unknown fuzzy set 'HUGE'"):
        MamdaniSystem((s, s), s, table)
    with pytest.raises(InputError, match="strictly increasing"):
        FuzzyVariable("S", (0.0, -1.0, 1.0), ("A", "B", "C"))
    with pytest.raises(InputError, match="scaling factors must be finite and > 0"):
        fsmc_system(0.0, 1.0)
    with pytest.raises(InputError, match="scaling factors must be finite and > 0"):
        afsmc_supervisor(scale_e=-2.0)
    with pytest.raises(InputError, match="defuzzifier"):
        fsmc_system(defuzzifier="bisector")
    with pytest.raises(InputError, match="unknown AFSMC supervisor preset"):
        afsmc_supervisor("aggressive")
