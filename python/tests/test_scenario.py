"""`softilc.load_scenario` and `Scenario.run`: the command line's files and outcome."""

import json

import numpy as np
import pytest
import softilc

from conftest import ROBOTS, SCENARIOS


def test_a_run_with_out_writes_what_softilc_run_writes(tmp_path):
    scenario = softilc.load_scenario(SCENARIOS / "track.ron")
    result = scenario.run(out=tmp_path)
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert {k: v for k, v in result.items() if k not in ("traces", "reference")} == on_disk
    assert (tmp_path / "index.html").is_file() and (tmp_path / "figures" / "rms.svg").is_file()
    assert (tmp_path / "traces" / "ilc" / "iteration-00.csv").is_file()
    ilc = result["traces"]["ilc"]
    assert len(ilc) == on_disk["runs"][0]["iterations"]
    assert ilc[0]["y"].shape == (501, 3) and ilc[0]["q"].shape == (501, 3)
    # The trace's RMS is the summary's.
    error = ilc[-1]["y"] - result["reference"]["y"]
    rms = np.sqrt(np.mean(np.sum(error**2, axis=1)))
    assert abs(rms - on_disk["runs"][0]["per_iteration"][-1]["rms"]) < 1e-12
    assert "pd" in result["traces"] or on_disk.get("pd_baseline") is None


def test_a_run_without_out_leaves_nothing(tmp_path, monkeypatch):
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    result = softilc.load_scenario(SCENARIOS / "track.ron").run()
    assert result["runs"][0]["converged"]
    assert list(tmp_path.iterdir()) == []


def test_a_run_that_fails_raises_run_error_with_what_was_recorded(tmp_path):
    path = tmp_path / "singular.ron"
    path.write_text(f"""Scenario(
    name: "singular",
    robot: "{ROBOTS / 'rig-pcc.ron'}",
    reference: MinimumJerk(from: [0.3, 0.2, 0.0], to: [0.3, 0.25, 0.0], duration: 1.0),
    controller: (initial_guess: Zero),
    simulation: (pcc_min_bend: 0.5),
    stop: (tolerance: 0.005, max_iterations: 4),
)""")
    with pytest.raises(softilc.RunError, match="ilc: trial failed: iteration 0, t = 0.0000 s: segment 0 bend") as caught:
        softilc.load_scenario(path).run()
    assert caught.value.summary["runs"][0]["error"].startswith("trial failed")


def test_scenario_files_that_are_missing_or_wrong_raise(tmp_path):
    with pytest.raises(FileNotFoundError):
        softilc.load_scenario(tmp_path / "none.ron")
    bad = tmp_path / "bad.ron"
    bad.write_text('Scenario(\n  name: "x",\n  robot: 5,\n)')
    with pytest.raises(ValueError, match=r"bad.ron:3:\d+: "):
        softilc.load_scenario(bad)
    missing_robot = tmp_path / "missing-robot.ron"
    text = (SCENARIOS / "track.ron").read_text().replace("robots/rig-delta-pcc.ron", "robots/none.ron")
    missing_robot.write_text(text)
    with pytest.raises(FileNotFoundError, match="none.ron"):
        softilc.load_scenario(missing_robot)


def test_a_run_that_cannot_write_its_folder_raises_run_error_without_a_summary(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    with pytest.raises(softilc.RunError, match="a-file") as caught:
        softilc.load_scenario(SCENARIOS / "track.ron").run(out=blocker / "run")
    assert caught.value.summary is None
