//! The simulated robot (the twin): the true plant, how the controller's input reaches the
//! actuators, and everything in which the true plant differs from the learning model.

use actuation::{MAX_TENDONS, TensionLimits, TensionMap};
use dynamics::{Model, Payload};
use kinematics::{Chain, CoordinateMap, OutputMap, Parametrization, Real};
use nalgebra::{DMatrix, DVector, Vector3};

/// A sample is saturated when the tensions miss the requested wrench by more than this,
/// relative to `1 + ‖v‖` (so an absolute floor of 10⁻⁹ N or N·m for small requests). Unclamped
/// tensions `ū + P v` deliver `v` to rounding, ~10⁻¹⁵ relative (`cond(W) ≈ 30` on the rig
/// twin): 10⁻⁹ leaves six orders of margin, and a shortfall below it is nothing physical (the
/// rig's motors resolve ~0.05 N). The same test as `actuation`'s tension distribution uses.
pub const SHORTFALL_TOLERANCE: f64 = 1e-9;

/// How the controller's input `v` becomes actuator inputs `u`.
#[derive(Debug, Clone, PartialEq)]
pub enum InputMap {
    /// `u = v` (direct actuation, e.g. the 2PCC's `A = [I₃, I₃]ᵀ`).
    Direct,
    /// Tendon tensions from `v = [τx, τy, fz]` ([`TensionMap::tensions`]): `ū 1 + P v` with the
    /// geometric `P = W⁺` and a uniform pre-tension `ū` (N) while that is within the limits;
    /// beyond them the tensions within the limits that deliver `v` exactly (through the null
    /// space of `W`: bending by one tendon alone), or, for a request no tensions can deliver,
    /// as nearly as the limits allow. Pre-tension adds `fz = −m ū` (tendons only pull), which
    /// the learning absorbs like any other repeatable force.
    Tendons(Box<TensionMap>),
}

impl InputMap {
    /// Tendon tensions from `v` through `P` (m × 3), pre-tension `ū` and `limits`.
    pub fn tendons(
        p: DMatrix<f64>,
        pretension: f64,
        limits: TensionLimits,
    ) -> Result<Self, actuation::ActuationError> {
        TensionMap::new(p, pretension, limits).map(|m| InputMap::Tendons(Box::new(m)))
    }

    /// Controller input dimension `p` for `m` actuators.
    pub fn controls(&self, actuators: usize) -> usize {
        match self {
            InputMap::Direct => actuators,
            InputMap::Tendons(map) => map.p().ncols(),
        }
    }

    /// The tendon map, `None` for direct actuation.
    pub fn tension_map(&self) -> Option<&TensionMap> {
        match self {
            InputMap::Direct => None,
            InputMap::Tendons(map) => Some(map),
        }
    }

    /// Writes `u(v)` into `u` and returns whether any tension is held at a limit (which need
    /// not cost wrench: see [`InputMap::shortfall`]). Dual parts of `v` carry through the
    /// map's slope on its active set.
    pub fn apply<T: Real>(&self, v: &[T], u: &mut [T]) -> bool {
        match self {
            InputMap::Direct => {
                u.copy_from_slice(v);
                false
            }
            InputMap::Tendons(map) => {
                let request = [v[0].re(), v[1].re(), v[2].re()];
                let mut tensions = [0.0; MAX_TENDONS];
                let m = u.len();
                let active = map.tensions(&request, &mut tensions[..m]);
                let mut slope = [[0.0; 3]; MAX_TENDONS];
                let moving = v.iter().any(|x| *x != T::from(x.re()));
                if moving {
                    map.slope(&active, &mut slope);
                }
                for (j, uj) in u.iter_mut().enumerate() {
                    let mut x = T::from(tensions[j]);
                    if moving {
                        for (k, &vk) in v.iter().enumerate() {
                            x += (vk - T::from(vk.re())) * T::from(slope[j][k]);
                        }
                    }
                    *uj = x;
                }
                active.any_held()
            }
        }
    }

    /// `u = clamp(ū 1 + P v, u_min, u_max)`, a plain saturated drive: how the PD baseline's
    /// feedback reaches the tendons (a feedback law knows nothing of the realisable set, and
    /// its high gains through the free tendons of [`InputMap::apply`] make the trial too stiff
    /// to integrate: sim-poly's PD at `K_P = 10⁴` exceeded 200 000 steps by t = 0.7 s).
    /// Returns whether any tension was clamped.
    pub fn apply_saturating<T: Real>(&self, v: &[T], u: &mut [T]) -> bool {
        match self {
            InputMap::Direct => {
                u.copy_from_slice(v);
                false
            }
            InputMap::Tendons(map) => {
                let (p, limits) = (map.p(), map.limits());
                let mut saturated = false;
                for (j, uj) in u.iter_mut().enumerate() {
                    let mut x = T::from(map.pretension());
                    for (k, &vk) in v.iter().enumerate() {
                        x += vk * T::from(p[(j, k)]);
                    }
                    *uj = if x.re() < limits.min {
                        saturated = true;
                        T::from(limits.min)
                    } else if x.re() > limits.max {
                        saturated = true;
                        T::from(limits.max)
                    } else {
                        x
                    };
                }
                saturated
            }
        }
    }

    /// The controller input that [`InputMap::apply_saturating`] delivers for `v`:
    /// `W (clamp(ū 1 + P v) − ū 1)` (what the PD baseline's tendons gave the arm), `v` itself
    /// for direct actuation.
    pub fn delivered_saturating(&self, v: &[f64]) -> Vec<f64> {
        match self {
            InputMap::Direct => v.to_vec(),
            InputMap::Tendons(map) => {
                let mut u = vec![0.0; map.tendons()];
                self.apply_saturating(v, &mut u);
                map.delivered(&u).iter().copied().collect()
            }
        }
    }

    /// The wrench map `W` (p × m) whose pseudo-inverse is `P` (`W P = I`): the wrench
    /// `[τx, τy, fz]` that tensions `u` deliver is `W (u − ū 1)`. `None` for direct actuation.
    pub fn wrench_map(&self) -> Option<DMatrix<f64>> {
        self.tension_map().map(|map| map.wrench_map().clone())
    }

    /// What the applied actuator inputs `u` fall short of the requested `v` by:
    /// `v − W (u − ū 1)` (N·m, N·m, N for tendons), i.e. the part of the request the tension
    /// limits cost. Zero for every realisable request, and always zero for direct actuation,
    /// which never saturates.
    pub fn shortfall(&self, v: &[f64], u: &[f64]) -> DVector<f64> {
        let requested = DVector::from_column_slice(v);
        match self.tension_map() {
            Some(map) if map.tendons() == u.len() => {
                let delivered = map.delivered(u);
                requested - DVector::from_column_slice(delivered.as_slice())
            }
            _ => requested * 0.0,
        }
    }

    /// Whether a `shortfall` of request `v` is a real one, more than rounding:
    /// `‖shortfall‖ > SHORTFALL_TOLERANCE · (1 + ‖v‖)` (see [`SHORTFALL_TOLERANCE`]).
    pub fn falls_short(shortfall: &DVector<f64>, v: &[f64]) -> bool {
        let size = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        shortfall.norm() > SHORTFALL_TOLERANCE * (1.0 + size)
    }

    /// The actuator inputs for `v = 0`, the pre-tension `ū 1` (zero for direct actuation).
    pub fn offset(&self, actuators: usize) -> Vec<f64> {
        match self {
            InputMap::Direct => vec![0.0; actuators],
            InputMap::Tendons(map) => vec![map.pretension(); actuators],
        }
    }

    /// The linear part `∂u/∂v` (m × p) away from the limits (`P`). Within the realisable set
    /// the wrench `A u` responds to `v` through `A P` even where a limit holds a tendon
    /// (the others take its share through the null space of `W`).
    pub fn gain(&self, actuators: usize) -> DMatrix<f64> {
        match self {
            InputMap::Direct => DMatrix::identity(actuators, actuators),
            InputMap::Tendons(map) => map.p().clone(),
        }
    }
}

/// A push on the robot's tip during chosen iterations (an operator's hit): force (N, base
/// frame) over `[start, end)` (s). A short window makes it an impulse of `force · (end − start)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Hit {
    /// Iterations (0-based) in which the hit happens.
    pub iterations: Vec<usize>,
    /// Start time (s).
    pub start: f64,
    /// End time (s).
    pub end: f64,
    /// Force at the tip (N, base frame).
    pub force: Vector3<f64>,
}

/// Where the true plant departs from the learning model (all optional).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PlantDifferences {
    /// Payloads only the true plant carries (e.g. the unmodelled 200 g load).
    pub extra_payloads: Vec<Payload>,
    /// Tip hits.
    pub hits: Vec<Hit>,
    /// Standard deviation of the measurement noise added to `y` and `ẏ` (output units), one
    /// per output component (missing components are noise-free).
    pub measurement_noise: Vec<f64>,
    /// Standard deviation of the actuator noise `ξ`, a generalised force held over each
    /// sample period (N·m or N per coordinate).
    pub actuator_noise: f64,
    /// Added to the initial configuration of every trial.
    pub initial_error: Vec<f64>,
    /// Seed of every random draw; a trial's draws depend on (seed, iteration) only.
    pub seed: u64,
}

/// Integration method.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Integrator {
    /// diffsol's ESDIRK3(4): an L-stable, stiffly accurate singly diagonally implicit
    /// Runge–Kutta pair with error control and the Jacobian by autodiff (default). A one-step
    /// method restarts cleanly at every sample, where the piecewise-linear input has a kink.
    Esdirk34 {
        /// Relative tolerance.
        rtol: f64,
        /// Absolute tolerance.
        atol: f64,
    },
    /// diffsol's variable-order BDF with error control and the Jacobian by autodiff. Its
    /// multistep history spans the input's kinks, so it needs ~100× tighter tolerances than
    /// `Esdirk34` for the same accuracy here (docs/model.md).
    Bdf {
        /// Relative tolerance.
        rtol: f64,
        /// Absolute tolerance.
        atol: f64,
    },
    /// Classical fixed-step Runge–Kutta 4, for comparison (needs `dt ≲ 1e-4 s` here).
    Rk4 {
        /// Step (s).
        dt: f64,
    },
}

impl Default for Integrator {
    /// ESDIRK3(4) at `rtol = 1e-4`, `atol = 1e-6`: on the shipped twins the sampled output is
    /// within 5e-6 of a `rtol = 1e-11` solution (docs/model.md).
    fn default() -> Self {
        Integrator::Esdirk34 {
            rtol: 1e-4,
            atol: 1e-6,
        }
    }
}

/// Sampling and safety limits of a trial.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimSettings {
    /// Control period: states are recorded and inputs given every `sample_period` (s).
    pub sample_period: f64,
    /// The integrator.
    pub integrator: Integrator,
    /// A trial stops with an error after this many internal steps (never hangs).
    pub max_steps: usize,
    /// A `Pcc` bend `|θ|` below this (rad) ends the trial: the model is singular at 0.
    pub pcc_min_bend: f64,
}

impl Default for SimSettings {
    fn default() -> Self {
        Self {
            sample_period: 0.01,
            integrator: Integrator::default(),
            max_steps: 200_000,
            pcc_min_bend: 1e-4,
        }
    }
}

/// How the learning model's coordinates are read off a true plant that is another robot
/// (e.g. a ΔPCC arm seen through a PCC model).
#[derive(Debug, Clone, PartialEq)]
pub struct ModelView {
    /// The learning model's chain: coordinate outputs are evaluated on it.
    pub chain: Chain,
    /// Plant coordinates → model coordinates.
    pub map: CoordinateMap,
    /// The model configuration the first sample's angles stay near (the nominal start).
    pub start: Vec<f64>,
}

/// The simulated robot: true dynamics, output, input map and differences.
#[derive(Debug, Clone)]
pub struct Twin {
    /// The true plant (the learning model plus `differences.extra_payloads`, or a robot of
    /// its own).
    pub model: Model,
    /// `y = h(q)`, the learning model's output map. With a [`ModelView`], `TipPosition` is the
    /// plant's own tip and every other map is evaluated on the model's coordinates.
    pub output: OutputMap,
    /// Where the plant is another robot: how its state is expressed in the model's
    /// coordinates before anyone sees it. `None`: the plant's coordinates are the model's.
    pub view: Option<ModelView>,
    /// `v → u`.
    pub inputs: InputMap,
    /// What differs from the learning model.
    pub differences: PlantDifferences,
    /// Sampling, integrator, limits.
    pub settings: SimSettings,
    /// Initial configuration (before `initial_error`); trials start at rest.
    pub initial_q: Vec<f64>,
}

impl Twin {
    /// The plant configuration `q` (and its rate, through the dual parts) in the learning
    /// model's coordinates; angles stay near `near` (model coordinates).
    pub fn model_coordinates<T: Real>(&self, q: &[T], near: &[f64]) -> Vec<T> {
        match &self.view {
            Some(view) => view.map.apply(q, near),
            None => q.to_vec(),
        }
    }

    /// `y = h(q)` of the plant state `q` (plant coordinates) as the learning sees it.
    pub fn observe<T: Real>(&self, q: &[T], near: &[f64]) -> DVector<T> {
        match &self.view {
            Some(view) if !matches!(self.output, OutputMap::TipPosition) => {
                let mapped = view.map.apply(q, near);
                self.output.evaluate(&view.chain, &mapped)
            }
            _ => self.output.evaluate(self.model.chain(), q),
        }
    }

    /// `∂y/∂q_plant` at plant state `q` (`near`: the model coordinates of `q`).
    pub fn output_jacobian(&self, q: &[f64], near: &[f64]) -> DMatrix<f64> {
        match &self.view {
            Some(view) if !matches!(self.output, OutputMap::TipPosition) => {
                self.output.jacobian(&view.chain, near) * view.map.jacobian(q, near)
            }
            _ => self.output.jacobian(self.model.chain(), q),
        }
    }

    /// The true plant's input-to-output-acceleration gain `∂ÿ/∂v = ∂y/∂q M⁻¹ A ∂u/∂v` at every
    /// recorded sample (away from saturation): what decides whether the learning contracts.
    pub fn input_gains(&self, record: &crate::TrialRecord) -> Result<Vec<DMatrix<f64>>, String> {
        let mut data = dynamics::Data::<f64>::new(&self.model);
        (0..record.time.len())
            .map(|k| {
                self.input_gain_at(
                    &mut data,
                    (
                        record.plant_q[k].as_slice(),
                        record.plant_qdot[k].as_slice(),
                    ),
                    record.q[k].as_slice(),
                )
                .map_err(|e| format!("t = {:.3} s: {e}", record.time[k]))
            })
            .collect()
    }

    /// `∂ÿ/∂v` at the plant state `(q, q̇)` (plant coordinates; `near`: `q` in the model's).
    pub fn input_gain_at(
        &self,
        data: &mut dynamics::Data<f64>,
        (q, qdot): (&[f64], &[f64]),
        near: &[f64],
    ) -> Result<DMatrix<f64>, String> {
        let du_dv = self.inputs.gain(self.model.inputs());
        dynamics::terms(&self.model, data, q, qdot);
        let chol = (data.mass_matrix.clone().cholesky())
            .ok_or_else(|| "the plant's mass matrix is singular".to_owned())?;
        let minv_a = chol.solve(&(&data.actuation * &du_dv));
        Ok(self.output_jacobian(q, near) * minv_a)
    }

    /// Indices `(segment, coordinate of θ)` of every `Pcc` bend, for the singularity check.
    pub(crate) fn pcc_bends(&self) -> Vec<(usize, usize)> {
        let chain = self.model.chain();
        (0..chain.segments().len())
            .filter(|&i| chain.segments()[i].parametrization() == Parametrization::Pcc)
            .map(|i| (i, chain.coordinates(i).start + 1))
            .collect()
    }
}
