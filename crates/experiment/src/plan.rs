//! A scenario's plan: its spec and robots become the twin, the model view, the reference,
//! the learning model, the input map, the controllers and the stop rule.

use actuation::{Actuation, TensionLimits};
use dynamics::Payload;
use ilc::{
    FeedbackTerms, InitialGuess, Learner, LearningGain, LearningLaw, LearningModel, OutputGain,
    PdGains, PointwiseGain, StopMeasure, StopRule, Tolerance, TrialDomainGain, initial_guess_from,
};
use kinematics::{CoordinateMap, OutputMap, common_unit};
use nalgebra::{DMatrix, DVector, Vector3};
use sim::{Hit, InputMap, Integrator, ModelView, PlantDifferences, SimSettings, Trajectory, Twin};
use softilc_files::{
    ActuationSpec, CheckError, ComponentSummary, DEFAULT_PRETENSION, DEFAULT_TENSION_LIMITS,
    GainSpec, GainValue, GuessSpec, LawSpec, MeasureSpec, MethodSpec, ReferenceSpec, Robot,
    RobotSpec, ScaleSpec, ScenarioError, ScenarioSpec, TermsSpec, load_robot, read_scenario_spec,
};
use std::path::{Path, PathBuf};

/// `ε` of the default tip-position law's R ([`Scenario::tip_input_weights`]): an input change
/// that moves the tip by δ costs ε times a tip error of δ held for one sample.
pub const TIP_INPUT_WEIGHT: f64 = 1e-2;

/// A loaded, checked scenario.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The file as written.
    pub spec: ScenarioSpec,
    /// The robot (the learning model's).
    pub robot: Robot,
    /// The true plant's own robot (`plant.robot`), if it has one.
    pub plant_robot: Option<Robot>,
    /// Where the file was.
    pub path: PathBuf,
}

/// One controller configuration to run: the scenario's own or a variant.
#[derive(Debug, Clone)]
pub struct ControllerSetup {
    /// "ilc" for the scenario's controller, else the variant's name.
    pub name: String,
    /// The law.
    pub law: LearningLaw,
    /// The law in the scenario file's words (`summary.json`'s `law`).
    pub law_spec: LawSpec,
    /// u₀.
    pub initial_guess: InitialInput,
}

/// Where a controller's first input `u₀` comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InitialInput {
    /// From the learning model ([`ilc::initial_guess`]).
    Model(InitialGuess),
    /// The controller input the PD baseline trial applied (`TrialData::input`: its feedback,
    /// sampled): the learning starts from the recorded feedback trial, so trial 0 replays it
    /// open loop.
    Baseline,
}

impl InitialInput {
    /// The keyword as written in the scenario (`Zero`, `ModelBased`, `Baseline`).
    pub fn keyword(self) -> &'static str {
        match self {
            InitialInput::Model(InitialGuess::Zero) => "Zero",
            InitialInput::Model(InitialGuess::ModelBased) => "ModelBased",
            InitialInput::Baseline => "Baseline",
        }
    }
}

/// Reads and checks a scenario file.
pub fn load_scenario(path: &Path) -> Result<Scenario, ScenarioError> {
    let spec = read_scenario_spec(path)?;
    Scenario::from_spec(spec, path)
}

impl Scenario {
    /// A scenario from its (possibly edited) spec, as if read from `path`: loads the robots
    /// relative to `path` and makes the checks of [`load_scenario`].
    pub fn from_spec(spec: ScenarioSpec, path: &Path) -> Result<Scenario, ScenarioError> {
        let load = |file: &str| {
            let robot_path = path.parent().unwrap_or(Path::new(".")).join(file);
            load_robot(&robot_path).map_err(|cause| ScenarioError::Robot {
                path: path.to_owned(),
                robot: file.to_owned(),
                cause,
            })
        };
        let robot = load(&spec.robot)?;
        let plant_robot = spec.plant.robot.as_deref().map(load).transpose()?;
        let scenario = Scenario {
            spec,
            robot,
            plant_robot,
            path: path.to_owned(),
        };
        scenario
            .check()
            .map_err(|e| ScenarioError::invalid(path, &scenario.spec.spans, e))?;
        Ok(scenario)
    }
}

/// A robot the learning can drive.
fn check_actuated(robot: &Robot) -> Result<(), CheckError> {
    match robot.model.actuation() {
        Some(_) => Ok(()),
        None => Err("the robot has no actuation to learn".into()),
    }
}

/// `robot` with the scenario's multiplicative plant errors applied (exact for factors of 1).
fn scaled(robot: &RobotSpec, scale: &ScaleSpec) -> Result<RobotSpec, String> {
    let mut out = robot.clone();
    for s in &mut out.segments {
        s.kappa *= scale.kappa.0;
        s.kappa_phi = s.kappa_phi.map(|k| k * scale.kappa.0);
        s.kappa_dl *= scale.kappa_dl.0;
        s.mass *= scale.mass.0;
        s.inertia = (
            s.inertia.0 * scale.mass.0,
            s.inertia.1 * scale.mass.0,
            s.inertia.2 * scale.mass.0,
        );
        s.d *= scale.damping.0;
        s.d_phi = s.d_phi.map(|d| d * scale.damping.0);
        s.d_dl *= scale.damping.0;
    }
    match &mut out.actuation {
        Some(ActuationSpec::TipTendons(t) | ActuationSpec::RoutedTendons(t)) => {
            t.radius *= scale.tendon_radius.0;
        }
        Some(ActuationSpec::Direct { .. }) | None if scale.tendon_radius.0 != 1.0 => {
            return Err(format!(
                "tendon_radius is {} but robot {:?} has no tendons",
                scale.tendon_radius.0, robot.name
            ));
        }
        Some(ActuationSpec::Direct { .. }) | None => {}
    }
    Ok(out)
}

/// The law `spec` says; `(outputs, controls)`: the sizes of Q and R.
fn law_of(spec: &LawSpec, (outputs, controls): (usize, usize)) -> LearningLaw {
    LearningLaw {
        gain: match &spec.gain {
            GainSpec::Paper {
                zeta,
                inertia_bound,
            } => LearningGain::Pointwise(PointwiseGain::Paper {
                zeta: *zeta,
                inertia_bound: *inertia_bound,
            }),
            GainSpec::ModelInverse { zeta } => {
                LearningGain::Pointwise(PointwiseGain::ModelInverse { zeta: *zeta })
            }
            GainSpec::InputInverse => LearningGain::Pointwise(PointwiseGain::Paper {
                zeta: 1.0,
                inertia_bound: Some(1.0),
            }),
            GainSpec::Identity => LearningGain::Pointwise(PointwiseGain::Identity),
            GainSpec::NormOptimal { q, r } => {
                LearningGain::TrialDomain(TrialDomainGain::NormOptimal {
                    output_weights: q.weights(outputs),
                    input_weights: r.weights(controls),
                })
            }
            GainSpec::Gradient { step, q } => {
                LearningGain::TrialDomain(TrialDomainGain::Gradient {
                    step: *step,
                    output_weights: q.weights(outputs),
                })
            }
        },
        kp: output_gain(&spec.kp),
        kv: output_gain(&spec.kv),
        acceleration_weight: spec.acceleration_weight,
        feedback_terms: match spec.feedback_terms {
            TermsSpec::Direct => FeedbackTerms::Direct,
            TermsSpec::ThroughGain => FeedbackTerms::ThroughGain,
        },
        inverse_damping: spec.inverse_damping,
    }
}

fn output_gain(value: &GainValue) -> OutputGain {
    match value {
        GainValue::Uniform(k) => OutputGain::Uniform(*k),
        GainValue::PerOutput(k) => OutputGain::PerOutput(DVector::from_column_slice(k)),
    }
}

fn guess_of(g: GuessSpec) -> InitialInput {
    match g {
        GuessSpec::Zero => InitialInput::Model(InitialGuess::Zero),
        GuessSpec::ModelBased => InitialInput::Model(InitialGuess::ModelBased),
        GuessSpec::Baseline => InitialInput::Baseline,
    }
}

impl Scenario {
    /// Every check of the scenario, spec first, then what needs its robots and twin.
    fn check(&self) -> Result<(), CheckError> {
        let spec = &self.spec;
        let outputs = self.robot.output.dim(self.robot.model.chain());
        let controls = (self.checked_input_map())?.controls(self.robot.model.inputs());
        let has_baseline = spec.baseline.is_some();
        (spec.reference.check(outputs)).map_err(|e| e.within("reference"))?;
        (spec.simulation)
            .check(spec.reference.duration())
            .map_err(|e| e.within("simulation"))?;
        spec.check_speed_series()?;
        spec.check_variant_names()?;
        (spec.controller)
            .check(outputs, controls, has_baseline)
            .map_err(|e| e.within("controller"))?;
        for (i, v) in spec.variants.iter().enumerate() {
            v.check(outputs, controls, has_baseline)
                .map_err(|e| e.within(&format!("variants[{i}]")))?;
        }
        check_actuated(&self.robot)?;
        spec.check_initial_q(self.robot.model.dof())?;
        spec.stop.check(outputs).map_err(|e| e.within("stop"))?;
        self.checked_q_filter(spec.simulation.sample_period)?;
        let plant_dof = self.plant_robot.as_ref().unwrap_or(&self.robot).model.dof();
        (spec.plant.check(outputs, plant_dof)).map_err(|e| e.within("plant"))?;
        let twin = self.checked_twin()?;
        self.check_desired_path(&twin)
    }

    /// Where a controller starts from eq. (25) on a nonlinear output, the reference's
    /// configurations by inverse kinematics: the run would refuse a path that leaves the
    /// workspace before its first trial, so the check does.
    fn check_desired_path(&self, twin: &Twin) -> Result<(), CheckError> {
        let model_based = (self.controllers().iter())
            .any(|c| c.initial_guess == InitialInput::Model(InitialGuess::ModelBased));
        if !model_based || !matches!(self.robot.output, OutputMap::TipPosition) {
            return Ok(());
        }
        let start = self.model_initial_q()?;
        (self.learning_model())
            .desired_configurations_from(&self.sampled_reference(twin), &start)
            .map(|_| ())
            .map_err(|e| CheckError::at("reference", format!("initial_guess: ModelBased: {e}")))
    }

    /// The reference sampled at `twin`'s control period, one sample per trial sample.
    pub fn sampled_reference(&self, twin: &Twin) -> ilc::Reference {
        let trajectory = self.trajectory();
        let samples = twin.samples(trajectory.duration());
        let chain = self.robot.model.chain();
        let periods = (self.robot.output.components(chain).iter())
            .map(|c| c.period)
            .collect();
        ilc::Reference::sample(samples, twin.settings.sample_period, |t| {
            trajectory.sample(t)
        })
        .with_periods(periods)
        .with_flips(self.robot.output.bend_flips(chain))
    }

    /// The reference trajectory.
    pub fn trajectory(&self) -> Trajectory {
        let v = |x: &[f64]| DVector::from_column_slice(x);
        match &self.spec.reference {
            ReferenceSpec::MinimumJerk { from, to, duration } => Trajectory::MinimumJerk {
                from: v(from),
                to: v(to),
                duration: *duration,
            },
            ReferenceSpec::Waypoints { points, duration } => Trajectory::Waypoints {
                points: points.iter().map(|p| v(p)).collect(),
                duration: *duration,
            },
            ReferenceSpec::Constant {
                value, duration, ..
            } => Trajectory::Constant {
                value: v(value),
                duration: *duration,
            },
            ReferenceSpec::Lissajous {
                start,
                centre,
                amplitude,
                frequency,
                phase,
                ramp,
                duration,
            } => Trajectory::Lissajous {
                start: v(start),
                centre: v(centre),
                amplitude: v(amplitude),
                frequency: v(frequency),
                phase: v(phase),
                ramp: *ramp,
                duration: *duration,
            },
        }
    }

    /// This scenario with its reference retimed to last `duration` seconds (the same path at
    /// another speed) and no speed series of its own.
    pub fn with_duration(&self, duration: f64) -> Result<Scenario, ScenarioError> {
        let mut scenario = self.clone();
        scenario.spec.speed_series.clear();
        match &mut scenario.spec.reference {
            ReferenceSpec::MinimumJerk { duration: d, .. }
            | ReferenceSpec::Waypoints { duration: d, .. }
            | ReferenceSpec::Constant { duration: d, .. } => *d = duration,
            ReferenceSpec::Lissajous {
                frequency,
                ramp,
                duration: d,
                ..
            } => {
                // The same path at another speed: every time scales by duration / d.
                let speed = *d / duration;
                frequency.iter_mut().for_each(|f| *f *= speed);
                *ramp /= speed;
                *d = duration;
            }
        }
        // The retimed fields are not the file's.
        scenario.spec.spans.forget("reference");
        scenario.spec.spans.forget("speed_series");
        scenario.check().map_err(|e| {
            let e = CheckError {
                message: format!("speed series at {duration} s: {}", e.message),
                ..e
            };
            ScenarioError::invalid(&self.path, &scenario.spec.spans, e)
        })?;
        Ok(scenario)
    }

    /// Where the output starts (the Constant reference's `from`, else the trajectory start).
    pub fn start_output(&self) -> DVector<f64> {
        match &self.spec.reference {
            ReferenceSpec::Constant { from, .. } => DVector::from_column_slice(from),
            _ => self.trajectory().start(),
        }
    }

    /// How `v` reaches the actuators (a scenario that passed its checks has one; see
    /// [`Scenario::checked_input_map`]).
    pub fn input_map(&self) -> InputMap {
        self.checked_input_map().unwrap_or(InputMap::Direct)
    }

    /// How `v` reaches the actuators, or why the tendons and limits give no map.
    pub fn checked_input_map(&self) -> Result<InputMap, String> {
        match self.robot.model.actuation() {
            Some(act @ (Actuation::TipTendons(_) | Actuation::RoutedTendons(_))) => {
                let (min, max) = self
                    .spec
                    .controller
                    .tension_limits
                    .unwrap_or(DEFAULT_TENSION_LIMITS);
                let p = act
                    .p_mapping()
                    .unwrap_or_else(|| DMatrix::zeros(act.inputs(), 3));
                let pretension = (self.spec.controller.pretension).unwrap_or(DEFAULT_PRETENSION);
                InputMap::tendons(p, pretension, TensionLimits { min, max })
                    .map_err(|e| format!("controller: {e}"))
            }
            _ => Ok(InputMap::Direct),
        }
    }

    /// The learning model.
    pub fn learning_model(&self) -> LearningModel {
        let map = self.input_map();
        let m = self.robot.model.inputs();
        LearningModel {
            model: self.robot.model.clone(),
            output: self.robot.output.clone(),
            input_gain: map.gain(m),
            input_offset: DVector::from_vec(map.offset(m)),
            tension_limits: map.tension_map().map(|t| (t.limits().min, t.limits().max)),
            input_hold: ilc::InputHold::Linear,
        }
    }

    /// Whether the simulated plant's dynamics are the learning model's (no `plant.robot`,
    /// `plant.scale` or unmodelled payloads; hits and noise are not dynamics).
    pub fn plant_is_model(&self) -> bool {
        let plant = &self.spec.plant;
        plant.robot.is_none() && plant.scale.is_none() && plant.payloads.is_empty()
    }

    /// The true plant's robot: `plant.robot` or the scenario's, with `plant.scale` applied.
    pub fn true_robot(&self) -> Result<Robot, String> {
        self.checked_true_robot().map_err(|e| e.message)
    }

    fn checked_true_robot(&self) -> Result<Robot, CheckError> {
        let base = self.plant_robot.as_ref().unwrap_or(&self.robot);
        let Some(scale) = &self.spec.plant.scale else {
            return Ok(base.clone());
        };
        scaled(&base.spec, scale)
            .and_then(|spec| spec.build())
            .map_err(|e| CheckError::at("plant.scale", format!("plant.scale: {e}")))
    }

    /// How the learning model reads the true plant, `None` when their coordinates agree.
    fn model_view(&self, plant: &Robot) -> Result<Option<ModelView>, CheckError> {
        let (field, file) = match &self.spec.plant.robot {
            Some(file) => ("plant.robot", file),
            None => ("robot", &self.spec.robot),
        };
        let error = |what: String| CheckError::at(field, format!("plant.robot {file:?}: {what}"));
        let (model, true_model) = (&self.robot.model, &plant.model);
        if true_model.inputs() != model.inputs() {
            return Err(error(format!(
                "the plant has {} actuators, the learning model {}: the input cannot be shared",
                true_model.inputs(),
                model.inputs()
            )));
        }
        let map = CoordinateMap::new(true_model.chain(), model.chain()).map_err(|e| {
            error(format!(
                "its outputs cannot be mapped into the model's: {e}"
            ))
        })?;
        if map.is_identity() {
            return Ok(None);
        }
        Ok(Some(ModelView {
            chain: model.chain().clone(),
            map,
            start: self.model_initial_q()?,
        }))
    }

    /// The initial configuration in the learning model's coordinates: `initial_q`, else the
    /// configuration of the reference's start output (for the tip position, by inverse
    /// kinematics from the straight arm).
    pub fn model_initial_q(&self) -> Result<Vec<f64>, String> {
        match &self.spec.initial_q {
            Some(q) => Ok(q.clone()),
            None => {
                let lm = self.learning_model();
                let start = self.start_output();
                let reference = ilc::Reference {
                    time: vec![0.0],
                    y: vec![start.clone()],
                    ydot: vec![start.clone() * 0.0],
                    yddot: vec![start * 0.0],
                    periods: Vec::new(),
                    flips: Vec::new(),
                };
                let [q, _, _] = lm
                    .desired_configurations(&reference)
                    .map_err(|e| format!("initial_q: {e}"))?;
                Ok(q[0].iter().copied().collect())
            }
        }
    }

    /// The simulated plant (the true robot plus the scenario's differences).
    pub fn twin(&self) -> Result<Twin, String> {
        self.checked_twin().map_err(|e| e.message)
    }

    fn checked_twin(&self) -> Result<Twin, CheckError> {
        let plant = self.checked_true_robot()?;
        let view = self.model_view(&plant)?;
        let last = plant.model.segments().len() - 1;
        let extra: Vec<Payload> = (self.spec.plant.payloads.iter())
            .map(|p| Payload {
                mass: p.mass,
                segment: p.segment.unwrap_or(last),
                s: p.s,
            })
            .collect();
        let mut payloads = plant.model.payloads().to_vec();
        payloads.extend(extra.iter().copied());
        let model = (plant.model.with_payloads(payloads))
            .map_err(|e| CheckError::at("plant.payloads", format!("plant.payloads: {e}")))?;
        let model_q = self.model_initial_q()?;
        // The same physical start in the plant's coordinates.
        let initial_q = match &view {
            Some(_) => CoordinateMap::new(self.robot.model.chain(), model.chain())
                .map_err(|e| format!("initial_q: {e}"))?
                .apply(&model_q, &[]),
            None => model_q,
        };
        Ok(Twin {
            model,
            output: self.robot.output.clone(),
            view,
            inputs: self.input_map(),
            differences: self.differences(extra),
            settings: self.sim_settings(),
            initial_q,
        })
    }

    /// What the true plant has that the learning model does not: `extra` payloads, hits and
    /// noise.
    fn differences(&self, extra: Vec<Payload>) -> PlantDifferences {
        let plant = &self.spec.plant;
        PlantDifferences {
            extra_payloads: extra,
            hits: (plant.hits.iter())
                .map(|h| Hit {
                    iterations: h.iterations.clone(),
                    start: h.start,
                    end: h.end,
                    force: Vector3::new(h.force.0, h.force.1, h.force.2),
                })
                .collect(),
            measurement_noise: (0..self.robot.output.dim(self.robot.model.chain()))
                .map(|i| plant.measurement_noise.component(i))
                .collect(),
            actuator_noise: plant.actuator_noise,
            initial_error: plant.initial_error.clone(),
            seed: plant.seed,
        }
    }

    /// The sampling and the integrator.
    fn sim_settings(&self) -> SimSettings {
        let sim = &self.spec.simulation;
        SimSettings {
            sample_period: sim.sample_period,
            integrator: match sim.method {
                MethodSpec::Esdirk34 => Integrator::Esdirk34 {
                    rtol: sim.rtol,
                    atol: sim.atol,
                },
                MethodSpec::Bdf => Integrator::Bdf {
                    rtol: sim.rtol,
                    atol: sim.atol,
                },
                MethodSpec::Rk4 { dt } => Integrator::Rk4 { dt },
            },
            pcc_min_bend: sim.pcc_min_bend,
            ..SimSettings::default()
        }
    }

    /// The scenario's controller and its variants.
    pub fn controllers(&self) -> Vec<ControllerSetup> {
        let c = &self.spec.controller;
        let default_damping = self.learning_model().default_inverse_damping();
        let outputs = self.robot.output.dim(self.robot.model.chain());
        let controls = self.input_map().controls(self.robot.model.inputs());
        let setup = |name: &str, law_spec: LawSpec, guess: GuessSpec| ControllerSetup {
            name: name.to_owned(),
            law: law_of(&law_spec, (outputs, controls)),
            law_spec,
            initial_guess: guess_of(guess),
        };
        let default_gain = self.default_gain();
        let mut out = vec![setup(
            "ilc",
            c.law(default_damping, &default_gain),
            c.initial_guess,
        )];
        for v in &self.spec.variants {
            out.push(setup(
                &v.name,
                v.law(c, default_damping, &default_gain),
                v.initial_guess.unwrap_or(c.initial_guess),
            ));
        }
        out
    }

    /// The gain of a controller that gives none, by output map: the shipped `InputInverse` for
    /// a linear output; for the tip position it stalls (its `K_P` moves the stiff axial
    /// direction ≈ 10³× slower than the bend: docs/learning.md, "Cartesian outputs"), so
    /// `NormOptimal` with `Q = 1` per m² and [`Self::tip_input_weights`].
    pub fn default_gain(&self) -> GainSpec {
        match self.robot.output {
            OutputMap::TipPosition => GainSpec::NormOptimal {
                q: GainValue::Uniform(1.0),
                r: GainValue::PerOutput(self.tip_input_weights()),
            },
            _ => GainSpec::InputInverse,
        }
    }

    /// R of the default tip-position law: input `i` weighed by `ε ‖g_i‖²`, `g_i = ∂h K⁻¹ A P e_i`
    /// the static tip displacement a unit of it holds at the initial configuration (m per N
    /// or N·m), `ε` = [`TIP_INPUT_WEIGHT`]. Every input then costs the same per millimetre it
    /// moves the tip, whatever its unit (a newton of `f_z` moves the rig's tip 0.1 mm, a N·m
    /// of `τ` 5 mm). An input that moves nothing gets the largest weight.
    fn tip_input_weights(&self) -> Vec<f64> {
        let lm = self.learning_model();
        let chain = lm.model.chain();
        let q = self
            .model_initial_q()
            .unwrap_or_else(|_| vec![0.0; lm.model.dof()]);
        let mut data = dynamics::Data::<f64>::new(&lm.model);
        let a = dynamics::actuation_matrix(&lm.model, &mut data, &q).clone();
        let compliance = lm
            .model
            .stiffness()
            .clone()
            .pseudo_inverse(1e-12)
            .unwrap_or_else(|_| DMatrix::zeros(q.len(), q.len()));
        let g = lm.output.jacobian(chain, &q) * compliance * a * &lm.input_gain;
        let squares: Vec<f64> = g.column_iter().map(|c| c.norm_squared()).collect();
        let largest = squares.iter().copied().fold(0.0, f64::max);
        (squares.iter())
            .map(|&s| TIP_INPUT_WEIGHT * if s > 0.0 { s } else { largest.max(1.0) })
            .collect()
    }

    /// Algorithm 1's stopping rule.
    pub fn stop_rule(&self) -> StopRule {
        let s = &self.spec.stop;
        StopRule {
            tolerance: match &s.tolerance {
                GainValue::Uniform(t) => Tolerance::Aggregate(*t),
                GainValue::PerOutput(t) => Tolerance::PerComponent(t.clone()),
            },
            measure: match s.measure {
                Some(MeasureSpec::FinalError) => StopMeasure::FinalError,
                _ => StopMeasure::Rms,
            },
            max_iterations: s.max_iterations,
            min_iterations: s.min_iterations,
        }
    }

    /// The output's components, named and with their units, in `y`'s order.
    pub fn output_components(&self) -> Vec<ComponentSummary> {
        let chain = self.robot.model.chain();
        (self.robot.output.components(chain).into_iter())
            .map(|c| ComponentSummary {
                name: c.name,
                unit: c.unit.to_owned(),
            })
            .collect()
    }

    /// The controller input's components in `v`'s order: the tip wrench `τx, τy, fz` (N·m,
    /// N·m, N, tip frame) through tendons; the actuator inputs `u0, u1, …` of direct
    /// actuation, each in the unit of the generalised forces its column of `A` drives.
    pub fn input_components(&self) -> Vec<ComponentSummary> {
        let component = |name: &str, unit: &str| ComponentSummary {
            name: name.to_owned(),
            unit: unit.to_owned(),
        };
        match self.robot.model.actuation() {
            Some(Actuation::Direct(a)) => {
                let q = self.robot.model.chain().coordinate_components();
                (0..a.ncols())
                    .map(|j| {
                        let driven = (0..a.nrows().min(q.len())).filter(|&k| a[(k, j)] != 0.0);
                        let unit = common_unit(driven.map(|k| q[k].conjugate_force_unit()));
                        component(&format!("u{j}"), unit)
                    })
                    .collect()
            }
            Some(_) => vec![
                component("τx", "N·m"),
                component("τy", "N·m"),
                component("fz", "N"),
            ],
            None => Vec::new(),
        }
    }

    /// PD baseline gains, if any.
    pub fn baseline(&self) -> Option<PdGains> {
        self.spec.baseline.map(|g| PdGains { kp: g.kp, kv: g.kv })
    }

    /// The learning model as the trials on `target` see the input: the rig writes one command
    /// per period and holds it, the twin interpolates.
    pub fn learning_model_on(&self, target: Target) -> LearningModel {
        let mut model = self.learning_model();
        if target == Target::Rig {
            model.input_hold = ilc::InputHold::Zero;
        }
        model
    }

    /// The controllers that run on `target`: on the one rig only the scenario's own (its
    /// variants, the paper's divergent gains among them, are not run on the arm).
    pub fn controllers_on(&self, target: Target) -> Vec<ControllerSetup> {
        let mut controllers = self.controllers();
        if target == Target::Rig {
            controllers.truncate(1);
        }
        controllers
    }

    /// λ of the λ-norm (default 1).
    pub fn lambda(&self) -> f64 {
        self.spec.controller.lambda.unwrap_or(1.0)
    }
}

/// What a run is built from before its first trial: everything a run can refuse before any
/// trial (the twin, the Q-filter, each controller's `u₀`) is refused here, so `softilc check`
/// refuses it too.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The simulated plant.
    pub twin: Twin,
    /// The reference trajectory.
    pub trajectory: Trajectory,
    /// The reference sampled at the twin's control period.
    pub reference: ilc::Reference,
    /// The learning model as the trials on the target see the input.
    pub model: LearningModel,
    /// The controllers that run on the target.
    pub controllers: Vec<ControllerSetup>,
    /// Each controller's `u₀`; `None` for one that starts from the PD baseline's trial (known
    /// once that trial has run).
    pub first_inputs: Vec<Option<Vec<DVector<f64>>>>,
    /// The Q-filter at the twin's control period, if the controller has one.
    pub q_filter: Option<ilc::QFilter>,
    /// The inertia bound of each controller's gain (eq. 24).
    pub inertia_bounds: Vec<f64>,
    /// The learning model's initial configuration, where `q_d` is continued from.
    pub start: Vec<f64>,
}

impl Plan {
    /// Algorithm 1 for controller `index` of this plan of `scenario`: its law and inertia
    /// bound, the plan's model, reference and Q-filter, the scenario's stop rule and λ.
    pub fn learner(&self, scenario: &Scenario, index: usize) -> Learner {
        Learner {
            model: self.model.clone(),
            law: self.controllers[index].law.clone(),
            reference: self.reference.clone(),
            stop: scenario.stop_rule(),
            q_filter: self.q_filter,
            lambda: scenario.lambda(),
            inertia_bound: self.inertia_bounds[index],
        }
    }
}

impl Scenario {
    /// The plan of a run on `target`, or why the run would stop before its first trial (at
    /// the field at fault, as [`load_scenario`]'s errors).
    pub fn plan(&self, target: Target) -> Result<Plan, ScenarioError> {
        let invalid = |e: CheckError| ScenarioError::invalid(&self.path, &self.spec.spans, e);
        let twin = self.checked_twin().map_err(invalid)?;
        let q_filter = self
            .checked_q_filter(twin.settings.sample_period)
            .map_err(invalid)?;
        let reference = self.sampled_reference(&twin);
        let model = self.learning_model_on(target);
        let controllers = self.controllers_on(target);
        let start =
            (self.model_initial_q()).map_err(|e| invalid(CheckError::at("initial_q", e)))?;
        let first_inputs = (controllers.iter().enumerate())
            .map(|(i, c)| match c.initial_guess {
                InitialInput::Model(guess) => initial_guess_from(guess, &model, &reference, &start)
                    .map(Some)
                    .map_err(|e| {
                        invalid(CheckError::at(
                            self.guess_field(i),
                            format!(
                                "controller {}: initial guess {}: {e}",
                                c.name,
                                c.initial_guess.keyword()
                            ),
                        ))
                    }),
                InitialInput::Baseline => Ok(None),
            })
            .collect::<Result<_, _>>()?;
        let desired = model
            .desired_configurations_from(&reference, &start)
            .map(|[q, _, _]| q)
            .unwrap_or_else(|_| reference.y.clone());
        let inertia_bounds = (controllers.iter())
            .map(|c| c.inertia_bound(&model, &desired))
            .collect();
        Ok(Plan {
            start,
            trajectory: self.trajectory(),
            inertia_bounds,
            twin,
            reference,
            model,
            controllers,
            first_inputs,
            q_filter,
        })
    }

    /// Where controller `index`'s initial guess is written: the variant's own, else the
    /// scenario controller's.
    fn guess_field(&self, index: usize) -> String {
        match index.checked_sub(1) {
            Some(v) if (self.spec.variants.get(v)).is_some_and(|v| v.initial_guess.is_some()) => {
                format!("variants[{v}].initial_guess")
            }
            _ => "controller.initial_guess".to_owned(),
        }
    }

    /// The Q-filter at `sample_period` (s), refused where its cut-off is no frequency below
    /// Nyquist (a filter that cannot be built is not silently left out).
    fn checked_q_filter(&self, sample_period: f64) -> Result<Option<ilc::QFilter>, CheckError> {
        let Some(hz) = self.spec.controller.q_filter_hz else {
            return Ok(None);
        };
        match ilc::QFilter::new(hz, sample_period) {
            Some(filter) => Ok(Some(filter)),
            None => Err(CheckError::at(
                "controller.q_filter_hz",
                format!(
                    "controller.q_filter_hz: {hz} Hz is not between 0 and the Nyquist frequency {} Hz of the {sample_period} s sample period",
                    0.5 / sample_period
                ),
            )),
        }
    }
}

/// Where a plan's trials run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// The simulated twin.
    Twin,
    /// The rig, real or emulated.
    Rig,
}

impl Target {
    /// The rig when `hardware`, else the twin.
    pub fn on_hardware(hardware: bool) -> Target {
        match hardware {
            true => Target::Rig,
            false => Target::Twin,
        }
    }
}

impl ControllerSetup {
    /// The inertia bound of eq. (24) for this controller's gain: the one the law gives, else
    /// the model's along `desired` configurations.
    pub fn inertia_bound(&self, model: &LearningModel, desired: &[DVector<f64>]) -> f64 {
        match self.law.gain {
            LearningGain::Pointwise(PointwiseGain::Paper {
                inertia_bound: Some(b),
                ..
            }) => b,
            _ => model.inertia_bound(desired),
        }
    }
}
