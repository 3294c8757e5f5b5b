//! How an FMU is run: the interface a scenario asks for and the integrator of a Model Exchange
//! FMU; the scenario (`plant.interface`, `plant.solver`) and the importer share them.

/// `plant.interface` of an FMU plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum FmuInterface {
    /// Co-Simulation if the FMU has it, else Model Exchange.
    #[default]
    Auto,
    /// The FMU's own solver, one doStep per period part.
    CoSimulation,
    /// The FMU's derivatives, integrated by plant-sim's RK4.
    ModelExchange,
}

/// `plant.solver`: how plant-sim integrates a Model Exchange FMU.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum MeSolver {
    /// Classical RK4, the native plants' integrator.
    #[default]
    Rk4,
    /// Forward Euler, x += h ẋ (FMPy's fixed-step solver, for comparisons).
    Euler,
}

impl MeSolver {
    /// Its scenario name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Rk4 => "RK4",
            Self::Euler => "forward Euler",
        }
    }
}
