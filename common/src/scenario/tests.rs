use super::*;

#[test]
fn builtins_parse() {
    for (name, _) in BUILTINS {
        Scenario::load(name).unwrap();
    }
}

#[test]
fn unknown_key_names_file_and_key() {
    let text = BUILTINS[0].1.replace("[run]", "[run]\nperiod = 0.001");
    let err = Scenario::parse(&text, "my.toml").unwrap_err().to_string();
    assert!(
        err.contains("my.toml")
            && err.contains("unknown field `period`")
            && err.contains("period_s"),
        "{err}"
    );
}

#[test]
fn wrong_type_and_bad_values_are_named() {
    let text = BUILTINS[0]
        .1
        .replace("duration_s = 10.0", "duration_s = \"ten\"");
    let err = Scenario::parse(&text, "x.toml").unwrap_err().to_string();
    assert!(
        err.contains("x.toml") && err.contains("duration_s"),
        "{err}"
    );
    let text = BUILTINS[0]
        .1
        .replace("poles = [-2.0, -1.5]", "poles = [-2.0]");
    let err = Scenario::parse(&text, "x.toml").unwrap_err().to_string();
    assert!(
        err.contains("controller.poles") && err.contains("2 poles"),
        "{err}"
    );
}

#[test]
fn physical_parameters_are_positive_and_reduce_to_a_finite_plant() {
    let physical = "[plant.physical]\nm0 = 0.08\nm1 = 0.08\nr1 = 0.013\nr2 = 0.013\nl = 0.12\ni1 = 6.76e-6\ni2 = 6.76e-6\n";
    let text = BUILTINS[0].1.replace(
        "a = 149.3003   # s^-2, eq. (22)\nb = 2214.3     # (N m s^2)^-1, eq. (22)\n",
        "",
    );
    let with = |ph: &str| text.replace("[controller]", &format!("{ph}\n[controller]"));
    Scenario::parse(&with(physical), "ok.toml").unwrap();
    let err = Scenario::parse(&with(&physical.replace("l = 0.12", "l = 0.0")), "x.toml")
        .unwrap_err()
        .to_string();
    assert!(err.contains("plant.physical.l"), "{err}");
}

#[test]
fn an_event_tolerance_outside_its_range_is_refused_by_name() {
    let fmu = BUILTINS.iter().find(|b| b.0 == "pendulum-fmu").unwrap().1;
    let with = |tol: &str| {
        fmu.replace(
            "[plant]\n",
            &format!("[plant]\nevent_tolerance_s = {tol}\n"),
        )
    };
    Scenario::parse(&with("1e-9"), "ok.toml").unwrap();
    for bad in ["0.0", "1e-16", "2e-3", "nan", "inf", "-1e-10"] {
        let err = Scenario::parse(&with(bad), "x.toml")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("plant.event_tolerance_s")
                && (err.contains("[1e-15, 1e-3]") || err.contains("a finite number")),
            "{bad}: {err}"
        );
    }
}

#[test]
fn missing_file_lists_builtins() {
    let err = Scenario::load("no-such-scenario").unwrap_err().to_string();
    assert!(err.contains("pendulum") && err.contains("msd"), "{err}");
}
