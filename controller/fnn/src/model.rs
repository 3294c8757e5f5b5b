//! Local linear models and their fuzzy inference, eq. (2), (11), (12).

use nalgebra::{SMatrix, SVector};

use crate::fuzzy::FuzzyGrid;

/// One rule's consequent, ẋ = A_i x + B_i u. Its weighting matrix is W_i = [A_iᵀ; B_iᵀ], eq. (11).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalModel<const N: usize, const M: usize> {
    /// A_i.
    pub a: SMatrix<f64, N, N>,
    /// B_i.
    pub b: SMatrix<f64, N, M>,
}

impl<const N: usize, const M: usize> LocalModel<N, M> {
    /// From W_i given row by row as in Table 3-1: n rows of Aᵀ, then m rows of Bᵀ.
    pub fn from_w_rows(w: &[Vec<f64>]) -> Option<Self> {
        if w.len() != N + M || w.iter().any(|row| row.len() != N) {
            return None;
        }
        let a = SMatrix::<f64, N, N>::from_fn(|i, j| w[j][i]);
        let b = SMatrix::<f64, N, M>::from_fn(|i, j| w[N + j][i]);
        Some(Self { a, b })
    }

    /// W_i = [A_iᵀ; B_iᵀ] row by row, the layout of Table 3-1.
    pub fn w_rows(&self) -> Vec<Vec<f64>> {
        let mut rows: Vec<Vec<f64>> = (0..N)
            .map(|j| (0..N).map(|i| self.a[(i, j)]).collect())
            .collect();
        rows.extend((0..M).map(|j| (0..N).map(|i| self.b[(i, j)]).collect()));
        rows
    }

    /// The zero model, where an inference's sum starts.
    pub fn zeros() -> Self {
        Self {
            a: SMatrix::zeros(),
            b: SMatrix::zeros(),
        }
    }

    /// Adds μ_i (A_i, B_i): one term of eq. (2).
    #[inline]
    pub fn add_weighted(&mut self, rule: &Self, mu: f64) {
        self.a += rule.a * mu;
        self.b += rule.b * mu;
    }

    /// ẋ = A x + B u, eq. (12) for an inferred model. For n = 2, m = 1 on scalars, with
    /// nalgebra's products and sums in its order.
    #[inline]
    pub fn output(&self, x: &SVector<f64, N>, u: &SVector<f64, M>) -> SVector<f64, N> {
        if N == 2 && M == 1 {
            let (a, b, x, u) = (self.a.as_slice(), self.b.as_slice(), x.as_slice(), u[0]);
            return SVector::from_column_slice(&[
                a[0] * x[0] + a[2] * x[1] + b[0] * u,
                a[1] * x[0] + a[3] * x[1] + b[1] * u,
            ]);
        }
        self.a * x + self.b * u
    }

    /// Frobenius norm of W_i.
    pub fn norm(&self) -> f64 {
        self.norm_squared().sqrt()
    }

    /// ‖W_i‖², column by column as nalgebra sums it.
    #[inline]
    pub fn norm_squared(&self) -> f64 {
        if N == 2 && M == 1 {
            let (a, b) = (self.a.as_slice(), self.b.as_slice());
            let columns = (a[0] * a[0] + a[1] * a[1]) + (a[2] * a[2] + a[3] * a[3]);
            return columns + (b[0] * b[0] + b[1] * b[1]);
        }
        self.a.norm_squared() + self.b.norm_squared()
    }
}

/// The TS-type FNN: premise grid, local models and the latest firing strengths.
#[derive(Debug, Clone)]
pub struct Fnn<const N: usize, const M: usize> {
    grid: FuzzyGrid,
    pub(crate) rules: Vec<LocalModel<N, M>>,
    pub(crate) mu: Vec<f64>,
    /// Scratch of [`FuzzyGrid::firing_strengths`].
    memberships: Vec<f64>,
}

/// Why an FNN cannot be assembled.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    #[error("the grid has {premises} premise variables but the model has {states} states (premise variables are the states)")]
    /// The grid's premise count is not the state count.
    PremiseCount {
        /// Premise variables of the grid.
        premises: usize,
        /// States of the models.
        states: usize,
    },
    #[error("the grid has {grid} rules but {given} local models were given")]
    /// One local model per grid rule is needed.
    RuleCount {
        /// Rules of the grid.
        grid: usize,
        /// Models given.
        given: usize,
    },
}

impl<const N: usize, const M: usize> Fnn<N, M> {
    /// The FNN of one local model per grid rule.
    pub fn new(grid: FuzzyGrid, rules: Vec<LocalModel<N, M>>) -> Result<Self, ModelError> {
        if grid.premises() != N {
            return Err(ModelError::PremiseCount {
                premises: grid.premises(),
                states: N,
            });
        }
        if grid.rules() != rules.len() {
            return Err(ModelError::RuleCount {
                grid: grid.rules(),
                given: rules.len(),
            });
        }
        let mu = vec![1.0 / rules.len() as f64; rules.len()];
        let memberships = vec![0.0; grid.points()];
        Ok(Self {
            grid,
            rules,
            mu,
            memberships,
        })
    }

    /// The membership grid.
    pub fn grid(&self) -> &FuzzyGrid {
        &self.grid
    }

    /// The rules' local models.
    pub fn rules(&self) -> &[LocalModel<N, M>] {
        &self.rules
    }

    /// Firing strengths from the last [`Fnn::fire`].
    pub fn mu(&self) -> &[f64] {
        &self.mu
    }

    /// Evaluates μ_i(z) with z = x, eq. (3).
    pub fn fire(&mut self, x: &SVector<f64, N>) {
        self.grid
            .firing_strengths(x.as_slice(), &mut self.memberships, &mut self.mu);
    }

    /// A_f = Σ μ_i A_i and B_f = Σ μ_i B_i at the last firing strengths, eq. (2).
    pub fn inferred(&self) -> LocalModel<N, M> {
        let mut f = LocalModel::zeros();
        for (rule, &mu) in self.rules.iter().zip(&self.mu) {
            f.add_weighted(rule, mu);
        }
        f
    }

    /// Model output ẋ_f = (Rᵀ W)ᵀ = A_f x + B_f u, eq. (12).
    pub fn output(&self, x: &SVector<f64, N>, u: &SVector<f64, M>) -> SVector<f64, N> {
        self.inferred().output(x, u)
    }

    /// Squared error J = Tr(E Eᵀ)/(2mn) with E = Rᵀ W − D, eq. (13)-(15).
    pub fn cost(&self, x: &SVector<f64, N>, u: &SVector<f64, M>, xdot: &SVector<f64, N>) -> f64 {
        cost_of::<N, M>(&(self.output(x, u) - xdot))
    }
}

/// J = ‖E‖²/(2mn) of the residual E = ẋ_f − ẋ, eq. (13)-(15).
pub fn cost_of<const N: usize, const M: usize>(residual: &SVector<f64, N>) -> f64 {
    residual.norm_squared() / (2.0 * (M * N) as f64)
}
