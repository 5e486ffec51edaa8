"""Model terms agree with `softilc model --json`, batches with single calls, and bad input
raises the documented exceptions."""

import json

import numpy as np
import pytest
import softilc

from conftest import REPO, ROBOTS, run_cli

SHIPPED = sorted(ROBOTS.glob("*.ron"))


def random_state(robot, rng):
    """A state away from PCC's singularity: bends 0.3..0.9 rad, elongations within ±1 cm."""
    q = np.empty(robot.dof)
    for i, name in enumerate(robot.coordinates):
        if name.startswith("δL"):
            q[i] = rng.uniform(-0.01, 0.01)
        elif name.startswith("θ"):
            q[i] = rng.uniform(0.3, 0.9)
        else:
            q[i] = rng.uniform(-0.6, 0.6)
    return q, rng.uniform(-0.5, 0.5, robot.dof), rng.uniform(0.5, 5.0, robot.inputs)


def close(a, b):
    """Within 1e-12 of the command line's value, relative to the quantity's own scale."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = max(1.0, float(np.max(np.abs(b))))
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * scale)


def test_the_version_is_the_workspace_version():
    text = (REPO / "Cargo.toml").read_text()
    workspace = text[text.index("[workspace.package]"):]
    version = workspace.split('version = "', 1)[1].split('"', 1)[0]
    assert softilc.__version__ == version


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_every_term_agrees_with_the_command_line(path, softilc_bin):
    robot = softilc.load_robot(path)
    rng = np.random.default_rng(7)
    for _ in range(3):
        q, qdot, u = random_state(robot, rng)
        args = ["model", "--robot", path, "--q", ",".join(repr(float(x)) for x in q), "--qdot", ",".join(repr(float(x)) for x in qdot), "--json"]
        if robot.inputs:
            args += ["--u", ",".join(repr(float(x)) for x in u)]
        cli = json.loads(run_cli(softilc_bin, *args))
        assert cli["dof"] == robot.dof and cli["coordinates"] == robot.coordinates
        close(robot.mass_matrix(q), cli["M"])
        close(robot.bias(q, qdot), cli["n"])
        position, rotation = robot.tip_pose(q)
        close(position, cli["tip_position"])
        close(rotation, cli["tip_rotation"])
        close(robot.tip_jacobian(q), cli["tip_jacobian"])
        close(robot.output(q), cli["output"])
        close(robot.stiffness, cli["K"])
        close(robot.damping, cli["D"])
        if robot.inputs:
            close(robot.actuation(q), cli["A"])
            close(robot.forward_dynamics(q, qdot, u), cli["qddot"])


def test_a_batch_of_1000_states_equals_1000_single_calls():
    robot = softilc.load_robot(ROBOTS / "two-pcc-upright.ron")
    rng = np.random.default_rng(1)
    states = [random_state(robot, rng) for _ in range(1000)]
    q, qdot, u = (np.array([s[i] for s in states]) for i in range(3))
    batch = robot.forward_dynamics(q, qdot, u)
    single = np.array([robot.forward_dynamics(*s) for s in states])
    assert batch.shape == (1000, robot.dof)
    np.testing.assert_array_equal(batch, single)
    np.testing.assert_array_equal(robot.mass_matrix(q), np.array([robot.mass_matrix(s[0]) for s in states]))
    np.testing.assert_array_equal(robot.bias(q, qdot), np.array([robot.bias(s[0], s[1]) for s in states]))
    np.testing.assert_array_equal(robot.tip_jacobian(q), np.array([robot.tip_jacobian(s[0]) for s in states]))
    positions, rotations = robot.tip_pose(q)
    np.testing.assert_array_equal(positions, np.array([robot.tip_pose(s[0])[0] for s in states]))
    np.testing.assert_array_equal(rotations, np.array([robot.tip_pose(s[0])[1] for s in states]))


def test_states_broadcast_over_leading_dimensions():
    robot = softilc.load_robot(ROBOTS / "two-pcc-upright.ron")
    rng = np.random.default_rng(2)
    q = np.array([[random_state(robot, rng)[0]] for _ in range(4)])  # (4, 1, 6)
    qdot = rng.uniform(-0.5, 0.5, (3, 6))  # (3, 6)
    u = np.array([0.3, 1.5, -2.0])  # (3,)
    out = robot.forward_dynamics(q, qdot, u)
    assert out.shape == (4, 3, 6)
    for i in range(4):
        for j in range(3):
            np.testing.assert_array_equal(out[i, j], robot.forward_dynamics(q[i, 0], qdot[j], u))
    assert robot.mass_matrix(q).shape == (4, 1, 6, 6)
    # Lists are arrays too; a tip wrench pushes the tip.
    pushed = robot.forward_dynamics(list(q[0, 0]), [0.0] * 6, u, tau_ext=[1.0, 0, 0, 0, 0, 0])
    assert not np.allclose(pushed, robot.forward_dynamics(q[0, 0], np.zeros(6), u))


def test_the_mass_matrix_is_symmetric_positive_definite_on_every_state():
    robot = softilc.load_robot(ROBOTS / "rig-delta-pcc.ron")
    rng = np.random.default_rng(3)
    q = rng.uniform(-1.0, 1.0, (500, 3)) * np.array([1.0, 1.0, 0.01])
    m = robot.mass_matrix(q)
    np.testing.assert_allclose(m, np.swapaxes(m, -1, -2), rtol=0, atol=1e-15)
    assert np.all(np.linalg.eigvalsh(m) > 0)


def test_wrong_shapes_name_the_expected_length():
    robot = softilc.load_robot(ROBOTS / "two-pcc-upright.ron")
    with pytest.raises(ValueError, match=r"q has shape \[5\]: its last dimension must be 6 \(robot two-pcc-upright: φ1, θ1"):
        robot.mass_matrix(np.zeros(5))
    with pytest.raises(ValueError, match=r"u has shape \[4\]: its last dimension must be 3"):
        robot.forward_dynamics(np.ones(6), np.zeros(6), np.zeros(4))
    with pytest.raises(ValueError, match="do not broadcast together: q \\[2\\], qdot \\[3\\]"):
        robot.bias(np.ones((2, 6)), np.zeros((3, 6)))
    with pytest.raises(ValueError, match="tau_ext has shape"):
        robot.forward_dynamics(np.ones(6), np.zeros(6), np.zeros(3), tau_ext=np.zeros(3))


def test_an_argument_that_is_no_array_of_numbers_is_a_type_error():
    robot = softilc.load_robot(ROBOTS / "two-pcc-upright.ron")
    with pytest.raises(TypeError, match="^q: not an array of numbers"):
        robot.mass_matrix("abc")
    with pytest.raises(TypeError, match="^u: not an array of numbers"):
        robot.forward_dynamics(np.ones(6), np.zeros(6), {"a": 1})


def test_nan_states_are_refused_with_their_index():
    robot = softilc.load_robot(ROBOTS / "two-pcc-upright.ron")
    q = np.ones((3, 6))
    q[2, 4] = np.nan
    with pytest.raises(ValueError, match=r"q\[2, 4\] is NaN: every value must be finite"):
        robot.mass_matrix(q)
    with pytest.raises(ValueError, match=r"qdot\[1\] is inf"):
        robot.bias(np.ones(6), [0, np.inf, 0, 0, 0, 0])


def test_robot_files_that_are_missing_or_wrong_raise():
    with pytest.raises(FileNotFoundError, match="cannot read robot file .*nowhere.ron"):
        softilc.load_robot(ROBOTS / "nowhere.ron")
    with pytest.raises(ValueError, match=r"^inline.ron:2:\d+: "):
        softilc.Robot.from_ron('Robot(\n  name: 3,\n)', "inline.ron")
    text = (ROBOTS / "rig-delta-pcc.ron").read_text()
    robot = softilc.Robot.from_ron(text)
    assert (robot.dof, robot.inputs, robot.outputs) == (3, 4, 3)
    with pytest.raises(ValueError, match="has no actuation"):
        softilc.Robot.from_ron(text.split("actuation:")[0] + ")").actuation(np.zeros(3))


def test_fortran_ordered_and_strided_arrays_are_read_as_numpy_indexes_them():
    robot = softilc.load_robot(ROBOTS / "two-pcc-upright.ron")
    rng = np.random.default_rng(4)
    q = np.array([random_state(robot, rng)[0] for _ in range(100)])
    expected = robot.mass_matrix(q)
    np.testing.assert_array_equal(robot.mass_matrix(np.asfortranarray(q)), expected)
    np.testing.assert_array_equal(robot.mass_matrix(np.ascontiguousarray(q.T).T), expected)
    np.testing.assert_array_equal(robot.mass_matrix(np.repeat(q, 2, axis=0)[::2]), expected)


def test_threads_sharing_one_robot_neither_block_nor_mix_their_states():
    import threading

    robot = softilc.load_robot(ROBOTS / "two-pcc-upright.ron")
    rng = np.random.default_rng(5)
    q = np.array([random_state(robot, rng)[0] for _ in range(2000)])
    qdot, u = np.zeros(6), np.array([0.3, 1.5, -2.0])
    batch = robot.forward_dynamics(q, qdot, u)
    singles = [robot.forward_dynamics(x, qdot, u) for x in q[:200]]
    failures = []

    def batches():
        for _ in range(20):
            if not np.array_equal(robot.forward_dynamics(q, qdot, u), batch):
                failures.append("batch")

    def single_calls():
        for _ in range(10):
            if any(not np.array_equal(robot.forward_dynamics(x, qdot, u), s) for x, s in zip(q[:200], singles)):
                failures.append("single")

    threads = [threading.Thread(target=f) for f in (batches, single_calls, batches, single_calls)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    assert not any(t.is_alive() for t in threads), "a thread is stuck"
    assert failures == []


def test_a_broadcast_too_large_to_allocate_raises_memory_error():
    robot = softilc.load_robot(ROBOTS / "two-pcc-upright.ron")
    # 2^17 × 2^17 states of 6 values: 824 GB (the arguments themselves are views of one row).
    q = np.broadcast_to(np.ones(6), (1 << 17, 1, 6))
    qdot = np.broadcast_to(np.zeros(6), (1 << 17, 6))
    with pytest.raises(MemoryError, match=r"broadcast to shape \[131072, 131072\] × 6 values: too large to allocate"):
        robot.bias(q, qdot)
