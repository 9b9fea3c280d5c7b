//! What a user sees: a fresh recording and a live fleet opened in a real
//! Foxglove-compatible app, Foxglove Studio 1.48 (the last open-source
//! release; its prebuilt web bundle is the npm package
//! `@foxglove/studio-base@1.48.0`), in headless Chromium (Debian's
//! `chromium`), both installed where missing by `tests/viewer/setup.sh`
//! into `target/viewer/`.
//!
//! Each check opens the app on the shipped layout
//! (`docs/foxglove/fleet-layout.json`, touching no setting) through the URL
//! parameters a user would type, and asserts that the app reports no
//! problem, that the Data Source Info panel lists every channel with its
//! schema, and that the 3D panel drew the robots: the colours of their
//! states at that moment appear in a screenshot of the panel. The
//! screenshots stay in `target/viewer/shots/` (the README's picture is
//! one).
//!
//! **Live, through a relay.** Studio 1.48 predates the Foxglove SDK's
//! WebSocket subprotocol: it offers only `foxglove.websocket.v1`, which the
//! SDK's server (`fleet run --live`) refuses with HTTP 400, a limit of
//! that old app, not of the project (Lichtblick and current Foxglove offer
//! `foxglove.sdk.v1`). So the live check connects the app through
//! [`Relay`], which renames the subprotocol in the opening handshake, both
//! ways, and then copies the bytes unchanged: every frame the app parses is
//! the server's own. (Building Lichtblick from source instead takes most
//! of an hour on two cores.)

use crate::harness::{Dir, assert_clean, fleet, fleet_bin, fleet_id};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{Shutdown, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, channel};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};

/// The longest the set-up may take (a fresh machine installs chromium and
/// downloads the bundle: about 2 minutes).
const SETUP_LIMIT: Duration = Duration::from_secs(600);
/// The longest one opening of the app may take, from navigation to the
/// last check (the 56 MB bundle loads in 5-15 s on two cores).
const APP_LIMIT: Duration = Duration::from_secs(180);
/// The window's size.
const WIDTH: u32 = 1600;
const HEIGHT: u32 = 1000;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// `target/viewer`: the app, and the screenshots.
fn viewer_dir() -> PathBuf {
    let bin = fleet_bin();
    bin.parent().and_then(Path::parent).expect("target folder").join("viewer")
}

/// Run `tests/viewer/setup.sh` once (bounded), then copy this test's page
/// into the app; the app's folder.
fn app() -> PathBuf {
    static APP: OnceLock<PathBuf> = OnceLock::new();
    APP.get_or_init(|| {
        let dir = viewer_dir();
        let mut child = Command::new("bash")
            .arg(repo().join("tests/viewer/setup.sh"))
            .arg(&dir)
            .stdin(Stdio::null())
            .spawn()
            .expect("run tests/viewer/setup.sh");
        let started = Instant::now();
        let status = loop {
            if let Some(s) = child.try_wait().unwrap() {
                break s;
            }
            if started.elapsed() > SETUP_LIMIT {
                let _ = child.kill();
                let _ = child.wait();
                panic!("watchdog: tests/viewer/setup.sh still runs after {SETUP_LIMIT:?}");
            }
            std::thread::sleep(Duration::from_millis(100));
        };
        assert!(status.success(), "tests/viewer/setup.sh failed");
        let app = dir.join("app");
        for f in ["index.html", "boot.js"] {
            std::fs::copy(repo().join("tests/viewer").join(f), app.join(f)).unwrap();
        }
        app
    })
    .clone()
}

/// A static HTTP server on 127.0.0.1 with Range support (the app's
/// remote-file source reads an MCAP by ranges and refuses a server
/// without them): `/layout.json` is the shipped layout, `/data/NAME` a
/// file given to [`Server::start`], anything else a file of the app.
struct Server {
    port: u16,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Server {
    fn start(app: PathBuf, data: Vec<(String, PathBuf)>) -> Server {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let port = listener.local_addr().unwrap().port();
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let routes = Arc::new((app, data));
        let thread = std::thread::spawn(move || {
            for conn in listener.incoming() {
                if flag.load(Ordering::Relaxed) {
                    break;
                }
                let Ok(conn) = conn else { continue };
                let routes = routes.clone();
                std::thread::spawn(move || {
                    let _ = serve(conn, &routes.0, &routes.1);
                });
            }
        });
        Server { port, stop, thread: Some(thread) }
    }

    fn url(&self, path: &str) -> String {
        format!("http://127.0.0.1:{}{path}", self.port)
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        let _ = TcpStream::connect(("127.0.0.1", self.port));
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Answer the requests of one connection (keep-alive) until it closes.
fn serve(conn: TcpStream, app: &Path, data: &[(String, PathBuf)]) -> std::io::Result<()> {
    conn.set_read_timeout(Some(Duration::from_secs(30)))?;
    let mut reader = BufReader::new(conn.try_clone()?);
    let mut out = conn;
    loop {
        let mut line = String::new();
        if reader.read_line(&mut line)? == 0 {
            return Ok(());
        }
        let mut parts = line.split_whitespace();
        let (method, target) = (parts.next().unwrap_or(""), parts.next().unwrap_or("/"));
        let mut range = None;
        loop {
            let mut h = String::new();
            if reader.read_line(&mut h)? == 0 || h.trim().is_empty() {
                break;
            }
            if let Some((k, v)) = h.split_once(':')
                && k.eq_ignore_ascii_case("range")
            {
                range = Some(v.trim().to_string());
            }
        }
        let path = target.split(['?', '#']).next().unwrap_or("/");
        let file = match path {
            "/layout.json" => Some(repo().join("docs/foxglove/fleet-layout.json")),
            p if p.starts_with("/data/") => {
                data.iter().find(|(n, _)| p == format!("/data/{n}")).map(|(_, f)| f.clone())
            }
            p if !p.contains("..") => Some(app.join(p.trim_start_matches('/'))),
            _ => None,
        };
        let body = file.as_ref().filter(|f| f.is_file()).and_then(|f| std::fs::read(f).ok());
        let Some(body) = body else {
            out.write_all(b"HTTP/1.1 404 Not Found\r\nContent-Length: 0\r\n\r\n")?;
            continue;
        };
        let kind = match path.rsplit('.').next().unwrap_or("") {
            "html" => "text/html",
            "js" => "text/javascript",
            "json" => "application/json",
            "wasm" => "application/wasm",
            "png" => "image/png",
            "svg" => "image/svg+xml",
            "css" => "text/css",
            _ => "application/octet-stream",
        };
        let total = body.len();
        let (status, lo, hi) = match range
            .as_deref()
            .and_then(|r| r.strip_prefix("bytes="))
            .and_then(|r| r.split_once('-'))
        {
            Some((a, b)) => {
                let (lo, hi) = match (a.parse::<usize>().ok(), b.parse::<usize>().ok()) {
                    (Some(lo), Some(hi)) => (lo, hi.min(total.saturating_sub(1))),
                    (Some(lo), None) => (lo, total.saturating_sub(1)),
                    (None, Some(n)) => (total.saturating_sub(n), total.saturating_sub(1)),
                    (None, None) => (1, 0),
                };
                if lo > hi || lo >= total {
                    let head = format!(
                        "HTTP/1.1 416 Range Not Satisfiable\r\nContent-Range: bytes */{total}\r\nContent-Length: 0\r\n\r\n"
                    );
                    out.write_all(head.as_bytes())?;
                    continue;
                }
                ("206 Partial Content", lo, hi)
            }
            None => ("200 OK", 0, total.saturating_sub(1)),
        };
        let len = if total == 0 { 0 } else { hi - lo + 1 };
        let mut head = format!(
            "HTTP/1.1 {status}\r\nContent-Type: {kind}\r\nContent-Length: {len}\r\nAccept-Ranges: bytes\r\n\
             Access-Control-Allow-Origin: *\r\nAccess-Control-Expose-Headers: Accept-Ranges, Content-Range, Content-Length\r\n\
             Cache-Control: no-store\r\n"
        );
        if status.starts_with("206") {
            head += &format!("Content-Range: bytes {lo}-{hi}/{total}\r\n");
        }
        head += "\r\n";
        out.write_all(head.as_bytes())?;
        if method != "HEAD" && len > 0 {
            out.write_all(&body[lo..=hi])?;
        }
    }
}

/// A relay on 127.0.0.1 for an app that offers only the WebSocket
/// subprotocol `foxglove.websocket.v1` (Foxglove Studio 1.48) to the
/// Foxglove SDK's server, which accepts `foxglove.sdk.v1`: it renames the
/// subprotocol in the opening handshake (the request's, then the
/// answer's), and from then on copies the bytes both ways unchanged.
struct Relay {
    port: u16,
    stop: Arc<AtomicBool>,
    conns: Arc<Mutex<Vec<TcpStream>>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Relay {
    fn start(upstream: u16) -> Relay {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let port = listener.local_addr().unwrap().port();
        let stop = Arc::new(AtomicBool::new(false));
        let conns = Arc::new(Mutex::new(Vec::new()));
        let (flag, open) = (stop.clone(), conns.clone());
        let thread = std::thread::spawn(move || {
            for client in listener.incoming() {
                if flag.load(Ordering::Relaxed) {
                    break;
                }
                let Ok(client) = client else { continue };
                let open = open.clone();
                std::thread::spawn(move || {
                    let _ = relay(client, upstream, &open);
                });
            }
        });
        Relay { port, stop, conns, thread: Some(thread) }
    }
}

impl Drop for Relay {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        let _ = TcpStream::connect(("127.0.0.1", self.port));
        for c in self.conns.lock().unwrap().iter() {
            let _ = c.shutdown(Shutdown::Both);
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Read an HTTP head (up to the blank line) from `r`.
fn head(r: &mut impl Read) -> std::io::Result<String> {
    let mut bytes = Vec::new();
    let mut b = [0u8; 1];
    while !bytes.ends_with(b"\r\n\r\n") {
        if r.read(&mut b)? == 0 {
            return Err(std::io::ErrorKind::UnexpectedEof.into());
        }
        bytes.push(b[0]);
    }
    Ok(String::from_utf8_lossy(&bytes).into_owned())
}

/// `head` with its `Sec-WebSocket-Protocol` header's value set to `to`.
fn rename_subprotocol(head: &str, to: &str) -> String {
    head.split_inclusive("\r\n")
        .map(|l| match l.split_once(':') {
            Some((k, _)) if k.eq_ignore_ascii_case("sec-websocket-protocol") => format!("{k}: {to}\r\n"),
            _ => l.to_string(),
        })
        .collect()
}

fn relay(mut client: TcpStream, upstream: u16, open: &Mutex<Vec<TcpStream>>) -> std::io::Result<()> {
    let request = head(&mut client)?;
    let mut server = TcpStream::connect(("127.0.0.1", upstream))?;
    server.write_all(rename_subprotocol(&request, "foxglove.sdk.v1").as_bytes())?;
    let answer = head(&mut server)?;
    client.write_all(rename_subprotocol(&answer, "foxglove.websocket.v1").as_bytes())?;
    open.lock().unwrap().extend([client.try_clone()?, server.try_clone()?]);
    let (mut c2, mut s2) = (client.try_clone()?, server.try_clone()?);
    let up = std::thread::spawn(move || {
        let _ = std::io::copy(&mut c2, &mut s2);
        let _ = s2.shutdown(Shutdown::Both);
    });
    let _ = std::io::copy(&mut server, &mut client);
    let _ = client.shutdown(Shutdown::Both);
    let _ = up.join();
    Ok(())
}

/// Headless Chromium in a process group of its own, driven over the
/// DevTools protocol (one page); stopped, with its profile folder removed,
/// when dropped.
struct Browser {
    // Dropped in this order: the connection, chromium's group, then its profile.
    ws: WebSocket<MaybeTlsStream<TcpStream>>,
    _chromium: Group,
    _profile: Dir,
    next_id: u64,
    /// Console messages and exceptions, as they came.
    log: Vec<String>,
}

impl Browser {
    fn start(name: &str) -> Browser {
        use std::os::unix::process::CommandExt;
        let profile = Dir::new(&format!("chromium-{name}"));
        let child = Command::new("chromium")
            .args([
                "--headless=new",
                "--no-sandbox",
                "--disable-gpu-sandbox",
                "--enable-unsafe-swiftshader",
                "--use-angle=swiftshader",
                "--ignore-gpu-blocklist",
                "--no-first-run",
                "--no-default-browser-check",
                "--disable-extensions",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--remote-debugging-address=127.0.0.1",
                "--remote-debugging-port=0",
                &format!("--window-size={WIDTH},{HEIGHT}"),
                &format!("--user-data-dir={}", profile.s()),
                "about:blank",
            ])
            .args(["--disable-breakpad", "--disable-crash-reporter"])
            // Whatever it writes outside its profile (crash database, caches, temporary files) goes into it.
            .envs(["HOME", "TMPDIR", "XDG_CONFIG_HOME", "XDG_CACHE_HOME"].map(|k| (k, profile.s())))
            .process_group(0)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start chromium (tests/viewer/setup.sh installs it)");
        let chromium = Group(child);
        // Chromium writes the port it chose into its profile.
        let port_file = profile.path("DevToolsActivePort");
        let until = Instant::now() + Duration::from_secs(60);
        let port: u16 = loop {
            if let Some(p) = std::fs::read_to_string(&port_file).ok().and_then(|s| s.lines().next()?.parse().ok()) {
                break p;
            }
            assert!(Instant::now() < until, "chromium opened no DevTools port within 60 s");
            std::thread::sleep(Duration::from_millis(100));
        };
        let ws = connect_page(port);
        let mut b = Browser { ws, _chromium: chromium, _profile: profile, next_id: 0, log: Vec::new() };
        for domain in ["Runtime", "Page"] {
            b.call(&format!("{domain}.enable"), serde_json::json!({}));
        }
        b.call(
            "Emulation.setDeviceMetricsOverride",
            serde_json::json!({"width": WIDTH, "height": HEIGHT, "deviceScaleFactor": 1, "mobile": false}),
        );
        b
    }

    /// Call `method` and wait for its result, keeping the events that come meanwhile.
    fn call(&mut self, method: &str, params: serde_json::Value) -> serde_json::Value {
        self.next_id += 1;
        let id = self.next_id;
        let msg = serde_json::json!({"id": id, "method": method, "params": params});
        self.ws.send(Message::text(msg.to_string())).expect("send to chromium");
        let until = Instant::now() + Duration::from_secs(60);
        loop {
            assert!(Instant::now() < until, "chromium did not answer {method} within 60 s");
            if let Some(v) = self.read()
                && v["id"].as_u64() == Some(id)
            {
                assert!(v.get("error").is_none(), "{method}: {}", v["error"]);
                return v["result"].clone();
            }
        }
    }

    /// One message from chromium (none within 200 ms: `None`); events go to the log.
    fn read(&mut self) -> Option<serde_json::Value> {
        let msg = match self.ws.read() {
            Ok(Message::Text(t)) => t,
            Ok(_) => return None,
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) =>
            {
                return None;
            }
            Err(e) => panic!("the DevTools connection failed: {e}"),
        };
        let v: serde_json::Value = serde_json::from_str(msg.as_str()).unwrap();
        let p = &v["params"];
        match v["method"].as_str() {
            Some("Runtime.consoleAPICalled") => {
                let args: Vec<String> = p["args"]
                    .as_array()
                    .map(|a| {
                        a.iter()
                            .map(|x| match &x["value"] {
                                serde_json::Value::String(s) => s.clone(),
                                serde_json::Value::Null => x["description"].as_str().unwrap_or("").to_string(),
                                other => other.to_string(),
                            })
                            .collect()
                    })
                    .unwrap_or_default();
                self.log.push(format!("console.{}: {}", p["type"].as_str().unwrap_or("?"), args.join(" ")));
            }
            Some("Runtime.exceptionThrown") => {
                let d = &p["exceptionDetails"];
                let what = d["exception"]["description"].as_str().or(d["text"].as_str()).unwrap_or("?");
                self.log.push(format!("EXCEPTION: {what}"));
            }
            _ => {}
        }
        Some(v)
    }

    /// Keep reading events for `d`.
    fn pump(&mut self, d: Duration) {
        let until = Instant::now() + d;
        while Instant::now() < until {
            self.read();
        }
    }

    /// Evaluate `js` in the page; its value.
    fn eval(&mut self, js: &str) -> serde_json::Value {
        let r = self.call("Runtime.evaluate", serde_json::json!({"expression": js, "returnByValue": true}));
        r["result"]["value"].clone()
    }

    /// Open `url` and wait for the app's first render.
    fn open(&mut self, url: &str) {
        self.log.push(format!("open {url}"));
        self.call("Page.navigate", serde_json::json!({"url": url}));
        let until = Instant::now() + APP_LIMIT;
        while !self.log.iter().any(|l| l.contains("fleet-test: app rendered")) {
            assert!(!self.log.iter().any(|l| l.contains("fleet-test: boot failed")), "{:#?}", self.log);
            assert!(Instant::now() < until, "the app did not render within {APP_LIMIT:?}: {:#?}", self.log);
            self.read();
        }
    }

    /// A PNG screenshot of the page's region `clip` (x, y, width, height).
    fn screenshot(&mut self, clip: Option<[f64; 4]>) -> Vec<u8> {
        use base64::Engine;
        let mut params = serde_json::json!({"format": "png"});
        if let Some([x, y, width, height]) = clip {
            params["clip"] = serde_json::json!({"x": x, "y": y, "width": width, "height": height, "scale": 1});
        }
        let r = self.call("Page.captureScreenshot", params);
        base64::engine::general_purpose::STANDARD.decode(r["data"].as_str().unwrap()).unwrap()
    }
}

impl Browser {
    /// A PNG screenshot of the whole page, scaled by `scale`.
    fn screenshot_scaled(&mut self, scale: f64) -> Vec<u8> {
        use base64::Engine;
        let clip = serde_json::json!({"x": 0, "y": 0, "width": WIDTH, "height": HEIGHT, "scale": scale});
        let r = self.call("Page.captureScreenshot", serde_json::json!({"format": "png", "clip": clip}));
        base64::engine::general_purpose::STANDARD.decode(r["data"].as_str().unwrap()).unwrap()
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.ws.close(None);
    }
}

/// A process this test started in a process group of its own, led by it:
/// when dropped, the group gets SIGTERM, and SIGKILL if the leader has not
/// ended within 10 s.
struct Group(Child);

impl Drop for Group {
    fn drop(&mut self) {
        let group = -(self.0.id() as i32);
        // SAFETY: signals the process group this test started.
        unsafe { libc::kill(group, libc::SIGTERM) };
        let until = Instant::now() + Duration::from_secs(10);
        while self.0.try_wait().ok().flatten().is_none() && Instant::now() < until {
            std::thread::sleep(Duration::from_millis(50));
        }
        // SAFETY: as above; whatever of the group is left.
        unsafe { libc::kill(group, libc::SIGKILL) };
        let _ = self.0.wait();
    }
}

/// The DevTools WebSocket of chromium's first page, on `port`.
fn connect_page(port: u16) -> WebSocket<MaybeTlsStream<TcpStream>> {
    let until = Instant::now() + Duration::from_secs(30);
    let url = loop {
        // Chromium keeps the connection open: read the head, then Content-Length bytes.
        let list = (|| -> std::io::Result<String> {
            let mut s = TcpStream::connect(("127.0.0.1", port))?;
            s.set_read_timeout(Some(Duration::from_secs(5)))?;
            s.write_all(format!("GET /json/list HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n").as_bytes())?;
            let h = head(&mut s)?;
            let len = h
                .lines()
                .find_map(|l| l.split_once(':').filter(|(k, _)| k.eq_ignore_ascii_case("content-length")))
                .and_then(|(_, v)| v.trim().parse::<usize>().ok())
                .unwrap_or(0);
            let mut body = vec![0; len];
            s.read_exact(&mut body)?;
            Ok(h + &String::from_utf8_lossy(&body))
        })();
        let page = list.ok().and_then(|b| {
            let json = &b[b.find("\r\n\r\n")? + 4..];
            let targets: serde_json::Value = serde_json::from_str(json).ok()?;
            let t = targets.as_array()?.iter().find(|t| t["type"] == "page")?;
            t["webSocketDebuggerUrl"].as_str().map(String::from)
        });
        if let Some(u) = page {
            break u;
        }
        assert!(Instant::now() < until, "chromium listed no page within 30 s");
        std::thread::sleep(Duration::from_millis(200));
    };
    let (ws, _) = tungstenite::connect(url.as_str()).expect("connect to chromium's page");
    if let MaybeTlsStream::Plain(s) = ws.get_ref() {
        s.set_read_timeout(Some(Duration::from_millis(200))).unwrap();
    }
    ws
}

/// Click the element whose own text is `text` (a tab, a button).
const CLICK: &str = r#"(function (text) {
  const own = (e) => [...e.childNodes].filter((n) => n.nodeType === 3).map((n) => n.textContent).join("").trim();
  const hit = [...document.querySelectorAll("*")].find((e) => own(e) === text);
  if (!hit) return false;
  (hit.closest("button, [role=tab], [role=button], li, a") || hit).click();
  return true;
})"#;

/// The 3D panel's canvas: the largest canvas of the page (x, y, width, height).
const CANVAS: &str = r#"(function () {
  const all = [...document.querySelectorAll("canvas")].map((c) => c.getBoundingClientRect());
  all.sort((a, b) => b.width * b.height - a.width * a.height);
  return all.length ? [all[0].x, all[0].y, all[0].width, all[0].height] : null;
})()"#;

/// The colour of a robot in `state` as the scene draws it (0-255).
fn state_colour(state: &str) -> [u8; 3] {
    use fleet_core::wire::RobotState::*;
    let s = [Wander, Acquire, Follow, SeekGoal, Deliver, Consume, Graze, Failed]
        .into_iter()
        .find(|s| s.name() == state)
        .unwrap_or_else(|| panic!("no robot state {state}"));
    fleet_monitor::recorder::state_rgb(s).map(|c| (c * 255.0).round() as u8)
}

/// A screenshot decoded: its width, height and RGB pixels, row by row.
struct Image {
    w: usize,
    h: usize,
    px: Vec<[u8; 3]>,
}

impl Image {
    fn decode(png: &[u8]) -> Image {
        let decoder = png::Decoder::new(png);
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        let px = buf[..info.buffer_size()].chunks(info.color_type.samples()).map(|p| [p[0], p[1], p[2]]).collect();
        Image { w: info.width as usize, h: info.height as usize, px }
    }

    fn at(&self, x: usize, y: usize) -> [u8; 3] {
        self.px[y * self.w + x]
    }

    /// The commonest pixel colour: the 3D panel's floor.
    fn commonest(&self) -> [u8; 3] {
        let mut counts = std::collections::BTreeMap::new();
        for p in &self.px {
            *counts.entry(*p).or_insert(0usize) += 1;
        }
        counts.into_iter().max_by_key(|&(p, n)| (n, p)).unwrap().0
    }

    /// Pixels within `r` pixels of (`cx`, `cy`) for which `f` holds.
    fn near(&self, (cx, cy): (f64, f64), r: f64, f: impl Fn([u8; 3]) -> bool) -> usize {
        let (x0, x1) = ((cx - r).floor().max(0.0) as usize, ((cx + r).ceil() as usize).min(self.w.saturating_sub(1)));
        let (y0, y1) = ((cy - r).floor().max(0.0) as usize, ((cy + r).ceil() as usize).min(self.h.saturating_sub(1)));
        let mut n = 0;
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (dx, dy) = (x as f64 - cx, y as f64 - cy);
                if dx * dx + dy * dy <= r * r && f(self.at(x, y)) {
                    n += 1;
                }
            }
        }
        n
    }
}

/// Whether pixel `p` has the hue of `colour` (a saturated one): the panel
/// lights its spheres, so a robot's pixels run from dark to bright shades
/// of its colour; each is compared by its channels over its brightest
/// one, within [`TOLERANCE`]. Greys never match.
fn like(p: [u8; 3], colour: [u8; 3]) -> bool {
    let hue = |p: [u8; 3]| {
        let m = f32::from(p[0].max(p[1]).max(p[2]).max(1));
        [f32::from(p[0]) / m, f32::from(p[1]) / m, f32::from(p[2]) / m]
    };
    let (hi, lo) = (p[0].max(p[1]).max(p[2]), p[0].min(p[1]).min(p[2]));
    let (h, want) = (hue(p), hue(colour));
    hi >= 60 && f32::from(hi - lo) >= 0.4 * f32::from(hi) && (0..3).all(|i| (h[i] - want[i]).abs() <= TOLERANCE)
}

/// Whether pixel `p` is `colour` drawn over `floor`, at least half
/// covering it (an antialiased line's edge mixes the two, whatever the
/// app's theme makes the floor): `p` lies within 24 of the straight line
/// in RGB from `floor` to `colour`, at least half way along it.
fn blended(p: [u8; 3], colour: [u8; 3], floor: [u8; 3]) -> bool {
    let f = |c: [u8; 3]| c.map(f64::from);
    let (p, c, b) = (f(p), f(colour), f(floor));
    let d: Vec<f64> = (0..3).map(|i| c[i] - b[i]).collect();
    let len2: f64 = d.iter().map(|v| v * v).sum();
    if len2 < 60.0 * 60.0 {
        return false; // the colour is too near the floor's to tell
    }
    let a = (0..3).map(|i| (p[i] - b[i]) * d[i]).sum::<f64>() / len2;
    let off: f64 = (0..3).map(|i| (p[i] - b[i] - a * d[i]).powi(2)).sum::<f64>().sqrt();
    (0.5..=1.1).contains(&a) && off <= 24.0
}

/// The obstacles' colour as the panel draws their tops (within 6 of [`OBSTACLE`]).
fn obstacle_like(p: [u8; 3]) -> bool {
    (0..3).all(|i| p[i].abs_diff(OBSTACLE[i]) <= 6)
}

/// One robot in one world state of a recording.
#[derive(Clone, Debug)]
struct Robot {
    x: f64,
    y: f64,
    state: String,
    failed: bool,
}

/// The world states of the recording `bytes`, indexed by step (a missing
/// one, as in a file still being written, ends them).
fn worlds(bytes: &[u8]) -> Vec<Vec<Robot>> {
    let mut decoder = fleet_monitor::decode::Decoder::default();
    let mut out: Vec<Vec<Robot>> = Vec::new();
    let Ok(stream) = mcap::MessageStream::new(bytes) else { return out };
    for m in stream {
        // A file still being written ends in a chunk not yet whole.
        let Ok(m) = m else { break };
        if m.channel.topic != "/world" {
            continue;
        }
        let w = decoder.value(&m.channel, &m.data).unwrap();
        if w["step"].as_u64() != Some(out.len() as u64) {
            break;
        }
        let robots = w["robots"].as_array().unwrap();
        out.push(
            robots
                .iter()
                .map(|r| Robot {
                    x: r["x"].as_f64().unwrap(),
                    y: r["y"].as_f64().unwrap(),
                    state: r["state"].as_str().unwrap().to_string(),
                    failed: r["failed"] == true,
                })
                .collect(),
        );
    }
    out
}

/// The fixed scene of a recording, as `/scene/static` draws it.
struct Arena {
    /// Centre and radius of each obstacle.
    obstacles: Vec<(f64, f64, f64)>,
    /// Centre and radius of the home base.
    home: (f64, f64, f64),
    /// The arena's side (its border runs from (0, 0) to (side, side)).
    side: f64,
}

fn arena(bytes: &[u8]) -> Arena {
    let mut decoder = fleet_monitor::decode::Decoder::default();
    for m in mcap::MessageStream::new(bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic != "/scene/static" {
            continue;
        }
        let v = decoder.value(&m.channel, &m.data).unwrap();
        let entity = |id: &str| v["entities"].as_array().unwrap().iter().find(|e| e["id"] == id).unwrap().clone();
        let circle = |c: &serde_json::Value| {
            let p = &c["pose"]["position"];
            (p["x"].as_f64().unwrap(), p["y"].as_f64().unwrap(), c["size"]["x"].as_f64().unwrap() / 2.0)
        };
        let obstacles = entity("obstacles")["cylinders"].as_array().unwrap().iter().map(circle).collect();
        let home = circle(&entity("home")["cylinders"][0]);
        let side = entity("arena")["lines"][0]["points"][1]["x"].as_f64().unwrap();
        return Arena { obstacles, home, side };
    }
    panic!("no /scene/static in the recording");
}

/// Where the 3D panel drew the arena: arena point (x, y) is pixel
/// `origin + x * ux + y * uy`.
struct Drawn {
    origin: (f64, f64),
    ux: (f64, f64),
    uy: (f64, f64),
}

impl Drawn {
    /// Find the arena in the panel's screenshot by its obstacles, whatever
    /// the app's theme: the box around the pixels of the obstacles' colour
    /// is the box around their discs (no robot, trail or label covers an
    /// obstacle's edge from above), which gives the scale and the offset;
    /// of the eight ways to lay the arena on it, the one that puts the
    /// obstacles' centres on pixels of their colour is the one drawn (most
    /// of them must be, or the scene is not there).
    fn find(img: &Image, arena: &Arena) -> Drawn {
        let (mut left, mut right, mut top, mut bottom) = (usize::MAX, 0, usize::MAX, 0);
        for y in 0..img.h {
            for x in 0..img.w {
                if obstacle_like(img.at(x, y)) {
                    (left, right, top, bottom) = (left.min(x), right.max(x), top.min(y), bottom.max(y));
                }
            }
        }
        assert!(left < right && top < bottom, "no obstacle in the 3D panel");
        let (left, right, top, bottom) = (left as f64, right as f64 + 1.0, top as f64, bottom as f64 + 1.0);
        let lo = |f: fn(&(f64, f64, f64)) -> f64| arena.obstacles.iter().map(f).fold(f64::INFINITY, f64::min);
        let hi = |f: fn(&(f64, f64, f64)) -> f64| arena.obstacles.iter().map(f).fold(f64::NEG_INFINITY, f64::max);
        let (x0, x1) = (lo(|o| o.0 - o.2), hi(|o| o.0 + o.2));
        let (y0, y1) = (lo(|o| o.1 - o.2), hi(|o| o.1 + o.2));
        let mut best: Option<(usize, Drawn)> = None;
        for k in 0..8 {
            let (flip_x, flip_y, swap) = (k & 1 == 1, k & 2 == 2, k & 4 == 4);
            // Pixels a foot along the panel's x and y, and where the
            // obstacles' box starts on each, for arena x and y.
            let (sx, sy) = if swap {
                ((bottom - top) / (x1 - x0), (right - left) / (y1 - y0))
            } else {
                ((right - left) / (x1 - x0), (bottom - top) / (y1 - y0))
            };
            if (sx / sy - 1.0).abs() >= 0.05 {
                continue;
            }
            // Arena x along one screen axis, arena y along the other.
            let (ax_lo, ax_hi, ay_lo, ay_hi) =
                if swap { (top, bottom, left, right) } else { (left, right, top, bottom) };
            let (ox, ex) = if flip_x { (ax_hi + x0 * sx, -sx) } else { (ax_lo - x0 * sx, sx) };
            let (oy, ey) = if flip_y { (ay_lo - y0 * sy, sy) } else { (ay_hi + y0 * sy, -sy) };
            let d = if swap {
                Drawn { origin: (oy, ox), ux: (0.0, ex), uy: (ey, 0.0) }
            } else {
                Drawn { origin: (ox, oy), ux: (ex, 0.0), uy: (0.0, ey) }
            };
            let hits = arena.obstacles.iter().filter(|o| img.near(d.px(o.0, o.1), 1.5, obstacle_like) > 0).count();
            if best.as_ref().is_none_or(|(b, _)| hits > *b) {
                best = Some((hits, d));
            }
        }
        let (hits, d) = best.unwrap_or_else(|| {
            panic!("the obstacles' box is not to scale: {left}-{right} x {top}-{bottom} pixels for {x0}-{x1} x {y0}-{y1} ft")
        });
        assert!(
            hits * 10 >= arena.obstacles.len() * 8,
            "the obstacles are not where their box says: {hits} of {} found",
            arena.obstacles.len()
        );
        d
    }

    fn px(&self, x: f64, y: f64) -> (f64, f64) {
        (self.origin.0 + x * self.ux.0 + y * self.uy.0, self.origin.1 + x * self.ux.1 + y * self.uy.1)
    }

    /// Pixels a foot.
    fn scale(&self) -> f64 {
        self.ux.0.hypot(self.ux.1)
    }
}

/// Assert that every robot of `robots` in a state of a colour of its own
/// (wander is grey, like the panel's own lines) is drawn where it is: its
/// sphere's disc holds at least [`ROBOT_PIXELS`] pixels of its state's
/// colour.
fn assert_robots_drawn(img: &Image, view: &Drawn, robots: &[Robot], what: &str) {
    let mut checked = 0;
    for (k, r) in robots.iter().enumerate() {
        let state = if r.failed { "failed" } else { r.state.as_str() };
        if ["wander", "acquire", "follow", "seek_goal"].contains(&state) && !r.failed {
            continue;
        }
        let n = img.near(view.px(r.x, r.y), 0.5 * view.scale(), |p| like(p, state_colour(state)));
        assert!(n >= ROBOT_PIXELS, "{what}: robot {k} ({state}) is not drawn at ({}, {}): {n} pixels", r.x, r.y);
        checked += 1;
    }
    assert!(checked > 0, "{what}: no robot in a colour of its own to look for");
}

/// Points of the robots' paths up to step `before` (robot, step, x, y)
/// that only the whole trail draws: each where its robot moved into it and
/// out of it while up (so a drawn segment, solid or a dash, touches it),
/// at least [`RECENT_FT`] from everywhere that robot was from step `after`
/// on, at least 1.5 ft from every robot then (their spheres), at least
/// 0.7 ft from where any other robot was before `before` (its trail), not on the
/// home base, an obstacle or the border. Up to four a robot, spread over
/// its path.
fn early_points(worlds: &[Vec<Robot>], arena: &Arena, before: usize, after: usize) -> Vec<(usize, usize, f64, f64)> {
    let dist = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).hypot(a.1 - b.1);
    let robots = worlds[0].len();
    let mut out = Vec::new();
    for k in 0..robots {
        let later: Vec<(f64, f64)> = worlds[after..].iter().map(|w| (w[k].x, w[k].y)).collect();
        let anyone: Vec<(f64, f64)> = worlds[after..].iter().flat_map(|w| w.iter().map(|r| (r.x, r.y))).collect();
        // Where the others went before: their trails lie there too, and the
        // last drawn covers the rest (robots carrying one attractor move as
        // one body, on one path).
        let others: Vec<(f64, f64)> = worlds[..before.min(worlds.len())]
            .iter()
            .flat_map(|w| w.iter().enumerate().filter(|(j, _)| *j != k).map(|(_, r)| (r.x, r.y)))
            .collect();
        let candidates: Vec<usize> = (1..before.min(worlds.len() - 1))
            .filter(|&e| {
                let (a, p, b) = (&worlds[e - 1][k], &worlds[e][k], &worlds[e + 1][k]);
                let at = (p.x, p.y);
                !(a.failed || p.failed || b.failed)
                    && dist((a.x, a.y), at) > 0.2
                    && dist(at, (b.x, b.y)) > 0.2
                    && later.iter().all(|&q| dist(q, at) >= RECENT_FT)
                    && anyone.iter().all(|&q| dist(q, at) >= 1.5)
                    && others.iter().all(|&q| dist(q, at) >= 0.7)
                    && dist(at, (arena.home.0, arena.home.1)) >= arena.home.2 + 1.0
                    && arena.obstacles.iter().all(|o| dist(at, (o.0, o.1)) >= o.2 + 0.5)
                    && at.0.min(at.1) >= 1.0
                    && at.0.max(at.1) <= arena.side - 1.0
            })
            .collect();
        let n = candidates.len();
        for j in 0..n.min(4) {
            let e = candidates[j * n / n.min(4)];
            out.push((k, e, worlds[e][k].x, worlds[e][k].y));
        }
    }
    out
}

/// Assert that the trail of each of `points` (robot, step, x, y) is drawn
/// there: at least [`TRAIL_PIXELS`] pixels of its robot's path colour
/// within 0.5 ft ([`blended`] with the panel's floor, as a line a pixel or
/// two wide is drawn); and that the points are of two robots at least.
fn assert_trails_drawn(img: &Image, view: &Drawn, points: &[(usize, usize, f64, f64)], what: &str) {
    let robots: std::collections::BTreeSet<usize> = points.iter().map(|p| p.0).collect();
    assert!(robots.len() >= 2, "{what}: too few points of early paths to look for: {points:?}");
    let floor = img.commonest();
    for &(k, step, x, y) in points {
        let colour = fleet_monitor::recorder::path_rgb(k);
        let n = img.near(view.px(x, y), 0.5 * view.scale(), |p| blended(p, colour, floor));
        assert!(
            n >= TRAIL_PIXELS,
            "{what}: robot {k}'s trail is not drawn where it was at step {step}, ({x:.2}, {y:.2}): {n} pixels of its colour"
        );
    }
}

/// One opening of the app: what it showed.
struct Shown {
    /// The 3D panel's screenshot (PNG).
    panel: Vec<u8>,
    /// The page's visible text with the Problems tab open.
    problems_text: String,
    /// The page's visible text with the layout's panels (topic list).
    text: String,
}

/// Open the app at `url` in `browser`, wait until the Data Source Info panel
/// lists `/scene` and `settle` more, and take what it shows; screenshots
/// and the browser's log go to `target/viewer/shots/NAME.*`.
fn look(browser: &mut Browser, url: &str, name: &str, settle: Duration) -> Shown {
    browser.open(url);
    let until = Instant::now() + APP_LIMIT;
    let mut text = String::new();
    while !text.contains("/scene/static") {
        assert!(Instant::now() < until, "no /scene/static listed within {APP_LIMIT:?}: {text}\n{:#?}", browser.log);
        browser.pump(Duration::from_millis(500));
        text = browser.eval("document.body.innerText").as_str().unwrap_or("").to_string();
    }
    browser.pump(settle);
    text = browser.eval("document.body.innerText").as_str().unwrap_or("").to_string();
    let shots = viewer_dir().join("shots");
    std::fs::create_dir_all(&shots).unwrap();
    std::fs::write(shots.join(format!("{name}.png")), browser.screenshot(None)).unwrap();
    // The same at 60 %, small enough for the README (docs/pictures/live-fleet.png is the live one).
    let small = browser.screenshot_scaled(0.6);
    std::fs::write(shots.join(format!("{name}-small.png")), small).unwrap();
    let rect: Vec<f64> = serde_json::from_value(browser.eval(CANVAS)).expect("the 3D panel's canvas");
    let panel = browser.screenshot(Some([rect[0], rect[1], rect[2], rect[3]]));
    std::fs::write(shots.join(format!("{name}-3d.png")), &panel).unwrap();
    assert_eq!(browser.eval(&format!("{CLICK}({})", serde_json::json!("Problems"))), true, "no Problems tab");
    browser.pump(Duration::from_secs(2));
    let problems_text = browser.eval("document.body.innerText").as_str().unwrap_or("").to_string();
    std::fs::write(shots.join(format!("{name}-problems.png")), browser.screenshot(None)).unwrap();
    std::fs::write(shots.join(format!("{name}.log")), browser.log.join("\n") + "\n").unwrap();
    Shown { panel, problems_text, text }
}

/// The app reported no problem (its Problems list is empty, and it logged
/// none), and listed every one of `channels` (topic, schema) in the Data
/// Source Info panel.
fn assert_no_problem_and_every_channel(shown: &Shown, browser: &Browser, channels: &[(String, String)], what: &str) {
    let problems: Vec<&String> = browser.log.iter().filter(|l| l.contains("Player problem")).collect();
    assert!(problems.is_empty(), "{what}: the app reported problems: {problems:#?}");
    assert!(
        shown.problems_text.contains("No problems found"),
        "{what}: the Problems list is not empty:\n{}",
        shown.problems_text
    );
    for (topic, schema) in channels {
        let listed = shown.text.lines().any(|l| l.trim() == topic);
        assert!(
            listed && shown.text.contains(schema.as_str()),
            "{what}: {topic} ({schema}) not listed:\n{}",
            shown.text
        );
    }
}

/// `ns` after the epoch, as the app's `time` URL parameter reads it.
fn iso(ns: u64) -> String {
    let (s, frac) = (ns / 1_000_000_000, ns % 1_000_000_000);
    format!("1970-01-01T{:02}:{:02}:{:02}.{frac:09}Z", s / 3600, s / 60 % 60, s % 60)
}

/// How far a drawn shade may be from a state's colour, each channel over
/// the brightest.
const TOLERANCE: f32 = 0.1;
/// Pixels of a robot's colour within its sphere's disc that count as the
/// robot drawn (a sphere of 1 ft in a top-down view of the 64 ft arena
/// covers about 110; a trail through the disc, under it, fewer than 25).
const ROBOT_PIXELS: usize = 40;
/// The step a late live viewer comes after: 8 s in at 10 steps a second,
/// when the robots have spread from home, so parts of their paths lie
/// where they do not come back to soon.
const LATE_STEP: usize = 80;
/// Pixels of a robot's path colour within 0.5 ft of a point of its path
/// that count as its trail drawn there (at the tests' 10 pixels a foot, a
/// trail of 0.15 ft crossing that disc covers about 14 at least half, a
/// dash ending there half of that).
const TRAIL_PIXELS: usize = 4;
/// How far a point of an early path must be from where its robot went
/// since, in feet: what only the whole trail, not a recent part, draws.
const RECENT_FT: f64 = 2.5;
/// Steps of a trail that a trail of recent segments only would show (the
/// scene's trail once faded after 100 steps).
const RECENT_STEPS: usize = 150;
/// Pixels of the obstacles' colour that count as the fixed scene drawn.
const OBSTACLE_PIXELS: usize = 5000;
/// The obstacles' colour (`/scene/static`: 0.25, 0.25, 0.3) as the panel
/// lights their flat tops, seen from above.
const OBSTACLE: [u8; 3] = [71, 71, 83];

/// Pixels within 3 units of `colour` (a flat, unlit one).
fn pixels_at(png: &[u8], colour: [u8; 3]) -> usize {
    let decoder = png::Decoder::new(png);
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf[..info.buffer_size()]
        .chunks(info.color_type.samples())
        .filter(|p| (0..3).all(|i| p[i].abs_diff(colour[i]) <= 3))
        .count()
}

#[test]
fn a_recording_opens_in_foxglove_studio_with_no_problem_draws_the_robots_and_after_a_seek_their_whole_trails() {
    let _heavy = crate::harness::exclusive();
    let app = app();
    let dir = Dir::new("viewer-recording");
    let id = fleet_id("viewer-recording");
    let file = dir.path("run.mcap");
    let args = ["run", "--fleet-id", &id, "--robots", "3", "--work", "3", "--seed", "1", "--latency", "--kill", "1@30"];
    let record = ["--record", file.to_str().unwrap()];
    fleet(&[&args[..], &record].concat(), Duration::from_secs(120)).ok();
    assert_clean(&id);
    let bytes = std::fs::read(&file).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let channels: Vec<(String, String)> =
        summary.channels.values().map(|c| (c.topic.clone(), c.schema.as_ref().unwrap().name.clone())).collect();
    let (worlds, arena) = (worlds(&bytes), arena(&bytes));
    // A moment after the kill when a robot delivers: robot 1 stands failed
    // (red), another carries an attractor home (blue).
    let at = (40..worlds.len())
        .find(|&k| worlds[k].iter().any(|r| !r.failed && r.state == "deliver"))
        .expect("a robot delivers after the kill");
    assert!(worlds[at][1].failed);

    let server = Server::start(app, vec![("run.mcap".into(), file.clone())]);
    let mut browser = Browser::start("recording");
    // The URL a user opens a recording with: the remote-file data source, the layout, a time.
    let open = |layout: &str, step: usize| {
        format!(
            "{}?ds=remote-file&ds.url={}{layout}&time={}",
            server.url("/index.html"),
            server.url("/data/run.mcap"),
            iso(step as u64 * 100_000_000)
        )
    };
    let shown = look(&mut browser, &open("&layoutId=fleet", at), "recording", Duration::from_secs(8));
    assert_no_problem_and_every_channel(&shown, &browser, &channels, "the recording");
    let thrown: Vec<&String> = browser.log.iter().filter(|l| l.starts_with("EXCEPTION")).collect();
    assert!(thrown.is_empty(), "the app threw: {thrown:#?}");
    let obstacles = pixels_at(&shown.panel, OBSTACLE);
    assert!(obstacles >= OBSTACLE_PIXELS, "the obstacles are not drawn: {obstacles} pixels of their colour");
    let img = Image::decode(&shown.panel);
    let view = Drawn::find(&img, &arena);
    assert_robots_drawn(&img, &view, &worlds[at], &format!("the recording at step {at}"));

    // Opened at its last step (the app seeks there: it holds the last
    // message of each topic before that time), it draws the robots' whole
    // trails: where each was early in the run, long before the recent
    // steps, and far from where it went since.
    let late = worlds.len() - 1;
    assert!(late > 2 * RECENT_STEPS, "the run is too short to tell a whole trail from a recent one: {late} steps");
    let points = early_points(&worlds, &arena, late - RECENT_STEPS, late - RECENT_STEPS);
    let shown = look(&mut browser, &open("&layoutId=fleet", late), "recording-late", Duration::from_secs(8));
    assert_no_problem_and_every_channel(&shown, &browser, &channels, "the recording at its end");
    let img = Image::decode(&shown.panel);
    let view = Drawn::find(&img, &arena);
    assert_trails_drawn(&img, &view, &points, &format!("the recording opened at step {late}"));
    assert_robots_drawn(&img, &view, &worlds[late], &format!("the recording at step {late}"));

    drop(browser);
    drop(server);
}

#[test]
fn a_live_fleet_opens_in_foxglove_studio_with_no_problem_draws_the_robots_and_to_a_late_viewer_their_whole_trails() {
    use std::os::unix::process::CommandExt;
    let _heavy = crate::harness::exclusive();
    let app = app();
    let id = fleet_id("viewer-live");
    let dir = Dir::new("viewer-live");
    let file = dir.path("live.mcap");
    // A fleet at 10 steps a second whose robot 1 dies at step 20 (red from
    // then on), recorded too: the recording says where the robots were.
    let mut child = Command::new(fleet_bin())
        .args(["run", "--fleet-id", &id, "--live", "127.0.0.1:0", "--rate", "10", "--record", file.to_str().unwrap()])
        .args(["--robots", "3", "--work", "7", "--seed", "2", "--latency", "--kill", "1@20"])
        .process_group(0)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start fleet");
    let err = child.stderr.take().unwrap();
    let fleet_group = Fleet(child);
    let lines: Receiver<String> = {
        let (tx, rx) = channel();
        std::thread::spawn(move || {
            for l in BufReader::new(err).lines().map_while(Result::ok) {
                let _ = tx.send(l);
            }
        });
        rx
    };
    let until = Instant::now() + Duration::from_secs(60);
    let port: u16 = loop {
        let line = lines.recv_timeout(until.saturating_duration_since(Instant::now())).expect("no live view address");
        if let Some((_, addr)) = line.split_once(" on ws://") {
            break addr.rsplit_once(':').unwrap().1.trim().parse().unwrap();
        }
    };
    // A late viewer: the app connects only once the recording being written
    // (its chunks are closed at least every second) holds step [`LATE_STEP`], so the
    // steps up to there went by before it came.
    let partial = fleet_monitor::partial_path(&file, &id);
    let until = Instant::now() + Duration::from_secs(60);
    let before = loop {
        let n = std::fs::read(&partial).map(|b| worlds(&b).len()).unwrap_or(0);
        if n > LATE_STEP {
            break n - 1;
        }
        assert!(
            Instant::now() < until,
            "the live fleet's recording holds no step {LATE_STEP} within 60 s ({n} states)"
        );
        std::thread::sleep(Duration::from_millis(200));
    };
    let relay = Relay::start(port);
    let server = Server::start(app, Vec::new());
    let mut browser = Browser::start("live");
    // The URL a user opens a live fleet with: the Foxglove WebSocket data source and the
    // layout. Here, and only here, the live view's address is given to the app (through
    // the relay, see the module's doc); a token or origin the view may require goes here.
    let url = format!(
        "{}?ds=foxglove-websocket&ds.url=ws://127.0.0.1:{}&layoutId=fleet",
        server.url("/index.html"),
        relay.port
    );
    let shown = look(&mut browser, &url, "live", Duration::from_secs(10));
    // Every channel the live view serves, with its schema.
    let mut channels: Vec<(String, String)> = [
        ("/world", "fleet.WorldState"),
        ("/scene/static", "foxglove.SceneUpdate"),
        ("/scene/attractors", "foxglove.SceneUpdate"),
        ("/scene", "foxglove.SceneUpdate"),
        ("/events", "foxglove.Log"),
        ("/radio", "fleet.Radio"),
        ("/latency", "fleet.StepLatency"),
        ("/faults", "fleet.Fault"),
        ("/tf", "foxglove.FrameTransform"),
    ]
    .iter()
    .map(|(t, s)| (t.to_string(), s.to_string()))
    .collect();
    channels.extend((1..=4).map(|k| (format!("/scene/trail/{k}"), "foxglove.SceneUpdate".to_string())));
    assert_no_problem_and_every_channel(&shown, &browser, &channels, "the live fleet");
    // Connected: the app names the server (the fleet), as the SDK's server calls itself.
    // (The sidebar is narrow: the page's text may break the name across lines.)
    let joined = shown.text.replace('\n', "");
    assert!(joined.contains(&format!("fleet {id}")), "the app is not connected to fleet {id}:\n{}", shown.text);
    // Studio 1.48 reads a service's schemas as ROS message definitions, not
    // JSON Schemas, and throws on the services' advertisement (it has no
    // Service Call panel either); nothing else may throw.
    let thrown: Vec<&String> = browser
        .log
        .iter()
        .filter(|l| {
            l.starts_with("EXCEPTION")
                && !(l.contains("While searching datatypes for \"fleet.") && l.contains("_Request\""))
        })
        .collect();
    assert!(thrown.is_empty(), "the app threw: {thrown:#?}");
    let obstacles = pixels_at(&shown.panel, OBSTACLE);
    assert!(obstacles >= OBSTACLE_PIXELS, "the obstacles are not drawn: {obstacles} pixels of their colour");
    drop(browser);
    drop(server);
    drop(relay);
    drop(fleet_group);
    assert_clean(&id);
    // Where the robots were: the recording, closed as the fleet stopped.
    let bytes = std::fs::read(&file).expect("the live fleet's recording");
    let (worlds, arena) = (worlds(&bytes), arena(&bytes));
    let img = Image::decode(&shown.panel);
    let view = Drawn::find(&img, &arena);
    // Robot 1 died at step 20, two seconds in: it is drawn red where it fell.
    let fell = &worlds[before][1];
    assert!(fell.failed, "robot 1 is not down at step {before}");
    let red = img.near(view.px(fell.x, fell.y), 0.5 * view.scale(), |p| like(p, state_colour("failed")));
    assert!(red >= ROBOT_PIXELS, "the failed robot is not drawn where it fell: {red} red pixels");
    // The trails of the steps before the app came, which it got only as the
    // levels' last messages, sent again when it subscribed: the whole paths
    // (away from where the robots went after step `before`).
    let points = early_points(&worlds, &arena, before, before);
    assert_trails_drawn(
        &img,
        &view,
        &points,
        &format!("the live fleet, to a viewer that came at step {before} or later"),
    );
}

/// A fleet started by the test in a process group of its own, stopped as
/// Ctrl-C stops it when dropped (the group: `fleet` and the processes it
/// started), killed if it does not end within 20 s.
struct Fleet(Child);

impl Drop for Fleet {
    fn drop(&mut self) {
        let group = -(self.0.id() as i32);
        // SAFETY: signals the process group this test started.
        unsafe { libc::kill(group, libc::SIGINT) };
        let until = Instant::now() + Duration::from_secs(20);
        while self.0.try_wait().ok().flatten().is_none() && Instant::now() < until {
            std::thread::sleep(Duration::from_millis(50));
        }
        // SAFETY: as above; whatever of the group is left.
        unsafe { libc::kill(group, libc::SIGKILL) };
        let _ = self.0.wait();
    }
}
