"""softilc: models, simulates and learns feedforward inputs for tendon-driven continuum soft
robots (A Provably Stable Iterative Learning Controller for Continuum Soft Robots, RA-L).

Every array is float64 (anything `numpy.asarray` takes is accepted). State arguments have
shape `(..., width)` and broadcast together over their leading dimensions as NumPy does; a
batch of 64 states or more runs on all cores with the GIL released. Units are SI: angles in
rad, lengths in m, forces in N, moments in N·m; positions and wrenches in the base frame.
Errors: `ValueError` for bad input (shape, NaN, a malformed file with `file:line:column`),
`FileNotFoundError` for a missing file, `SimulationError`, `LearningError` and `RunError`
(all `RuntimeError`) for a trial, an update or a run that failed.
"""

import pathlib
from os import PathLike
from typing import Any, Optional, Union

import numpy as np
import numpy.typing as npt

__version__: str

ArrayLike = npt.ArrayLike
Array = npt.NDArray[np.float64]
Path = Union[str, PathLike[str]]

class SimulationError(RuntimeError):
    """A trial on the twin failed (diverging, a PCC bend at its singularity, the step budget
    spent); the message names the iteration and the time."""

class LearningError(RuntimeError):
    """An update failed, the learned input diverged, or a learner was stepped out of turn."""

class RunError(RuntimeError):
    """A scenario run ended with an error (what `softilc run` exits 1 for)."""

    summary: Optional[dict[str, Any]]
    """What the run recorded (summary.json's content, with `traces`); None if it could record
    nothing (an `out` that cannot be written)."""

class Robot:
    """A robot file's model: `M(q) q̈ + C(q, q̇) q̇ + G(q) + D q̇ + K q = A(q) u + J(q)ᵀ τ_ext`."""

    @staticmethod
    def from_ron(text: str, path: str = "<string>") -> Robot:
        """A robot from a robot file's text (`path` names it in errors)."""
    @property
    def name(self) -> str: ...
    @property
    def dof(self) -> int:
        """Number of coordinates n."""
    @property
    def inputs(self) -> int:
        """Number of actuator inputs m (the columns of A(q); tendons: tensions in N)."""
    @property
    def outputs(self) -> int:
        """Number of outputs p of the file's y = h(q)."""
    @property
    def coordinates(self) -> list[str]:
        """The coordinates' names in q's order, e.g. ['Δx1', 'Δy1', 'δL1'] (rad, rad, m)."""
    @property
    def stiffness(self) -> Array:
        """K, (n, n)."""
    @property
    def damping(self) -> Array:
        """D, (n, n)."""
    def mass_matrix(self, q: ArrayLike) -> Array:
        """M(q), (..., n, n)."""
    def bias(self, q: ArrayLike, qdot: ArrayLike) -> Array:
        """C(q, q̇) q̇ + G(q) + K q + D q̇ (the `n` of `softilc model`), (..., n)."""
    def actuation(self, q: ArrayLike) -> Array:
        """A(q), (..., n, m); ValueError for a robot without actuation."""
    def output(self, q: ArrayLike) -> Array:
        """y = h(q), the robot file's output, (..., p)."""
    def tip_pose(self, q: ArrayLike) -> tuple[Array, Array]:
        """(position (..., 3) in m, rotation (..., 3, 3) mapping tip-frame vectors to the base frame)."""
    def tip_jacobian(self, q: ArrayLike) -> Array:
        """Geometric Jacobian of the tip, (..., 6, n): linear rows (m per unit of q) then angular (rad), base frame."""
    def forward_dynamics(
        self, q: ArrayLike, qdot: ArrayLike, u: ArrayLike, tau_ext: Optional[ArrayLike] = None
    ) -> Array:
        """q̈, (..., n), for actuator inputs u (..., m) and an optional tip wrench
        tau_ext = [fx, fy, fz, mx, my, mz] (N, N·m; base frame, at the tip origin)."""

def load_robot(path: Path) -> Robot:
    """Reads a robot file (FileNotFoundError; ValueError with file:line:column)."""

class Twin:
    """A scenario's simulated arm: the true plant (possibly another robot than the model),
    the tendon map with its limits, payloads, hits, noise and integrator."""

    @property
    def dof(self) -> int:
        """Number of the plant's own coordinates (q0 is given in them)."""
    @property
    def controls(self) -> int:
        """Controller inputs per sample (τx, τy, fz through tendons)."""
    @property
    def actuators(self) -> int:
        """Actuator inputs (tendons)."""
    @property
    def sample_period(self) -> float:
        """Control period (s)."""
    @property
    def initial_q(self) -> list[float]:
        """The plant's rest start (its coordinates)."""

def simulate(
    robot: Robot,
    t: ArrayLike,
    u: ArrayLike,
    q0: Optional[ArrayLike] = None,
    qdot0: Optional[ArrayLike] = None,
    plant: Optional[Twin] = None,
    method: Optional[str] = None,
    rtol: Optional[float] = None,
    atol: Optional[float] = None,
    dt: Optional[float] = None,
    iteration: int = 0,
) -> dict[str, Any]:
    """One trial on the twin: u (samples, inputs) sampled at t (from 0, one period apart),
    piecewise linear between samples; method "esdirk34", "bdf" or "rk4" (step dt), by default
    the plant's own (ESDIRK3(4) at rtol 1e-4, atol 1e-6 for a bare robot).

    Without plant: `robot` alone, u its m actuator inputs (unlimited), q0 required.
    With plant (`Scenario.twin`): that twin's trial `iteration` (its hits and noise), u the
    controller input, q0/qdot0 in the plant's coordinates (default its rest start), q and y in
    its learning model's, which `robot` must be (`Scenario.robot`).

    Returns arrays, one row per sample: t, q, qdot, y, ydot, tensions (actuator inputs
    applied), v (controller input), plant_q, plant_qdot, saturated (bool), shortfall; steps.
    """

class Scenario:
    """A loaded, checked scenario file."""

    @property
    def name(self) -> str: ...
    @property
    def path(self) -> pathlib.Path: ...
    @property
    def robot(self) -> Robot:
        """The learning model's robot."""
    @property
    def twin(self) -> Twin:
        """The simulated arm the trials run on."""
    @property
    def controllers(self) -> list[str]:
        """'ilc' (the scenario's own) and the variants' names."""
    @property
    def outputs(self) -> list[tuple[str, str]]:
        """(name, unit) of y's components."""
    @property
    def inputs(self) -> list[tuple[str, str]]:
        """(name, unit) of the controller input's components."""
    @property
    def reference(self) -> dict[str, Array]:
        """t (s), y, ydot, yddot at the control period."""
    def run(self, out: Optional[Path] = None, quiet: bool = True) -> dict[str, Any]:
        """Runs it as `softilc run` does (PD baseline, every controller). With out, writes the
        command's files there; without, keeps nothing on disk. Returns summary.json's content
        plus traces (per controller and 'pd', one dict of arrays per trial: t, y, ydot, q, qdot,
        v, feedforward) and reference. RunError if the run ended with an error. A speed_series
        is not run here (softilc run runs it): the scenario runs at its own duration."""

def load_scenario(path: Path) -> Scenario:
    """Reads and checks a scenario file and its robots (FileNotFoundError; ValueError with file:line:column)."""

class Learner:
    """Algorithm 1 with your plant: run `first_input()`, hand back what was measured with
    `update`, run what it returns, until it returns None."""

    def __init__(
        self,
        scenario: Scenario,
        controller: str = "ilc",
        initial_input: Optional[ArrayLike] = None,
        target: str = "twin",
    ) -> None:
        """The learner of `controller` on the scenario's model, reference, law and stop rule,
        from its initial guess or `initial_input` (samples, inputs). target="rig": the plant
        holds each sample's input over the period; "twin": it interpolates (softilc.simulate)."""
    def first_input(self) -> Array:
        """The first trial's input, (samples, inputs)."""
    @property
    def input(self) -> Array:
        """The next trial's input (the last one's once stopped)."""
    def update(
        self,
        t: ArrayLike,
        y: ArrayLike,
        ydot: ArrayLike,
        q: Optional[ArrayLike] = None,
        qdot: Optional[ArrayLike] = None,
    ) -> Optional[Array]:
        """What the trial measured at the reference's samples t: y, ydot (samples, outputs) and
        q, qdot (samples, dof; recovered from y where the output determines them). Returns the
        next trial's input, or None once the learning stopped."""
    def tensions(self, v: ArrayLike) -> Array:
        """The tendon tensions (N), (samples, tendons), that carry controller input v."""
    @property
    def converged(self) -> bool: ...
    @property
    def done(self) -> bool: ...
    @property
    def iteration(self) -> int:
        """Trials measured so far."""
    @property
    def history(self) -> list[dict[str, Any]]:
        """Per trial, summary.json's per_iteration keys: rms, rms_component, final_error,
        lambda_norm, sigma (σ̄), saturated_samples, shortfall_max, met, …"""
    @property
    def final_input(self) -> Array:
        """The learned input (a trial-domain law that did not converge: its best trial's)."""
    @property
    def reference(self) -> dict[str, Array]:
        """t (s), y, ydot, yddot."""
