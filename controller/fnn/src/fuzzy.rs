//! Triangular grid memberships with shoulders and normalized firing strengths, eq. (1)-(3).

/// One axis of nominal operating points per premise variable; rules are the grid's corners,
/// the last premise variable varying fastest (Table 3-1's order).
#[derive(Debug, Clone, PartialEq)]
pub struct FuzzyGrid {
    axes: Vec<Vec<f64>>,
    rules: usize,
    /// Rule r's membership on axis j is `memberships[corners[r * axes + j]]`, the memberships
    /// listed axis by axis.
    corners: Vec<usize>,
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
        let corners = Self::corners(&axes, rules);
        Ok(Self {
            axes,
            rules,
            corners,
        })
    }

    /// Where each rule's point of each axis sits among the memberships, rule by rule.
    fn corners(axes: &[Vec<f64>], rules: usize) -> Vec<usize> {
        let offsets: Vec<usize> = axes
            .iter()
            .scan(0, |next, axis| {
                let offset = *next;
                *next += axis.len();
                Some(offset)
            })
            .collect();
        let mut corners = vec![0; rules * axes.len()];
        for (rule, corner) in corners.chunks_exact_mut(axes.len()).enumerate() {
            let mut rest = rule;
            for (j, axis) in axes.iter().enumerate().rev() {
                corner[j] = offsets[j] + rest % axis.len();
                rest /= axis.len();
            }
        }
        corners
    }

    /// Operating points of all axes together: the length of the `memberships` scratch of
    /// [`FuzzyGrid::firing_strengths`].
    pub fn points(&self) -> usize {
        self.axes.iter().map(Vec::len).sum()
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
        triangle(&self.axes[axis], k, z)
    }

    /// Normalized firing strengths μ_i = Π_j F_ij / Σ_i Π_j F_ij, eq. (3). Writes `rules()`
    /// values into `mu`, with every point's membership F_jk into `memberships` (length
    /// [`FuzzyGrid::points`]) on the way, each evaluated once; allocation-free. Panics if
    /// `memberships` or `mu` is shorter than that.
    pub fn firing_strengths(&self, z: &[f64], memberships: &mut [f64], mu: &mut [f64]) {
        debug_assert_eq!(z.len(), self.axes.len());
        if let ([p, q], [zp, zq]) = (&self.axes[..], z) {
            if let (&[p0, p1], &[q0, q1]) = (&p[..], &q[..]) {
                return Self::two_by_two([p0, p1], [q0, q1], [*zp, *zq], memberships, mu);
            }
        }
        let mut slot = 0;
        for (points, &z) in self.axes.iter().zip(z) {
            for k in 0..points.len() {
                memberships[slot] = triangle(points, k, z);
                slot += 1;
            }
        }
        let mu = &mut mu[..self.rules];
        match self.axes.len() {
            1 => self.products::<1>(memberships, mu),
            2 => self.products::<2>(memberships, mu),
            3 => self.products::<3>(memberships, mu),
            4 => self.products::<4>(memberships, mu),
            _ => self.products::<0>(memberships, mu),
        }
        let total = mu.iter().sum::<f64>();
        if total > 0.0 {
            mu.iter_mut().for_each(|m| *m /= total);
        }
    }

    /// [`FuzzyGrid::firing_strengths`] of two premise variables of two points each: the same
    /// memberships, products, sum and divisions, on scalars.
    #[inline]
    fn two_by_two(p: [f64; 2], q: [f64; 2], z: [f64; 2], memberships: &mut [f64], mu: &mut [f64]) {
        let ([f0, f1], [f2, f3]) = (two_points(p, z[0]), two_points(q, z[1]));
        let f = [f0, f1, f2, f3];
        memberships[..4].copy_from_slice(&f);
        let mut strengths = [f[2] * f[0], f[3] * f[0], f[2] * f[1], f[3] * f[1]];
        let total = strengths.iter().sum::<f64>();
        if total > 0.0 {
            strengths.iter_mut().for_each(|m| *m /= total);
        }
        mu[..4].copy_from_slice(&strengths);
    }

    /// Each rule's Π_j F_ij, the last premise variable first as rule by rule; `A` axes known
    /// at compile time (unrolled), or any number for `A` = 0.
    #[inline(always)]
    fn products<const A: usize>(&self, memberships: &[f64], mu: &mut [f64]) {
        let axes = if A == 0 { self.axes.len() } else { A };
        for (out, corner) in mu.iter_mut().zip(self.corners.chunks_exact(axes)) {
            *out = corner
                .iter()
                .rev()
                .fold(1.0, |product, &c| product * memberships[c]);
        }
    }
}

/// [`triangle`] of both points of a two-point axis at `z`, in one pass over z's place.
#[inline]
fn two_points(p: [f64; 2], z: f64) -> [f64; 2] {
    if z <= p[0] {
        [1.0, 0.0]
    } else if z >= p[1] {
        [0.0, 1.0]
    } else if z > p[0] && z < p[1] {
        let width = p[1] - p[0];
        [(p[1] - z) / width, (z - p[0]) / width]
    } else {
        [0.0, 0.0] // NaN
    }
}

/// The membership of point `k` of the points `p` at `z`: a triangle over its neighbours, 1 beyond
/// the outermost points, eq. (1).
#[inline]
fn triangle(p: &[f64], k: usize, z: f64) -> f64 {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strengths_sum_to_one_everywhere() {
        let grid = FuzzyGrid::new(vec![vec![-1.0, 0.0, 1.0], vec![-2.0, 2.0]]).unwrap();
        let mut mu = vec![0.0; grid.rules()];
        let mut memberships = vec![0.0; grid.points()];
        for &a in &[-5.0, -1.0, -0.3, 0.0, 0.7, 1.0, 9.0] {
            for &b in &[-7.0, -2.0, 0.1, 2.0, 3.0] {
                grid.firing_strengths(&[a, b], &mut memberships, &mut mu);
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
        let mut memberships = vec![0.0; grid.points()];
        for rule in 0..4 {
            grid.firing_strengths(&grid.operating_point(rule), &mut memberships, &mut mu);
            assert_eq!(mu[rule], 1.0);
        }
        assert_eq!(grid.operating_point(1), vec![-2.0, 0.17]);
        assert_eq!(grid.operating_point(2), vec![2.0, -0.17]);
    }

    /// Eq. (3) rule by rule, as the thesis writes it: the reference for the evaluation that takes
    /// each membership once.
    fn strengths_rule_by_rule(grid: &FuzzyGrid, z: &[f64]) -> Vec<f64> {
        let mut mu: Vec<f64> = (0..grid.rules())
            .map(|rule| {
                let mut rest = rule;
                let mut product = 1.0;
                for (j, axis) in grid.axes().iter().enumerate().rev() {
                    product *= grid.membership(j, rest % axis.len(), z[j]);
                    rest /= axis.len();
                }
                product
            })
            .collect();
        let total: f64 = mu.iter().sum();
        if total > 0.0 {
            mu.iter_mut().for_each(|m| *m /= total);
        }
        mu
    }

    #[test]
    fn strengths_equal_the_rule_by_rule_formula_bit_for_bit() {
        let grid =
            FuzzyGrid::new(vec![vec![-1.0, 0.0, 0.3, 1.0], vec![0.5], vec![-2.0, 2.0]]).unwrap();
        assert_eq!((grid.rules(), grid.points()), (8, 7));
        let mut mu = vec![0.0; grid.rules()];
        let mut memberships = vec![0.0; grid.points()];
        let bits = |v: &[f64]| v.iter().map(|m| m.to_bits()).collect::<Vec<_>>();
        for &a in &[
            -3.0,
            -1.0,
            -0.999,
            -0.5,
            0.0,
            0.1,
            0.3,
            0.7,
            1.0,
            1.0 + 1e-12,
            4.0,
        ] {
            for &b in &[-1.0, 0.5, 9.0] {
                for &c in &[-2.5, -2.0, -1.3, 0.0, 1.7, 2.0, 3.0] {
                    grid.firing_strengths(&[a, b, c], &mut memberships, &mut mu);
                    let expected = strengths_rule_by_rule(&grid, &[a, b, c]);
                    assert_eq!(bits(&mu), bits(&expected), "at {a},{b},{c}");
                }
            }
        }
    }

    #[test]
    fn two_premises_of_two_points_equal_the_rule_by_rule_formula_bit_for_bit() {
        let grid = FuzzyGrid::new(vec![vec![-2.0, 2.0], vec![-0.17, 0.17]]).unwrap();
        let mut mu = vec![0.0; 4];
        let mut memberships = vec![0.0; 4];
        let bits = |v: &[f64]| v.iter().map(|m| m.to_bits()).collect::<Vec<_>>();
        let edges = [
            -2.0,
            2.0,
            -0.17,
            0.17,
            2.0 - 1e-15,
            -0.17 + 1e-17,
            -0.0,
            f64::NAN,
        ];
        // Inside the grid (scaled down), beyond it, and every pair of edges.
        let values = crate::test_values(3, 2000);
        let points: Vec<f64> = values
            .iter()
            .map(|v| v * 1e-2)
            .chain(values.clone())
            .collect();
        let pairs = points.iter().zip(points.iter().rev());
        for (a, b) in pairs.chain(edges.iter().flat_map(|a| edges.iter().map(move |b| (a, b)))) {
            grid.firing_strengths(&[*a, *b], &mut memberships, &mut mu);
            let expected = strengths_rule_by_rule(&grid, &[*a, *b]);
            assert_eq!(bits(&mu), bits(&expected), "at {a},{b}");
            let each = (0..4).map(|k| grid.membership(k / 2, k % 2, [*a, *b][k / 2]));
            assert_eq!(
                bits(&memberships),
                bits(&each.collect::<Vec<_>>()),
                "at {a},{b}"
            );
        }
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
