//! A run's recordings in the tools users already open, read back by those tools' own readers
//! from PyPI: `hil export --mcap` by the `mcap` package, value for value against
//! trajectory.csv; `hil check --junit` by `junitparser`, for a passing, a failing and an
//! unusable run; and the Markdown summary `GITHUB_STEP_SUMMARY` receives.

use std::path::Path;

use hil_tests::{run_hil, run_real_time, scratch_dir, venv_python};

/// Reads FILE.mcap with the `mcap` package and compares every message with trajectory.csv.
const MCAP_CHECK: &str = r#"
import json, math, sys
from mcap.reader import make_reader
mcap_path, csv_path = sys.argv[1], sys.argv[2]
lines = open(csv_path).read().splitlines()
header = lines[1].split(",")
rows = [[float(v) for v in line.split(",")] for line in lines[2:]]
def value(v):
    return math.nan if v is None else float(v)
def same(a, b):
    return (math.isnan(a) and math.isnan(b)) or a == b
counts, compared, mismatches, encodings, events = {}, 0, [], {}, []
with open(mcap_path, "rb") as f:
    reader = make_reader(f)
    summary = reader.get_summary()
    for ch in summary.channels.values():
        encodings[ch.topic] = [ch.message_encoding, summary.schemas[ch.schema_id].encoding]
    for schema, channel, message in reader.iter_messages():
        topic = channel.topic
        data = json.loads(message.data)
        n = counts.get(topic, 0)
        counts[topic] = n + 1
        if topic == "/events":
            events.append(data["kind"])
            continue
        if topic == "/report":
            report_run_id = data["run_id"]
            continue
        row = rows[n]
        if message.log_time != round(row[0] * 1e9):
            mismatches.append([topic, n, "log_time", message.log_time])
        for key, v in data.items():
            compared += 1
            if not same(value(v), row[header.index(key)]):
                mismatches.append([topic, n, key, v, row[header.index(key)]])
        json.dumps(schema.data.decode())
print(json.dumps({"counts": counts, "compared": compared, "mismatches": mismatches[:5],
                  "encodings": encodings, "events": events, "rows": len(rows),
                  "columns": header, "report_run_id": report_run_id}))
"#;

/// Parses a JUnit file with `junitparser`: each case's name, result and message.
const JUNIT_CHECK: &str = r#"
import json, sys
from junitparser import JUnitXml, Failure, Error
xml = JUnitXml.fromfile(sys.argv[1])
cases = []
for suite in xml:
    for case in suite:
        kinds = [type(r).__name__ for r in case.result]
        messages = [r.message for r in case.result]
        cases.append({"name": case.name, "results": kinds, "messages": messages})
print(json.dumps({"tests": xml.tests, "failures": xml.failures, "errors": xml.errors, "cases": cases}))
"#;

fn python(script: &str, args: &[&Path]) -> serde_json::Value {
    let out = std::process::Command::new(venv_python())
        .arg("-c")
        .arg(script)
        .args(args)
        .output()
        .expect("run the venv's python");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn an_mcap_export_read_back_by_the_python_reader_equals_trajectory_csv_value_for_value() {
    let dir = scratch_dir("export-mcap");
    let run = dir.join("run");
    // A swap and a sensor: the events channel and a measured column.
    run_real_time(&[
        "run",
        "rig",
        "--duration",
        "3",
        "--swap-at",
        "1.5",
        "--swap-to",
        "rig-fmu",
        "--out",
        run.to_str().unwrap(),
    ]);
    let file = dir.join("run.mcap");
    let result = run_hil(&[
        "export",
        run.to_str().unwrap(),
        "--mcap",
        file.to_str().unwrap(),
    ]);
    assert_eq!(result.status.code(), Some(0), "{result:?}");
    let read = python(MCAP_CHECK, &[&file, &run.join("trajectory.csv")]);
    let rows = read["rows"].as_u64().unwrap();
    assert!(rows > 2000, "{read}");
    assert_eq!(read["mismatches"], serde_json::json!([]), "{read}");
    for topic in ["/states", "/commands", "/latency", "/misses"] {
        assert_eq!(
            read["counts"][topic].as_u64(),
            Some(rows),
            "{topic}: {read}"
        );
        assert_eq!(
            read["encodings"][topic],
            serde_json::json!(["json", "jsonschema"])
        );
    }
    // Every column of every row was compared once, t in each of the four groups.
    let columns = read["columns"].as_array().unwrap().len() as u64;
    assert_eq!(
        read["compared"].as_u64(),
        Some(rows * (columns + 3)),
        "{read}"
    );
    assert!(read["columns"]
        .as_array()
        .unwrap()
        .iter()
        .any(|c| c.as_str().unwrap().ends_with("_measured")));
    let events: Vec<&str> = read["events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e.as_str().unwrap())
        .collect();
    assert!(
        events.contains(&"swap") && events.last() == Some(&"end"),
        "{events:?}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("report.json")).unwrap()).unwrap();
    assert_eq!(read["report_run_id"], report["run_id"]);
    // An existing file is kept unless --overwrite; a folder that is not a run's is refused.
    let again = run_hil(&[
        "export",
        run.to_str().unwrap(),
        "--mcap",
        file.to_str().unwrap(),
    ]);
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("--overwrite"));
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let refused = run_hil(&[
        "export",
        empty.to_str().unwrap(),
        "--mcap",
        dir.join("x.mcap").to_str().unwrap(),
    ]);
    assert_eq!(refused.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&refused.stderr).contains("not a run folder"));
    assert!(!dir.join("x.mcap").exists());
}

#[test]
#[allow(
    clippy::too_many_lines,
    reason = "an end-to-end scenario read top to bottom: each step's assertion beside the step"
)]
fn junit_files_of_a_passing_a_failing_and_an_unusable_run_parse_with_junitparser() {
    let dir = scratch_dir("export-junit");
    let run = dir.join("run");
    run_real_time(&[
        "run",
        "pendulum",
        "--duration",
        "6",
        "--out",
        run.to_str().unwrap(),
    ]);
    let summary = dir.join("summary.md");
    let check = |label: &str, extra: &[&str]| {
        let file = dir.join(format!("{label}.xml"));
        let mut args = vec![
            "check",
            run.to_str().unwrap(),
            "--junit",
            file.to_str().unwrap(),
        ];
        args.extend(extra);
        let result = std::process::Command::new(hil_tests::hil_bin())
            .args(&args)
            .env("GITHUB_STEP_SUMMARY", &summary)
            .output()
            .unwrap();
        (result.status.code(), python(JUNIT_CHECK, &[&file]))
    };
    let (code, passing) = check("pass", &["--max-fraction", "1e6", "--max-open-loop", "0.5"]);
    assert_eq!(code, Some(0), "{passing}");
    assert_eq!(
        (passing["failures"].as_u64(), passing["errors"].as_u64()),
        (Some(0), Some(0))
    );
    let names: Vec<&str> = passing["cases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    for gate in [
        "completed",
        "outcome",
        "budget-fraction",
        "budget-source",
        "misses",
        "host",
        "rejected",
        "open-loop",
        "controller",
        "recordings",
    ] {
        assert!(names.contains(&gate), "{gate}: {names:?}");
    }
    assert_eq!(passing["tests"].as_u64(), Some(names.len() as u64));
    let (code, failing) = check(
        "fail",
        &[
            "--max-fraction",
            "1e-6",
            "--max-misses",
            "0",
            "--max-open-loop",
            "0.5",
        ],
    );
    assert_eq!(code, Some(1), "{failing}");
    let failed: Vec<&serde_json::Value> = failing["cases"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["results"] == serde_json::json!(["Failure"]))
        .collect();
    let budget = failed
        .iter()
        .find(|c| c["name"] == "budget-fraction")
        .expect("budget-fraction failed");
    assert!(
        budget["messages"][0]
            .as_str()
            .unwrap()
            .contains("above --max-fraction 0.000001"),
        "{budget}"
    );
    assert_eq!(failing["failures"].as_u64(), Some(failed.len() as u64));
    // A folder that cannot be judged: exit 2 and one erroring case that says why.
    std::fs::write(run.join("plant.json"), "{").unwrap();
    let (code, error) = check("error", &[]);
    assert_eq!(code, Some(2));
    assert_eq!(error["errors"].as_u64(), Some(1), "{error}");
    assert!(
        error["cases"][0]["messages"][0]
            .as_str()
            .unwrap()
            .contains("plant.json"),
        "{error}"
    );
    let text = std::fs::read_to_string(&summary).unwrap();
    assert!(
        text.contains("### fnn-hil pendulum: PASS") && text.contains("### fnn-hil pendulum: FAIL"),
        "{text}"
    );
    assert!(
        text.contains("| budget-fraction | **FAIL**: consumed delay"),
        "{text}"
    );
}
