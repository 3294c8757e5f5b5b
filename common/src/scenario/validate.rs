//! Every section of a parsed scenario checked, key by key, in the order its first error is
//! reported ([`Scenario::validate`] is the table of sections).

use super::*;

/// One section's checks of a parsed scenario.
type SectionCheck = fn(&Scenario) -> Result<(), ScenarioError>;

impl Scenario {
    /// The pendulum's gains: b (k_v) non-zero, friction ≥ 0, and eq. (21)'s parameters positive
    /// with a finite (a, b).
    fn validate_pendulum(&self, p: &PendulumSpec) -> Result<(), ScenarioError> {
        if p.b == Some(0.0) {
            return Err(self.invalid("plant.b", "a non-zero input gain (the plant has no input)"));
        }
        if p.friction < 0.0 {
            return Err(self.invalid("plant.friction", "a friction c ≥ 0"));
        }
        let Some(ph) = &p.physical else {
            return Ok(());
        };
        for (key, v) in [
            ("plant.physical.m0", ph.m0),
            ("plant.physical.m1", ph.m1),
            ("plant.physical.r1", ph.r1),
            ("plant.physical.r2", ph.r2),
            ("plant.physical.l", ph.l),
            ("plant.physical.i1", ph.i1),
            ("plant.physical.i2", ph.i2),
        ] {
            if !is_positive(v) {
                return Err(self.invalid(
                    key,
                    format!("a positive number, got {}", crate::bounds::num(v)),
                ));
            }
        }
        let (a, b) = ph.parameters().reduce();
        if !(a.is_finite() && b.is_finite() && b != 0.0) {
            return Err(self.invalid(
                "plant.physical",
                format!("parameters that give a finite a and a non-zero b, got a = {a}, b = {b}"),
            ));
        }
        Ok(())
    }

    /// `run`: period, duration (at least two periods), sub-steps and the settle criterion.
    fn validate_run(&self) -> Result<(), ScenarioError> {
        use crate::bounds::{self, TimingFlags, TimingInputs};
        let r = &self.run;
        let flags = TimingFlags {
            period: "run.period_s",
            duration: "run.duration_s",
            inject_delay: "run",
        };
        TimingInputs {
            period_s: r.period_s,
            duration_s: r.duration_s,
            inject_delay_s: 0.0,
            swap_at_s: None,
        }
        .check(&flags)
        .map_err(|e| self.bounds(e))?;
        if r.initial_state.len() != self.states() {
            return Err(self.invalid("run.initial_state", format!("{} numbers", self.states())));
        }
        if !(1..=10_000).contains(&r.substeps) {
            return Err(self.invalid("run.substeps", "an integer in [1, 10000]"));
        }
        if let Some(limit) = r.call_timeout_s {
            bounds::positive_up_to("run.call_timeout_s", limit, bounds::TIMEOUT_MAX_S)
                .map_err(|e| self.bounds(e))?;
        }
        bounds::positive_up_to("run.settle_tolerance", r.settle_tolerance, 1e6)
            .map_err(|e| self.bounds(e))?;
        if self.controller.is_none() || self.reference.is_some() {
            // An open-loop or tracking run is not judged on the settle window.
            return Ok(());
        }
        let window = bounds::positive_up_to("run.settle_window_s", r.settle_window_s, r.duration_s)
            .map_err(|e| self.bounds(e))?;
        if window < r.period_s {
            return Err(self.invalid(
                "run.settle_window_s",
                format!("at least one period ({} s), got {window}", r.period_s),
            ));
        }
        Ok(())
    }

    /// `reference.error_window_s`: inside the run and at least one period long; `tolerance` > 0.
    fn validate_error_window(&self, r: &ReferenceSpec) -> Result<(), ScenarioError> {
        crate::bounds::positive_up_to("reference.tolerance", r.tolerance, 1e6)
            .map_err(|e| self.bounds(e))?;
        let Some([from, to]) = r.error_window_s else {
            return Ok(());
        };
        let end = self.run.duration_s;
        if !(from >= 0.0 && to <= end && to - from >= self.run.period_s) {
            return Err(self.invalid(
                "reference.error_window_s",
                format!(
                    "[from, to] inside the run [0, {end}] s and at least one period long, got \
                     [{from}, {to}]"
                ),
            ));
        }
        Ok(())
    }

    /// `margin`: horizon, search bound and a tolerance the bisection can reach.
    fn validate_margin(&self, m: &MarginSpec) -> Result<(), ScenarioError> {
        use crate::bounds::{self, DELAY_MAX_S, HORIZON_MAX_S, TOLERANCE_MIN_S};

        let fail = |e| self.bounds(e);
        bounds::positive_up_to("margin.horizon_s", m.horizon_s, HORIZON_MAX_S).map_err(fail)?;
        let periods = m.horizon_s / self.run.period_s;
        if !(8.0..=bounds::OFFLINE_SAMPLES_MAX).contains(&periods) {
            return Err(self.invalid(
                "margin.horizon_s",
                format!(
                    "8 to {} periods of run.period_s, got {}",
                    bounds::num(bounds::OFFLINE_SAMPLES_MAX),
                    bounds::num(periods)
                ),
            ));
        }
        bounds::positive_up_to("margin.search_max_s", m.search_max_s, DELAY_MAX_S).map_err(fail)?;
        bounds::within(
            "margin.tolerance_s",
            m.tolerance_s,
            TOLERANCE_MIN_S,
            m.search_max_s,
        )
        .map_err(fail)?;
        Ok(())
    }

    /// Training: thresholds ≥ 0, e2 in (0, 1], 1 to 1000 iterations.
    fn validate_training(&self, c: &ControllerSpec) -> Result<(), ScenarioError> {
        use crate::bounds;
        let fail = |e| self.bounds(e);
        bounds::within("controller.threshold", c.threshold, 0.0, f64::MAX).map_err(fail)?;
        bounds::within(
            "controller.min_regressor_norm",
            c.min_regressor_norm,
            0.0,
            f64::MAX,
        )
        .map_err(fail)?;
        bounds::positive_up_to("controller.e2", c.e2, 1.0).map_err(fail)?;
        if !(1..=1000).contains(&c.max_iterations) {
            return Err(self.invalid("controller.max_iterations", "an integer in [1, 1000]"));
        }
        Ok(())
    }

    /// Every section's checks, in the order their first error is reported (a table: a new
    /// section adds a row).
    pub(super) fn validate(&self) -> Result<(), ScenarioError> {
        let sections: [SectionCheck; 13] = [
            Self::validate_name,
            Self::validate_external,
            Self::validate_pendulum_plant,
            Self::validate_fmu_plant,
            Self::validate_controller,
            Self::validate_initial,
            Self::validate_run,
            Self::validate_reference,
            Self::validate_margin_section,
            Self::validate_sensor,
            Self::validate_estimator,
            Self::validate_swing_up,
            Self::validate_closure,
        ];
        sections.iter().try_for_each(|check| check(self))
    }

    /// `name`: it names services, folders and plots.
    fn validate_name(&self) -> Result<(), ScenarioError> {
        if !crate::bounds::is_scenario_name(&self.name) {
            return Err(self.invalid(
                "name",
                format!(
                    "1 to {} letters, digits, '-', '_' or '.' (it names services, folders and \
                     plots; got {})",
                    crate::bounds::SCENARIO_NAME_MAX_LEN,
                    crate::bounds::one_line(&format!("{:?}", self.name))
                ),
            ));
        }
        Ok(())
    }

    /// `[external] gain`: one finite number per state.
    fn validate_external(&self) -> Result<(), ScenarioError> {
        let n = self.states();
        if let Some(e) = &self.external {
            if e.gain.len() != n || e.gain.iter().any(|k| !k.is_finite()) {
                return Err(self.invalid(
                    "external.gain",
                    format!("{n} finite numbers, one per state (got {:?})", e.gain),
                ));
            }
        }
        Ok(())
    }

    /// A pendulum `[plant]`: `a`/`b` or `physical`, and `u_max`.
    fn validate_pendulum_plant(&self) -> Result<(), ScenarioError> {
        if let PlantSpec::Pendulum(p) = &self.plant {
            match (p.a, p.b, &p.physical) {
                (Some(_), Some(_), None) | (None, None, Some(_)) => {}
                _ => {
                    return Err(self.invalid(
                        "plant",
                        "either both `a` and `b`, or a `physical` table, not both",
                    ))
                }
            }
            if p.u_max.is_some_and(|u| !is_positive(u)) {
                return Err(self.invalid("plant.u_max", "a positive number"));
            }
            self.validate_pendulum(p)?;
        }
        Ok(())
    }

    /// An FMU `[plant]`: the state and derivative names, tolerances, the twin.
    fn validate_fmu_plant(&self) -> Result<(), ScenarioError> {
        if let PlantSpec::Fmu(f) = &self.plant {
            if f.states.is_empty() || f.states.len() > crate::link::MAX_STATES {
                return Err(self.invalid(
                    "plant.states",
                    format!("1 to {} FMU output variable names", crate::link::MAX_STATES),
                ));
            }
            if f.derivatives.len() != f.states.len() {
                return Err(self.invalid(
                    "plant.derivatives",
                    format!(
                        "{} names, one per state (\"\" for a finite difference)",
                        f.states.len()
                    ),
                ));
            }
            if !f.initial_state.is_empty() && f.initial_state.len() != f.states.len() {
                return Err(self.invalid(
                    "plant.initial_state",
                    format!("empty or {} variable names", f.states.len()),
                ));
            }
            if !(1e-15..=1e-3).contains(&f.event_tolerance_s) {
                return Err(self.invalid("plant.event_tolerance_s", "a time in [1e-15, 1e-3] s"));
            }
            if f.twin == self.name {
                return Err(self.invalid("plant.twin", "a native scenario other than this one"));
            }
        }
        Ok(())
    }

    /// `[controller]`: poles, operating points, kinematic rows, training, limits.
    fn validate_controller(&self) -> Result<(), ScenarioError> {
        let n = self.states();
        let Some(c) = &self.controller else {
            return Ok(());
        };
        if c.poles.len() + 2 * c.pole_pairs.len() != n {
            return Err(self.invalid(
                "controller.poles",
                format!("{n} poles in all (with pole_pairs counting two each)"),
            ));
        }
        if c.poles.iter().any(|p| !is_negative(*p))
            || c.pole_pairs.iter().any(|p| !is_negative(p[0]))
        {
            return Err(self.invalid(
                "controller.poles",
                "poles in the open left half plane (negative real parts)",
            ));
        }
        if c.operating_points.len() != n {
            return Err(self.invalid(
                "controller.operating_points",
                format!("{n} lists, one per state"),
            ));
        }
        if c.operating_points.iter().any(|axis| {
            axis.is_empty()
                || axis
                    .windows(2)
                    .any(|w| w[0].partial_cmp(&w[1]) != Some(std::cmp::Ordering::Less))
        }) {
            return Err(self.invalid(
                "controller.operating_points",
                "non-empty, strictly increasing lists",
            ));
        }
        if c.kinematic
            .iter()
            .any(|[row, state]| *row >= n || *state >= n)
        {
            return Err(self.invalid(
                "controller.kinematic",
                format!("[row, state] pairs with indices below {n}"),
            ));
        }
        if c.train_every == 0 {
            return Err(self.invalid("controller.train_every", "an integer ≥ 1"));
        }
        self.validate_training(c)?;
        if c.u_limit.is_some_and(|u| !is_positive(u)) {
            return Err(self.invalid("controller.u_limit", "a positive number"));
        }
        Ok(())
    }

    /// `[controller.initial]`: W(0) as a table, from step experiments, or by least squares.
    fn validate_initial(&self) -> Result<(), ScenarioError> {
        let Some(c) = &self.controller else {
            return Ok(());
        };
        match &c.initial {
            InitialSpec::Table(table) => self.validate_table(c, table),
            InitialSpec::Steps(st) => self.validate_steps(c, st),
            InitialSpec::LeastSquares(e) => self.validate_excitation(e),
        }
    }

    /// W_i(0) as a table: one (n+1)×n matrix per rule.
    fn validate_table(
        &self,
        c: &ControllerSpec,
        table: &[Vec<Vec<f64>>],
    ) -> Result<(), ScenarioError> {
        let n = self.states();
        let rules: usize = c.operating_points.iter().map(Vec::len).product();
        if table.len() != rules {
            return Err(self.invalid(
                "controller.initial.table",
                format!("{rules} matrices, one per rule"),
            ));
        }
        if table
            .iter()
            .any(|w| w.len() != n + 1 || w.iter().any(|row| row.len() != n))
        {
            return Err(self.invalid(
                "controller.initial.table",
                format!(
                    "each W_i as {} rows of {n} numbers ({n} rows of Aᵀ, then Bᵀ)",
                    n + 1
                ),
            ));
        }
        Ok(())
    }

    /// W(0) from the step experiment: the pendulum, positive amplitudes and triggers.
    fn validate_steps(&self, c: &ControllerSpec, st: &StepSpec) -> Result<(), ScenarioError> {
        let n = self.states();
        if n != 2 || c.kinematic.is_empty() {
            return Err(self.invalid(
                "controller.initial.steps",
                "a two-state angle/rate plant with a `kinematic` row (the pendulum)",
            ));
        }
        if !is_positive(st.volts)
            || !is_positive(st.window_s)
            || st.trigger_deg.is_empty()
            || st.trigger_deg.iter().any(|d| !is_positive(*d))
        {
            return Err(self.invalid(
                "controller.initial.steps",
                "positive volts and window_s and a non-empty list of positive trigger_deg",
            ));
        }
        if st.smoothing_half_width < 2 {
            return Err(self.invalid(
                "controller.initial.steps.smoothing_half_width",
                "at least 2 samples",
            ));
        }
        Ok(())
    }

    /// W(0) by least squares: the excitation's initial state, bounds and length.
    fn validate_excitation(&self, e: &ExcitationSpec) -> Result<(), ScenarioError> {
        let n = self.states();
        if e.initial_state.len() != n {
            return Err(self.invalid(
                "controller.initial.least-squares.initial_state",
                format!("{n} numbers"),
            ));
        }
        if !e.state_bound.is_empty() && e.state_bound.len() != n {
            return Err(self.invalid(
                "controller.initial.least-squares.state_bound",
                format!("empty or {n} numbers"),
            ));
        }
        // The excitation is simulated sample by sample and fitted whole: bounded as
        // an offline run (1e6 s at 1 kHz asked for a 56 GB allocation).
        let samples = e.duration_s / self.run.period_s;
        let bound = crate::bounds::OFFLINE_SAMPLES_MAX;
        if !is_positive(e.duration_s) || samples.is_nan() || samples > bound {
            return Err(self.invalid(
                "controller.initial.least-squares.duration_s",
                format!(
                    "a positive number of seconds, at most {:e} periods of run.period_s \
                     (got {})",
                    bound,
                    crate::bounds::num(e.duration_s)
                ),
            ));
        }
        Ok(())
    }

    /// `[reference]`: state indices and the error window.
    fn validate_reference(&self) -> Result<(), ScenarioError> {
        let n = self.states();
        if let Some(reference) = &self.reference {
            if reference.position_state >= n || reference.velocity_state >= n {
                return Err(self.invalid("reference", format!("state indices below {n}")));
            }
            self.validate_error_window(reference)?;
        }
        Ok(())
    }

    /// `[margin]`: the perturbation and the search.
    fn validate_margin_section(&self) -> Result<(), ScenarioError> {
        let n = self.states();
        if let Some(m) = &self.margin {
            if m.perturbation.len() != n || m.perturbation.iter().all(|p| *p == 0.0) {
                return Err(
                    self.invalid("margin.perturbation", format!("{n} numbers, not all zero"))
                );
            }
            self.validate_margin(m)?;
        }
        Ok(())
    }

    /// `[sensor]`: one measured state, its noise, and an estimator to go with it.
    fn validate_sensor(&self) -> Result<(), ScenarioError> {
        let n = self.states();
        if let Some(sensor) = &self.sensor {
            if sensor.state >= n {
                return Err(self.invalid("sensor.state", format!("a state index below {n}")));
            }
            if !(sensor.noise_std >= 0.0 && sensor.noise_std.is_finite()) {
                return Err(self.invalid("sensor.noise_std", "a number ≥ 0"));
            }
            if self
                .controller
                .as_ref()
                .is_some_and(|c| c.estimator.is_none())
            {
                return Err(self.invalid(
                    "controller.estimator",
                    "an estimator: with a [sensor] the controller measures one state only",
                ));
            }
        }
        Ok(())
    }

    /// `[controller.estimator]`: its bandwidth and the plant it can serve.
    fn validate_estimator(&self) -> Result<(), ScenarioError> {
        let n = self.states();
        if let Some(c) = self.controller.as_ref().filter(|c| c.estimator.is_some()) {
            let est = c.estimator.as_ref().expect("filtered");
            if !is_positive(est.bandwidth_rad_s) {
                return Err(
                    self.invalid("controller.estimator.bandwidth_rad_s", "a positive number")
                );
            }
            if self.sensor.is_none() || n != 2 || c.kinematic.is_empty() {
                return Err(self.invalid(
                    "controller.estimator",
                    "a [sensor] section and a two-state angle/rate plant with a `kinematic` row",
                ));
            }
        }
        Ok(())
    }

    /// `[swing_up]`: the two-state plant, the voltage, the window.
    fn validate_swing_up(&self) -> Result<(), ScenarioError> {
        let n = self.states();
        if let Some(sw) = &self.swing_up {
            if n != 2
                || sw.angle_state >= n
                || sw.rate_state >= n
                || sw.angle_state == sw.rate_state
            {
                return Err(self.invalid(
                    "swing_up",
                    "a two-state plant with distinct angle_state and rate_state",
                ));
            }
            if !is_positive(sw.v_max) || !is_positive(sw.time_limit_s) {
                return Err(self.invalid("swing_up", "positive v_max and time_limit_s"));
            }
            if !(sw.handover_deg > 0.0 && sw.handover_deg < 90.0) {
                return Err(self.invalid("swing_up.handover_deg", "an angle between 0 and 90"));
            }
            if !(sw.arrive_deg >= 0.0 && sw.arrive_deg < sw.handover_deg) {
                return Err(self.invalid(
                    "swing_up.arrive_deg",
                    "an angle ≥ 0 and below handover_deg (the swing must reach the window)",
                ));
            }
            if self.controller.is_none() {
                return Err(self.invalid("controller", "a stage-2 controller after the swing-up"));
            }
        }
        Ok(())
    }

    /// A closed loop or an open-loop experiment: one of the two.
    fn validate_closure(&self) -> Result<(), ScenarioError> {
        if self.controller.is_none() && self.open_loop.is_none() {
            return Err(self.invalid(
                "controller",
                "a [controller] section (closed loop) or an [open_loop] section",
            ));
        }
        Ok(())
    }
}
