//! Forged run folders (issue 27) against `hil check`: each forgery is refused (exit 2) or judged
//! on the raw data (exit 1) without a key, and every one, even those consistent enough to pass
//! a keyless check, is refused with the key of `hil run --sign-key`.

use std::path::{Path, PathBuf};

use hil_tests::{run_hil, scratch_dir};
use serde_json::Value;

fn read(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn write(path: &Path, value: &Value) {
    std::fs::write(path, serde_json::to_string_pretty(value).unwrap()).unwrap();
}

/// A signed lock-step run of the pendulum with `extra` flags.
fn signed_run(dir: &Path, name: &str, key: &Path, extra: &[&str]) -> PathBuf {
    let out = dir.join(name);
    let mut args = vec!["run", "pendulum", "--lockstep", "--duration", "5"];
    args.extend_from_slice(extra);
    args.extend([
        "--sign-key",
        key.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let result = run_hil(&args);
    assert!(matches!(result.status.code(), Some(0 | 1)), "{result:?}");
    assert!(out.join("signature.json").is_file());
    out
}

fn copy_of(run: &Path, to: &Path) -> PathBuf {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(run).unwrap() {
        let entry = entry.unwrap();
        std::fs::copy(entry.path(), to.join(entry.file_name())).unwrap();
    }
    to.to_path_buf()
}

/// The report's derived figures recomputed from its raw ones, as a careful forger would
/// (lock-step: compute p99.9 + link p50; docs/concepts.md).
fn recompute(r: &mut Value) {
    let ns = |k: &str, p: &str| r["latency_ns"][k][p].as_f64().unwrap() * 1e-9;
    let counted = ns("compute", "p999") + ns("transport", "p50");
    let worst = ns("compute", "max") + ns("transport", "p50");
    let h = r["period_s"].as_f64().unwrap();
    let inject = r["inject_delay_s"].as_f64().unwrap();
    let b = &r["budget"];
    let simulated = b["simulated_max_delay_s"].as_f64().unwrap_or(f64::INFINITY) + h / 2.0;
    let allowed = b["analytic_delay_margin_s"]
        .as_f64()
        .unwrap()
        .min(simulated);
    let consumed = h / 2.0 + inject + counted;
    r["transport_delay_s"] = counted.into();
    r["consumed_delay_s"] = consumed.into();
    r["budget"]["allowed_delay_s"] = allowed.into();
    r["consumed_fraction"] = (consumed / allowed).into();
    r["consumed_fraction_worst"] = ((h / 2.0 + inject + worst) / allowed).into();
    r["remaining_margin_s"] = (allowed - consumed).into();
    r["pass"] = true.into();
    r["reasons"] = serde_json::json!([]);
}

fn lines(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(str::to_owned)
        .collect()
}

fn write_lines(path: &Path, lines: &[String]) {
    std::fs::write(path, lines.join("\n") + "\n").unwrap();
}

/// Which signed run a forgery starts from.
#[derive(Clone, Copy)]
enum Base {
    Passing,
    Failing,
}

type Forgery = (&'static str, Base, Option<i32>, Box<dyn Fn(&Path, &Path)>);

/// Each forgery: its name, what a keyless check must give (None: only the key catches it), and
/// how it edits a copy of its base folder (the copy, the passing run).
#[allow(
    clippy::too_many_lines,
    reason = "an end-to-end scenario read top to bottom: each step's assertion beside the step"
)]
fn forgeries() -> Vec<Forgery> {
    let report = |d: &Path| d.join("report.json");
    let csv = |d: &Path| d.join("trajectory.csv");
    vec![
        (
            "a failing run's pass flag set",
            Base::Failing,
            Some(1),
            Box::new(move |d, _| {
                let mut r = read(&report(d));
                r["pass"] = true.into();
                r["reasons"] = serde_json::json!([]);
                write(&report(d), &r);
            }),
        ),
        (
            "a failing run's figures recomputed without its injected delay",
            Base::Failing,
            Some(2),
            Box::new(move |d, _| {
                let mut r = read(&report(d));
                r["inject_delay_s"] = 0.0.into();
                recompute(&mut r);
                write(&report(d), &r);
            }),
        ),
        (
            "the same with plant.json and its config rewritten too",
            Base::Failing,
            None,
            Box::new(move |d, _| {
                let mut r = read(&report(d));
                r["inject_delay_s"] = 0.0.into();
                recompute(&mut r);
                write(&report(d), &r);
                for file in ["plant.json", "plant-config.json"] {
                    let mut p = read(&d.join(file));
                    if p.get("inject_delay_s").is_some() {
                        p["inject_delay_s"] = 0.0.into();
                    }
                    write(&d.join(file), &p);
                }
            }),
        ),
        (
            "a passing run's report moved into a failing run's folder",
            Base::Failing,
            Some(2),
            Box::new(move |d, pass| {
                std::fs::copy(report(pass), report(d)).unwrap();
            }),
        ),
        (
            "a passing run's report and plant.json moved in",
            Base::Failing,
            Some(2),
            Box::new(move |d, pass| {
                std::fs::copy(report(pass), report(d)).unwrap();
                std::fs::copy(pass.join("plant.json"), d.join("plant.json")).unwrap();
            }),
        ),
        (
            "trajectory.csv truncated",
            Base::Passing,
            Some(2),
            Box::new(move |d, _| {
                let l = lines(&csv(d));
                write_lines(&csv(d), &l[..l.len() - 300]);
            }),
        ),
        (
            "a row duplicated",
            Base::Passing,
            Some(2),
            Box::new(move |d, _| {
                let mut l = lines(&csv(d));
                let row = l[500].clone();
                l.insert(500, row);
                write_lines(&csv(d), &l);
            }),
        ),
        (
            "two rows swapped",
            Base::Passing,
            Some(2),
            Box::new(move |d, _| {
                let mut l = lines(&csv(d));
                l.swap(400, 401);
                write_lines(&csv(d), &l);
            }),
        ),
        (
            "the raw rows deleted",
            Base::Passing,
            Some(2),
            Box::new(move |d, _| {
                std::fs::remove_file(csv(d)).unwrap();
            }),
        ),
        (
            "a p99.9 the rows do not give",
            Base::Passing,
            Some(2),
            Box::new(move |d, _| {
                let mut r = read(&report(d));
                r["latency_ns"]["compute"]["p999"] = 1.into();
                recompute(&mut r);
                write(&report(d), &r);
            }),
        ),
        (
            "late commands changed",
            Base::Passing,
            Some(2),
            Box::new(move |d, _| {
                let mut r = read(&report(d));
                r["late_commands"] = 7.into();
                write(&report(d), &r);
            }),
        ),
        (
            "lock-step relabelled real time",
            Base::Passing,
            Some(2),
            Box::new(move |d, _| {
                let mut r = read(&report(d));
                r["mode"] = "real-time".into();
                write(&report(d), &r);
            }),
        ),
        (
            "a raised max_fraction in the report",
            Base::Failing,
            Some(1),
            Box::new(move |d, _| {
                let mut r = read(&report(d));
                r["limits"]["max_fraction"] = 1e9.into();
                r["pass"] = true.into();
                write(&report(d), &r);
            }),
        ),
        (
            "an interrupted plant relabelled completed",
            Base::Passing,
            Some(2),
            Box::new(move |d, _| {
                let mut p = read(&d.join("plant.json"));
                p["exit"] = "interrupted".into();
                write(&d.join("plant.json"), &p);
            }),
        ),
        (
            "a completed run cut short consistently",
            Base::Passing,
            Some(2),
            Box::new(move |d, _| {
                let l = lines(&csv(d));
                let keep = l.len() - 500;
                write_lines(&csv(d), &l[..keep]);
                let n = (keep - 2) as u64;
                for file in ["report.json", "plant.json"] {
                    let mut v = read(&d.join(file));
                    v["samples"] = n.into();
                    v["answered"] = n.into();
                    write(&d.join(file), &v);
                }
            }),
        ),
        (
            "the budget raised consistently",
            Base::Failing,
            None,
            Box::new(move |d, _| {
                let mut r = read(&report(d));
                r["budget"]["analytic_delay_margin_s"] = 1.0.into();
                r["budget"]["simulated_max_delay_s"] = 1.0.into();
                recompute(&mut r);
                write(&report(d), &r);
            }),
        ),
        (
            "a plot replaced",
            Base::Passing,
            None,
            Box::new(move |d, _| {
                std::fs::write(d.join("budget.svg"), "<svg/>").unwrap();
            }),
        ),
        (
            "a file added",
            Base::Passing,
            None,
            Box::new(move |d, _| {
                std::fs::write(d.join("notes.txt"), "all good").unwrap();
            }),
        ),
        (
            "the signature deleted",
            Base::Passing,
            None,
            Box::new(move |d, _| {
                std::fs::remove_file(d.join("signature.json")).unwrap();
            }),
        ),
        (
            "the HMAC rewritten",
            Base::Passing,
            None,
            Box::new(move |d, _| {
                let mut s = read(&d.join("signature.json"));
                s["hmac"] = "00".repeat(32).into();
                write(&d.join("signature.json"), &s);
            }),
        ),
    ]
}

#[test]
fn every_forgery_is_refused_or_judged_and_the_key_refuses_them_all() {
    let dir = scratch_dir("forgeries");
    let key = dir.join("ci.key");
    std::fs::write(&key, "the CI job's secret, 32 bytes ok").unwrap();
    let pass = signed_run(&dir, "pass", &key, &[]);
    let fail = signed_run(&dir, "fail", &key, &["--inject-delay", "0.03"]);
    let check = |d: &Path, with_key: bool| {
        let mut args = vec!["check", d.to_str().unwrap()];
        if with_key {
            args.extend(["--key", key.to_str().unwrap()]);
        }
        let out = run_hil(&args);
        let text = String::from_utf8_lossy(&out.stdout).into_owned()
            + &String::from_utf8_lossy(&out.stderr);
        (out.status.code(), text)
    };
    assert_eq!(check(&pass, true).0, Some(0), "{}", check(&pass, true).1);
    assert_eq!(check(&fail, true).0, Some(1), "{}", check(&fail, true).1);
    let mut key_only = Vec::new();
    for (i, (name, base, keyless, forge)) in forgeries().into_iter().enumerate() {
        let base = match base {
            Base::Failing => &fail,
            Base::Passing => &pass,
        };
        let copy = copy_of(base, &dir.join(format!("forged-{i}")));
        forge(&copy, &pass);
        let (code, text) = check(&copy, false);
        match keyless {
            Some(expected) => assert_eq!(code, Some(expected), "{name}: {text}"),
            None => key_only.push(format!("{name}: keyless check {code:?}")),
        }
        let (code, text) = check(&copy, true);
        assert_eq!(code, Some(2), "{name} with the key: {text}");
        assert!(
            text.contains("signature") || text.contains("signed"),
            "{name}: {text}"
        );
    }
    eprintln!("caught by the key alone: {key_only:#?}");
}
