//! Triangular grid memberships with shoulders and normalized firing strengths, eq. (1)-(3).

/// One axis of nominal operating points per premise variable; rules are the grid's corners,
/// the last premise variable varying fastest (Table 3-1's order).
#[derive(Debug, Clone, PartialEq)]
pub struct FuzzyGrid {
    axes: Vec<Vec<f64>>,
    rules: usize,
}

/// Why a grid cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GridError {
    #[error("premise variable {axis} has no operating points")]
    /// A premise variable without operating points.
    EmptyAxis {
        /// The premise variable.
        axis: usize,
    },
    #[error("operating points of premise variable {axis} must be finite and strictly increasing, got {points:?}")]
    /// Operating points out of order.
    NotIncreasing {
        /// The premise variable.
        axis: usize,
        /// Its points.
        points: Vec<f64>,
    },
    #[error("the grid needs at least one premise variable")]
    /// No premise variables at all.
    NoAxes,
}

impl FuzzyGrid {
    /// The grid over these operating points, one increasing list per premise variable.
    pub fn new(axes: Vec<Vec<f64>>) -> Result<Self, GridError> {
        if axes.is_empty() {
            return Err(GridError::NoAxes);
        }
        for (axis, points) in axes.iter().enumerate() {
            if points.is_empty() {
                return Err(GridError::EmptyAxis { axis });
            }
            let ordered =
                points.iter().all(|p| p.is_finite()) && points.windows(2).all(|w| w[0] < w[1]);
            if !ordered {
                return Err(GridError::NotIncreasing {
                    axis,
                    points: points.clone(),
                });
            }
        }
        let rules = axes.iter().map(Vec::len).product();
        Ok(Self { axes, rules })
    }

    /// Rules: the product of the axes' point counts.
    pub fn rules(&self) -> usize {
        self.rules
    }

    /// Premise variables.
    pub fn premises(&self) -> usize {
        self.axes.len()
    }

    /// The operating points, per premise variable.
    pub fn axes(&self) -> &[Vec<f64>] {
        &self.axes
    }

    /// The nominal operating point of `rule` (one coordinate per premise variable).
    pub fn operating_point(&self, rule: usize) -> Vec<f64> {
        let mut point = vec![0.0; self.axes.len()];
        let mut rest = rule;
        for (j, axis) in self.axes.iter().enumerate().rev() {
            point[j] = axis[rest % axis.len()];
            rest /= axis.len();
        }
        point
    }

    /// Membership F of point `k` on `axis` at `z`: a triangle over the neighbouring points,
    /// value 1 beyond the outermost points.
    pub fn membership(&self, axis: usize, k: usize, z: f64) -> f64 {
        let p = &self.axes[axis];
        let last = p.len() - 1;
        if (k == 0 && z <= p[0]) || (k == last && z >= p[last]) {
            return 1.0;
        }
        if k > 0 && z > p[k - 1] && z <= p[k] {
            return (z - p[k - 1]) / (p[k] - p[k - 1]);
        }
        if k < last && z >= p[k] && z < p[k + 1] {
            return (p[k + 1] - z) / (p[k + 1] - p[k]);
        }
        0.0
    }

    /// Normalized firing strengths μ_i = Π_j F_ij / Σ_i Π_j F_ij, eq. (3). Writes `rules()`
    /// values into `mu`; allocation-free.
    pub fn firing_strengths(&self, z: &[f64], mu: &mut [f64]) {
        debug_assert_eq!(z.len(), self.axes.len());
        let mut total = 0.0;
        for (rule, out) in mu.iter_mut().enumerate().take(self.rules) {
            let mut rest = rule;
            let mut product = 1.0;
            for (j, axis) in self.axes.iter().enumerate().rev() {
                product *= self.membership(j, rest % axis.len(), z[j]);
                rest /= axis.len();
            }
            *out = product;
            total += product;
        }
        if total > 0.0 {
            mu.iter_mut().take(self.rules).for_each(|m| *m /= total);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strengths_sum_to_one_everywhere() {
        let grid = FuzzyGrid::new(vec![vec![-1.0, 0.0, 1.0], vec![-2.0, 2.0]]).unwrap();
        let mut mu = vec![0.0; grid.rules()];
        for &a in &[-5.0, -1.0, -0.3, 0.0, 0.7, 1.0, 9.0] {
            for &b in &[-7.0, -2.0, 0.1, 2.0, 3.0] {
                grid.firing_strengths(&[a, b], &mut mu);
                let sum: f64 = mu.iter().sum();
                assert!((sum - 1.0).abs() < 1e-12, "sum {sum} at {a},{b}");
                assert!(mu.iter().all(|&m| (0.0..=1.0).contains(&m)));
            }
        }
    }

    #[test]
    fn rule_at_its_operating_point_fires_alone() {
        let grid = FuzzyGrid::new(vec![vec![-2.0, 2.0], vec![-0.17, 0.17]]).unwrap();
        let mut mu = vec![0.0; 4];
        for rule in 0..4 {
            grid.firing_strengths(&grid.operating_point(rule), &mut mu);
            assert_eq!(mu[rule], 1.0);
        }
        assert_eq!(grid.operating_point(1), vec![-2.0, 0.17]);
        assert_eq!(grid.operating_point(2), vec![2.0, -0.17]);
    }

    #[test]
    fn bad_axes_are_rejected() {
        assert!(matches!(
            FuzzyGrid::new(vec![vec![1.0, 1.0]]),
            Err(GridError::NotIncreasing { .. })
        ));
        assert!(matches!(
            FuzzyGrid::new(vec![vec![]]),
            Err(GridError::EmptyAxis { axis: 0 })
        ));
    }
}
