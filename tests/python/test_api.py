"""The Python API against its contract: scenarios use the CLI's keys and text,
runs and sweeps write the CLI's bytes, columns are zero-copy views that keep
their result alive, the GIL is released (another thread keeps ticking) and
Ctrl-C interrupts a sweep, errors are typed, name their key and pickle, the
Jacobian matches finite differences of the forward kinematics, and the stubs
match the native module.

The CLI comparisons run the real binary (tests/all.sh builds it) and are
skipped without one; numpy, matplotlib, mcap and mypy are optional (skips).
"""

from __future__ import annotations

import concurrent.futures as cf
import gc
import math
import pickle
import platform
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path

import pytest

import excav
from conftest import short_sets


def _np():
    """numpy, or a skip: the package itself never needs it."""
    return pytest.importorskip("numpy")


# --------------------------------------------------------------------------- package


def test_package_exports_what_all_says():
    for name in excav.__all__:
        assert hasattr(excav, name), name
    assert excav.__version__ == excav._excav.__version__
    assert list(excav.COLUMNS)[:3] == ["t_s", "q1", "q2"]
    assert "max_depth_err" in excav.METRICS


def test_typed_package_ships_stub_and_marker():
    pkg = Path(excav.__file__).parent
    assert (pkg / "py.typed").is_file()
    assert (pkg / "_excav.pyi").is_file()


def test_stubs_match_the_native_module():
    pytest.importorskip("mypy")
    allow = Path(__file__).with_name("stubtest_allowlist.txt")
    cmd = [sys.executable, "-m", "mypy.stubtest", "excav._excav"]
    if allow.is_file():
        cmd += ["--allowlist", str(allow)]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr


def test_the_package_type_checks_strictly():
    pytest.importorskip("mypy")
    p = subprocess.run(
        [sys.executable, "-m", "mypy", "--strict", "--no-incremental", "-p", "excav"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stdout + p.stderr


# --------------------------------------------------------------------------- Scenario


def test_builtins_and_keys_are_the_cores():
    assert excav.Scenario.builtins() == excav.builtin_scenarios()
    assert {"paper-moving", "paper-fixed"} <= set(excav.Scenario.builtins())
    keys = excav.Scenario.keys()
    assert "soil.k_x" in keys and "control.pd.kp" in keys and "sim.substeps" in keys
    assert len(keys) == len(set(keys))
    info = excav.Scenario.key_info("soil.k_x")
    assert info["key"] == "soil.k_x" and "N/m" in info["unit"]


def test_get_returns_float_list_or_word():
    sc = excav.Scenario.builtin("paper-moving")
    assert isinstance(sc.get("soil.k_x"), float)
    assert sc.get("arm.link_mass") == [2.0, 2.0, 0.5]
    assert sc.get("soil.setpoint") == "moving"
    assert excav.Scenario.builtin("paper-fixed").get("soil.setpoint") == "fixed"
    assert sc.get("control.controller") == "compliance"
    assert sc.get("sim.substeps") == "1"


def test_set_and_with_both_spellings():
    sc = excav.Scenario.builtin("paper-moving")
    a = sc.with_({"soil.k_x": 1500, "soil.zelenin.blows": 2.5})
    b = sc.with_(soil__k_x=1500, soil__zelenin__blows=2.5)
    assert a == b
    assert a.get("soil.k_x") == 1500.0 and sc.get("soil.k_x") != 1500.0  # a copy
    c = sc.copy()
    c.set("control.pd.kp", (900, 900, 250))
    c.set("control.pd.gravity_comp", True)
    c.set("path.elbow", "down")
    c.set("sim.substeps", 2)
    assert c.get("control.pd.kp") == [900.0, 900.0, 250.0]
    assert c.get("control.pd.gravity_comp") == "true"
    assert c.get("path.elbow") == "down"
    assert c.get("sim.substeps") == "2"
    assert sc.get("path.elbow") == "up"


def test_text_is_the_clis(cli):
    for name in excav.Scenario.builtins():
        shown = cli("scenario", "show", name)
        assert shown == f"# excav scenario: {name}\n" + excav.Scenario.builtin(name).to_text()


def test_text_round_trips_exactly(tmp_path):
    sc = excav.Scenario.builtin("paper-fixed").with_({"soil.k_x": 1234.5678901234567})
    back = excav.Scenario.from_text(sc.to_text())
    assert back == sc
    f = tmp_path / "s.txt"
    f.write_text("base = paper-fixed\nsoil.k_x = 999  # a comment\n")
    from_file = excav.Scenario.from_file(f)
    assert from_file.get("soil.k_x") == 999.0 and from_file.get("soil.setpoint") == "fixed"
    assert excav.Scenario.from_file(str(f)) == from_file


def test_scenario_pickles_and_copies():
    sc = excav.Scenario.builtin("paper-moving").with_(soil__b_x=3333.25)
    assert pickle.loads(pickle.dumps(sc)) == sc
    import copy

    d = copy.deepcopy(sc)
    d.set("soil.b_x", 1)
    assert sc.get("soil.b_x") == 3333.25


# --------------------------------------------------------------------------- errors


def test_unknown_key_is_a_value_error_naming_it_and_the_nearest():
    sc = excav.Scenario.builtin("paper-moving")
    with pytest.raises(ValueError) as ei:
        sc.set("soil.kx", 1)
    e = ei.value
    assert isinstance(e, excav.ParameterError) and isinstance(e, excav.ExcavError)
    assert "soil.kx" in str(e) and "soil.k_x" in str(e)
    assert e.key == "soil.kx" and e.suggestion == "soil.k_x"
    for call in (lambda: sc.get("soil.kx"), lambda: sc.with_(soil__kx=1)):
        with pytest.raises(excav.ParameterError, match="soil.k_x"):
            call()


def test_bad_value_names_the_key_and_the_allowed_range():
    sc = excav.Scenario.builtin("paper-moving")
    with pytest.raises(excav.ParameterError) as ei:
        sc.set("soil.k_x", -5)
    assert ei.value.key == "soil.k_x"
    assert "soil.k_x" in str(ei.value) and ">= 0" in str(ei.value)
    assert sc.get("soil.k_x") == 1200.0  # unchanged
    with pytest.raises(excav.ParameterError, match="sim.dt"):
        sc.with_(sim__dt=0.0)
    with pytest.raises(excav.ParameterError, match="path.elbow"):
        sc.set("path.elbow", "sideways")
    with pytest.raises(excav.ParameterError, match="3 comma-separated"):
        sc.set("arm.link_mass", [1, 2])
    with pytest.raises(excav.ParameterError, match="finite"):
        sc.set("soil.k_x", float("nan"))


def test_parse_errors_name_the_line_and_files_name_the_path(tmp_path):
    with pytest.raises(excav.ParameterError, match=r"<text>:2:"):
        excav.Scenario.from_text("soil.k_x = 1\nsoil.k_x = 2\n")
    with pytest.raises(excav.ParameterError, match="mine.txt:1:.*sim.dt"):
        excav.Scenario.from_text("sim.dt = 1e-3x\n", source="mine.txt")
    missing = tmp_path / "nope.txt"
    with pytest.raises(excav.ExcavError) as ei:
        excav.Scenario.from_file(missing)
    assert ei.value.path == str(missing)
    with pytest.raises(excav.ParameterError, match="built-in"):
        excav.Scenario.builtin("paper-sideways")


def test_a_scenario_that_is_neither_built_in_nor_a_file_is_a_parameter_error(tmp_path):
    calls = (
        lambda s: excav.Simulator(s),
        lambda s: excav.simulate(s),
        lambda s: excav.sweep(s, samples=2),
        lambda s: excav.Batch(s, 2),
    )
    for call in calls:
        with pytest.raises(excav.ParameterError) as ei:
            call("paper-movin")
        assert ei.value.key == "scenario"
        assert 'did you mean "paper-moving"' in str(ei.value), str(ei.value)
        missing = tmp_path / "dig.txt"
        with pytest.raises(excav.ParameterError) as ei:
            call(str(missing))
        assert ei.value.key == "scenario" and "there is no file" in str(ei.value)
        assert "did you mean" not in str(ei.value)
    # A file that is there but does not parse is still a file's error.
    bad = tmp_path / "bad.txt"
    bad.write_text("soil.k_x = soft\n")
    with pytest.raises(excav.ExcavError) as ei:
        excav.Simulator(str(bad))
    assert str(bad) in str(ei.value) and "no file" not in str(ei.value)


def test_bad_arguments_raise_parameter_errors(short):
    with pytest.raises(excav.ParameterError, match="controller"):
        excav.simulate(short, controller="fuzzy")
    with pytest.raises(excav.ParameterError, match="every"):
        excav.simulate(short, every=0)
    with pytest.raises(TypeError):
        excav.simulate(42)
    arm = excav.Arm()
    with pytest.raises(excav.ParameterError, match="q: expected 3 numbers, got 2"):
        arm.fk([0.1, 0.2])
    with pytest.raises(excav.ParameterError, match="q"):
        arm.mass_matrix("abc")
    with pytest.raises(excav.ParameterError, match="finite"):
        arm.gravity([0.0, float("inf"), 0.0])
    with pytest.raises(excav.ParameterError, match="qd"):
        arm.coriolis([0, 0, 0], [0, 0])
    with pytest.raises(excav.ParameterError, match="workspace"):
        arm.ik(5.0, 0.0, 0.0)
    with pytest.raises(excav.ParameterError, match="elbow"):
        arm.ik(1.0, -0.1, -math.pi / 2, elbow="left")
    with pytest.raises(excav.ParameterError, match="arm.link_length"):
        excav.Arm(link_length=[1.0, 0.0, 0.2])
    with pytest.raises(TypeError):
        excav.Arm([2, 2, 0.5])  # keyword-only
    with pytest.raises(excav.ParameterError, match="samples"):
        excav.sweep(short, samples=0)
    with pytest.raises(excav.ParameterError, match="controllers"):
        excav.sweep(short, samples=2, controllers=("pd", "external"))
    with pytest.raises(excav.ParameterError, match="soil.kx"):
        excav.sweep(short, samples=2, vary={"soil.kx": excav.Uniform(1, 2)})


def test_simulation_errors_carry_time_and_step(short):
    with pytest.raises(excav.SimulationError) as ei:
        excav.simulate(short.with_({"control.pd.kp": [1e7, 1e7, 1e7]}), controller="pd")
    e = ei.value
    assert isinstance(e, RuntimeError) and isinstance(e, excav.ExcavError)
    assert e.status == "diverged" and e.step >= 1 and e.t > 0
    assert f"control step {e.step}" in str(e)
    run = excav.simulate(short.with_({"control.compliance.beta0_x": 1e4}), check=False)
    assert run.status == "unreachable" and run.metrics["status"] == "unreachable"
    assert "unreachable" in run.error and len(run) >= 1


def test_exceptions_pickle_with_type_message_and_attributes(short):
    errors = []
    for call in (
        lambda: excav.Scenario.builtin("paper-moving").set("soil.kx", 1),
        lambda: excav.simulate(short.with_({"control.pd.kp": [1e7] * 3}), controller="pd"),
        lambda: excav.Scenario.from_file("/nonexistent/excav.txt"),
    ):
        with pytest.raises(excav.ExcavError) as ei:
            call()
        errors.append(ei.value)
    for e in errors:
        back = pickle.loads(pickle.dumps(e))
        assert type(back) is type(e) and str(back) == str(e)
        assert back.status == e.status
    assert errors[0].key == pickle.loads(pickle.dumps(errors[0])).key == "soil.kx"
    b = pickle.loads(pickle.dumps(errors[1]))
    assert (b.t, b.step) == (errors[1].t, errors[1].step)
    assert excav.ParameterError.__module__ == "excav._excav"


# --------------------------------------------------------------------------- simulate and Run


def test_run_columns_metrics_and_every(short):
    run = excav.simulate(short, controller="pd")
    assert run.columns == list(excav.COLUMNS)
    assert len(run) == 3501 and run.controller == "pd" and run.status == "ok"
    assert run["t_s"][0] == 0.0 and run["t_s"][-1] == pytest.approx(3.5)
    m = run.metrics
    assert set(excav.METRICS) <= set(m) and m["status"] == "ok" and m["error"] is None
    assert isinstance(m["failures"], int) and m["t_end"] == pytest.approx(3.5)
    sparse = excav.simulate(short, controller="pd", every=100)
    assert len(sparse) == 36
    assert list(sparse["tip_y"]) == list(run["tip_y"][::100])
    assert sparse.metrics == m
    assert "tip_y" in run and "tip_z" not in run
    with pytest.raises(KeyError, match="tip_y"):
        run["tip_yy"]
    assert set(run.to_dict()) == set(excav.COLUMNS)
    assert run.scenario.get("control.controller") == "pd"


def test_default_controller_is_the_scenarios(short):
    assert excav.simulate(short).controller == "compliance"
    pd = short.with_({"control.controller": "pd"})
    assert excav.simulate(pd).controller == "pd"
    assert excav.simulate("paper-moving", controller="pd", every=70000).controller == "pd"


def test_paper_moving_compliance_keeps_the_depth_within_a_centimetre():
    run = excav.simulate(excav.Scenario.builtin("paper-moving"), controller="compliance")
    assert run.metrics["status"] == "ok"
    assert run.metrics["max_depth_err"] < 0.01


def test_run_csv_is_the_clis_bytes(cli, short, tmp_path):
    ours, theirs = tmp_path / "py.csv", tmp_path / "cli.csv"
    excav.simulate(short, controller="compliance", every=10).write_csv(ours)
    cli("run", "--controller", "compliance", *short_sets(), "--every", "10", "--csv", str(theirs))
    assert ours.read_bytes() == theirs.read_bytes()
    strip = lambda p: [l for l in p.read_text().splitlines() if not l.startswith("meta.command")]
    assert strip(Path(f"{ours}.meta")) == strip(Path(f"{theirs}.meta"))
    rerun = excav.Scenario.from_file(f"{ours}.meta")
    assert rerun == short.with_({"control.controller": "compliance"})


def test_run_mcap_is_the_clis_log(cli, short, tmp_path):
    reader = pytest.importorskip("mcap.reader")
    ours, theirs = tmp_path / "py.mcap", tmp_path / "cli.mcap"
    excav.simulate(short, controller="pd", every=50).write_mcap(ours)
    cli("run", "--controller", "pd", *short_sets(), "--mcap", str(theirs), "--mcap-every", "50")

    def messages(p: Path):
        with open(p, "rb") as f:
            return [
                (c.topic, m.log_time, m.data)
                for _, c, m in reader.make_reader(f).iter_messages(log_time_order=False)
            ]

    got = messages(ours)
    assert got and got == messages(theirs)
    assert len({t for t, _, _ in got}) == 6
    assert not list(tmp_path.glob("*.tmp.*"))


def test_failed_runs_write_no_mcap(short, tmp_path):
    run = excav.simulate(short.with_({"control.compliance.beta0_x": 1e4}), check=False)
    with pytest.raises(excav.SimulationError):
        run.write_mcap(tmp_path / "x.mcap")
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- zero copy


def test_columns_are_zero_copy_views_that_keep_the_run_alive(short):
    np = _np()
    run = excav.simulate(short, controller="compliance")
    col = run["tip_y"]
    a = np.asarray(col)
    assert a.dtype == np.float64 and a.shape == (len(run),)
    assert not a.flags.owndata and not a.flags.writeable
    assert a.base is col
    ptr = col.__array_interface__["data"][0]
    assert ptr == col.__array_interface__["data"][0] == a.__array_interface__["data"][0]
    assert ptr == a.ctypes.data
    assert run["tip_y"].__array_interface__["data"][0] == ptr  # one block per run
    with pytest.raises(ValueError):
        a[0] = 1.0
    expect = list(col)
    del run, col
    gc.collect()
    assert a.tolist() == expect  # the array keeps the block alive


def test_column_slices_are_strided_views(short):
    np = _np()
    run = excav.simulate(short, controller="pd", every=7)
    full = np.asarray(run["q1"])
    for s in (slice(None, None, 2), slice(None, None, -1), slice(5, 50, 3), slice(40, 2, -5), slice(3, 3)):
        view = run["q1"][s]
        arr = np.asarray(view)
        assert np.array_equal(arr, full[s])
        assert arr.size == 0 or np.shares_memory(arr, full)
        assert list(view) == full[s].tolist()


def test_columns_are_float_sequences_without_numpy(short):
    run = excav.simulate(short, controller="pd", every=500)
    col = run["t_s"]
    assert isinstance(col, Sequence)
    assert len(col) == 8
    assert col[0] == 0.0 and col[-1] == pytest.approx(3.5) and col[1] == pytest.approx(0.5)
    assert list(col[::-1]) == list(reversed(list(col)))
    assert col[2:4].tolist() == [col[2], col[3]]
    assert sum(col) == pytest.approx(sum(0.5 * i for i in range(8)))
    assert 0.0 in col and 99.0 not in col
    assert all(isinstance(v, float) for v in col)
    with pytest.raises(IndexError):
        col[8]
    with pytest.raises(TypeError):
        col[1.0]
    assert "t_s" in repr(col) and col.name == "t_s"


# --------------------------------------------------------------------------- Simulator


def test_stepping_reproduces_simulate(short):
    sim = excav.Simulator(short, controller="pd")
    assert sim.step_index == 0 and not sim.finished and sim.metrics["status"] == "running"
    st = sim.step()
    assert st["step"] == 1 and st["t"] == pytest.approx(sim.dt)
    for key in ("t", "q", "qd", "tip", "force", "setpoint", "step", "tau", "in_soil"):
        assert key in sim.state
    sim.step(1000)
    assert sim.step_index == 1001
    sim.step(10**9)  # stops at the end
    assert sim.finished and sim.step_index == sim.n_steps == 3500
    ref = excav.simulate(short, controller="pd")
    assert sim.metrics == ref.metrics
    assert sim.record["tip_y"] == ref["tip_y"][-1]
    sim.reset()
    assert sim.step_index == 0 and sim.state["q"] == [ref["q1"][0], ref["q2"][0], ref["q3"][0]]


def test_external_torques_from_python(short):
    sim = excav.Simulator(short, controller="external")
    arm = sim.arm
    q0 = sim.state["q"]
    for _ in range(300):  # gravity compensation: the arm stays at rest
        sim.step(tau=arm.gravity(sim.state["q"]))
    assert max(abs(a - b) for a, b in zip(sim.state["q"], q0)) < 1e-9
    assert sim.state["tau"] == pytest.approx(arm.gravity(sim.state["q"]))
    with pytest.raises(excav.ParameterError, match="tau"):
        sim.step(tau=[0.0, 0.0])
    with pytest.raises(excav.ParameterError, match="external"):
        excav.Simulator(short, controller="pd").step(tau=[0.0, 0.0, 0.0])
    with pytest.raises(excav.ParameterError, match="n"):
        sim.step(-1)
    with pytest.raises(excav.SimulationError) as ei:
        for _ in range(1000):
            sim.step(tau=[1e5, 0.0, 0.0])
    assert ei.value.status == "diverged"
    with pytest.raises(excav.SimulationError):  # and stays failed
        sim.step()
    assert sim.metrics["status"] == "diverged"


# --------------------------------------------------------------------------- Arm


def test_arm_defaults_are_table_2():
    arm = excav.Arm()
    m = arm.mass_matrix([0.0, 0.0, 0.0])
    expect = [[10.29, 3.823333, 0.106667], [3.823333, 1.773333, 0.056667], [0.106667, 0.056667, 0.006667]]
    for r, e in zip(m, expect):
        assert r == pytest.approx(e, abs=1e-6)
    assert arm.gravity([0.0, 0.0, 0.0]) == pytest.approx([66.708, 20.1105, 0.4905])
    assert arm.params == {
        "link_mass": [2.0, 2.0, 0.5],
        "link_length": [1.0, 1.0, 0.2],
        "joint_mass": [0.75, 0.75, 0.5],
        "gravity": 9.81,
    }
    assert excav.Arm(gravity=0.0).gravity([0.3, 0.2, 0.1]) == [0.0, 0.0, 0.0]


def test_fk_ik_and_joint_positions_agree():
    arm = excav.Arm(link_length=(1.1, 0.9, 0.25))
    for x, y, phi in [(1.0, -0.15, -math.pi / 2), (0.6, 0.3, -1.0), (1.4, -0.5, 0.2)]:
        for elbow in ("up", "down"):
            q = arm.ik(x, y, phi, elbow=elbow)
            assert arm.fk(q) == pytest.approx([x, y], abs=1e-12)
            assert sum(q) == pytest.approx(phi)
            assert (q[1] <= 0) == (elbow == "up")
            pts = arm.joint_positions(q)
            assert pts[0] == [0.0, 0.0] and pts[3] == pytest.approx([x, y], abs=1e-12)


def test_jacobian_matches_finite_differences():
    import random

    rng = random.Random(5)
    arm = excav.Arm(link_mass=(1.7, 2.2, 0.4), link_length=(0.9, 1.2, 0.3))
    h = 1e-6
    for _ in range(20):
        q = [rng.uniform(-math.pi, math.pi) for _ in range(3)]
        j = arm.jacobian(q)
        jt = arm.task_jacobian(q)
        for k in range(3):
            qp, qm = list(q), list(q)
            qp[k] += h
            qm[k] -= h
            fp, fm = arm.fk(qp), arm.fk(qm)
            for i in range(2):
                fd = (fp[i] - fm[i]) / (2 * h)
                assert j[i][k] == pytest.approx(fd, abs=1e-8)
                assert jt[i][k] == j[i][k]
            assert jt[2][k] == 1.0


def test_coriolis_matrix_times_qd_is_the_coriolis_vector_and_energy_is_consistent():
    import random

    rng = random.Random(9)
    arm = excav.Arm()
    for _ in range(10):
        q = [rng.uniform(-3, 3) for _ in range(3)]
        qd = [rng.uniform(-2, 2) for _ in range(3)]
        c = arm.coriolis_matrix(q, qd)
        cq = [sum(c[i][k] * qd[k] for k in range(3)) for i in range(3)]
        assert cq == pytest.approx(arm.coriolis(q, qd), abs=1e-12)
        m = arm.mass_matrix(q)
        ke = 0.5 * sum(qd[i] * m[i][k] * qd[k] for i in range(3) for k in range(3))
        assert arm.kinetic_energy(q, qd) == pytest.approx(ke, rel=1e-12)
        # Free fall from rest: M qdd = -G.
        qdd = arm.forward_dynamics(q, [0, 0, 0], [0, 0, 0])
        g = arm.gravity(q)
        mq = [sum(m[i][k] * qdd[k] for k in range(3)) for i in range(3)]
        assert mq == pytest.approx([-v for v in g], abs=1e-9)


# --------------------------------------------------------------------------- distributions


def test_distributions_print_the_cli_grammar():
    assert excav.Uniform(800, 1600).text() == "uniform(800,1600)"
    assert excav.Scale(excav.Uniform(0.7, 1.3)).text() == "*uniform(0.7,1.3)"
    assert excav.Scale(excav.Uniform(0.7, 1.3)) == excav.Uniform(0.7, 1.3, relative=True)
    assert excav.Normal(1.0, 0.1).text() == "normal(1.0,0.1)"
    assert excav.LogNormal(0.0, 0.2, relative=True).text() == "*lognormal(0.0,0.2)"
    assert excav.Choice("fixed", "moving").text() == "choice(fixed,moving)"
    assert excav.Choice([1, 2, 4]).text() == "choice(1,2,4)"
    assert excav.Scale(1.1).text() == "*1.1"
    for d in (excav.Uniform(1, 2), excav.Choice("a", "b"), excav.Scale(excav.Normal(1, 0.5))):
        assert pickle.loads(pickle.dumps(d)) == d and hash(d) == hash(pickle.loads(pickle.dumps(d)))
    key, d = excav.parse_vary("soil.b_x=*uniform(0.7, 1.3)")
    assert key == "soil.b_x" and d == excav.Scale(excav.Uniform(0.7, 1.3))
    dv = excav.default_vary()
    assert set(dv) >= {"soil.k_x", "soil.b_y", "soil.s_dist_offset"}
    assert all(v == excav.Scale(excav.Uniform(0.7, 1.3)) for v in dv.values())


def test_distributions_are_checked_by_the_cli_grammar():
    for bad in (
        lambda: excav.Uniform(2, 1),
        lambda: excav.Normal(0, -1),
        lambda: excav.Uniform(0, float("inf")),
        lambda: excav.Choice(),
        lambda: excav.Choice("a,b"),
        lambda: excav.Scale(excav.Scale(excav.Uniform(1, 2))),
        lambda: excav.parse_vary("soil.k_x=gamma(1,2)"),
    ):
        with pytest.raises(excav.ParameterError):
            bad()


# --------------------------------------------------------------------------- sweep


def test_sweep_columns_and_summary(short):
    res = excav.sweep(
        short,
        vary={"soil.k_x": excav.Uniform(800, 1600), "soil.b_x": excav.Scale(excav.Uniform(0.7, 1.3))},
        samples=6,
        seed=4,
    )
    assert len(res) == res.samples == 6 and res.seed == 4
    assert res.controllers == ["pd", "compliance"]
    assert res.vary == ["soil.k_x=uniform(800,1600)", "soil.b_x=*uniform(0.7,1.3)"]
    kx = res["soil.k_x"]
    assert len(kx) == 6 and all(800 <= v < 1600 for v in kx)
    base_bx = short.get("soil.b_x")
    assert all(0.7 * base_bx <= v < 1.3 * base_bx for v in res["soil.b_x"])
    assert res["pd.max_depth_err"].tolist() == res["pd", "max_depth_err"].tolist()
    assert res["compliance.status"] == ["ok"] * 6
    assert res["compliance.error"] == [None] * 6
    assert res.columns[:2] == ["soil.k_x", "soil.b_x"]
    assert set(res.to_dict()) == set(res.columns)
    with pytest.raises(KeyError, match="pd.max_depth_err"):
        res["pd.max_depth_er"]
    s = res.summary()
    st = s["stats"]["compliance"]["max_depth_err"]
    vals = sorted(res["compliance", "max_depth_err"])
    assert st["n"] == 6 and st["mean"] == pytest.approx(sum(vals) / 6)
    assert st["p50"] == pytest.approx((vals[2] + vals[3]) / 2)
    p = s["paired"]["compliance"]["max_depth_err"]
    assert p["pairs"] == 6 and 0.0 <= p["share_better"] <= 1.0
    assert s["failures"] == {"pd": {}, "compliance": {}}
    # One sample at a time gives the same draws and metrics (index-addressed RNG).
    one = excav.sweep(short, vary=res.vary, samples=6, seed=4, threads=1)
    assert one == res
    assert excav.sweep(short, vary=res.vary, samples=6, seed=5) != res


def test_sweep_lanes_give_the_same_result_and_reject_bad_widths(short):
    kw = dict(samples=9, seed=6, controllers=("pd", "compliance", "adaptive"))
    scalar = excav.sweep(short, lanes=1, **kw)
    for lanes in (2, 4, 8, 16, "auto"):
        assert excav.sweep(short, lanes=lanes, **kw) == scalar, lanes
    with cf.ThreadPoolExecutor(2) as ex:
        assert excav.sweep(short, lanes=4, executor=ex, shards=3, **kw) == scalar
    for bad in (3, 0, "wide", True, 2.0, "4:sse2"):
        with pytest.raises(excav.ParameterError, match="lanes"):
            excav.sweep(short, lanes=bad, **kw)
    # The baseline kernel (every x86-64 CPU runs it) gives the same result,
    # locally and on an executor; an unknown or unavailable set is refused.
    base = "sse2" if platform.machine().lower() in ("x86_64", "amd64") else "portable"
    for lanes in (2, "auto"):
        assert excav.sweep(short, lanes=lanes, isa=base, **kw) == scalar, lanes
    with cf.ThreadPoolExecutor(2) as ex:
        assert excav.sweep(short, isa=base, executor=ex, shards=3, **kw) == scalar
    for bad in ("avx9", "SSE2", 2, "sse2:x"):
        with pytest.raises(excav.ParameterError, match="isa"):
            excav.sweep(short, isa=bad, **kw)


def test_sweep_vary_forms_agree(short):
    kw = dict(samples=3, seed=2, controllers="pd")
    a = excav.sweep(short, vary={"soil.k_x": excav.Scale(excav.Uniform(0.7, 1.3))}, **kw)
    b = excav.sweep(short, vary={"soil.k_x": "*uniform(0.7,1.3)"}, **kw)
    c = excav.sweep(short, vary=["soil.k_x=*uniform(0.7, 1.3)"], **kw)
    assert a == b == c
    words = excav.sweep(short, vary={"soil.setpoint": excav.Choice("fixed", "moving")}, **kw)
    assert set(words["soil.setpoint"]) <= {"fixed", "moving"}


def test_sweep_csv_is_the_clis_bytes(cli, short, tmp_path):
    ours, theirs = tmp_path / "py.csv", tmp_path / "cli.csv"
    res = excav.sweep(short, samples=5, seed=7, controllers=("pd", "compliance"))
    res.write_csv(ours)
    cli("sweep", *short_sets(), "--samples", "5", "--seed", "7", "--csv", str(theirs), "-q")
    assert ours.read_bytes() == theirs.read_bytes()
    vary = {"soil.k_x": excav.Uniform(800, 1600), "soil.setpoint": excav.Choice("fixed", "moving")}
    excav.sweep(short, vary=vary, samples=4, seed=3, controllers="compliance,pd").write_csv(ours)
    cli(
        "sweep", *short_sets(), "--samples", "4", "--seed", "3", "--controllers", "compliance,pd",
        "--vary", "soil.k_x=uniform(800,1600)", "--vary", "soil.setpoint=choice(fixed,moving)",
        "--csv", str(theirs), "-q",
    )
    assert ours.read_bytes() == theirs.read_bytes()
    strip = lambda p: [l for l in p.read_text().splitlines() if not l.startswith("meta.command")]
    assert strip(Path(f"{ours}.meta")) == strip(Path(f"{theirs}.meta"))


def test_summary_is_the_clis_table(cli, short):
    """Every number of `excav sweep`'s table, to its printed precision."""
    import re

    res = excav.sweep(short, samples=9, seed=5, controllers=("pd", "compliance", "adaptive"))
    s = res.summary()
    out = cli("sweep", *short_sets(), "--samples", "9", "--seed", "5", "--controllers", "pd,compliance,adaptive", "-q")
    scale = {"cm": 100.0, "N": 1.0, "": 1.0}
    rows = pairs = 0
    for line in out.splitlines():
        t = line.split()
        if t and t[0] in res.controllers and len(t) >= 8 and "beats" not in t and t[1] != "failed":
            unit = t[2].strip("[]") if t[2].startswith("[") else ""
            nums = t[3:] if unit else t[2:]
            st = s["stats"][t[0]][t[1]]
            assert int(nums[0]) == st["n"], line
            for printed, key in zip(nums[1:], ("mean", "std", "p5", "p50", "p95")):
                assert float(printed) == pytest.approx(st[key] * scale[unit], abs=6e-4), line
            rows += 1
        m = re.match(r"\s+(\S+)\s+beats (\S+) on (\S+)\s+in\s+([\d.]+)% of (\d+) samples; median improvement (\S+) (\S*)", line)
        if m:
            c, base, metric, share, n, med, unit = m.groups()
            assert base == "pd"
            p = s["paired"][c][metric]
            assert int(n) == p["pairs"]
            assert float(share) == pytest.approx(100 * p["share_better"], abs=0.06)
            assert float(med) == pytest.approx(p["median_improvement"] * scale[unit], abs=6e-4)
            pairs += 1
    assert rows == 3 * 6 and pairs == 2 * 3


def test_failed_samples_are_reported_not_raised(short):
    res = excav.sweep(
        short,
        vary={"control.compliance.beta0_x": excav.Choice(0.001, 10000)},
        samples=8,
        seed=1,
        controllers=("pd", "compliance"),
    )
    status = res["compliance.status"]
    assert "unreachable" in status and "ok" in status
    bad = [i for i, s in enumerate(status) if s != "ok"]
    assert all(math.isnan(res["compliance", "max_depth_err"][i]) for i in bad)
    assert res.summary()["failures"]["compliance"] == {"unreachable": len(bad)}
    assert res.summary()["stats"]["compliance"]["max_depth_err"]["n"] == 8 - len(bad)


# --------------------------------------------------------------------------- concurrency


def test_another_thread_keeps_running_during_a_sweep(short):
    ticks = 0
    stop = threading.Event()

    def ticker():
        nonlocal ticks
        while not stop.is_set():
            ticks += 1
            time.sleep(0.001)

    t = threading.Thread(target=ticker)
    t.start()
    try:
        time.sleep(0.01)
        before = ticks
        # Long enough for a 1 ms ticker to tick well over 10 times on a
        # fast core (48 samples took 13 ms on an AVX-512 guest: 9 ticks).
        excav.sweep(short, samples=240, seed=1, threads=2)
        during = ticks - before
    finally:
        stop.set()
        t.join()
    assert during > 10, f"the ticker thread ran {during} times during the sweep: the GIL was held"


def test_two_python_threads_sweep_in_parallel(short):
    ref = excav.sweep(short, samples=16, seed=11, threads=1)
    spans, results = {}, {}

    def work(name):
        t0 = time.monotonic()
        results[name] = excav.sweep(short, samples=16, seed=11, threads=1)
        spans[name] = (t0, time.monotonic())

    ts = [threading.Thread(target=work, args=(n,)) for n in ("a", "b")]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    assert results["a"] == results["b"] == ref
    (a0, a1), (b0, b1) = spans["a"], spans["b"]
    assert a0 < b1 and b0 < a1, "the two sweeps did not overlap"


def test_ctrl_c_interrupts_a_long_sweep_within_a_second(short, sigint_soon):
    fired = sigint_soon
    with pytest.raises(KeyboardInterrupt):
        excav.sweep(short, samples=1_000_000, seed=1, threads=2)
    late = time.monotonic() - fired["t"]
    assert late < 1.5, f"KeyboardInterrupt came {late:.2f} s after SIGINT"


def test_ctrl_c_interrupts_long_stepping(short, sigint_soon):
    sim = excav.Simulator(short.with_({"path.duration": 1e5}), controller="pd")
    fired = sigint_soon
    with pytest.raises(KeyboardInterrupt):
        sim.step(10**9)
    assert time.monotonic() - fired["t"] < 1.5
    assert 0 < sim.step_index < sim.n_steps  # it stopped between chunks, in a valid state
    sim.step()


# --------------------------------------------------------------------------- plots


def test_plots_of_a_run_and_a_sweep(short, tmp_path):
    pytest.importorskip("matplotlib")
    import matplotlib.pyplot as plt

    runs = {c: excav.simulate(short, controller=c, every=10) for c in ("pd", "compliance")}
    fig = excav.plot.run_figure(runs, title="short dig")
    fig.savefig(tmp_path / "run.png")
    ax = excav.plot.tip_path(runs["pd"])
    assert ax.get_xlabel() == "x [m]"
    res = excav.sweep(short, samples=6, seed=1)
    excav.plot.sweep_figure(res).savefig(tmp_path / "sweep.png")
    plt.close("all")
    assert (tmp_path / "run.png").stat().st_size > 1000
    assert (tmp_path / "sweep.png").stat().st_size > 1000


def test_plots_without_matplotlib_say_how_to_install_it(short, monkeypatch):
    run = excav.simulate(short, every=100)
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    monkeypatch.setitem(sys.modules, "matplotlib.pyplot", None)
    with pytest.raises(ImportError, match="pip install"):
        excav.plot.tip_path(run)


# --------------------------------------------------------------------------- paths


def test_paths_beyond_the_trench(tmp_path, monkeypatch):
    # The dig cycle: the new columns and metrics, the desired bucket turning.
    run = excav.simulate(excav.Scenario.builtin("dig-cycle").with_({"path.time_scale": 0.1}),
                         controller="pd", every=10)
    for c in ("bucket_des", "normal_err", "lag"):
        assert c in excav.COLUMNS and len(run[c]) == len(run["t_s"])
    assert min(run["bucket_des"]) < -3.5 < -1.8 < max(run["bucket_des"])  # -205 deg, -100 deg
    assert {"max_normal_err", "rms_normal_err", "max_lag", "rms_lag"} <= set(excav.METRICS)
    assert 0.0 < run.metrics["max_normal_err"] < 0.5  # 10x the speed: far behind
    # On the trench the normal error is the depth error, to the bit.
    trench = excav.simulate(_short_trench(), controller="pd")
    assert trench.metrics["max_normal_err"] == trench.metrics["max_depth_err"]
    # A path file, relative to the working directory when set from Python...
    (tmp_path / "p.csv").write_text("t,x,y,phi_deg\n0,1.0,-0.1,-95\n4,0.9,-0.12,-100\n8,0.8,-0.1,-100\n")
    monkeypatch.chdir(tmp_path)
    sc = excav.Scenario.builtin("paper-moving").with_(
        {"path.kind": "file", "path.file": "p.csv", "path.hold": 0.5})
    r = excav.simulate(sc, controller="pd", every=100)
    assert r.status == "ok" and r["t_s"][-1] == 8.5
    # ... and relative to the scenario file when read from one.
    sub = tmp_path / "sub"
    sub.mkdir()
    (sub / "p.csv").write_text((tmp_path / "p.csv").read_text())
    (sub / "s.scn").write_text("path.kind = file\npath.file = p.csv\n")
    monkeypatch.chdir("/")
    assert excav.Scenario.from_file(sub / "s.scn").get("path.file") == str(sub / "p.csv")
    # A malformed file: the file and line.
    (tmp_path / "bad.csv").write_text("t,x,y,phi_deg\n0,1,-0.1,-90\n0,1,-0.1,-90\n")
    with pytest.raises(excav.ParameterError, match=r"bad.csv:3: .*rise strictly"):
        excav.simulate(sc.with_({"path.file": str(tmp_path / "bad.csv")}))
    # A trench key on a waypoint path names the key.
    with pytest.raises(excav.ParameterError) as e:
        excav.simulate(excav.Scenario.builtin("dig-cycle").with_({"path.depth": 0.2}))
    assert e.value.key == "path.depth"


def _short_trench() -> excav.Scenario:
    return excav.Scenario.builtin("paper-moving").with_({"path.duration": 3, "path.hold": 0.5})
