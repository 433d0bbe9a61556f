"""Frozen controllers: parameters cannot change after construction; ``with_`` builds another."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import armfuzzy as af
from armfuzzy.control.controllers import REGISTRY, make_controller
from armfuzzy.studies.scenarios import get_scenario

# A parameter of each built-in controller and a value that changes its run.
CHANGES = {
    "smc": ("kp", 30.0),
    "fsmc": ("kf", 3000.0),
    "afsmc": ("kp", 30.0),
    "asmc": ("gamma", 5.0e4),
    "pid": ("kd", 100.0),
    "ctc": ("kp", 100.0),
}


@pytest.fixture(scope="module")
def robot():
    return af.load_robot()


@pytest.fixture(scope="module")
def reference():
    return get_scenario("high-speed").reference


def _run(robot, ctrl):
    return af.simulate(robot, ctrl, 0.3, np.full(3, 0.05))


def test_every_builtin_is_covered():
    assert set(CHANGES) == set(REGISTRY)


@pytest.mark.parametrize("name", sorted(CHANGES))
def test_assigning_a_parameter_raises_and_leaves_the_run_alone(name, robot, reference):
    ctrl = make_controller(name, robot, reference)
    first = _run(robot, ctrl)  # builds (and caches) whatever the controller derives
    gain, value = CHANGES[name]
    with pytest.raises(af.FrozenError, match=rf"{gain} cannot be assigned.*with_\({gain}="):
        setattr(ctrl, gain, np.full(3, value))
    with pytest.raises(af.FrozenError):
        setattr(ctrl, gain, value)  # a scalar too (it broke batch_size before)
    with pytest.raises(af.FrozenError, match="deleted"):
        delattr(ctrl, gain)
    with pytest.raises(ValueError, match="read-only"):
        getattr(ctrl, gain)[0] = value  # in place, behind the cache's back
    again = _run(robot, ctrl)
    assert np.array_equal(first.q, again.q) and np.array_equal(first.tau, again.tau)


@pytest.mark.parametrize("name", sorted(CHANGES))
def test_with_gives_a_new_controller_whose_run_differs(name, robot, reference):
    ctrl = make_controller(name, robot, reference)
    first = _run(robot, ctrl)
    gain, value = CHANGES[name]
    changed = ctrl.with_(**{gain: value})
    assert type(changed) is type(ctrl) and changed is not ctrl
    assert np.all(getattr(changed, gain) == value)
    assert not np.all(getattr(ctrl, gain) == value)  # the original is unchanged
    res = _run(robot, changed)
    assert np.abs(res.q - first.q).max() > 1e-9
    fresh = make_controller(name, robot, reference, {gain: value})
    ref = _run(robot, fresh)
    assert np.array_equal(res.q, ref.q) and np.array_equal(res.tau, ref.tau)
    # The original still runs exactly as before.
    assert np.array_equal(_run(robot, ctrl).q, first.q)


def test_with_validates_as_construction_does(robot, reference):
    ctrl = make_controller("afsmc", robot, reference)
    with pytest.raises(af.InputError, match=r"unknown parameters \['kpp'\].*kf_min"):
        ctrl.with_(kpp=3.0)
    with pytest.raises(af.InputError, match="kf_min < kf_max"):
        ctrl.with_(kf_min=9000.0)
    with pytest.raises(af.InputError, match="gain kp"):
        ctrl.with_(kp=-1.0)
    with pytest.raises(af.InputError, match="kf"):  # AFSMC sets FSMC's kf itself
        ctrl.with_(kf=3.0)


def test_parameters_and_other_arguments(robot, reference):
    ctrl = af.SMC(robot, reference, k=100.0, dt=2e-3)
    assert ctrl.parameters["k"] == 100.0 and ctrl.parameters["model"] is robot
    with pytest.raises(TypeError):
        ctrl.parameters["k"] = 1.0  # a read-only view
    other = ctrl.with_(reference=get_scenario("pick-and-place").reference)
    assert other.dt == 2e-3 and np.all(other.k == 100.0)
    assert other.reference is not ctrl.reference


def test_the_callers_gain_array_stays_its_own(robot, reference):
    kp = np.array([10.0, 11.0, 12.0])
    ctrl = af.SMC(robot, reference, kp=kp)
    kp[0] = 99.0  # the caller may reuse its array
    assert kp.flags.writeable and ctrl.kp[0] == 10.0


def test_pickled_controllers_stay_frozen(robot, reference):
    ctrl = make_controller("afsmc", robot, reference)
    back = pickle.loads(pickle.dumps(ctrl))
    with pytest.raises(af.FrozenError):
        back.kp = 1.0
    assert np.array_equal(_run(robot, back).q, _run(robot, ctrl).q)


def test_a_subclass_sets_its_own_attributes_before_it_freezes(robot, reference):
    class Halved(af.SMC):
        def __init__(self, model, reference, *, factor=0.5, **kw):
            super().__init__(model, reference, **kw)
            self.factor = factor

        def switching(self, s, sdot, e, ed, state):
            tau, extra = super().switching(s, sdot, e, ed, state)
            return self.factor * tau, extra

    ctrl = Halved(robot, reference, k=200.0)
    with pytest.raises(af.FrozenError):
        ctrl.factor = 1.0
    other = ctrl.with_(factor=1.0)
    assert other.factor == 1.0 and np.all(other.k == 200.0)


def test_arguments_are_copies_and_copies_stay_frozen(robot, reference):
    """What the review found: the recorded arguments aliased the caller's array, and a deep copy
    or a pickle came back with writable gains and a stale fused plan."""
    import copy

    kp = np.array([10.0, 11.0, 12.0])
    ctrl = af.SMC(robot, reference, kp=kp)
    kp[0] = 99.0
    assert ctrl.parameters["kp"][0] == 10.0 and ctrl.with_(k=100.0).kp[0] == 10.0
    with pytest.raises(ValueError, match="read-only"):
        ctrl.parameters["kp"][1] = -5.0
    first = _run(robot, ctrl)
    for other in (copy.deepcopy(ctrl), pickle.loads(pickle.dumps(ctrl))):
        assert not other.kp.flags.writeable and other._plan is None
        with pytest.raises(ValueError, match="read-only"):
            other.kp[0] = 50.0
        assert np.array_equal(_run(robot, other).q, first.q)


def test_the_nominal_model_is_the_controllers_own(robot, reference):
    """A plant made heavier on the caller's model after the controller was built stays a
    model error: the controller keeps its own copy of the nominal model."""
    plant = af.load_robot()
    ctrl = make_controller("ctc", plant, reference)
    assert ctrl.model is not plant
    nominal = _run(plant, ctrl)
    plant.set_mass_scale(2.0)
    heavy = _run(plant, ctrl)
    assert np.all(ctrl.model.mass_scale == 1.0)
    assert np.abs(heavy.q - nominal.q).max() > 1e-4


def test_tick_law_hands_out_copies(robot, reference):
    ctrl = make_controller("smc", robot, reference)
    first = _run(robot, ctrl)
    law = ctrl.tick_law()
    law.gains[:] = 0.0
    law.state_rows.clear()
    assert np.array_equal(_run(robot, ctrl).q, first.q)


def test_gains_for_different_batches_are_refused_at_construction(robot, reference):
    with pytest.raises(af.InputError, match="disagree on the batch size"):
        af.SMC(robot, reference, kp=np.ones((3, 3)), ki=np.ones((4, 3)))


def test_with_rebuilds_positional_and_forwarded_arguments(robot, reference):
    """Subclasses with *args or positional-only parameters: with_ rebuilds them in place (it
    shifted *args into keywords, or failed, before)."""

    class Extra(af.SMC):
        def __init__(self, model, reference, *extra, **kw):
            super().__init__(model, reference, **kw)
            self.extra = extra

    class PositionalOnly(af.SMC):
        def __init__(self, model, reference, /, **kw):
            super().__init__(model, reference, **kw)

    ctrl = Extra(robot, reference, 1, 2, k=100.0)
    other = ctrl.with_(kp=3.0)
    assert other.extra == (1, 2) and np.all(other.k == 100.0) and np.all(other.kp == 3.0)
    assert ctrl.parameters["k"] == 100.0 and ctrl.parameters["extra"] == (1, 2)
    other = PositionalOnly(robot, reference, k=7.0).with_(kp=4.0)
    assert np.all(other.k == 7.0) and np.all(other.kp == 4.0)
