//! The FMU importer: a conformance zoo of the project's FMU with every optional attribute and
//! element the FMI 2.0 and 3.0 XSDs allow (FMPy validates each), and every bad-FMU case with the
//! message a user can act on.

use std::path::Path;

use hil_tests::fmu::{assert_bad_fmu, fmu_parts, repack, scenario_with};
use hil_tests::{built_fmu, scratch_dir};

#[test]
fn corrupt_zip() {
    let dir = scratch_dir("corrupt");
    let fmu = dir.join("corrupt.fmu");
    std::fs::write(&fmu, b"PK\x03\x04 this is not a zip archive").unwrap();
    assert_bad_fmu(
        &scenario_with(&dir, &fmu, |t| t),
        &dir,
        &["cannot open FMU", "corrupt.fmu"],
    );
}

#[test]
fn zip_slip_entry_is_refused_and_nothing_escapes() {
    let dir = scratch_dir("zip-slip");
    let (xml, lib) = fmu_parts();
    let fmu = dir.join("slip.fmu");
    repack(
        &fmu,
        &[
            ("modelDescription.xml", xml.into_bytes()),
            ("binaries/linux64/pendulum_fmu.so", lib),
            (
                "../../../../../../tmp/hil-zip-slip-escaped",
                b"gotcha".to_vec(),
            ),
        ],
    );
    let _ = std::fs::remove_file("/tmp/hil-zip-slip-escaped");
    assert_bad_fmu(
        &scenario_with(&dir, &fmu, |t| t),
        &dir,
        &["cannot open FMU"],
    );
    assert!(
        !Path::new("/tmp/hil-zip-slip-escaped").exists(),
        "an entry escaped the extraction folder"
    );
}

#[test]
fn no_binary_for_this_platform() {
    let dir = scratch_dir("no-binary");
    let (xml, lib) = fmu_parts();
    let fmu = dir.join("win.fmu");
    repack(
        &fmu,
        &[
            ("modelDescription.xml", xml.into_bytes()),
            ("binaries/win64/pendulum_fmu.dll", lib),
        ],
    );
    assert_bad_fmu(
        &scenario_with(&dir, &fmu, |t| t),
        &dir,
        &["no binary for this platform", "linux64"],
    );
}

#[test]
fn a_model_exchange_only_fmu_runs_through_model_exchange_by_default() {
    let dir = scratch_dir("me-only");
    let (xml, lib) = fmu_parts();
    let me_only: String = xml
        .lines()
        .filter(|l| !l.trim_start().starts_with("<CoSimulation"))
        .map(|l| format!("{l}\n"))
        .collect();
    let fmu = dir.join("me.fmu");
    repack(
        &fmu,
        &[
            ("modelDescription.xml", me_only.into_bytes()),
            ("binaries/linux64/pendulum_fmu.so", lib),
        ],
    );
    hil_tests::fmu::lockstep_rows(&scenario_with(&dir, &fmu, |t| t), &dir.join("run"));
    let report = std::fs::read_to_string(dir.join("run/report.json")).unwrap();
    assert!(
        report.contains("FMI 2.0 Model Exchange (plant-sim RK4"),
        "{report}"
    );
}

#[test]
fn missing_or_wrong_causality_variables() {
    let dir = scratch_dir("variables");
    let fmu = built_fmu();
    let missing = scenario_with(&dir, &fmu, |t| {
        t.replace(
            r#"states = ["theta_dot", "theta"]"#,
            r#"states = ["theta_dot", "phi"]"#,
        )
    });
    assert_bad_fmu(&missing, &dir, &["variable `phi` does not exist"]);
    let wrong = scenario_with(&dir, &fmu, |t| {
        t.replace(r#"input = "u""#, r#"input = "theta""#)
    });
    assert_bad_fmu(
        &wrong,
        &dir,
        &["variable `theta`", "causality Output", "the input"],
    );
}

#[test]
fn failing_instantiate() {
    let dir = scratch_dir("instantiate");
    let (xml, lib) = fmu_parts();
    let token = pendulum_fmu_model::xml::token();
    let fmu = dir.join("guid.fmu");
    repack(
        &fmu,
        &[
            (
                "modelDescription.xml",
                xml.replace(&token, "{not-this-binary}").into_bytes(),
            ),
            ("binaries/linux64/pendulum_fmu.so", lib),
        ],
    );
    assert_bad_fmu(
        &scenario_with(&dir, &fmu, |t| t),
        &dir,
        &[
            "fmi2Instantiate failed",
            "the FMU logged",
            "does not match this binary",
        ],
    );
}

/// The project's FMU of `version` ("fmi2" or "fmi3"): its modelDescription.xml and library.
fn parts(version: &str) -> (String, Vec<u8>) {
    let fmu = built_fmu().with_file_name(format!("pendulum-{version}.fmu"));
    hil_tests::fmu::fmu_parts_of(&fmu)
}

/// `xml` with `what` put before the first `before`, which must be there.
fn insert_before(xml: &str, before: &str, what: &str) -> String {
    assert!(xml.contains(before), "no {before} in the description");
    xml.replacen(before, &format!("{what}{before}"), 1)
}

/// The optional root attributes, a display unit, and log categories before
/// `<DefaultExperiment>` (the same in both XSDs).
fn zoo_header(xml: &str) -> String {
    let xml = xml.replacen(
        "<fmiModelDescription ",
        "<fmiModelDescription author=\"a zoo\" copyright=\"none\" license=\"MIT\" version=\"1.2\" \
         generationDateAndTime=\"2026-12-15T12:00:00Z\" ",
        1,
    );
    let xml = with_attributes(
        &xml,
        "<Unit name=\"rad\"><BaseUnit rad=\"1\"/>",
        "",
        "<DisplayUnit name=\"deg\" factor=\"57.29577951308232\"/>",
    );
    insert_before(
        &xml,
        "  <DefaultExperiment",
        "  <LogCategories><Category name=\"logAll\" description=\"everything\"/></LogCategories>\n",
    )
}

/// `xml` with the text starting `start` given `attributes` in place of `after`.
fn with_attributes(xml: &str, start: &str, after: &str, attributes: &str) -> String {
    let from = format!("{start}{after}");
    assert!(xml.contains(&from), "no {from} in the description");
    xml.replacen(&from, &format!("{start}{attributes}"), 1)
}

const OUTPUT: &str = "causality=\"output\" variability=\"continuous\" initial=\"calculated\"";

/// Every optional attribute and element the FMI 2.0 XSD allows, in the XSD's order.
fn fmi2_zoo(xml: &str) -> String {
    let xml = zoo_header(xml);
    let xml = with_attributes(
        &xml,
        "<SimpleType name=\"Angle\"",
        "><Real unit=\"rad\"/>",
        " description=\"an angle\"><Real quantity=\"Angle\" unit=\"rad\" displayUnit=\"deg\"/>",
    );
    let xml = insert_before(
        &xml,
        "  <ModelVariables>",
        "  <VendorAnnotations><Tool name=\"zoo\"><Anything goes=\"here\"/></Tool></VendorAnnotations>\n",
    );
    let theta = "<ScalarVariable name=\"theta\" valueReference=\"0\" description=\"pendulum angle from upright\" ";
    let xml = with_attributes(
        &xml,
        theta,
        &format!("{OUTPUT}><Real declaredType=\"Angle\"/>"),
        &format!(
            "{OUTPUT}><Real declaredType=\"Angle\" unit=\"rad\" nominal=\"0.5\" \
             relativeQuantity=\"false\" unbounded=\"false\"/><Annotations><Tool name=\"zoo\"/></Annotations>"
        ),
    );
    with_attributes(
        &xml,
        "<ScalarVariable name=\"u\" valueReference=\"3\"",
        "",
        " canHandleMultipleSetPerTimeInstant=\"true\"",
    )
}

/// Every optional attribute and element the FMI 3.0 XSD allows, in the XSD's order.
fn fmi3_zoo(xml: &str) -> String {
    let xml = zoo_header(xml);
    let xml = insert_before(
        &xml,
        "  <LogCategories>",
        "  <TypeDefinitions><Float64Type name=\"Angle\" quantity=\"Angle\" unit=\"rad\" \
         displayUnit=\"deg\"/></TypeDefinitions>\n",
    );
    let theta =
        "<Float64 name=\"theta\" valueReference=\"0\" description=\"pendulum angle from upright\" ";
    let xml = with_attributes(
        &xml,
        theta,
        &format!("{OUTPUT} unit=\"rad\"/>"),
        &format!(
            "{OUTPUT} unit=\"rad\" declaredType=\"Angle\" quantity=\"Angle\" displayUnit=\"deg\" \
             relativeQuantity=\"false\" unbounded=\"false\" nominal=\"0.5\"><Annotations>\
             <Annotation type=\"zoo\"/></Annotations></Float64>"
        ),
    );
    insert_before(
        &xml,
        "</fmiModelDescription>",
        "  <Annotations><Annotation type=\"zoo\"><Anything goes=\"here\"/></Annotation></Annotations>\n",
    )
}

/// FMPy's `validate_fmu`: its problems, one per line (none: valid).
fn fmpy_problems(fmu: &Path) -> Vec<String> {
    let script = "import sys, fmpy.validation as v; print('\\n'.join(v.validate_fmu(sys.argv[1])))";
    let mut python = std::process::Command::new(hil_tests::venv_python());
    hil_tests::stdout_of(python.args(["-c", script]).arg(fmu))
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(String::from)
        .collect()
}

#[test]
fn every_optional_attribute_and_element_is_accepted_and_units_are_shown() {
    use hil_tests::fmu::{FMI2_LIBRARY, FMI3_LIBRARY};
    let zoo2 = fmi2_zoo as fn(&str) -> String;
    for (version, zoo, library) in [
        ("fmi2", zoo2, FMI2_LIBRARY),
        ("fmi3", fmi3_zoo, FMI3_LIBRARY),
    ] {
        let dir = scratch_dir(&format!("zoo-{version}"));
        let (xml, lib) = parts(version);
        let variant = zoo(&xml);
        assert_ne!(variant, xml);
        let fmu = dir.join(format!("zoo-{version}.fmu"));
        repack(
            &fmu,
            &[
                ("modelDescription.xml", variant.into_bytes()),
                (library, lib),
            ],
        );
        // FMPy is the judge: the variant is valid FMI.
        assert_eq!(fmpy_problems(&fmu), Vec::<String>::new(), "{version}");
        let scenario = scenario_with(&dir, &fmu, |t| t);
        let out = dir.join("run");
        let r = hil_tests::ok_json(&hil_tests::run_json(&scenario, "--lockstep", &out));
        assert_eq!(r["outcome"]["stabilized"], true, "{version}");
        let plant = r["plant"].as_str().unwrap();
        assert!(
            plant.contains("theta_dot [rad/s], theta [rad]"),
            "{version}: {plant}"
        );
    }
}

/// The FMU of `version` with `edit` applied to its description, and a scenario mapping it.
fn edited(
    dir: &Path,
    version: &str,
    edit: impl Fn(&str) -> String,
    scenario: impl Fn(String) -> String,
) -> std::path::PathBuf {
    let (xml, lib) = parts(version);
    let library = match version {
        "fmi2" => hil_tests::fmu::FMI2_LIBRARY,
        _ => hil_tests::fmu::FMI3_LIBRARY,
    };
    let fmu = dir.join(format!("edited-{version}.fmu"));
    repack(
        &fmu,
        &[
            ("modelDescription.xml", edit(&xml).into_bytes()),
            (library, lib),
        ],
    );
    scenario_with(dir, &fmu, scenario)
}

fn state_named(name: &'static str) -> impl Fn(String) -> String {
    move |t: String| {
        t.replace(
            r#"states = ["theta_dot", "theta"]"#,
            &format!(r#"states = ["theta_dot", "{name}"]"#),
        )
    }
}

#[test]
fn a_state_of_another_type_is_refused_not_read_through_a_shared_value_reference() {
    // FMI 2 value references are unique per type: Integer 0 is not Real 0 (theta).
    let dir = scratch_dir("typed-lookup");
    let integer = "<ScalarVariable name=\"count\" valueReference=\"0\" causality=\"output\" \
                   variability=\"discrete\" initial=\"calculated\"><Integer/></ScalarVariable>\n";
    let scenario = edited(
        &dir,
        "fmi2",
        |x| insert_before(x, "  </ModelVariables>", integer),
        state_named("count"),
    );
    assert_bad_fmu(
        &scenario,
        &dir,
        &[
            "variable `count`",
            "is an Integer variable",
            "must be a Real",
        ],
    );
}

#[test]
fn an_array_mapped_as_a_state_is_refused_naming_it() {
    let dir = scratch_dir("array-state");
    let array = "<Float64 name=\"arr\" valueReference=\"30\" causality=\"output\" \
                 variability=\"continuous\" initial=\"calculated\"><Dimension start=\"2\"/>\
                 </Float64>\n";
    let scenario = edited(
        &dir,
        "fmi3",
        |x| insert_before(x, "  </ModelVariables>", array),
        state_named("arr"),
    );
    assert_bad_fmu(
        &scenario,
        &dir,
        &["variable `arr`", "is an array (Float64)", "scalar Float64"],
    );
}

#[test]
fn a_scheduled_execution_fmu_is_refused_by_its_name() {
    let dir = scratch_dir("scheduled");
    let scheduled = |x: &str| {
        x.lines()
            .filter(|l| !l.trim_start().starts_with("<ModelExchange"))
            .map(|l| match l.trim_start().starts_with("<CoSimulation") {
                true => r#"  <ScheduledExecution modelIdentifier="pendulum_fmu"/>"#.to_owned(),
                false => l.to_owned(),
            })
            .collect::<Vec<_>>()
            .join("\n")
    };
    let scenario = edited(&dir, "fmi3", scheduled, |t| t);
    assert_bad_fmu(
        &scenario,
        &dir,
        &["no Co-Simulation interface (Scheduled Execution only)"],
    );
}

/// The `fnn-hil-fmu-*` folders in `temp`.
fn unpacked_in(temp: &Path) -> Vec<std::path::PathBuf> {
    std::fs::read_dir(temp)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with("fnn-hil-fmu-")
        })
        .collect()
}

#[test]
fn a_killed_plant_sims_fmu_folder_is_removed_by_the_next_one() {
    built_fmu();
    let dir = scratch_dir("stale-unpack");
    let temp = dir.join("tmp");
    std::fs::create_dir_all(&temp).unwrap();
    // A plant that waits for a controller that never comes, with its FMU unpacked.
    let mut plant = std::process::Command::new(hil_tests::bin("plant-sim"))
        .args([
            "pendulum-fmu",
            "--run-id",
            "stale-unpack",
            "--startup-timeout",
            "30",
        ])
        .arg("--out")
        .arg(dir.join("out"))
        .env("TMPDIR", &temp)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let started = std::time::Instant::now();
    while unpacked_in(&temp).is_empty() {
        assert!(
            started.elapsed().as_secs() < 20,
            "the plant never unpacked its FMU"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    plant.kill().unwrap();
    plant.wait().unwrap();
    let left = unpacked_in(&temp);
    assert_eq!(left.len(), 1, "{left:?}");
    // The next plant-sim, even one that refuses its scenario, clears it.
    let scenario = scenario_with(&dir, &dir.join("missing.fmu"), |t| t);
    let out = std::process::Command::new(hil_tests::bin("plant-sim"))
        .arg(&scenario)
        .args(["--run-id", "stale-unpack-2", "--out"])
        .arg(dir.join("out2"))
        .env("TMPDIR", &temp)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(unpacked_in(&temp), Vec::<std::path::PathBuf>::new());
}

#[test]
fn run_initial_state_that_the_fmu_cannot_take_is_refused_not_ignored() {
    let dir = scratch_dir("start-state");
    let unmapped = |t: String| {
        t.replace(
            "initial_state = [\"theta_dot_start\", \"theta_start\"]\n",
            "",
        )
    };
    let scenario = scenario_with(&dir, &built_fmu(), unmapped);
    assert_bad_fmu(
        &scenario,
        &dir,
        &[
            "starts in [0.0, 0.0] by its own start values",
            "not in run.initial_state [-2.0, 0.17]",
            "plant.initial_state",
        ],
    );
    // Where the FMU starts by itself, the run may start too.
    let at_start = |t: String| {
        unmapped(t).replace("initial_state = [-2.0, 0.17]", "initial_state = [0.0, 0.0]")
    };
    let scenario = scenario_with(&dir, &built_fmu(), at_start);
    let out = dir.join("run");
    let result = hil_tests::run_hil(&[
        "run",
        scenario.to_str().unwrap(),
        "--lockstep",
        "--duration",
        "2",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let r = hil_tests::ok_json(&result);
    assert_eq!(r["plant_exit"], "completed");
}

#[test]
fn open_loop_rows_read_a_feedthrough_output_with_their_own_input_applied() {
    // θ̈ = a sin θ − c θ̇ + b u depends directly on u: mapped as a state, row k must show it at
    // u(t_k), and its finite-difference derivative must come from the same readings.
    let dir = scratch_dir("feedthrough");
    let scenario = dir.join("feedthrough.toml");
    std::fs::write(
        &scenario,
        format!(
            "name = \"feedthrough\"\n[plant]\nmodel = \"fmu\"\npath = \"{}\"\n\
             states = [\"theta_ddot\"]\nderivatives = [\"\"]\ninput = \"u\"\n\
             initial_state = [\"theta_start\"]\ntwin = \"pendulum\"\n[plant.parameters]\na = 0.0\nb = 2.0\n\
             [run]\nperiod_s = 0.001\nduration_s = 0.01\ninitial_state = [0.1]\n\
             [open_loop]\nsignal = \"step\"\noffset = 0.75\namplitude = 0.5\nat_s = 0.005\n",
            built_fmu().display()
        ),
    )
    .unwrap();
    let out = dir.join("run");
    let result = hil_tests::run_hil(&[
        "run",
        scenario.to_str().unwrap(),
        "--open-loop",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    hil_tests::ok_json(&result);
    let text = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 11);
    // Columns: t, theta_ddot, d_theta_ddot, u. With a = 0 and no friction θ̈ = b u exactly.
    assert_eq!(rows[0][3], 0.75);
    assert_eq!(
        rows[0][1],
        2.0 * 0.75,
        "row 0 read before u(0) was applied: {:?}",
        rows[0]
    );
    for w in rows.windows(2) {
        assert_eq!(w[1][1], 2.0 * w[1][3], "{:?}", w[1]);
        let fd = (w[1][1] - w[0][1]) / (w[1][0] - w[0][0]);
        assert!(
            (w[1][2] - fd).abs() <= 1e-9 * fd.abs().max(1.0),
            "{:?} after {:?}",
            w[1],
            w[0]
        );
    }
}

#[test]
fn model_exchange_fmus_integrated_by_plant_sim_match_the_native_plant_bit_for_bit() {
    built_fmu();
    let dir = scratch_dir("model-exchange");
    for (version, substeps) in [("fmi2", 1), ("fmi2", 3), ("fmi3", 1), ("fmi3", 3)] {
        let at = |t: String| t.replace("substeps = 1", &format!("substeps = {substeps}"));
        let fmu = built_fmu().with_file_name(format!("pendulum-{version}.fmu"));
        let me = scenario_with(&dir, &fmu, |t| {
            let model_exchange = "input = \"u\"\ninterface = \"model-exchange\"";
            at(t).replace("input = \"u\"", model_exchange)
        });
        let run = dir.join(format!("me-{version}-{substeps}"));
        let me_rows = hil_tests::fmu::lockstep_rows(&me, &run);
        let native = dir.join("native.toml");
        std::fs::write(&native, at(hil_tests::builtin_text("pendulum"))).unwrap();
        let native_run = dir.join(format!("native-{version}-{substeps}"));
        let native_rows = hil_tests::fmu::lockstep_rows(&native, &native_run);
        assert_eq!(me_rows.len(), 3001);
        assert_eq!(me_rows, native_rows, "{version}, {substeps} sub-step(s)");
        let report = std::fs::read_to_string(run.join("report.json")).unwrap();
        let fmi = if version == "fmi2" {
            "FMI 2.0"
        } else {
            "FMI 3.0"
        };
        let said = format!(
            "{fmi} Model Exchange (plant-sim RK4, {substeps} sub-step(s) per period, 3 event \
             indicator(s))"
        );
        assert!(report.contains(&said), "{report}");
    }
}

#[test]
fn model_exchange_fmus_the_importer_cannot_integrate_are_refused() {
    let dir = scratch_dir("model-exchange-refused");
    let me = |t: String| {
        t.replace(
            "input = \"u\"",
            "input = \"u\"\ninterface = \"model-exchange\"",
        )
    };
    let events = edited(
        &dir,
        "fmi2",
        |x| {
            x.replace(
                "numberOfEventIndicators=\"3\"",
                "numberOfEventIndicators=\"17\"",
            )
        },
        me,
    );
    assert_bad_fmu(
        &events,
        &dir,
        &["17 event indicators, more than the 16 plant-sim locates"],
    );
    let cs_only = |x: &str| {
        x.lines()
            .filter(|l| !l.trim_start().starts_with("<ModelExchange"))
            .map(|l| format!("{l}\n"))
            .collect::<String>()
    };
    let fmi3 = edited(&dir, "fmi3", cs_only, me);
    assert_bad_fmu(&fmi3, &dir, &["has no Model Exchange interface"]);
}

#[test]
fn fmi3_float32_states_derivatives_and_input_are_converted_and_balance_the_pendulum() {
    // The test-only FMU answers fmi3Get/SetFloat32 for its variables; its description here
    // declares the mapped states, derivative and input Float32.
    let faulty = hil_tests::faulty_fmu().with_file_name("pendulum-faulty-fmi3.fmu");
    let dir = scratch_dir("float32");
    let fmu = dir.join("float32.fmu");
    let as_float32 = |xml: &str| {
        ["theta", "theta_dot", "theta_ddot", "u"]
            .iter()
            .fold(xml.to_owned(), |x, name| {
                x.replace(
                    &format!(r#"<Float64 name="{name}" "#),
                    &format!(r#"<Float32 name="{name}" "#),
                )
            })
    };
    hil_tests::fmu::with_description(&faulty, &fmu, as_float32);
    let run = |fmu: &Path, out: &str| {
        let scenario = scenario_with(&dir, fmu, |t| t);
        let r = hil_tests::ok_json(&hil_tests::run_json(
            &scenario,
            "--lockstep",
            &dir.join(out),
        ));
        let rows = hil_tests::hil_rows(&dir.join(out).join("trajectory.csv"));
        (r, rows)
    };
    let (r32, rows32) = run(&fmu, "float32");
    assert_eq!(r32["outcome"]["stabilized"], true, "{r32}");
    let (_, rows64) = run(&faulty, "float64");
    assert_eq!(rows32.len(), rows64.len());
    // θ read as f32: the same loop to f32's precision, not bit for bit.
    let worst = rows32
        .iter()
        .zip(&rows64)
        .map(|(a, b)| (a[2] - b[2]).abs())
        .fold(0.0, f64::max);
    assert!(worst > 0.0 && worst < 1e-5, "θ apart by {worst:e}");
    assert!(
        rows32.iter().all(|r| r[2] == f64::from(r[2] as f32)),
        "θ came as an f32"
    );
}
