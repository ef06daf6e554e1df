//! A studio on a free port and raw HTTP/1.1 to it, for the studio tests
//! (each test binary uses a different subset).
#![allow(dead_code)]

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::Duration;

use r4_train::studio::{Running, Studio, StudioConfig};
use serde_json::Value;

/// The token every test studio is given.
pub const TOKEN: &str = "0123456789abcdef0123456789abcdef";

/// `cfg` on a free port with [`TOKEN`]: its address and the running server.
pub fn start(mut cfg: StudioConfig) -> (SocketAddr, Running) {
    cfg.port = 0;
    cfg.token = Some(TOKEN.into());
    let server = Studio::open(cfg).unwrap().bind().unwrap();
    let addr = server.addr();
    (addr, server.spawn().unwrap())
}

/// One request as raw bytes; returns the status and the body.
pub fn raw(addr: SocketAddr, request: &[u8]) -> (u16, Vec<u8>) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
    s.write_all(request).unwrap();
    let mut out = Vec::new();
    s.read_to_end(&mut out).unwrap();
    let text = String::from_utf8_lossy(&out);
    let status: u16 = text
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or_else(|| panic!("no status in {text:?}"));
    let at = out
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .map_or(out.len(), |k| k + 4);
    (status, out[at..].to_vec())
}

/// A request with the token and the right Host, `body` of type `kind`;
/// returns the status and the body as JSON (null when it is not JSON).
pub fn send(addr: SocketAddr, method: &str, path: &str, kind: &str, body: &[u8]) -> (u16, Value) {
    let mut req = format!(
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\nX-R4-Token: {TOKEN}\r\nContent-Type: {kind}\r\nContent-Length: {}\r\n\r\n",
        body.len()
    )
    .into_bytes();
    req.extend_from_slice(body);
    let (s, b) = raw(addr, &req);
    (s, serde_json::from_slice(&b).unwrap_or(Value::Null))
}

/// [`send`] with a JSON body (none when `None`).
pub fn json(addr: SocketAddr, method: &str, path: &str, body: Option<Value>) -> (u16, Value) {
    let b = body.map(|b| b.to_string()).unwrap_or_default();
    send(addr, method, path, "application/json", b.as_bytes())
}
