//! Plants and references from scenario sections.

use hil_common::scenario::{FmuSpec, PlantSpec, ReferenceSpec, Scenario};

use crate::fmu_import::{self, FmuError};
use crate::{MassSpringDamper, Native, Pendulum, Plant, SineReference, Stepper};

/// Builds the scenario's native plant (`None` for an FMU, which [`crate::fmu_import`] opens).
pub fn native(spec: &PlantSpec) -> Option<Box<dyn Plant>> {
    Some(match spec {
        PlantSpec::Pendulum(p) => {
            let base = match (&p.physical, p.a, p.b) {
                (Some(ph), _, _) => Pendulum::from_physical(&ph.parameters()),
                (None, Some(a), Some(b)) => Pendulum {
                    a,
                    b,
                    c: 0.0,
                    u_max: None,
                },
                _ => unreachable!("validated by Scenario::parse"),
            };
            Box::new(Pendulum {
                c: p.friction,
                u_max: p.u_max,
                ..base
            })
        }
        PlantSpec::Msd(m) => Box::new(MassSpringDamper {
            damping_cubic: m.damping_cubic,
            stiffness: m.stiffness,
            stiffness_cubic: m.stiffness_cubic,
        }),
        PlantSpec::Fmu(_) => return None,
    })
}

/// The scenario's reference, if it tracks one.
pub fn reference(spec: Option<&ReferenceSpec>) -> Option<SineReference> {
    spec.map(|r| SineReference {
        amplitude: r.amplitude,
        omega: r.omega_rad_s,
        position: r.position_state,
        velocity: r.velocity_state,
    })
}

/// Opens an FMU plant from its scenario section, in `initial_state`.
pub fn open_fmu(
    f: &FmuSpec,
    scenario_source: &str,
    initial_state: &[f64],
    substeps: u32,
) -> Result<Box<dyn Stepper>, FmuError> {
    let path = fmu_import::resolve_path(&f.path, scenario_source);
    let parameters: Vec<(String, f64)> =
        f.parameters.iter().map(|(k, v)| (k.clone(), *v)).collect();
    let mapping = fmu_import::Mapping {
        states: &f.states,
        derivatives: &f.derivatives,
        input: &f.input,
        initial_state_vars: &f.initial_state,
        initial_state,
        parameters: &parameters,
        interface: f.interface,
        solver: f.solver,
        event_tolerance_s: f.event_tolerance_s,
        substeps,
    };
    Ok(Box::new(fmu_import::FmuPlant::open(&path, &mapping)?))
}

/// The scenario's plant, ready to step from `initial_state`.
pub fn stepper(scenario: &Scenario, initial_state: &[f64]) -> Result<Box<dyn Stepper>, FmuError> {
    match &scenario.plant {
        PlantSpec::Fmu(f) => open_fmu(f, &scenario.source, initial_state, scenario.run.substeps),
        spec => Ok(Box::new(Native::new(
            native(spec).expect("native plant spec"),
            scenario.run.substeps,
            initial_state,
        ))),
    }
}
