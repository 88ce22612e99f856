//! The MCAP log read back with the mcap crate's own reader, against the CSV of
//! the same run recorded at the same `every`: every channel present with its
//! schema name and encodings, one message per CSV row on each channel, log and
//! publish time equal to the row's `t_s` in ns, every flat field bit-equal to
//! its CSV column, the provenance metadata (full scenario text, command), the
//! frame chain, and no file or temporary left by an unfinished recorder.
//!
//! The CSV writer is independent of the JSON writer (it formats with `{}`), so
//! a wrong field, a misnamed column, a dropped row or a skewed clock fails here.

use excav::record::mcap::{McapRecorder, SceneLines};
use excav::record::{COLUMNS, CsvRecorder};
use excav::{ControllerKind, Recorder, Scenario, StepRecord};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The channels and their schemas (the module docs of `record::mcap`).
const CHANNELS: [(&str, &str); 6] = [
    ("/joints", "excav.Joints"),
    ("/tip", "excav.Tip"),
    ("/soil", "excav.Soil"),
    ("/controller", "excav.Controller"),
    ("/tf", "foxglove.FrameTransforms"),
    ("/scene", "foxglove.SceneUpdate"),
];

/// A scratch directory, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> Self {
        let p = std::env::temp_dir().join(format!("excav-mcap-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        TempDir(p)
    }

    fn files(&self) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(&self.0)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A short compliance dig that enters the soil: 2 s of path, 0.5 s hold.
fn short_dig(controller: ControllerKind) -> Scenario {
    let mut sc = Scenario::paper_moving();
    sc.controller = controller;
    sc.path.duration = 2.0;
    sc.path.hold = 0.5;
    sc
}

/// Runs `sc` once into a CSV and an MCAP at the same `every`.
fn record_both(sc: &Scenario, every: u64, dir: &Path) -> (PathBuf, PathBuf) {
    let csv_path = dir.join("run.csv");
    let mcap_path = dir.join("run.mcap");
    let mut sim = sc.build().unwrap();
    let mut csv = CsvRecorder::create(&csv_path).unwrap();
    let provenance = [
        ("command", "excav run --mcap run.mcap".to_owned()),
        ("controller", sc.controller.name().to_owned()),
        ("mcap_every", every.to_string()),
    ];
    let mut mcap =
        McapRecorder::for_simulator(&mcap_path, &sim, &sc.to_text(), &provenance).unwrap();
    let mut both = |r: &StepRecord| {
        csv.record(r);
        mcap.record(r);
    };
    sim.run(every, &mut both).unwrap();
    csv.finish().unwrap();
    mcap.finish().unwrap();
    (csv_path, mcap_path)
}

fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_owned)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap()).collect())
        .collect();
    (header, rows)
}

/// A flat JSON object of scalars (what the `excav.*` channels hold), as
/// (key, raw value text) in order. Numbers, booleans only: no nesting, no strings.
fn flat_fields(json: &str) -> Vec<(String, String)> {
    let body = json
        .strip_prefix('{')
        .and_then(|s| s.strip_suffix('}'))
        .unwrap_or_else(|| panic!("not an object: {json}"));
    body.split(',')
        .map(|kv| {
            let (k, v) = kv.split_once(':').unwrap();
            let k = k
                .strip_prefix('"')
                .and_then(|k| k.strip_suffix('"'))
                .unwrap();
            assert!(!v.contains(['{', '[', '"']), "not flat: {kv}");
            (k.to_owned(), v.to_owned())
        })
        .collect()
}

fn ns(t_s: f64) -> u64 {
    (t_s * 1e9).round() as u64
}

#[test]
fn mcap_holds_the_csv_rows_on_every_channel() {
    let dir = TempDir::new("rows");
    // 7 does not divide the run length: the last partial interval is dropped alike.
    let every = 7;
    let sc = short_dig(ControllerKind::Compliance);
    let (csv_path, mcap_path) = record_both(&sc, every, &dir.0);
    assert_eq!(dir.files(), ["run.csv", "run.mcap"], "no temporaries left");
    let (header, rows) = read_csv(&csv_path);
    assert_eq!(header, COLUMNS);
    assert_eq!(
        rows.len() as u64,
        sc.build().unwrap().config().n_steps / every + 1
    );
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    // The dig must reach soil, or the soil columns would test nothing.
    assert!(rows.iter().any(|r| r[col("in_soil")] == 1.0));

    let buf = std::fs::read(&mcap_path).unwrap();
    let summary = mcap::Summary::read(&buf)
        .unwrap()
        .expect("a summary section");
    let mut by_topic = BTreeMap::new();
    for ch in summary.channels.values() {
        let schema = ch.schema.as_ref().expect("every channel has a schema");
        assert_eq!(schema.encoding, "jsonschema", "{}", ch.topic);
        assert_eq!(ch.message_encoding, "json", "{}", ch.topic);
        by_topic.insert(ch.topic.clone(), (ch.id, schema.name.clone()));
    }
    let names: BTreeMap<&str, &str> = by_topic
        .iter()
        .map(|(t, (_, s))| (t.as_str(), s.as_str()))
        .collect();
    assert_eq!(names, CHANNELS.into_iter().collect());
    let stats = summary.stats.as_ref().unwrap();
    for (id, _) in by_topic.values() {
        assert_eq!(stats.channel_message_counts[id], rows.len() as u64);
    }
    assert_eq!(stats.message_count, 6 * rows.len() as u64);
    assert!(
        summary
            .chunk_indexes
            .iter()
            .all(|c| c.compression == "zstd")
    );

    // Message k on each channel is row k.
    let mut next: BTreeMap<String, usize> = BTreeMap::new();
    let mut fields_seen: BTreeMap<String, ()> = BTreeMap::new();
    for m in mcap::MessageStream::new(&buf).unwrap() {
        let m = m.unwrap();
        let topic = m.channel.topic.clone();
        let k = next.entry(topic.clone()).or_default();
        let row = &rows[*k];
        let t = row[col("t_s")];
        assert_eq!(m.log_time, ns(t), "{topic} row {k}");
        assert_eq!(m.publish_time, m.log_time);
        assert_eq!(m.sequence as usize, *k);
        let text = std::str::from_utf8(&m.data).unwrap();
        match topic.as_str() {
            "/tf" => {
                let sec = ns(t) / 1_000_000_000;
                let nsec = ns(t) % 1_000_000_000;
                let stamp = format!("\"timestamp\":{{\"sec\":{sec},\"nsec\":{nsec}}}");
                assert_eq!(text.matches(&stamp).count(), 5, "{text}");
                for (parent, child) in [
                    ("world", "base"),
                    ("base", "boom"),
                    ("boom", "stick"),
                    ("stick", "bucket"),
                    ("bucket", "tip"),
                ] {
                    let pair =
                        format!("\"parent_frame_id\":\"{parent}\",\"child_frame_id\":\"{child}\"");
                    assert!(text.contains(&pair), "{pair}");
                }
            }
            "/scene" => {
                for id in [
                    "ground",
                    "desired_path",
                    "links",
                    "bucket",
                    "setpoint",
                    "force",
                ] {
                    assert!(text.contains(&format!("\"id\":\"{id}\"")), "{id}");
                }
            }
            _ => {
                for (key, raw) in flat_fields(text) {
                    let want = row[col(&key)];
                    let got = match raw.as_str() {
                        "true" => 1.0,
                        "false" => 0.0,
                        r => r.parse::<f64>().unwrap(),
                    };
                    assert_eq!(
                        got.to_bits(),
                        want.to_bits(),
                        "{topic}.{key} row {k}: {raw}"
                    );
                    fields_seen.insert(key, ());
                }
            }
        }
        *k += 1;
    }
    assert!(next.values().all(|&n| n == rows.len()), "{next:?}");
    let mut all: Vec<&str> = fields_seen.keys().map(String::as_str).collect();
    let mut cols = COLUMNS.to_vec();
    all.sort_unstable();
    cols.sort_unstable();
    assert_eq!(all, cols, "the flat channels carry every CSV column");
}

#[test]
fn mcap_metadata_holds_the_scenario_and_command() {
    let dir = TempDir::new("meta");
    let sc = short_dig(ControllerKind::Adaptive);
    let (_, mcap_path) = record_both(&sc, 50, &dir.0);
    let buf = std::fs::read(&mcap_path).unwrap();
    let mut found = Vec::new();
    for rec in mcap::read::LinearReader::new(&buf).unwrap() {
        if let mcap::records::Record::Metadata(m) = rec.unwrap() {
            found.push(m);
        }
    }
    assert_eq!(found.len(), 1);
    let m = &found[0].metadata;
    assert_eq!(found[0].name, "excav");
    assert_eq!(m["scenario"], sc.to_text());
    assert_eq!(m["command"], "excav run --mcap run.mcap");
    assert_eq!(m["controller"], "adaptive");
    assert_eq!(m["mcap_every"], "50");
    assert_eq!(m["excav_version"], excav::VERSION);
    // The stored scenario reruns to the same scenario.
    let back = Scenario::from_text(&m["scenario"], "<mcap>").unwrap();
    assert_eq!(back.to_text(), sc.to_text());
}

#[test]
fn unfinished_recorder_leaves_no_file() {
    let dir = TempDir::new("drop");
    let sc = short_dig(ControllerKind::Pd);
    let mut sim = sc.build().unwrap();
    let path = dir.0.join("never.mcap");
    let mut rec =
        McapRecorder::create(&path, sim.arm(), SceneLines::of(&sim), &sc.to_text(), &[]).unwrap();
    for _ in 0..100 {
        rec.record(sim.step().unwrap());
    }
    assert_eq!(
        dir.files(),
        ["never.mcap.partial"],
        "the partial log while writing"
    );
    assert!(!path.exists());
    drop(rec);
    assert!(dir.files().is_empty(), "{:?}", dir.files());
}

#[test]
fn non_finite_value_fails_finish_and_leaves_no_file() {
    let dir = TempDir::new("nan");
    let sc = short_dig(ControllerKind::Pd);
    let sim = sc.build().unwrap();
    let path = dir.0.join("nan.mcap");
    let mut rec = McapRecorder::for_simulator(&path, &sim, &sc.to_text(), &[]).unwrap();
    let mut r = *sim.record();
    rec.record(&r);
    r.t += 0.001;
    r.ctrl.beta[0] = f64::NAN;
    rec.record(&r);
    let err = rec.finish().unwrap_err().to_string();
    assert!(
        err.contains("non-finite") && err.contains("/controller"),
        "{err}"
    );
    assert!(dir.files().is_empty(), "{:?}", dir.files());
}

/// Every message of an MCAP byte buffer as (topic, log time, data).
fn messages(bytes: &[u8]) -> Vec<(String, u64, Vec<u8>)> {
    mcap::MessageStream::new(bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (m.channel.topic.clone(), m.log_time, m.data.to_vec())
        })
        .collect()
}

#[test]
fn recover_keeps_every_complete_chunk_of_a_killed_log() {
    let dir = TempDir::new("recover");
    let sc = short_dig(ControllerKind::Compliance);
    let (_, whole_path) = record_both(&sc, 1, &dir.0);
    let whole = messages(&std::fs::read(&whole_path).unwrap());
    // The same run, stopped before its summary: what an interrupted run keeps.
    let mut sim = sc.build().unwrap();
    let path = dir.0.join("cut.mcap");
    let provenance = [("command", "excav run --mcap cut.mcap".to_owned())];
    let mut rec = McapRecorder::for_simulator(&path, &sim, &sc.to_text(), &provenance).unwrap();
    sim.run(1, &mut rec).unwrap();
    let partial = rec.keep_partial().unwrap();
    assert_eq!(partial, dir.0.join("cut.mcap.partial"));
    assert!(!path.exists());
    let bytes = std::fs::read(&partial).unwrap();
    assert!(
        !matches!(mcap::Summary::read(&bytes), Ok(Some(_))),
        "a partial log has no summary"
    );
    // Cut it as a kill would, at several points; each recovery is a valid,
    // indexed MCAP holding a prefix of the run's messages (its whole
    // chunks), with the provenance.
    let mut counts = Vec::new();
    for cut in [bytes.len(), bytes.len() * 3 / 4, bytes.len() / 2, 200] {
        let cut_path = dir.0.join("killed.mcap.partial");
        std::fs::write(&cut_path, &bytes[..cut]).unwrap();
        let out = dir.0.join("fixed.mcap");
        let got = excav::record::mcap::recover(&cut_path, &out).unwrap();
        let fixed = std::fs::read(&out).unwrap();
        let summary = mcap::Summary::read(&fixed).unwrap().expect("a summary");
        assert_eq!(summary.stats.unwrap().message_count, got.messages);
        if got.messages > 0 {
            assert_eq!(summary.channels.len(), CHANNELS.len());
        }
        let back = messages(&fixed);
        assert_eq!(back.len() as u64, got.messages);
        assert_eq!(
            back[..],
            whole[..back.len()],
            "a prefix of the run, cut {cut}"
        );
        if cut > 1000 {
            assert_eq!(got.metadata, 1, "the provenance survives");
        }
        if cut == bytes.len() {
            assert_eq!(back.len(), whole.len(), "a flushed partial loses nothing");
        } else {
            assert!(got.truncated);
            assert!(back.len() < whole.len());
        }
        counts.push(back.len());
    }
    assert!(
        counts.windows(2).all(|w| w[0] >= w[1]) && counts[1] > counts[2] && counts[2] > 0,
        "{counts:?}"
    );
    let not_mcap = dir.0.join("text.mcap");
    std::fs::write(&not_mcap, "hello").unwrap();
    let e = excav::record::mcap::recover(&not_mcap, &dir.0.join("o.mcap")).unwrap_err();
    assert!(e.to_string().contains("not an MCAP"), "{e}");
    assert!(!dir.0.join("o.mcap").exists());
}
