"""`softilc.simulate`: the scenario's own trial reproduced, a bare robot settling where its
forces balance, and bad input refused."""

import numpy as np
import pytest
import softilc

from conftest import ROBOTS, SCENARIOS


def test_simulate_reproduces_the_runs_trial_on_the_scenarios_twin():
    scenario = softilc.load_scenario(SCENARIOS / "disturbance.ron")
    summary = scenario.run()
    twin, robot = scenario.twin, scenario.robot
    for j in (0, 2):  # trial 2 is hit
        trace = summary["traces"]["ilc"][j]
        trial = softilc.simulate(robot, trace["t"], trace["feedforward"], plant=twin, iteration=j)
        for key in ("y", "ydot", "q", "qdot", "v"):
            np.testing.assert_array_equal(trial[key], trace[key], err_msg=key)
    hit, calm = (softilc.simulate(robot, trace["t"], trace["feedforward"], plant=twin, iteration=j) for j in (2, 3))
    assert np.max(np.abs(hit["y"] - calm["y"])) > 0.01  # the push moves the tip


def test_a_bare_robot_settles_where_tensions_stiffness_and_gravity_balance():
    robot = softilc.load_robot(ROBOTS / "rig-delta-pcc.ron")
    t = np.arange(0, 3.001, 0.01)
    tensions = np.tile([20.0, 5.0, 5.0, 5.0], (len(t), 1))
    trial = softilc.simulate(robot, t, tensions, q0=np.zeros(3), qdot0=np.zeros(3))
    assert trial["q"].shape == (len(t), 3) and trial["tensions"].shape == (len(t), 4)
    np.testing.assert_array_equal(trial["tensions"], tensions)
    q_end = trial["q"][-1]
    # Settled: its speed down to a hundredth of the swing's.
    assert np.max(np.abs(trial["qdot"][-1])) < 1e-2 * np.max(np.abs(trial["qdot"]))
    # At rest the forces balance, A(q) u = G(q) + K q: the residual M q̈ is a small part of them.
    qddot = robot.forward_dynamics(q_end, np.zeros(3), tensions[-1])
    residual = robot.mass_matrix(q_end) @ qddot
    assert np.max(np.abs(residual)) < 1e-3 * np.max(np.abs(robot.bias(q_end, np.zeros(3))))
    assert abs(q_end[0]) > 0.05  # the strong tendon bent it
    # The other integrators agree to their tolerances.
    bdf = softilc.simulate(robot, t, tensions, q0=np.zeros(3), method="bdf", rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(bdf["q"], trial["q"], rtol=0, atol=1e-4)


def test_bad_input_is_refused_with_its_reason():
    robot = softilc.load_robot(ROBOTS / "rig-delta-pcc.ron")
    t = np.arange(0, 1.001, 0.01)
    u = np.zeros((len(t), 4))
    with pytest.raises(ValueError, match="q0 is needed"):
        softilc.simulate(robot, t, u)
    with pytest.raises(ValueError, match=r"u has shape \[101, 3\], expected \(101, 4\)"):
        softilc.simulate(robot, t, u[:, :3], q0=np.zeros(3))
    bent = t.copy()
    bent[40] += 0.003
    with pytest.raises(ValueError, match=r"t\[40\] = 0.403"):
        softilc.simulate(robot, bent, u, q0=np.zeros(3))
    with pytest.raises(ValueError, match=r"q0\[1\] is NaN"):
        softilc.simulate(robot, t, u, q0=[0.0, np.nan, 0.0])
    with pytest.raises(ValueError, match='method "euler"'):
        softilc.simulate(robot, t, u, q0=np.zeros(3), method="euler")
    scenario = softilc.load_scenario(SCENARIOS / "track.ron")
    with pytest.raises(ValueError, match="the plant's control period is 0.01 s"):
        softilc.simulate(scenario.robot, t * 2, np.zeros((len(t), 3)), plant=scenario.twin)


def test_a_failing_trial_raises_simulation_error_naming_the_time():
    robot = softilc.load_robot(ROBOTS / "rig-pcc.ron")
    t = np.arange(0, 1.001, 0.01)
    with pytest.raises(softilc.SimulationError, match=r"t = 0.0000 s: segment 0 bend θ = 0.000e0 rad is within"):
        softilc.simulate(robot, t, np.zeros((len(t), 4)), q0=np.zeros(3))


def test_simulate_on_a_plant_integrates_as_the_plant_does(tmp_path):
    text = (SCENARIOS / "track.ron").read_text().replace('"robots/', f'"{SCENARIOS}/robots/')
    text = text.replace("    stop:", "    simulation: (method: Bdf, rtol: 1e-7, atol: 1e-9),\n    stop:", 1)
    path = tmp_path / "track-bdf.ron"
    path.write_text(text)
    scenario = softilc.load_scenario(path)
    trace = scenario.run()["traces"]["ilc"][1]
    twin, robot = scenario.twin, scenario.robot
    trial = softilc.simulate(robot, trace["t"], trace["feedforward"], plant=twin, iteration=1)
    np.testing.assert_array_equal(trial["y"], trace["y"])
    esdirk = softilc.simulate(robot, trace["t"], trace["feedforward"], plant=twin, iteration=1, method="esdirk34")
    assert not np.array_equal(esdirk["y"], trace["y"])
    np.testing.assert_allclose(esdirk["y"], trace["y"], rtol=0, atol=1e-4)
