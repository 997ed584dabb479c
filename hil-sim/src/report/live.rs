//! `vigil sil --live`: the run's `run.mcap` channels served while the run goes on, over the
//! Foxglove WebSocket protocol (`foxglove.websocket.v1`), on a local address. Foxglove's
//! *Open connection → Foxglove WebSocket* (`ws://127.0.0.1:8765`) shows the run as it happens,
//! with the same layout as the file (`tools/foxglove/vigil-layout.json`).
//!
//! The protocol's server side, what Foxglove needs of it: on connection `serverInfo`, then
//! `advertise` with the four channels (topic, `json` encoding, schema name, JSON schema, as in
//! `run.mcap`); a client's `subscribe` / `unsubscribe` (JSON text frames) choose what it
//! receives; each message goes as a binary frame: opcode 0x01, the subscription id (u32 LE),
//! the timestamp (u64 LE, ns of simulated time), the JSON payload. Each client has its own
//! thread and a bounded queue ([`QUEUE`] messages): a slow client loses messages (counted),
//! the run never waits for it. The server stops with the run.

use std::collections::BTreeMap;
use std::io;
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread::{self, JoinHandle};
use std::time::Duration;

use serde_json::{json, Value};
use tungstenite::handshake::server::{Request, Response};
use tungstenite::{Message, WebSocket};

use crate::report::foxglove::{channel_schemas, CHANNELS, MESSAGE_ENCODING, SCHEMA_ENCODING};

/// The WebSocket subprotocol of Foxglove's protocol.
pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";
/// Foxglove's default address.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";
/// Messages queued per client at most; beyond, the client loses them.
pub const QUEUE: usize = 4096;

/// One message for the clients: channel index (in [`CHANNELS`] order), time (ns), payload.
type Item = (usize, u64, Arc<[u8]>);

/// The live server.
#[derive(Debug)]
pub struct LiveServer {
    addr: SocketAddr,
    clients: Arc<Mutex<Vec<SyncSender<Item>>>>,
    stop: Arc<AtomicBool>,
    dropped: Arc<AtomicU64>,
    accept: Option<JoinHandle<()>>,
}

/// The channel id a client sees for channel index `k` (Foxglove ids start at 1).
fn channel_id(k: usize) -> u64 {
    u64::try_from(k).unwrap_or(u64::MAX - 1) + 1
}

/// `advertise`: the four channels with their schemas.
fn advertise() -> Value {
    let schemas = channel_schemas();
    let channels: Vec<Value> = CHANNELS
        .iter()
        .zip(&schemas)
        .enumerate()
        .map(|(k, (c, schema))| {
            json!({
                "id": channel_id(k),
                "topic": c.topic,
                "encoding": MESSAGE_ENCODING,
                "schemaName": c.schema,
                "schema": schema,
                "schemaEncoding": SCHEMA_ENCODING,
            })
        })
        .collect();
    json!({"op": "advertise", "channels": channels})
}

impl LiveServer {
    /// Listens on `addr` (e.g. [`DEFAULT_ADDR`], or port 0 for any free port) and accepts
    /// clients on a thread of its own.
    pub fn start(addr: &str) -> io::Result<LiveServer> {
        let listener = TcpListener::bind(addr)?;
        listener.set_nonblocking(true)?;
        let addr = listener.local_addr()?;
        let clients: Arc<Mutex<Vec<SyncSender<Item>>>> = Arc::default();
        let stop = Arc::new(AtomicBool::new(false));
        let (c, s) = (Arc::clone(&clients), Arc::clone(&stop));
        let accept = thread::Builder::new()
            .name("vigil-live".into())
            .spawn(move || {
                while !s.load(Ordering::SeqCst) {
                    match listener.accept() {
                        Ok((stream, _)) => {
                            let (tx, rx) = mpsc::sync_channel(QUEUE);
                            let stop = Arc::clone(&s);
                            if thread::Builder::new()
                                .name("vigil-live-client".into())
                                .spawn(move || {
                                    // A client that goes away or breaks the protocol is only
                                    // dropped.
                                    let _ = serve(stream, &rx, &stop);
                                })
                                .is_ok()
                            {
                                if let Ok(mut v) = c.lock() {
                                    v.push(tx);
                                }
                            }
                        }
                        Err(_) => thread::sleep(Duration::from_millis(10)),
                    }
                }
            })?;
        Ok(LiveServer {
            addr,
            clients,
            stop,
            dropped: Arc::default(),
            accept: Some(accept),
        })
    }

    /// The address it listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Messages that a client's full queue lost.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::SeqCst)
    }

    /// Hands a message of channel `k` to every client (never blocks; a gone client is
    /// forgotten).
    pub fn publish(&self, k: usize, ns: u64, payload: &[u8]) {
        let Ok(mut clients) = self.clients.lock() else {
            return;
        };
        if clients.is_empty() {
            return;
        }
        let payload: Arc<[u8]> = Arc::from(payload);
        clients.retain(|tx| match tx.try_send((k, ns, Arc::clone(&payload))) {
            Ok(()) => true,
            Err(TrySendError::Full(_)) => {
                self.dropped.fetch_add(1, Ordering::SeqCst);
                true
            }
            Err(TrySendError::Disconnected(_)) => false,
        });
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Ok(mut v) = self.clients.lock() {
            v.clear();
        }
        if let Some(h) = self.accept.take() {
            let _ = h.join();
        }
    }
}

/// One client: the handshake (with the subprotocol), `serverInfo` and `advertise`, then its
/// subscriptions and the messages it subscribed to, until it goes or the run ends.
fn serve(stream: TcpStream, rx: &Receiver<Item>, stop: &AtomicBool) -> Result<(), String> {
    stream.set_nonblocking(false).map_err(|e| e.to_string())?;
    let offered = |req: &Request, mut resp: Response| {
        let wants = req
            .headers()
            .get_all("Sec-WebSocket-Protocol")
            .iter()
            .filter_map(|v| v.to_str().ok())
            .any(|v| v.split(',').any(|p| p.trim() == SUBPROTOCOL));
        if wants {
            if let Ok(v) = SUBPROTOCOL.parse() {
                resp.headers_mut().insert("Sec-WebSocket-Protocol", v);
            }
        }
        Ok(resp)
    };
    let mut ws: WebSocket<TcpStream> =
        tungstenite::accept_hdr(stream, offered).map_err(|e| e.to_string())?;
    ws.get_ref()
        .set_read_timeout(Some(Duration::from_millis(20)))
        .map_err(|e| e.to_string())?;
    let info = json!({
        "op": "serverInfo",
        "name": "vigil",
        "capabilities": [],
        "supportedEncodings": [],
        "metadata": {"version": env!("CARGO_PKG_VERSION")},
    });
    ws.send(Message::text(info.to_string()))
        .map_err(|e| e.to_string())?;
    ws.send(Message::text(advertise().to_string()))
        .map_err(|e| e.to_string())?;
    // Subscription id by channel index.
    let mut subs: BTreeMap<usize, u32> = BTreeMap::new();
    loop {
        match ws.read() {
            Ok(Message::Text(t)) => subscriptions(t.as_str(), &mut subs),
            Ok(Message::Close(_)) => return Ok(()),
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                ) => {}
            Err(e) => return Err(e.to_string()),
        }
        loop {
            match rx.try_recv() {
                Ok((k, ns, payload)) => {
                    if let Some(&id) = subs.get(&k) {
                        let mut frame = Vec::with_capacity(13 + payload.len());
                        frame.push(0x01);
                        frame.extend_from_slice(&id.to_le_bytes());
                        frame.extend_from_slice(&ns.to_le_bytes());
                        frame.extend_from_slice(&payload);
                        ws.write(Message::binary(frame))
                            .map_err(|e| e.to_string())?;
                    }
                }
                Err(mpsc::TryRecvError::Empty) => break,
                Err(mpsc::TryRecvError::Disconnected) => {
                    let _ = ws.close(None);
                    let _ = ws.flush();
                    return Ok(());
                }
            }
        }
        ws.flush().map_err(|e| e.to_string())?;
        if stop.load(Ordering::SeqCst) {
            let _ = ws.close(None);
            let _ = ws.flush();
            return Ok(());
        }
    }
}

/// Applies a client's `subscribe` or `unsubscribe` (anything else is ignored).
fn subscriptions(text: &str, subs: &mut BTreeMap<usize, u32>) {
    let Ok(v) = serde_json::from_str::<Value>(text) else {
        return;
    };
    match v.get("op").and_then(Value::as_str) {
        Some("subscribe") => {
            for s in v
                .get("subscriptions")
                .and_then(Value::as_array)
                .into_iter()
                .flatten()
            {
                let id = s
                    .get("id")
                    .and_then(Value::as_u64)
                    .and_then(|i| u32::try_from(i).ok());
                let ch = s.get("channelId").and_then(Value::as_u64);
                if let (Some(id), Some(ch)) = (id, ch) {
                    if let Some(k) = (0..CHANNELS.len()).find(|&k| channel_id(k) == ch) {
                        subs.insert(k, id);
                    }
                }
            }
        }
        Some("unsubscribe") => {
            let gone: Vec<u64> = v
                .get("subscriptionIds")
                .and_then(Value::as_array)
                .into_iter()
                .flatten()
                .filter_map(Value::as_u64)
                .collect();
            subs.retain(|_, id| !gone.contains(&u64::from(*id)));
        }
        _ => {}
    }
}
