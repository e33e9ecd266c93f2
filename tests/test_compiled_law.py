"""The laws inside the engines' compiled loops are the Python controllers, bit for bit.

``controllers/lqg_kernel.py`` repeats ``LQGController.step`` (steady estimator, ZOH or FOH
hold, u_d = −K x̂, Equation 20; clipped-optimal's and Lyapunov control's voltage rules on the
comfort LQG) and ``controllers/velocity_kernel.py`` ``VelocityLaw.step``
(skyhook, groundhook, hybrid, modal skyhook) for the engines' compiled loops; ``ControlPort.compiled_law``
offers them only where the port adds nothing (no noise, no delay, a voltage device). The
investigation's true-state bounds (``TrueStateLQG``) run the LQG law on the engine's state.
"""

from __future__ import annotations

import numpy as np
import pytest

from controllers.comfort_lqg import ComfortLQGController
from controllers.lqg import LQGController
from controllers.lqg_kernel import N_FIELDS as LQG_FIELDS
from controllers.lqg_kernel import lqg_step
from controllers.registry import make_controller
from controllers.true_state_lqr import TrueStateLQG
from controllers.velocity_kernel import N_FIELDS as VELOCITY_FIELDS
from controllers.velocity_kernel import DesiredTerms
from railmr_mj.model.params import default_params
from railmr_mj.sim import control_port
from railmr_mj.sim.runspec import RunSpec
from railmr_mj.sim.scenario import Scenario
from railmr_mj.sim.simulate import simulate

FIELDS = ("q", "qd", "qdd", "passenger", "deflection", "deflection_rate", "force", "force_desired",
          "voltage", "voltage_command")
P = default_params()


def _python_path(monkeypatch):
    monkeypatch.setattr(control_port.ControlPort, "compiled_law", lambda self: None)


@pytest.mark.parametrize("engine", ["analytic", "mujoco"])
@pytest.mark.parametrize("mode", ["semiactive", "semiactive-comfort",  # ZOH and FOH holds
                                  "skyhook", "skyhook-continuous", "groundhook", "hybrid",  # velocity laws
                                  "modal-skyhook", "clipped-optimal", "lyapunov"])
def test_compiled_law_equals_python_controller(engine, mode, monkeypatch):
    sc = RunSpec(mode=mode, track="fra6", duration=1.0, seed=3, engine=engine).scenario()
    assert control_port.ControlPort(sc, sc.make_device(), 1).compiled_law() is not None
    compiled = simulate(sc, engine=engine)
    _python_path(monkeypatch)
    python = simulate(sc, engine=engine)
    for f in FIELDS:
        assert np.array_equal(getattr(compiled, f), getattr(python, f), equal_nan=True), f
    assert np.ptp(compiled.voltage_command) > 0  # the law switched: the comparison means something


@pytest.mark.parametrize("mode, kw", [
    ("semiactive", {"sensor_noise": 0.05}),   # noise is drawn in the port, from numpy's generator
    ("semiactive", {"control_delay": 2e-3}),  # the delay line is the port's
    ("lyapunov", {"sensor_noise": 0.05}),
])
def test_compiled_law_only_where_exact(mode, kw):
    sc = RunSpec(mode=mode, track="fra6", duration=0.1, seed=3, **kw).scenario()
    assert control_port.ControlPort(sc, sc.make_device(), 1).compiled_law() is None


def test_velocity_law_with_its_own_desired_has_no_compiled_law():
    """A subclass that changes ``desired`` or ``terms`` alone would be compiled wrongly."""
    class Doubled(type(make_controller("skyhook", P))):
        def desired(self, qd):
            return 2.0 * super().desired(qd)

    class Halved(type(make_controller("skyhook", P))):
        def terms(self):
            return DesiredTerms(a_car=-0.5 * self.gains.c_sky)  # not what the inherited desired does

    assert Doubled(P).compiled_law() is None and Halved(P).compiled_law() is None
    assert make_controller("skyhook", P).compiled_law() is not None


def test_changed_instances_and_parts_have_no_compiled_law():
    """What the class checks cannot see: a method set on the instance, other kinematics, and a
    true-state wrapper whose state reading was changed."""
    patched = make_controller("skyhook", P)
    patched.desired = lambda qd: 2.0 * type(patched).desired(patched, qd)
    other_kin = make_controller("groundhook", P)
    other_kin.kin = type("Kinematics", (type(other_kin.kin),), {})(P)

    class Shifted(TrueStateLQG):
        def observe_state(self, t, x):
            super().observe_state(t, np.asarray(x) + 1e-3)

    rewired = TrueStateLQG(LQGController(P))
    rewired.inner.oracle_state = lambda t: np.zeros(18)
    for ctl in (patched, other_kin, Shifted(LQGController(P)), rewired):
        assert ctl.compiled_law() is None, type(ctl).__name__
    assert TrueStateLQG(LQGController(P)).compiled_law() is not None


@pytest.mark.parametrize("mode", ["clipped-optimal", "lyapunov"])
def test_comfort_rule_with_its_own_step_has_no_compiled_law(mode):
    """A subclass that changes the voltage rule's ``step`` would be compiled with the old rule."""
    class Inverted(type(make_controller(mode, P))):
        def step(self, t, accelerations, forces):
            return self._vmax - super().step(t, accelerations, forces)

    assert Inverted(P).compiled_law() is None and make_controller(mode, P).compiled_law() is not None


def test_comfort_rules_below_another_step_or_estimate_have_no_compiled_law():
    """What a subclass changes under the rule: the ``step`` its ``super()`` reaches (a mix-in
    earlier in the MRO than the LQG's), or the estimate Lyapunov control reads."""
    class Wobble(LQGController):
        def step(self, t, accelerations, forces):
            return super().step(t, 1.01 * np.asarray(accelerations), forces)

    class MixedClipped(type(make_controller("clipped-optimal", P)), Wobble):
        pass

    class MixedLyapunov(type(make_controller("lyapunov", P)), Wobble):
        pass

    class Shifted(type(make_controller("lyapunov", P))):
        @property
        def estimate(self):
            return super().estimate + 1e-3

    for cls in (MixedClipped, MixedLyapunov, Shifted):
        assert cls(P).compiled_law() is None, cls.__name__


def test_oracle_controller_has_no_compiled_law():
    ctl = make_controller("semiactive", P)
    ctl.oracle_state = lambda t: np.zeros(18)
    assert ctl.compiled_law() is None


def test_non_finite_input_is_refused():
    law = make_controller("semiactive", P).compiled_law()
    state = law.start_state()
    v = state[4]
    ok = lqg_step(law.as_kernel(), state[0], state[1], state[2], np.array([np.nan, 0.0, 0.0, 0.0]),
                  np.zeros(9), np.zeros(18), state[3], v)
    assert not ok and np.all(v == 0.0)


def _controllers_after_run(mode: str, engine: str, monkeypatch) -> list:
    """The controllers of a 0.5 s run with the compiled law, then with the Python path."""
    ctls = []
    for compiled in (True, False):
        sc = RunSpec(mode=mode, track="fra6", duration=0.5, seed=3, engine=engine).scenario()
        if not compiled:
            _python_path(monkeypatch)
        simulate(sc, engine=engine)
        ctls.append(sc.controller)
    return ctls


@pytest.mark.parametrize("engine", ["analytic", "mujoco"])
@pytest.mark.parametrize("mode", ["semiactive", "semiactive-comfort", "clipped-optimal", "lyapunov"])
def test_controller_reads_as_after_python_steps(engine, mode, monkeypatch):
    """After a compiled run the controller's estimate and desired force are the Python path's,
    and it steps on from there identically."""
    a, b = _controllers_after_run(mode, engine, monkeypatch)
    assert a.desired_force is not None and np.any(a.estimate)  # the run's own controller, stepped
    assert np.array_equal(a.estimate, b.estimate) and np.array_equal(a.desired_force, b.desired_force)
    y, u = np.full(9, 0.1), np.full(4, 50.0)
    assert np.array_equal(a.step(0.5, y, u), b.step(0.5, y, u)) and np.array_equal(a.estimate, b.estimate)


def _oracle_scenario(cls, engine: str) -> Scenario:
    sc = RunSpec(mode="semiactive", track="fra6", duration=1.0, seed=3, engine=engine).scenario()
    return Scenario(params=sc.params, profile=sc.profile, duration=sc.duration, mode="controlled",
                    controller=TrueStateLQG(cls(sc.params, dt=sc.dt)), dt=sc.dt)


@pytest.mark.parametrize("engine", ["analytic", "mujoco"])
@pytest.mark.parametrize("cls", [LQGController, ComfortLQGController])  # ZOH and FOH holds
def test_true_state_bound_compiled_equals_python(engine, cls, monkeypatch):
    """The investigation's true-state LQG (u_d = −K x, x̂ still stepped) compiled is the Python
    wrapper bit for bit, and ends in the same controller state."""
    runs, ctls = [], []
    for compiled in (True, False):
        sc = _oracle_scenario(cls, engine)
        if compiled:
            law = control_port.ControlPort(sc, sc.make_device(), 1).compiled_law()
            assert law is not None and law.true_state
        else:
            _python_path(monkeypatch)
        runs.append(simulate(sc, engine=engine))
        ctls.append(sc.controller)
    for f in FIELDS:
        assert np.array_equal(getattr(runs[0], f), getattr(runs[1], f), equal_nan=True), f
    a, b = ctls
    assert np.array_equal(a.inner.estimate, b.inner.estimate) and np.array_equal(a._x, b._x)
    assert np.array_equal(a.desired_force, b.desired_force)
    # The bound's force is not the estimate's: the true state was used, not x̂.
    assert not np.allclose(a.desired_force, -(a.inner.K @ a.inner.estimate))


@pytest.mark.parametrize("engine", ["analytic", "mujoco"])
@pytest.mark.parametrize("mode", ["skyhook-continuous", "hybrid"])
def test_velocity_law_reads_as_after_python_steps(engine, mode, monkeypatch):
    """After a compiled run a velocity law's integrator and desired force are the Python path's,
    and it steps on from there identically."""
    a, b = _controllers_after_run(mode, engine, monkeypatch)
    assert np.any(a.desired_force) and np.array_equal(a.desired_force, b.desired_force)
    y, u = np.full(9, 0.1), np.full(4, 50.0)
    assert np.array_equal(a.step(0.5, y, u), b.step(0.5, y, u)) and np.array_equal(a.desired_force, b.desired_force)


def test_law_kernels_are_told_apart_by_length():
    """``law_kernel.law_step`` picks the implementation from the kernel tuple's length."""
    lqg = make_controller("semiactive", P).compiled_law().as_kernel()
    velocity = make_controller("hybrid", P).compiled_law().as_kernel()
    assert (len(lqg), len(velocity)) == (LQG_FIELDS, VELOCITY_FIELDS) and LQG_FIELDS != VELOCITY_FIELDS
