//! `hil export RUN_DIR --mcap FILE` (docs/run-folder.md#mcap): a run folder as an MCAP file that
//! Foxglove, the MCAP CLI and the MCAP readers open. One JSON channel per signal group of
//! trajectory.csv ([`GROUPS`]), each message one sample with `t` and the group's columns, plus
//! `/events` (swap, FMU events, hand-over, loss, the end) and `/report` (report.json). Every
//! channel has a JSON Schema. Log times are the samples' run times in ns. Values are the rows'
//! exactly; JSON has no NaN or infinity, so NaN is `null` and ±∞ the strings `"inf"`, `"-inf"`.

use std::collections::BTreeMap;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use hil_common::exit;
use serde_json::{json, Map, Value};

use crate::recorded;
use crate::report::Report;

/// The signal groups: topic, and which trajectory columns it carries.
pub const GROUPS: [(&str, Group); 4] = [
    ("/states", Group::States),
    ("/commands", Group::Commands),
    ("/latency", Group::Latency),
    ("/misses", Group::Misses),
];

/// A signal group of trajectory.csv's columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Group {
    /// The states, their references and the sensor's reading.
    States,
    /// `u_applied`, `u_command`.
    Commands,
    /// `latency_ns`, `compute_ns`, `jitter_ns`, `delay_ns`.
    Latency,
    /// `missed`, `late`, `rejected`, `held`, `published_late`.
    Misses,
}

impl Group {
    /// The group a column belongs to (`t` is in every one).
    pub fn of(column: &str) -> Group {
        match column {
            "u_applied" | "u_command" => Group::Commands,
            "latency_ns" | "compute_ns" | "jitter_ns" | "delay_ns" => Group::Latency,
            "missed" | "late" | "rejected" | "held" | "published_late" => Group::Misses,
            _ => Group::States,
        }
    }
}

/// Why an export failed.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The run folder or the target is unusable (exit 2).
    #[error("{0}")]
    BadInput(String),
    /// The MCAP file could not be written (exit 3).
    #[error("cannot write {path}: {message}")]
    Write {
        /// The file.
        path: String,
        /// What failed.
        message: String,
    },
}

impl ExportError {
    /// The documented exit code.
    pub fn exit_code(&self) -> u8 {
        match self {
            ExportError::BadInput(_) => exit::BAD_INPUT,
            ExportError::Write { .. } => exit::IO,
        }
    }
}

/// What an export wrote.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Exported {
    /// The MCAP file.
    pub file: PathBuf,
    /// Samples (messages per signal group).
    pub samples: u64,
    /// Messages per topic.
    pub messages: BTreeMap<String, u64>,
}

/// A number as JSON: NaN is null, ±∞ a string.
fn number(v: f64) -> Value {
    match v {
        v if v.is_nan() => Value::Null,
        f64::INFINITY => Value::from("inf"),
        f64::NEG_INFINITY => Value::from("-inf"),
        v => json!(v),
    }
}

/// The JSON Schema of a group's messages.
fn schema(title: &str, columns: &[&str]) -> Vec<u8> {
    let number = json!({"type": ["number", "null", "string"]});
    let properties: Map<String, Value> = columns
        .iter()
        .map(|c| (c.to_string(), number.clone()))
        .collect();
    let schema = json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "description": "one sample of a fnn-hil run (trajectory.csv); null is NaN",
        "type": "object",
        "properties": properties,
        "required": columns,
    });
    serde_json::to_vec(&schema).expect("schema serializes")
}

fn event(t: f64, kind: &str, detail: String) -> (f64, Value) {
    (t, json!({"t": number(t), "kind": kind, "detail": detail}))
}

/// The run's events, in time order: the swap, FMU events, the hand-over, a loss, the end.
fn events(report: &Report) -> Vec<(f64, Value)> {
    let mut all = Vec::new();
    if let Some(s) = &report.swap {
        all.push(event(s.at_s, "swap", format!("to {} ({})", s.to, s.plant)));
    }
    if let Some(log) = &report.fmu_events {
        for &t in &log.state_event_times_s {
            all.push(event(t, "fmu-state-event", String::new()));
        }
        for &t in &log.time_event_times_s {
            all.push(event(t, "fmu-time-event", String::new()));
        }
    }
    if let Some(t) = report.handover_s {
        all.push(event(t, "stage-handover", "stage 2 took over".into()));
    }
    if let Some(t) = report.lost_at_s {
        all.push(event(
            t,
            "controller-lost",
            format!("{:?}", report.plant_exit),
        ));
    }
    let failure = report.failure.clone().unwrap_or_default();
    let end = format!("{:?}: {}", report.plant_exit, failure);
    all.push(event(
        report.duration_s,
        "end",
        end.trim_end_matches(": ").into(),
    ));
    all.sort_by(|a, b| a.0.total_cmp(&b.0));
    all
}

fn log_time(t: f64) -> u64 {
    match t.is_finite() && t > 0.0 {
        true => (t * 1e9).round() as u64,
        false => 0,
    }
}

/// Writes `dir`'s run as MCAP to `file` (atomically; an existing file only with `overwrite`).
pub fn mcap(dir: &Path, file: &Path, overwrite: bool) -> Result<Exported, ExportError> {
    let bad = |m: String| ExportError::BadInput(m);
    if file.exists() && !overwrite {
        return Err(bad(format!(
            "{} exists: give --overwrite to replace it",
            file.display()
        )));
    }
    let report_path = dir.join("report.json");
    let text = std::fs::read_to_string(&report_path)
        .map_err(|e| bad(format!("{}: {e}: not a run folder", report_path.display())))?;
    let report: Report = serde_json::from_str(&text)
        .map_err(|e| bad(format!("{}: not a run report: {e}", report_path.display())))?;
    let csv = dir.join("trajectory.csv");
    recorded::check_run_id(&csv, &report.run_id).map_err(|e| bad(e.to_string()))?;
    let shown = file.display().to_string();
    let write_error = |e: &dyn std::fmt::Display| ExportError::Write {
        path: shown.clone(),
        message: e.to_string(),
    };
    let temp = file.with_extension("mcap.partial");
    let out = std::fs::File::create(&temp).map_err(|e| write_error(&e))?;
    let written = write_mcap(out, &report, &text, &csv).map_err(|e| match e {
        Failed::Read(m) => bad(m),
        Failed::Write(m) => write_error(&m),
    });
    match written {
        Ok((samples, messages)) => {
            std::fs::rename(&temp, file).map_err(|e| write_error(&e))?;
            Ok(Exported {
                file: file.to_path_buf(),
                samples,
                messages,
            })
        }
        Err(e) => {
            let _ = std::fs::remove_file(&temp);
            Err(e)
        }
    }
}

enum Failed {
    Read(String),
    Write(String),
}

type Channels = Vec<(u16, Vec<usize>)>;

/// The four groups' channels over `columns`.
fn group_channels<W: std::io::Write + std::io::Seek>(
    w: &mut mcap::Writer<W>,
    columns: &[String],
) -> Result<Channels, mcap::McapError> {
    let mut channels = Vec::new();
    for (topic, group) in GROUPS {
        let picked: Vec<usize> = (0..columns.len())
            .filter(|&i| i == 0 || (i > 0 && Group::of(&columns[i]) == group))
            .collect();
        let names: Vec<&str> = picked.iter().map(|&i| columns[i].as_str()).collect();
        channels.push((channel(w, topic, &schema(topic, &names))?, picked));
    }
    Ok(channels)
}

fn write_mcap(
    out: std::fs::File,
    report: &Report,
    report_text: &str,
    csv: &Path,
) -> Result<(u64, BTreeMap<String, u64>), Failed> {
    let werr = |e: mcap::McapError| Failed::Write(e.to_string());
    let mut w = mcap::Writer::new(std::io::BufWriter::new(out)).map_err(werr)?;
    let reader = std::fs::File::open(csv)
        .map(BufReader::new)
        .map_err(|e| Failed::Read(format!("{}: {e}", csv.display())))?;
    let mut channels: Option<Channels> = None;
    let mut failed = None;
    let mut samples = 0u64;
    let header = recorded::visit_csv(reader, &csv.display().to_string(), |columns, row| {
        if failed.is_some() {
            return;
        }
        let step = (|| -> Result<(), mcap::McapError> {
            if channels.is_none() {
                channels = Some(group_channels(&mut w, columns)?);
            }
            for (id, picked) in channels.as_ref().expect("made above") {
                let fields: Map<String, Value> = picked
                    .iter()
                    .map(|&i| (columns[i].clone(), number(row[i])))
                    .collect();
                let data = serde_json::to_vec(&fields).expect("message serializes");
                message(&mut w, *id, samples as u32, row[0], &data)?;
            }
            Ok(())
        })();
        match step {
            Ok(()) => samples += 1,
            Err(e) => failed = Some(e),
        }
    })
    .map_err(|e| Failed::Read(e.to_string()))?;
    if let Some(e) = failed {
        return Err(werr(e));
    }
    let mut messages: BTreeMap<String, u64> = GROUPS
        .iter()
        .map(|(t, _)| (t.to_string(), samples))
        .collect();
    let events = write_run_channels(&mut w, report, report_text, &header.columns).map_err(werr)?;
    messages.insert("/events".into(), events);
    messages.insert("/report".into(), 1);
    w.finish().map_err(werr)?;
    let mut inner = w.into_inner();
    std::io::Write::flush(&mut inner).map_err(|e| Failed::Write(e.to_string()))?;
    inner
        .get_ref()
        .sync_all()
        .map_err(|e| Failed::Write(e.to_string()))?;
    Ok((samples, messages))
}

/// A channel of its own JSON Schema.
fn channel<W: std::io::Write + std::io::Seek>(
    w: &mut mcap::Writer<W>,
    topic: &str,
    schema: &[u8],
) -> Result<u16, mcap::McapError> {
    let schema_id = w.add_schema(topic, "jsonschema", schema)?;
    w.add_channel(schema_id, topic, "json", &BTreeMap::new())
}

/// One message at run time `t`.
fn message<W: std::io::Write + std::io::Seek>(
    w: &mut mcap::Writer<W>,
    channel_id: u16,
    sequence: u32,
    t: f64,
    data: &[u8],
) -> Result<(), mcap::McapError> {
    let header = mcap::records::MessageHeader {
        channel_id,
        sequence,
        log_time: log_time(t),
        publish_time: log_time(t),
    };
    w.write_to_known_channel(&header, data)
}

/// `/events`, `/report` and the metadata record; returns the events written.
fn write_run_channels<W: std::io::Write + std::io::Seek>(
    w: &mut mcap::Writer<W>,
    report: &Report,
    report_text: &str,
    columns: &[String],
) -> Result<u64, mcap::McapError> {
    let events_id = channel(w, "/events", &schema("/events", &["t", "kind", "detail"]))?;
    let all = events(report);
    for (n, (t, e)) in all.iter().enumerate() {
        let data = serde_json::to_vec(e).expect("event serializes");
        message(w, events_id, n as u32, *t, &data)?;
    }
    let report_schema = br#"{"title":"/report","description":"report.json of the run (docs/report.md)","type":"object"}"#;
    let report_id = channel(w, "/report", report_schema)?;
    let text = report_text.trim_end().as_bytes();
    message(w, report_id, 0, report.duration_s, text)?;
    w.write_metadata(&mcap::records::Metadata {
        name: "fnn-hil run".into(),
        metadata: BTreeMap::from([
            ("run_id".to_string(), report.run_id.clone()),
            ("scenario".to_string(), report.scenario.clone()),
            ("mode".to_string(), report.mode.clone()),
            ("pass".to_string(), report.pass.to_string()),
            ("columns".to_string(), columns.join(",")),
        ]),
    })?;
    Ok(all.len() as u64)
}
