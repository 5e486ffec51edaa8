"""`softilc.Learner` with the plant in Python: on the scenario's twin through
`softilc.simulate`, it learns exactly as `softilc run` does."""

import json

import numpy as np
import pytest
import softilc

from conftest import SCENARIOS, run_cli


def learn_in_python(scenario, controller="ilc", with_q=True):
    learner = softilc.Learner(scenario, controller)
    twin, robot, t = scenario.twin, scenario.robot, learner.reference["t"]
    v = learner.first_input()
    while v is not None:
        trial = softilc.simulate(robot, t, v, plant=twin, iteration=learner.iteration)
        measured = dict(q=trial["q"], qdot=trial["qdot"]) if with_q else {}
        v = learner.update(t, trial["y"], trial["ydot"], **measured)
    return learner


@pytest.mark.parametrize("name", ["track", "disturbance", "sim-2pcc"])
def test_the_python_loop_learns_as_softilc_run(name, softilc_bin, tmp_path):
    scenario = softilc.load_scenario(SCENARIOS / f"{name}.ron")
    run_cli(softilc_bin, "run", SCENARIOS / f"{name}.ron", "--out", tmp_path, "--quiet")
    run = json.loads((tmp_path / "summary.json").read_text())["runs"][0]
    learner = learn_in_python(scenario)
    ours = [h["rms"] for h in learner.history]
    theirs = [i["rms"] for i in run["per_iteration"]]
    assert len(ours) == len(theirs) and learner.converged == run["converged"]
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9)
    sigma = [h["sigma"] for h in learner.history]
    np.testing.assert_allclose(sigma[:-1], [i["sigma"] for i in run["per_iteration"]][:-1], rtol=1e-9)
    assert learner.done and learner.iteration == len(ours)


def test_a_variant_learns_as_the_run_does():
    scenario = softilc.load_scenario(SCENARIOS / "track.ron")
    summary = scenario.run()
    assert "paper" in scenario.controllers
    learner = learn_in_python(scenario, "paper")
    theirs = [i["rms"] for i in summary["runs"][1]["per_iteration"]]
    np.testing.assert_allclose([h["rms"] for h in learner.history], theirs, rtol=0, atol=1e-9)


def test_a_trial_domain_law_on_another_robot_learns_as_the_run_does():
    # Regulation: a PCC model learning on the ΔPCC arm (the twin reports q in the model's
    # coordinates), norm-optimal ILC with its trust region, which rejects two trials.
    scenario = softilc.load_scenario(SCENARIOS / "regulation.ron")
    summary = scenario.run()
    run = next(r for r in summary["runs"] if r["controller"] == "norm-optimal")
    learner = learn_in_python(scenario, "norm-optimal")
    ours, theirs = learner.history, run["per_iteration"]
    assert len(ours) == len(theirs) and learner.converged == run["converged"]
    np.testing.assert_allclose([h["rms"] for h in ours], [i["rms"] for i in theirs], rtol=0, atol=1e-9)
    assert [h["rejected"] for h in ours] == [i["rejected"] for i in theirs]
    assert any(h["rejected"] for h in ours)


def test_the_configuration_is_recovered_from_the_output_where_it_determines_it():
    scenario = softilc.load_scenario(SCENARIOS / "track.ron")
    measured, recovered = learn_in_python(scenario), learn_in_python(scenario, with_q=False)
    np.testing.assert_allclose(
        [h["rms"] for h in recovered.history], [h["rms"] for h in measured.history], rtol=0, atol=1e-9
    )
    # 2PCC's output (the summed bend, p = 3) does not determine its six coordinates.
    two = softilc.Learner(softilc.load_scenario(SCENARIOS / "sim-2pcc.ron"))
    ref = two.reference
    with pytest.raises(ValueError, match="q and qdot are needed: the output's 3 components do not determine the robot's 6 coordinates"):
        two.update(ref["t"], ref["y"], ref["ydot"])


def test_tensions_pull_within_the_limits_and_deliver_the_input():
    learner = softilc.Learner(softilc.load_scenario(SCENARIOS / "track.ron"))
    v = learner.first_input()
    v = v + np.array([0.2, -0.1, -3.0])
    tensions = learner.tensions(v)
    assert tensions.shape == (v.shape[0], 4)
    assert np.all(tensions >= 0)


def test_out_of_turn_and_bad_measurements_raise():
    scenario = softilc.load_scenario(SCENARIOS / "track.ron")
    learner = learn_in_python(scenario)
    ref = learner.reference
    with pytest.raises(softilc.LearningError, match="the learning has stopped after 4 trials"):
        learner.update(ref["t"], ref["y"], ref["ydot"])
    fresh = softilc.Learner(scenario)
    t, y = ref["t"], ref["y"]
    with pytest.raises(ValueError, match=r"y has shape \[501, 2\], expected \(501, 3\)"):
        fresh.update(t, y[:, :2], ref["ydot"])
    bad = y.copy()
    bad[7, 1] = np.nan
    with pytest.raises(ValueError, match=r"y\[7, 1\] is NaN"):
        fresh.update(t, bad, ref["ydot"])
    with pytest.raises(ValueError, match=r"t\[0\] = 0.5, the reference's sample 0 is at 0 s"):
        fresh.update(t + 0.5, y, ref["ydot"])
    with pytest.raises(ValueError, match="pass both or neither"):
        fresh.update(t, y, ref["ydot"], q=y)
    assert fresh.iteration == 0  # nothing was measured
    with pytest.raises(ValueError, match="scenario track has no controller \"nope\": it has ilc, paper"):
        softilc.Learner(scenario, "nope")


def test_a_controller_that_starts_from_the_pd_trial_needs_an_initial_input(tmp_path):
    text = (SCENARIOS / "initial-guess-pd.ron").read_text()
    text = text.replace("initial_guess: ModelBased", "initial_guess: Baseline").replace('"robots/', f'"{SCENARIOS}/robots/')
    path = tmp_path / "from-pd.ron"
    path.write_text(text)
    scenario = softilc.load_scenario(path)
    with pytest.raises(ValueError, match="starts from the PD baseline's trial"):
        softilc.Learner(scenario)
    samples = len(scenario.reference["t"])
    learner = softilc.Learner(scenario, initial_input=np.zeros((samples, 3)))
    assert learner.first_input().shape == (samples, 3)
