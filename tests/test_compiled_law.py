"""One law, one kernel, one control step: the compiled loops and the Python path agree bit for bit.

A compiled law (``controllers/law.py``) is a spec, its state arrays and one kernel; its
controller's ``step`` calls that kernel, and the engines run the same spec and arrays through
the one compiled control step (``railmr_mj/sim/control_step.py``) inside their loops.
``Scenario(compiled_control=False)`` calls the controller's ``step`` from Python instead: every
output array must be the same. A subclass cannot change a kernel-backed method.
"""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest
from numba.core.errors import TypingError

from controllers.comfort_lqg import ComfortLQGController
from controllers.law import call_law
from controllers.lqg import LQGController
from controllers.registry import MODES, make_controller
from controllers.skyhook import Skyhook
from controllers.true_state_lqr import TrueStateLQG
from controllers.velocity_law import DesiredTerms
from railmr_mj.model.params import default_params
from railmr_mj.sim import control_port
from railmr_mj.sim.runspec import RunSpec
from railmr_mj.sim.scenario import Scenario
from railmr_mj.sim.simulate import simulate

FIELDS = ("q", "qd", "qdd", "passenger", "deflection", "deflection_rate", "force", "force_desired",
          "voltage", "voltage_command")
LAWS = ["semiactive", "semiactive-comfort",  # ZOH and FOH holds
        "skyhook", "skyhook-continuous", "groundhook", "hybrid", "modal-skyhook",  # velocity laws
        "clipped-optimal", "lyapunov"]
P = default_params()
ROOT = Path(__file__).resolve().parents[1]


def _scenario(mode: str, engine: str, compiled: bool, duration: float = 1.0, **kw) -> Scenario:
    sc = RunSpec(level="paper", mode=mode, track="fra6", duration=duration, seed=3, engine=engine, **kw).scenario()
    return sc if compiled else dataclasses.replace(sc, compiled_control=False)


def _port(sc: Scenario) -> control_port.ControlPort:
    return control_port.ControlPort(sc, sc.make_device(), 1)


@pytest.mark.parametrize("engine", ["analytic", "mujoco"])
@pytest.mark.parametrize("mode", LAWS)
def test_compiled_control_equals_python_path(engine, mode):
    sc = _scenario(mode, engine, True)
    assert _port(sc).compiled_loop() is not None
    compiled = simulate(sc, engine=engine)
    python_sc = _scenario(mode, engine, False)
    assert _port(python_sc).compiled is None
    python = simulate(python_sc, engine=engine)
    for f in FIELDS:
        assert np.array_equal(getattr(compiled, f), getattr(python, f), equal_nan=True), f
    assert np.ptp(compiled.voltage_command) > 0  # the law switched: the comparison means something


@pytest.mark.parametrize("engine", ["analytic", "mujoco"])
@pytest.mark.parametrize("mode, kw", [
    ("semiactive", {"sensor_noise": 0.05}),   # noise is drawn in the port, from numpy's generator
    ("skyhook", {"control_delay": 2e-3}),     # the delay line is the port's
])
def test_noise_and_delay_stay_in_the_port_around_the_same_step(engine, mode, kw):
    """With noise or delay the engine calls the port, which runs the compiled control step from
    Python (or, with ``compiled_control=False``, the controller's ``step``): the same numbers."""
    sc = _scenario(mode, engine, True, duration=0.3, **kw)
    port = _port(sc)
    assert port.compiled is not None and port.compiled_loop() is None
    a = simulate(sc, engine=engine)
    b = simulate(_scenario(mode, engine, False, duration=0.3, **kw), engine=engine)
    for f in FIELDS:
        assert np.array_equal(getattr(a, f), getattr(b, f), equal_nan=True), f


def test_overriding_a_kernel_backed_method_is_a_type_error():
    """A subclass that changes what the kernel does would run the old law in the compiled loop."""
    with pytest.raises(TypeError, match="plain Python controller"):
        class Doubled(Skyhook):
            def desired(self, qd):
                return 2.0 * super().desired(qd)
    with pytest.raises(TypeError, match="Inverted.step overrides LQGController.step"):
        class Inverted(type(make_controller("clipped-optimal", P))):
            def step(self, t, accelerations, forces):
                return 12.0 - super().step(t, accelerations, forces)
    with pytest.raises(TypeError, match="LQGController.reset"):
        class Forgetful(ComfortLQGController):
            def reset(self):
                pass
    with pytest.raises(TypeError, match="observe_state"):
        class Shifted(TrueStateLQG):
            def observe_state(self, t, x):
                super().observe_state(t, np.asarray(x) + 1e-3)


def test_replacing_a_kernel_backed_method_on_an_instance_is_a_type_error():
    ctl = make_controller("skyhook", P)
    with pytest.raises(TypeError, match="cannot be replaced"):
        ctl.desired = lambda qd: np.zeros(4)
    with pytest.raises(TypeError, match="cannot be replaced"):
        make_controller("lyapunov", P).step = lambda t, a, f: np.zeros(4)


@pytest.mark.slow
def test_a_law_with_other_terms_is_compiled_with_them():
    """What a subclass may change, its force (``terms``), is what its kernel runs."""
    class Half(Skyhook):
        def terms(self):
            return DesiredTerms(a_car=-0.5 * self.gains.c_sky)

    half, full = Half(P), Skyhook(P)
    y, u = np.linspace(-1.0, 1.0, 9), np.full(4, 50.0)
    for _ in range(3):
        half.step(0.0, y, u), full.step(0.0, y, u)
    assert np.any(full.desired_force) and np.array_equal(half.desired_force, 0.5 * full.desired_force)
    qd = np.linspace(0.1, 0.9, 9)
    assert np.array_equal(half.desired(qd), 0.5 * full.desired(qd))


def test_continuous_skyhook_is_skyhook_with_the_flag():
    on_off, continuous = make_controller("skyhook", P), make_controller("skyhook-continuous", P)
    assert type(on_off) is type(continuous) is Skyhook
    assert not on_off.spec.voltage.continuous and continuous.spec.voltage.continuous
    e = MODES["skyhook-continuous"]
    assert (e.label, dict(e.style)) == ("Skyhook (continuous)", dict(color="navy", lw=1.0, ls="--"))


def test_laws_with_python_parts_offer_no_compiled_law():
    """A Python estimator or hook between the kernel's halves: the controller's ``step`` runs."""
    oracle = make_controller("semiactive", P)
    oracle.oracle_state = lambda t: np.zeros(18)
    rewired = TrueStateLQG(LQGController(P))
    rewired.inner.oracle_state = lambda t: np.zeros(18)
    for ctl in (oracle, LQGController(P, estimator="discrete-steady"), rewired):
        assert ctl.control_law() is None
    law = TrueStateLQG(LQGController(P)).control_law()
    assert law is not None and law.spec.true_state


def test_non_finite_input_is_refused():
    ctl = make_controller("semiactive", P)
    law = ctl.control_law()
    ok = call_law(law.spec, law.state, np.zeros(9), np.array([np.nan, 0.0, 0.0, 0.0]), np.zeros(18),
                  law.fd, law.v)
    assert not ok and np.all(law.v == 0.0)
    with pytest.raises(ValueError, match="not finite at t = 0.5 s"):
        ctl.step(0.5, np.zeros(9), np.array([np.inf, 0.0, 0.0, 0.0]))


def test_law_step_dispatches_on_the_spec_type():
    """Both families through the one call, each to its own kernel; a spec no family registered
    is a typing error, not a guess."""
    y, u = np.full(9, 0.1), np.full(4, 50.0)
    for mode in ("semiactive", "hybrid"):
        law = make_controller(mode, P).control_law()
        for _ in range(2):  # the ZOH estimate moves from the second sample on
            assert call_law(law.spec, law.state, y, u, np.zeros(18), law.fd, law.v)
        assert np.any(law.fd)

    class Unknown(NamedTuple):
        gain: float

    with pytest.raises(TypingError):
        call_law(Unknown(1.0), (np.zeros(1),), y, u, np.zeros(18), np.zeros(4), np.zeros(4))


def _controllers_after_run(mode: str, engine: str) -> list:
    """The controllers of a 0.5 s run with the compiled control step, then on the Python path."""
    ctls = []
    for compiled in (True, False):
        sc = _scenario(mode, engine, compiled, duration=0.5)
        simulate(sc, engine=engine)
        ctls.append(sc.controller)
    return ctls


@pytest.mark.parametrize("engine", ["analytic", "mujoco"])
@pytest.mark.parametrize("mode", ["semiactive", "semiactive-comfort", "clipped-optimal", "lyapunov"])
def test_controller_reads_as_after_python_steps(engine, mode):
    """After a compiled run the controller's estimate and desired force are the Python path's,
    and it steps on from there identically."""
    a, b = _controllers_after_run(mode, engine)
    assert a.desired_force is not None and np.any(a.estimate)  # the run's own controller, stepped
    assert np.array_equal(a.estimate, b.estimate) and np.array_equal(a.desired_force, b.desired_force)
    y, u = np.full(9, 0.1), np.full(4, 50.0)
    assert np.array_equal(a.step(0.5, y, u), b.step(0.5, y, u)) and np.array_equal(a.estimate, b.estimate)


def _oracle_scenario(cls, engine: str, compiled: bool) -> Scenario:
    sc = RunSpec(level="paper", mode="semiactive", track="fra6", duration=1.0, seed=3, engine=engine).scenario()
    return Scenario(params=sc.params, profile=sc.profile, duration=sc.duration, mode="controlled",
                    controller=TrueStateLQG(cls(sc.params, dt=sc.dt)), dt=sc.dt, compiled_control=compiled)


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["analytic", "mujoco"])
@pytest.mark.parametrize("cls", [LQGController, ComfortLQGController])  # ZOH and FOH holds
def test_true_state_bound_compiled_equals_python(engine, cls):
    """The investigation's true-state LQG (u_d = −K x, x̂ still stepped) compiled is the Python
    wrapper bit for bit, and ends in the same controller state."""
    runs, ctls = [], []
    for compiled in (True, False):
        sc = _oracle_scenario(cls, engine, compiled)
        cc = _port(sc).compiled_loop()
        assert (cc is not None and cc.law.spec.true_state) if compiled else cc is None
        runs.append(simulate(sc, engine=engine))
        ctls.append(sc.controller)
    for f in FIELDS:
        assert np.array_equal(getattr(runs[0], f), getattr(runs[1], f), equal_nan=True), f
    a, b = ctls
    assert np.any(a.true_state) and np.array_equal(a.true_state, b.true_state)
    assert np.array_equal(a.inner.estimate, b.inner.estimate)
    assert np.array_equal(a.desired_force, b.desired_force)
    # The bound's force is not the estimate's: the true state was used, not x̂.
    assert not np.allclose(a.desired_force, -(a.inner.K @ a.inner.estimate))


@pytest.mark.parametrize("engine", ["analytic", "mujoco"])
@pytest.mark.parametrize("mode", ["skyhook-continuous", "hybrid"])
def test_velocity_law_reads_as_after_python_steps(engine, mode):
    """After a compiled run a velocity law's integrator and desired force are the Python path's,
    and it steps on from there identically."""
    a, b = _controllers_after_run(mode, engine)
    assert np.any(a.desired_force) and np.array_equal(a.desired_force, b.desired_force)
    assert np.array_equal(a.state.x, b.state.x)
    y, u = np.full(9, 0.1), np.full(4, 50.0)
    assert np.array_equal(a.step(0.5, y, u), b.step(0.5, y, u)) and np.array_equal(a.desired_force, b.desired_force)


def test_nothing_outside_controllers_imports_a_law_family_kernel():
    """Engines and the port know the control step, not the law families."""
    families = {"controllers.lqg_kernel", "controllers.velocity_kernel"}
    found = []
    for path in sorted((ROOT / "railmr_mj").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            found += [f"{path.relative_to(ROOT)}: {n}" for n in names if n in families]
    assert found == []
