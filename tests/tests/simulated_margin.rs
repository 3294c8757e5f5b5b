//! The simulated maximum delay of the full nonlinear adaptive loop against the thesis's trials.

use hil::budget::{design_loop, establish, judge, window_for};
use hil::ResolvedScenario;

#[test]
fn pendulum_simulated_maximum_lies_in_the_thesis_bracket() {
    let resolved = ResolvedScenario::load("pendulum").unwrap();
    let b = establish(&resolved).unwrap();
    assert!(
        (0.022..0.023).contains(&b.simulated_max_delay_s),
        "pendulum: {}",
        b.simulated_max_delay_s
    );
    assert!(b.simulated_first_unstable_s - b.simulated_max_delay_s <= 1e-5);
    assert_eq!(b.within_thesis_bracket, Some(true));
    // The zero-order hold takes about h/2 of the analytic margin.
    let dm = b.analytic_delay_margin_s.unwrap();
    assert!(
        (dm - b.simulated_max_delay_s - b.sampling_delay_s).abs() < 2e-4,
        "DM {dm} vs simulated {}",
        b.simulated_max_delay_s
    );
}

#[test]
fn msd_simulated_maximum_lies_in_the_thesis_bracket() {
    let resolved = ResolvedScenario::load("msd").unwrap();
    let b = establish(&resolved).unwrap();
    assert!(
        (0.37..0.39).contains(&b.simulated_max_delay_s),
        "msd: {}",
        b.simulated_max_delay_s
    );
    assert_eq!(b.within_thesis_bracket, Some(true));
}

#[test]
fn verdicts_on_both_sides_of_the_edge() {
    // Near the margin a short or bounded-means-stable test misjudges: these must come out right.
    let resolved = ResolvedScenario::load("pendulum").unwrap();
    let window = window_for(&design_loop(&resolved).unwrap(), resolved.margin.horizon_s);
    let stable = judge(&resolved, 0.022, window);
    let unstable = judge(&resolved, 0.023, window);
    assert!(
        stable.stable && stable.growth_rate_per_s < 0.0,
        "{stable:?}"
    );
    assert!(!unstable.stable, "{unstable:?}");
    let limit_cycle = judge(&resolved, 0.024, window);
    assert!(
        !limit_cycle.stable,
        "0.024 s settles into a limit cycle, which is not stability: {limit_cycle:?}"
    );
}
