//! The live view's door: the address the user named is served by this gate,
//! which reads each connection's HTTP upgrade request, refuses it unless its
//! `Origin` (and, on loopback, its `Host`) is allowed, and otherwise hands
//! the connection byte for byte to the Foxglove SDK's server, which listens
//! on a port of 127.0.0.1 the system picks.
//!
//! Why a gate: the SDK's server (0.30) completes the WebSocket handshake
//! itself and shows its users no request header, so an `Origin` can only be
//! checked before the SDK sees the connection. What the gate does not own:
//! the token the steering services take (checked by their handlers, see
//! [`super`]), and the SDK's inner port, which a local process that finds it
//! reaches without the `Origin` check (it can read the view, and steer only
//! with the token).

use std::net::{IpAddr, SocketAddr};
use std::sync::Arc;
use std::time::Duration;
use tokio::io::{AsyncReadExt as _, AsyncWriteExt as _};
use tokio::net::{TcpListener, TcpStream};

/// Longest upgrade request read (a browser's is well under 2 KiB).
const MAX_HEAD: usize = 16 * 1024;
/// Time a client has to send its upgrade request.
const HEAD_TIMEOUT: Duration = Duration::from_secs(5);

/// The origins a browser app is let in from without being named: the
/// Foxglove web app, and the desktop apps (Foxglove, Lichtblick), whose
/// pages are files. Any `http://localhost:PORT`, `http://127.0.0.1:PORT` or
/// `http://[::1]:PORT` is let in too: a Studio or Lichtblick served locally.
pub const APP_ORIGINS: [&str; 3] = ["https://app.foxglove.dev", "https://studio.foxglove.dev", "file://"];

/// Who may connect.
#[derive(Clone, Debug, Default)]
pub struct Access {
    /// The user let the view be served on an address other machines reach
    /// (`--live-expose`): the `Host` header is then not checked.
    pub expose: bool,
    /// Origins the user let in besides [`APP_ORIGINS`] (`--live-origin`).
    pub origins: Vec<String>,
}

/// Why a non-loopback address is refused (`None`: it may be served).
pub fn refuse_address(addr: SocketAddr, expose: bool) -> Option<String> {
    (!addr.ip().is_loopback() && !expose).then(|| {
        format!(
            "the live view would be served on {addr}, which other machines can reach: anyone who reaches it watches the fleet, \
             and steers it with the token; serve it on 127.0.0.1 (the default), or say --live-expose to mean it"
        )
    })
}

/// `Origin` as browsers send it, compared without case and trailing slash.
fn normal(origin: &str) -> String {
    origin.trim().trim_end_matches('/').to_ascii_lowercase()
}

/// `host[:port]` without its port; an IPv6 literal without its brackets.
fn host_name(host: &str) -> &str {
    let host = host.trim();
    if let Some(rest) = host.strip_prefix('[') {
        return rest.split_once(']').map_or(rest, |(h, _)| h);
    }
    host.rsplit_once(':').map_or(host, |(h, _)| h)
}

fn is_loopback_name(host: &str) -> bool {
    let host = host_name(host);
    host.eq_ignore_ascii_case("localhost") || host.parse::<IpAddr>().is_ok_and(|ip| ip.is_loopback())
}

impl Access {
    /// Whether a browser page of `origin` may connect.
    fn origin_allowed(&self, origin: &str) -> bool {
        let o = normal(origin);
        if APP_ORIGINS.iter().copied().chain(self.origins.iter().map(String::as_str)).any(|a| normal(a) == o) {
            return true;
        }
        o.strip_prefix("http://").is_some_and(|rest| !rest.contains('/') && is_loopback_name(rest))
    }

    /// Check an upgrade request's head: `Ok`, or why it is refused.
    pub fn check(&self, head: &str) -> Result<(), String> {
        let mut origin = None;
        let mut host = None;
        for line in head.split("\r\n").skip(1) {
            let Some((name, value)) = line.split_once(':') else { continue };
            if name.trim().eq_ignore_ascii_case("origin") {
                origin = Some(value.trim());
            } else if name.trim().eq_ignore_ascii_case("host") {
                host = Some(value.trim());
            }
        }
        if let Some(o) = origin
            && !self.origin_allowed(o)
        {
            return Err(format!(
                "origin {o} may not connect to this live view (allowed: no origin, {}, http://localhost:*, \
                 http://127.0.0.1:*{}; add one with --live-origin)",
                APP_ORIGINS.join(", "),
                self.origins.iter().map(|o| format!(", {o}")).collect::<String>()
            ));
        }
        // A page that renamed its host to 127.0.0.1 (DNS rebinding) still sends its own name.
        if !self.expose
            && let Some(h) = host
            && !is_loopback_name(h)
        {
            return Err(format!("host {h} is not a loopback name; this live view serves 127.0.0.1 only"));
        }
        Ok(())
    }
}

/// Serve `listener`'s connections, each checked and then joined to the SDK's server at `inner`.
pub async fn serve(listener: TcpListener, inner: SocketAddr, access: Arc<Access>) {
    while let Ok((stream, _)) = listener.accept().await {
        tokio::spawn(pass(stream, inner, access.clone()));
    }
}

/// One connection: its request read and checked, then joined to `inner` (or refused with 403).
async fn pass(mut client: TcpStream, inner: SocketAddr, access: Arc<Access>) {
    let Ok(Some((head, read))) = tokio::time::timeout(HEAD_TIMEOUT, read_head(&mut client)).await else {
        return;
    };
    let text = String::from_utf8_lossy(&read[..head]);
    if let Err(why) = access.check(&text) {
        let answer = format!(
            "HTTP/1.1 403 Forbidden\r\nContent-Type: text/plain\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{why}",
            why.len()
        );
        let _ = client.write_all(answer.as_bytes()).await;
        let _ = client.shutdown().await;
        return;
    }
    let Ok(mut server) = TcpStream::connect(inner).await else { return };
    if server.write_all(&read).await.is_ok() {
        let _ = tokio::io::copy_bidirectional(&mut client, &mut server).await;
    }
}

/// Read up to the end of the request head: its length and all bytes read
/// (a client may send more behind it); `None` if the client closed or sent
/// more than [`MAX_HEAD`] without ending it.
async fn read_head(client: &mut TcpStream) -> Option<(usize, Vec<u8>)> {
    let mut buf = Vec::with_capacity(2048);
    let mut chunk = [0u8; 2048];
    loop {
        let n = client.read(&mut chunk).await.ok()?;
        if n == 0 {
            return None;
        }
        let from = buf.len().saturating_sub(3);
        buf.extend_from_slice(&chunk[..n]);
        if let Some(at) = buf[from..].windows(4).position(|w| w == b"\r\n\r\n") {
            return Some((from + at + 4, buf));
        }
        if buf.len() > MAX_HEAD {
            return None;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn head(origin: Option<&str>, host: &str) -> String {
        let o = origin.map(|o| format!("Origin: {o}\r\n")).unwrap_or_default();
        format!("GET / HTTP/1.1\r\nHost: {host}\r\n{o}Upgrade: websocket\r\n\r\n")
    }

    #[test]
    fn origins_are_checked_against_the_allow_list() {
        let a = Access { expose: false, origins: vec!["https://viewer.example.org/".into()] };
        for ok in [
            None,
            Some("https://app.foxglove.dev"),
            Some("HTTPS://APP.FOXGLOVE.DEV/"),
            Some("file://"),
            Some("http://localhost:8080"),
            Some("http://127.0.0.1:5173"),
            Some("http://[::1]:3000"),
            Some("https://viewer.example.org"),
        ] {
            assert_eq!(a.check(&head(ok, "127.0.0.1:8765")), Ok(()), "{ok:?}");
        }
        for bad in [
            "http://evil.example.com",
            "null",
            "https://app.foxglove.dev.evil.example.com",
            "http://localhost.evil.example.com:80",
            "https://localhost:8080",
            "http://127.0.0.1:80/x",
        ] {
            let e = a.check(&head(Some(bad), "127.0.0.1:8765")).unwrap_err();
            assert!(e.starts_with(&format!("origin {bad} may not connect")), "{e}");
        }
    }

    #[test]
    fn a_loopback_view_wants_a_loopback_host() {
        let a = Access::default();
        assert_eq!(a.check(&head(None, "localhost:8765")), Ok(()));
        assert_eq!(a.check(&head(None, "[::1]:8765")), Ok(()));
        let e = a.check(&head(Some("http://localhost:80"), "rebound.example.com:8765")).unwrap_err();
        assert!(e.contains("not a loopback name"), "{e}");
        let exposed = Access { expose: true, origins: vec![] };
        assert_eq!(exposed.check(&head(None, "fleet-host.lan:8765")), Ok(()));
    }

    #[test]
    fn only_loopback_is_served_unless_exposed() {
        assert!(refuse_address("127.0.0.1:0".parse().unwrap(), false).is_none());
        assert!(refuse_address("[::1]:8765".parse().unwrap(), false).is_none());
        let e = refuse_address("0.0.0.0:8765".parse().unwrap(), false).unwrap();
        assert!(e.contains("0.0.0.0:8765") && e.contains("--live-expose"), "{e}");
        assert!(refuse_address("0.0.0.0:8765".parse().unwrap(), true).is_none());
    }
}
