//! A client of the live view for the recording benchmark: it connects as
//! the Foxglove app does (subprotocol `foxglove.sdk.v1`), subscribes to
//! every channel advertised and reads everything until the fleet ends, so
//! that `fleet bench --only recording` measures what a watched fleet costs.

use std::net::TcpStream;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};

/// How long the watcher tries to connect before it gives up (the fleet's
/// start-up: its monitor binds the address first).
const CONNECT_PATIENCE: Duration = Duration::from_secs(30);

/// A port on 127.0.0.1 free now (the system's pick), for a live view the
/// watcher can find.
pub fn free_port() -> std::io::Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?.local_addr()?.port())
}

/// A watcher on its own thread.
pub struct Watcher {
    stop: Arc<AtomicBool>,
    thread: JoinHandle<u64>,
}

impl Watcher {
    /// Watch the live view at 127.0.0.1:`port` as soon as it is there.
    pub fn start(port: u16) -> Watcher {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::spawn(move || watch(port, &flag).unwrap_or(0));
        Watcher { stop, thread }
    }

    /// Stop, and say how many data messages came.
    pub fn finish(self) -> u64 {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.join().unwrap_or(0)
    }
}

fn connect(port: u16, stop: &AtomicBool) -> Option<WebSocket<MaybeTlsStream<TcpStream>>> {
    let until = Instant::now() + CONNECT_PATIENCE;
    while Instant::now() < until && !stop.load(Ordering::Relaxed) {
        let mut req = format!("ws://127.0.0.1:{port}").into_client_request().ok()?;
        req.headers_mut().insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().ok()?);
        if let Ok((ws, _)) = tungstenite::connect(req) {
            return Some(ws);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    None
}

/// Connect, subscribe to every channel as it is advertised, and count the
/// data messages until the connection ends or `stop`.
fn watch(port: u16, stop: &AtomicBool) -> Option<u64> {
    let mut ws = connect(port, stop)?;
    if let MaybeTlsStream::Plain(s) = ws.get_mut() {
        s.set_read_timeout(Some(Duration::from_millis(50))).ok()?;
    }
    let (mut data, mut next_id) = (0u64, 1u32);
    while !stop.load(Ordering::Relaxed) {
        match ws.read() {
            Ok(Message::Text(t)) => {
                let v: serde_json::Value = serde_json::from_str(t.as_str()).ok()?;
                if v["op"] != "advertise" {
                    continue;
                }
                let subs: Vec<serde_json::Value> = v["channels"]
                    .as_array()?
                    .iter()
                    .map(|ch| {
                        next_id += 1;
                        serde_json::json!({"id": next_id, "channelId": ch["id"]})
                    })
                    .collect();
                let msg = serde_json::json!({"op": "subscribe", "subscriptions": subs});
                ws.send(Message::text(msg.to_string())).ok()?;
            }
            Ok(Message::Binary(b)) if b.first() == Some(&1) => data += 1,
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {}
            Err(_) => break,
        }
    }
    Some(data)
}
