//! Turns a [`Scenario`] into a plant, the controller's initial model and its configuration.

use controller::fmu::{ControllerFmuError, FmuController};
use fnn::identify::{self, IdentifyError, Kinematic, RuleFitRows};
use fnn::place::DesiredPoles;
use fnn::sense::EstimatorConfig;
use fnn::swing_up::SwingUpConfig;
use fnn::train::{StepWeighting, TrainConfig};
use fnn::FuzzyGrid;
use fnn::{ControlLaw, ControllerConfig, TrainInput};
use hil_common::scenario::ControllerFmuSpec;
use hil_common::scenario::{
    ControllerSpec, ExcitationSpec, InitialSpec, PlantSpec, Scenario, StepWeightingSpec,
    TrainInputSpec,
};
use plant_sim::sampling::{self, Answer, PathOptions, PlantPath, Sample};
use plant_sim::Plant;
use std::convert::Infallible;
use std::path::Path;

/// Why a scenario cannot be set up.
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    #[error(transparent)]
    /// The scenario file is unusable.
    Scenario(#[from] hil_common::ScenarioError),
    #[error("{scenario}: least-squares initialization failed: {source}")]
    /// Least squares could not fit W(0).
    Identify {
        /// The scenario.
        scenario: String,
        /// Why.
        source: IdentifyError,
    },
    #[error("{scenario}: bad operating points: {source}")]
    /// The operating points make no grid.
    Grid {
        /// The scenario.
        scenario: String,
        /// Why.
        source: fnn::fuzzy::GridError,
    },
    #[error("{scenario}: key `plant.twin`: expected a native scenario, `{twin}` is not one")]
    /// `plant.twin` names no native scenario.
    Twin {
        /// The scenario.
        scenario: String,
        /// The twin named.
        twin: String,
    },
    #[error("{scenario}: a closed-loop run needs a [{section}] section (the scenario has only an open-loop plant)")]
    /// A closed-loop run lacks a section.
    Missing {
        /// The scenario.
        scenario: String,
        /// The section.
        section: &'static str,
    },
    #[error("{scenario}: controller: {source}")]
    /// The controller configuration does not build.
    Controller {
        /// The scenario.
        scenario: String,
        /// Why.
        source: fnn::BuildError,
    },
    #[error("{scenario}: {source}")]
    /// The controller FMU cannot take the controller's place.
    ControllerFmu {
        /// The scenario.
        scenario: String,
        /// Why.
        source: ControllerFmuError,
    },
}

/// Where W(0) came from.
#[derive(Debug, Clone, PartialEq)]
pub enum InitialSource {
    /// Typed in as `initial.table`.
    Table,
    /// Least squares, with each rule's fit and the number of excitation samples used.
    LeastSquares {
        /// Each rule's fit.
        fits: Vec<RuleFitRows>,
        /// Excitation samples used.
        samples: usize,
    },
    /// Least squares from the rig's step experiment.
    Steps(crate::step_experiment::StepFit),
}

/// A scenario made concrete: plant, W(0), controller configuration.
pub struct ResolvedScenario {
    /// The scenario as parsed.
    pub scenario: Scenario,
    /// The scenario's margin-search settings.
    pub margin: hil_common::scenario::MarginSpec,
    /// The native plant (an FMU scenario's design twin).
    pub plant: Box<dyn Plant>,
    /// The controller's configuration.
    pub config: ControllerConfig,
    /// Where W(0) came from.
    pub initial: InitialSource,
    /// A controller FMU in the FNN's place: its path resolved and the run's period filled in.
    pub controller_fmu: Option<ControllerFmuSpec>,
}

/// The native model behind a scenario: its own plant, or for an FMU scenario its twin's (used
/// for the delay budget and least-squares excitation; the HIL run drives the FMU itself).
pub fn design_plant(scenario: &Scenario) -> Result<Box<dyn Plant>, SetupError> {
    match &scenario.plant {
        PlantSpec::Fmu(f) => {
            let twin = Scenario::load(&f.twin)?;
            plant_sim::spec::native(&twin.plant).ok_or_else(|| SetupError::Twin {
                scenario: scenario.source.clone(),
                twin: f.twin.clone(),
            })
        }
        spec => Ok(plant_sim::spec::native(spec).expect("native plant spec")),
    }
}

/// Open-loop excitation u = A sin(ωt) sampled every period: (x, u, ẋ) rows for eq. (6)-(7),
/// through the shared sample path ([`sampling::run`]) behind the `Excitation` seam.
pub fn excite(
    plant: &(dyn Plant + 'static),
    spec: &ExcitationSpec,
    period_s: f64,
    substeps: u32,
) -> Vec<(Vec<f64>, f64, Vec<f64>)> {
    let mut native = plant_sim::Native::new(plant, substeps, &spec.initial_state);
    let steps = (spec.duration_s / period_s).round() as u64;
    let mut seam = Excitation {
        spec,
        rows: Vec::with_capacity(steps as usize + 1),
    };
    let mut path = PlantPath::new(PathOptions::open_loop(period_s));
    let mut plants = sampling::Plants::new(&mut native, None);
    let Ok(_) = sampling::run(&mut plants, &mut path, &mut seam, steps);
    seam.rows
}

/// The excitation's seam: the input is A sin(ωt) at the row's time, held for exactly h; the run
/// stops before a state beyond its bound or non-finite.
struct Excitation<'a> {
    spec: &'a ExcitationSpec,
    rows: Vec<(Vec<f64>, f64, Vec<f64>)>,
}

impl sampling::Seam for Excitation<'_> {
    type Error = Infallible;

    fn due(&mut self, _k: u64, _t: f64) -> Result<bool, Self::Error> {
        Ok(true)
    }

    fn input(&mut self, _k: u64, t: f64) -> Option<f64> {
        Some(self.spec.amplitude * (self.spec.omega_rad_s * t).sin())
    }

    fn exchange(&mut self, s: &Sample<'_>) -> Result<Answer, Infallible> {
        let bounds = &self.spec.state_bound;
        let out_of_bounds = bounds.iter().zip(s.x).any(|(b, v)| v.abs() > *b);
        Ok(Answer {
            command: None,
            stop: out_of_bounds || !s.x.iter().all(|v| v.is_finite()),
        })
    }

    fn record(&mut self, s: &Sample<'_>, answer: &Answer, _: &[f64]) -> Result<(), Infallible> {
        if !answer.stop {
            self.rows.push((s.x.to_vec(), s.applied, s.xdot.to_vec()));
        }
        Ok(())
    }

    fn period_end(&self, _k: u64, _t: f64, h: f64) -> sampling::PeriodEnd {
        sampling::PeriodEnd::After(h)
    }
}

impl ResolvedScenario {
    /// Loads a built-in scenario or a TOML file and resolves it.
    pub fn load(name_or_path: &str) -> Result<Self, SetupError> {
        Self::new(Scenario::load(name_or_path)?)
    }

    /// Resolves a parsed scenario: the plant, W(0) (fitted if asked), the controller.
    pub fn new(scenario: Scenario) -> Result<Self, SetupError> {
        let plant = design_plant(&scenario)?;
        let c = scenario
            .controller
            .as_ref()
            .ok_or_else(|| SetupError::Missing {
                scenario: scenario.source.clone(),
                section: "controller",
            })?;
        let margin = scenario.margin.clone().ok_or_else(|| SetupError::Missing {
            scenario: scenario.source.clone(),
            section: "margin",
        })?;
        let kinematic: Vec<Kinematic> = c
            .kinematic
            .iter()
            .map(|&[row, state]| Kinematic { row, state })
            .collect();
        let (initial_w, initial) = initial_model(&scenario, c, plant.as_ref(), &kinematic)?;
        let config = ControllerConfig {
            operating_points: c.operating_points.clone(),
            estimator: estimator_config(&scenario, c, &kinematic, &initial_w),
            swing_up: swing_up_config(&scenario, &initial_w),
            initial_w,
            kinematic,
            poles: DesiredPoles {
                real: c.poles.clone(),
                pairs: c.pole_pairs.iter().map(|p| (p[0], p[1])).collect(),
            },
            train: TrainConfig {
                e2: c.e2,
                max_iterations: c.max_iterations,
                weighting: match c.step_weighting {
                    StepWeightingSpec::Uniform => StepWeighting::Uniform,
                    StepWeightingSpec::Membership => StepWeighting::Membership,
                },
            },
            threshold: c.threshold,
            min_regressor_norm: c.min_regressor_norm,
            train_every: c.train_every,
            adapt: c.adapt,
            train_input: match c.train_input {
                TrainInputSpec::Applied => TrainInput::Applied,
                TrainInputSpec::Commanded => TrainInput::Commanded,
            },
            law: if scenario.reference.is_some() {
                ControlLaw::Tracking
            } else {
                ControlLaw::Regulation
            },
            u_limit: c.u_limit,
        };
        fnn::build(&config).map_err(|source| SetupError::Controller {
            scenario: scenario.source.clone(),
            source,
        })?;
        let controller_fmu = controller_fmu(&scenario, names_of(&scenario, plant.as_ref()))?;
        Ok(Self {
            scenario,
            margin,
            plant,
            config,
            initial,
            controller_fmu,
        })
    }

    /// An independent copy (own plant instance) for another thread; W(0) is not re-identified.
    pub fn fork(&self) -> Self {
        Self {
            scenario: self.scenario.clone(),
            margin: self.margin.clone(),
            plant: design_plant(&self.scenario).expect("the twin loaded in ResolvedScenario::new"),
            config: self.config.clone(),
            initial: self.initial.clone(),
            controller_fmu: self.controller_fmu.clone(),
        }
    }

    /// Loads a scenario with `controller_fmu` (`--controller-fmu`) in the controller's place.
    pub fn load_with(
        name_or_path: &str,
        controller_fmu: Option<&Path>,
    ) -> Result<Self, SetupError> {
        let mut scenario = Scenario::load(name_or_path)?;
        if let (Some(path), Some(c)) = (controller_fmu, scenario.controller.as_mut()) {
            let given = c.fmu.take();
            c.fmu = Some(ControllerFmuSpec {
                path: path.display().to_string(),
                ..given.unwrap_or_else(|| ControllerFmuSpec::at(""))
            });
        }
        Self::new(scenario)
    }

    /// A fresh controller in its initial state: the controller FMU if there is one, else the FNN.
    /// The FMU is opened again, so a file replaced or removed since [`new`](Self::new) is an
    /// error here, not a panic.
    pub fn controller(&self) -> Result<Box<dyn fnn::LoopController>, SetupError> {
        Ok(match self.controller_fmu_instance()? {
            Some(fmu) => Box::new(fmu),
            None => fnn::build(&self.config)
                .expect("configuration was checked in ResolvedScenario::new"),
        })
    }

    /// A fresh instance of the scenario's controller FMU, if it has one.
    pub fn controller_fmu_instance(&self) -> Result<Option<FmuController>, SetupError> {
        let Some(spec) = self.controller_fmu.as_ref() else {
            return Ok(None);
        };
        FmuController::open(Path::new(&spec.path), spec, self.states())
            .map(Some)
            .map_err(|source| SetupError::ControllerFmu {
                scenario: self.scenario.source.clone(),
                source,
            })
    }

    /// State dimension n.
    pub fn states(&self) -> usize {
        self.plant.states()
    }

    /// State names as the plant process records them (the FMU's variables for an FMU plant).
    pub fn state_names(&self) -> Vec<String> {
        names_of(&self.scenario, self.plant.as_ref())
    }

    /// Scale of each state for envelope norms: the largest operating point magnitude.
    pub fn state_scale(&self) -> Vec<f64> {
        self.config
            .operating_points
            .iter()
            .map(|axis| axis.iter().fold(0.0f64, |m, p| m.max(p.abs())))
            .map(|s| if s > 0.0 { s } else { 1.0 })
            .collect()
    }
}

/// The scenario's controller FMU, its path resolved, the period filled in, opened once to check
/// the mapping.
fn controller_fmu(
    scenario: &Scenario,
    state_names: Vec<String>,
) -> Result<Option<ControllerFmuSpec>, SetupError> {
    let states = state_names.len();
    let Some(mut spec) = scenario.controller.as_ref().and_then(|c| c.fmu.clone()) else {
        return Ok(None);
    };
    let path = plant_sim::fmu_import::resolve_path(&spec.path, &scenario.source);
    spec.path = path.display().to_string();
    spec.period_s = scenario.run.period_s;
    spec.state_names = state_names;
    FmuController::open(&path, &spec, states).map_err(|source| SetupError::ControllerFmu {
        scenario: scenario.source.clone(),
        source,
    })?;
    Ok(Some(spec))
}

/// State names as the plant process records them (the FMU's variables for an FMU plant).
fn names_of(scenario: &Scenario, plant: &dyn Plant) -> Vec<String> {
    match &scenario.plant {
        PlantSpec::Fmu(f) => f.states.clone(),
        _ => plant.state_names().iter().map(|s| s.to_string()).collect(),
    }
}

/// W_i(0) per rule: n rows of Aᵀ, then Bᵀ.
type InitialW = Vec<Vec<Vec<f64>>>;

/// W(0) as the scenario says: its table, the step experiment (thesis 3.4) or least squares
/// over an open-loop excitation.
fn initial_model(
    scenario: &Scenario,
    c: &ControllerSpec,
    plant: &(dyn Plant + 'static),
    kinematic: &[Kinematic],
) -> Result<(InitialW, InitialSource), SetupError> {
    let grid_of = |scenario: &Scenario| {
        FuzzyGrid::new(c.operating_points.clone()).map_err(|source| SetupError::Grid {
            scenario: scenario.source.clone(),
            source,
        })
    };
    let initial = match &c.initial {
        InitialSpec::Table(table) => (table.clone(), InitialSource::Table),
        InitialSpec::Steps(st) => {
            let grid = grid_of(scenario)?;
            let fit = crate::step_experiment::identify_steps(
                plant,
                scenario.sensor.as_ref(),
                st,
                &grid,
                kinematic,
                scenario.run.period_s,
                scenario.run.substeps,
            )
            .map_err(|source| SetupError::Identify {
                scenario: scenario.source.clone(),
                source,
            })?;
            (
                fit.fits.iter().map(|f| f.w.clone()).collect(),
                InitialSource::Steps(fit),
            )
        }
        InitialSpec::LeastSquares(e) => {
            let grid = grid_of(scenario)?;
            let data = excite(plant, e, scenario.run.period_s, scenario.run.substeps);
            let fits = identify::least_squares_rows(&grid, &data, kinematic).map_err(|source| {
                SetupError::Identify {
                    scenario: scenario.source.clone(),
                    source,
                }
            })?;
            (
                fits.iter().map(|f| f.w.clone()).collect(),
                InitialSource::LeastSquares {
                    fits,
                    samples: data.len(),
                },
            )
        }
    };
    Ok(initial)
}

/// The rate estimator a `[sensor]` scenario needs, from W(0)'s acceleration rows.
fn estimator_config(
    scenario: &Scenario,
    c: &ControllerSpec,
    kinematic: &[Kinematic],
    initial_w: &[Vec<Vec<f64>>],
) -> Option<EstimatorConfig> {
    c.estimator.as_ref().and_then(|e| {
        let sensor = scenario.sensor.as_ref()?;
        let velocity = kinematic.iter().find(|k| k.row == sensor.state)?.state;
        Some(EstimatorConfig {
            position: sensor.state,
            velocity,
            bandwidth_rad_s: e.bandwidth_rad_s,
            period_s: scenario.run.period_s,
            model: Some(crate::step_experiment::acceleration_model(
                initial_w,
                sensor.state,
                velocity,
            )),
        })
    })
}

/// The swing-up stage, its gravity and gain rows from W(0).
fn swing_up_config(scenario: &Scenario, initial_w: &[Vec<Vec<f64>>]) -> Option<SwingUpConfig> {
    scenario.swing_up.as_ref().map(|sw| {
        let (gravity, gain) =
            crate::step_experiment::gravity_and_gain_rows(initial_w, sw.angle_state, sw.rate_state);
        SwingUpConfig {
            angle: sw.angle_state,
            rate: sw.rate_state,
            v_max: sw.v_max,
            handover_rad: sw.handover_deg.to_radians(),
            arrive_rad: sw.arrive_deg.to_radians(),
            time_limit_s: sw.time_limit_s,
            gravity,
            gain,
        }
    })
}
