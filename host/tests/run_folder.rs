//! A run's folder (issue #16): `run.mcap` read back with an independent reader (the `mcap`
//! crate's), `run.json` and `scenario.toml`, and a run stopped by SIGINT halfway that still
//! leaves a complete summary, its figures, whole CSV rows and a valid MCAP, with exit code 130.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The channels the README lists: topic → (schema name, one message per tick).
const CHANNELS: [(&str, &str, bool); 4] = [
    ("/vigil/scene", "foxglove.SceneUpdate", true),
    ("/vigil/zones", "foxglove.SceneUpdate", true),
    ("/vigil/tick", "vigil.Tick", true),
    ("/vigil/events", "foxglove.Log", false),
];

/// Checks `v` against the JSON schema `schema` as far as Foxglove's schemas use it: `type`,
/// `required`, `properties`, `items`, and `oneOf` of `const`s (the enums). `at` names the place.
fn conforms(schema: &serde_json::Value, v: &serde_json::Value, at: &str) {
    use serde_json::Value;
    if let Some(options) = schema["oneOf"].as_array() {
        assert!(
            options.iter().any(|o| o["const"] == *v),
            "{at}: {v} is none of the enum's values"
        );
        return;
    }
    let types: Vec<&str> = match &schema["type"] {
        Value::String(t) => vec![t.as_str()],
        Value::Array(ts) => ts.iter().filter_map(Value::as_str).collect(),
        _ => Vec::new(),
    };
    if !types.is_empty() {
        let ok = types.iter().any(|t| match *t {
            "object" => v.is_object(),
            "array" => v.is_array(),
            "string" => v.is_string(),
            "boolean" => v.is_boolean(),
            "integer" => v.is_u64() || v.is_i64(),
            "number" => v.is_number(),
            "null" => v.is_null(),
            _ => false,
        });
        assert!(ok, "{at}: {v} is not of type {types:?}");
    }
    if let Some(required) = schema["required"].as_array() {
        for k in required.iter().filter_map(Value::as_str) {
            assert!(v.get(k).is_some(), "{at}: no `{k}`");
        }
    }
    if let (Some(props), Some(obj)) = (schema["properties"].as_object(), v.as_object()) {
        for (k, sub) in props {
            if let Some(x) = obj.get(k) {
                conforms(sub, x, &format!("{at}.{k}"));
            }
        }
        for k in obj.keys() {
            assert!(props.contains_key(k), "{at}: `{k}` is not in the schema");
        }
    }
    if let (Some(items), Some(arr)) = (schema.get("items"), v.as_array()) {
        for (i, x) in arr.iter().enumerate() {
            conforms(items, x, &format!("{at}[{i}]"));
        }
    }
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Every row of a CSV, each checked to have as many fields as the header.
fn rows(path: &Path) -> Vec<csv::StringRecord> {
    let mut r = csv::Reader::from_path(path).unwrap();
    let width = r.headers().unwrap().len();
    r.records()
        .map(|rec| {
            let rec = rec.unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert_eq!(rec.len(), width, "{}: a short row", path.display());
            rec
        })
        .collect()
}

/// Checks a fig3 run folder of `ticks` ticks (4 robots, 2 targets, 1 jammer).
fn check_folder(dir: &Path, ticks: u64, interrupted: bool) {
    let summary = json(&dir.join("summary.json"));
    assert_eq!(summary["ticks"], ticks);
    assert_eq!(summary["interrupted"], interrupted);
    assert!(summary["mean_trace"].as_f64().unwrap() > 0.0);
    let tick_rows = rows(&dir.join("ticks.csv"));
    assert_eq!(tick_rows.len() as u64, 4 * ticks);
    assert_eq!(
        tick_rows.last().unwrap()[0].parse::<u64>().unwrap(),
        ticks - 1
    );
    assert_eq!(rows(&dir.join("targets.csv")).len() as u64, 2 * ticks);
    // One row per zone per tick (fig3: one jammer).
    assert_eq!(rows(&dir.join("zones.csv")).len() as u64, ticks);
    let events = rows(&dir.join("events.csv"));
    let counted: u64 = summary["events"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(events.len() as u64, counted);
    for png in ["trajectories.png", "trace.png", "belief.png"] {
        let bytes = std::fs::read(dir.join(png)).unwrap();
        assert!(bytes.starts_with(&[0x89, b'P', b'N', b'G']), "{png}");
    }
    let run = json(&dir.join("run.json"));
    assert_eq!(run["seed"], summary["seed"]);
    assert_eq!(run["ticks_run"], ticks);
    assert_eq!(run["interrupted"], interrupted);
    assert_eq!(run["version"], env!("CARGO_PKG_VERSION"));
    let commit = run["git_commit"].as_str().unwrap();
    assert!(
        commit == "unknown"
            || (commit.len() == 40 && commit.bytes().all(|b| b.is_ascii_hexdigit())),
        "{commit}"
    );
    assert_eq!(run["command_line"][1], "sil");
    assert!(std::fs::read_to_string(dir.join("scenario.toml"))
        .unwrap()
        .contains("[[robots]]"));

    // run.mcap, read to the end by the mcap crate's reader: every channel's schema and count.
    let bytes = std::fs::read(dir.join("run.mcap")).unwrap();
    let mut count: BTreeMap<String, u64> = BTreeMap::new();
    let mut last_time = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let (_, schema, _) = CHANNELS
            .iter()
            .find(|(t, _, _)| *t == m.channel.topic)
            .unwrap_or_else(|| panic!("unknown topic {}", m.channel.topic));
        let s = m.channel.schema.as_ref().unwrap();
        assert_eq!(
            (s.name.as_str(), s.encoding.as_str()),
            (*schema, "jsonschema")
        );
        assert_eq!(m.channel.message_encoding, "json");
        assert!(m.log_time >= last_time, "messages in time order");
        last_time = m.log_time;
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        // Each message against its channel's schema (Foxglove's own for the scenes and logs),
        // the first few of each channel.
        if count.get(&m.channel.topic).copied().unwrap_or(0) < 3 {
            let schema: serde_json::Value = serde_json::from_slice(&s.data).unwrap();
            conforms(&schema, &v, &m.channel.topic);
        }
        if m.channel.topic == "/vigil/tick" {
            // Simulated time: tick × dt (0.1 s), in ns.
            assert_eq!(m.log_time, v["tick"].as_u64().unwrap() * 100_000_000);
            assert_eq!(v["trace"].as_array().unwrap().len(), 2);
        }
        *count.entry(m.channel.topic.clone()).or_default() += 1;
    }
    for (topic, _, per_tick) in CHANNELS {
        let n = count.get(topic).copied().unwrap_or(0);
        let want = if per_tick { ticks } else { events.len() as u64 };
        assert_eq!(n, want, "{topic}");
    }
    assert_eq!(last_time, (ticks - 1) * 100_000_000);
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary section");
    let stats = summary.stats.expect("statistics");
    assert_eq!(stats.message_count, count.values().sum::<u64>());
    let topics: Vec<&str> = summary
        .channels
        .values()
        .map(|c| c.topic.as_str())
        .collect();
    assert_eq!(topics.len(), CHANNELS.len(), "{topics:?}");
}

#[test]
fn a_run_folder_has_the_mcap_channels_and_what_reproduces_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = Command::new(env!("CARGO_BIN_EXE_vigil"))
        .args(["sil", "--link", "inproc", "--ticks", "60", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    check_folder(&out, 60, false);
    let shown = Command::new(env!("CARGO_BIN_EXE_vigil"))
        .args(["scenarios", "show", "fig3"])
        .output()
        .unwrap();
    assert_eq!(
        std::fs::read_to_string(out.join("scenario.toml"))
            .unwrap()
            .trim_end(),
        String::from_utf8_lossy(&shown.stdout).trim_end()
    );

    // --no-plots: everything but the figures.
    let bare = dir.path().join("bare");
    let o = Command::new(env!("CARGO_BIN_EXE_vigil"))
        .args([
            "sil",
            "--link",
            "inproc",
            "--ticks",
            "5",
            "--no-plots",
            "--out",
        ])
        .arg(&bare)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    assert!(bare.join("summary.json").is_file() && bare.join("run.mcap").is_file());
    assert!(!bare.join("trajectories.png").exists() && !bare.join("trace.png").exists());
    assert!(!bare.join("trajectories.svg").exists() && !bare.join("trace.svg").exists());
    assert!(!bare.join("belief.png").exists());
}

/// Runs `vigil sil ARGS… --ticks 20000`, sends it SIGINT once 2000 ticks are on disk, and
/// checks the folder of the ticks that ran and the exit code; returns the summary.
fn interrupted_run(link: &str) -> serde_json::Value {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let mut child = Command::new(env!("CARGO_BIN_EXE_vigil"))
        .args(["sil", "--link", link, "--ticks", "20000", "--out"])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until at least 2000 ticks are on disk (the CSVs are flushed every 64 ticks).
    let started = Instant::now();
    loop {
        let lines = std::fs::read_to_string(out.join("targets.csv"))
            .map(|t| t.lines().count())
            .unwrap_or(0);
        if lines > 2 * 2000 {
            break;
        }
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "the run did not get going"
        );
        assert!(child.try_wait().unwrap().is_none(), "the run ended early");
        std::thread::sleep(Duration::from_millis(20));
    }
    let pid = i32::try_from(child.id()).unwrap();
    // To the child's main thread (its thread id is its pid), the one that runs the ticks and
    // waits on the link: a signal there interrupts that wait (EINTR) when it is in one.
    // SAFETY: tgkill(2) on the child we spawned and have not yet waited for.
    let sent = unsafe { libc::syscall(libc::SYS_tgkill, pid, pid, libc::SIGINT) };
    assert_eq!(sent, 0);
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{o:?}");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("interrupted (Ctrl-C)"), "{stdout}");
    let summary = json(&out.join("summary.json"));
    let ticks = summary["ticks"].as_u64().unwrap();
    assert!((2000..20000).contains(&ticks), "{ticks}");
    check_folder(&out, ticks, true);
    summary
}

/// SIGINT halfway through a 20 000-tick run: the run stops at a tick boundary, exit code 130,
/// and every file is whole for the ticks that ran.
#[test]
fn sigint_halfway_leaves_a_complete_folder_and_exits_130() {
    interrupted_run("inproc");
}

/// Over the pty (the planner in its own process): the same clean stop, and the planner is
/// not restarted for it. (A signal that interrupts the host's wait on the link, EINTR, is
/// retried by `DeadlinePort`; this test does not force that case: it does not fail without
/// the retry, the signal rarely lands in the wait.)
#[test]
fn sigint_over_the_pty_stops_the_run_without_restarting_the_planner() {
    let summary = interrupted_run("pty");
    assert_eq!(summary["planner_restarts"], 0);
    assert_eq!(summary["link"], "pty");
}
