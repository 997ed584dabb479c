//! `vigil sil --live`: a WebSocket client (tungstenite) connects with Foxglove's subprotocol
//! while the run goes on, receives `serverInfo` and the advertisement of run.mcap's four
//! channels with their schemas, subscribes, and receives each per-tick channel's messages.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

use hil_sim::report::foxglove::CHANNELS;
use serde_json::Value;
use tungstenite::client::IntoClientRequest;
use tungstenite::Message;

fn text(m: Message) -> Value {
    match m {
        Message::Text(t) => serde_json::from_str(t.as_str()).unwrap(),
        other => panic!("expected a text frame, got {other:?}"),
    }
}

#[test]
fn a_live_run_serves_the_mcap_channels_over_foxglove_websocket() {
    let dir = tempfile::tempdir().unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_vigil"))
        .args([
            "sil",
            "--link",
            "inproc",
            "--realtime",
            "--ticks",
            "60",
            "--no-plots",
            "--live",
            "127.0.0.1:0",
            "--out",
        ])
        .arg(dir.path().join("run"))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    let addr = loop {
        let line = lines.next().expect("the live address on stderr").unwrap();
        if let Some(rest) = line.strip_prefix("live: ws://") {
            break rest.split_whitespace().next().unwrap().to_string();
        }
    };
    // Drain the rest of stderr so the run never blocks on it.
    let drain = std::thread::spawn(move || lines.map_while(Result::ok).collect::<Vec<_>>());

    let mut req = format!("ws://{addr}").into_client_request().unwrap();
    req.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        "foxglove.websocket.v1".parse().unwrap(),
    );
    let (mut ws, resp) = tungstenite::connect(req).unwrap();
    assert_eq!(
        resp.headers()["Sec-WebSocket-Protocol"],
        "foxglove.websocket.v1"
    );
    let info = text(ws.read().unwrap());
    assert_eq!(info["op"], "serverInfo");
    let adv = text(ws.read().unwrap());
    assert_eq!(adv["op"], "advertise");
    let channels = adv["channels"].as_array().unwrap();
    assert_eq!(channels.len(), CHANNELS.len());
    for (c, spec) in channels.iter().zip(CHANNELS) {
        assert_eq!(c["topic"], spec.topic);
        assert_eq!(c["schemaName"], spec.schema);
        assert_eq!(c["encoding"], "json");
        assert_eq!(c["schemaEncoding"], "jsonschema");
        let schema: Value = serde_json::from_str(c["schema"].as_str().unwrap()).unwrap();
        assert!(schema.is_object(), "{}: a JSON schema", spec.topic);
    }
    let subs: Vec<Value> = channels
        .iter()
        .enumerate()
        .map(|(k, c)| serde_json::json!({"id": 10 + k, "channelId": c["id"]}))
        .collect();
    let subscribe = serde_json::json!({"op": "subscribe", "subscriptions": subs});
    ws.send(Message::text(subscribe.to_string())).unwrap();

    // Three messages of each per-tick channel, in time order, each a JSON message.
    let per_tick: Vec<usize> = (0..CHANNELS.len())
        .filter(|&k| CHANNELS[k].per_tick)
        .collect();
    let mut seen = vec![Vec::<u64>::new(); CHANNELS.len()];
    while per_tick.iter().any(|&k| seen[k].len() < 3) {
        let Message::Binary(b) = ws.read().unwrap() else {
            continue;
        };
        assert_eq!(b[0], 0x01, "message data opcode");
        let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
        let ns = u64::from_le_bytes(b[5..13].try_into().unwrap());
        let k = usize::try_from(sub - 10).unwrap();
        assert!(k < CHANNELS.len(), "subscription {sub}");
        let msg: Value = serde_json::from_slice(&b[13..]).unwrap();
        assert!(msg.is_object());
        // Simulated time: whole ticks of 0.1 s.
        assert_eq!(ns % 100_000_000, 0, "{ns}");
        assert!(seen[k].last().is_none_or(|&t| t <= ns));
        seen[k].push(ns);
    }
    let topics: Vec<&str> = CHANNELS.iter().map(|c| c.topic).collect();
    let scene = &seen[topics.iter().position(|t| *t == "/vigil/scene").unwrap()];
    assert!(scene.len() >= 3);
    ws.close(None).unwrap();
    let status = child.wait().unwrap();
    let stderr = drain.join().unwrap();
    assert_eq!(status.code(), Some(0), "{stderr:?}");
}
