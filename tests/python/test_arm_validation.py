"""Arm methods return finite numbers or raise (docs/reliability.md
"Validation"): parameters whose M, C, G coefficients would overflow are
refused when the arm is built; joint rates, torques or tip forces so large
that a result overflows raise ParameterError (a ValueError) naming the
argument; a non-finite or endless argument is refused without reading on.
"""

from __future__ import annotations

import itertools
import math

import pytest

import excav

Q = [0.6, -1.2, -0.4]
QD = [0.3, -0.2, 0.1]
BIG = [1.7e308, -1.7e308, 1.7e308]  # squared or scaled by the coefficients: overflows


def finite(v) -> bool:
    if isinstance(v, (list, tuple)):
        return all(finite(x) for x in v)
    return math.isfinite(v)


@pytest.mark.parametrize(
    "kwargs, key",
    [
        ({"link_length": [1e200, 1.0, 0.2]}, "arm.link_length"),
        ({"link_length": [1.0, 1e-300, 0.2]}, "arm.link_length"),
        ({"link_mass": [1e300, 2.0, 0.5]}, "arm.link_mass"),
        ({"joint_mass": [0.75, 1e300, 0.5]}, "arm.joint_mass"),
        ({"gravity": 1e300}, "arm.gravity"),
    ],
)
def test_overflowing_parameters_are_refused(kwargs, key):
    with pytest.raises(excav.ParameterError) as e:
        excav.Arm(**kwargs)
    assert isinstance(e.value, ValueError)
    assert e.value.key == key
    assert key in str(e.value)


def test_every_method_is_finite_at_the_largest_arm():
    arm = excav.Arm(link_length=[1e6, 1e6, 1e6], link_mass=[1e9] * 3, joint_mass=[1e9] * 3,
                    gravity=1e6)
    q_big = [1e300, -1e300, 1e300]  # angles wrap: still finite
    for q in (Q, q_big):
        for name in ("fk", "joint_positions", "jacobian", "task_jacobian", "mass_matrix",
                     "gravity", "potential_energy"):
            assert finite(getattr(arm, name)(q)), name
        for name in ("coriolis", "coriolis_matrix", "jdot_qdot", "kinetic_energy"):
            assert finite(getattr(arm, name)(q, QD)), name
        assert finite(arm.forward_dynamics(q, QD, [1.0, 2.0, 3.0], f_tip=[10.0, -5.0]))


@pytest.mark.parametrize("name", ["coriolis", "coriolis_matrix", "jdot_qdot", "kinetic_energy"])
def test_overflowing_rates_raise_naming_qd(name):
    with pytest.raises(excav.ParameterError) as e:
        getattr(excav.Arm(), name)(Q, BIG)
    assert e.value.key == "qd"
    assert name in str(e.value)


@pytest.mark.parametrize(
    "qd, tau, f_tip, key",
    [
        (BIG, [0.0, 0.0, 0.0], [0.0, 0.0], "qd"),
        (QD, [1.7e308, -1.7e308, 1.7e308], [0.0, 0.0], "tau"),
        (QD, [0.0, 0.0, 0.0], [1.7e308, 1.7e308], "f_tip"),
    ],
)
def test_forward_dynamics_overflow_names_the_argument(qd, tau, f_tip, key):
    with pytest.raises(excav.ParameterError) as e:
        excav.Arm().forward_dynamics(Q, qd, tau, f_tip=f_tip)
    assert e.value.key == key


@pytest.mark.parametrize("bad", [[math.nan, 0.0, 0.0], [0.0, math.inf, 0.0], [0.0, 0.0]])
def test_non_finite_or_short_arguments_are_refused(bad):
    arm = excav.Arm()
    with pytest.raises(excav.ParameterError) as e:
        arm.fk(bad)
    assert e.value.key == "q"
    with pytest.raises(excav.ParameterError) as e:
        arm.coriolis(Q, bad)
    assert e.value.key == "qd"
    with pytest.raises(excav.ParameterError):
        arm.ik(math.nan, 0.0, 0.0)


def test_an_endless_iterator_is_refused_without_reading_on():
    arm = excav.Arm()
    with pytest.raises(excav.ParameterError) as e:
        arm.fk(itertools.count())
    assert "more than 3" in str(e.value)
    with pytest.raises(excav.ParameterError):
        excav.Arm(link_mass=itertools.repeat(1.0))
