//! A UDP link for crazyflie-lib: CrazySim and other software-in-the-loop Crazyflies.
//!
//! crazyflie-link 0.5.1 knows `radio://` and `usb://` only, but its [`ConnectionTrait`] is
//! public, so this module adds `udp://host:port` as one more implementation. The wire format is
//! cflib's `udpdriver`: **one CRTP packet per datagram**, the header byte followed by 0-30
//! payload bytes, with no framing, checksum or handshake. CrazySim listens on
//! `udp://127.0.0.1:19850` and one port more for each further drone.
//!
//! ```no_run
//! # async fn f() -> Result<(), Box<dyn std::error::Error>> {
//! use flock_runtime::backend::crazyflie::udp::UdpConnection;
//!
//! let link = UdpConnection::open_uri("udp://127.0.0.1:19850").await?.into_connection();
//! let cf = crazyflie_lib::Crazyflie::connect_from_link(link, crazyflie_lib::NoTocCache).await?;
//! cf.commander.setpoint_velocity_world(0.0, 0.0, 0.1, 0.0).await?;
//! # Ok(()) }
//! ```
//!
//! Unlike the radio there are no acknowledgements or retries: on loopback nothing is lost, and
//! over a real network the firmware's setpoint timeout is the safety net, as it is for a lost
//! radio packet.

use std::net::{SocketAddr, ToSocketAddrs};
use std::sync::Mutex;

use async_trait::async_trait;
use crazyflie_link::{ConnectionStatus, ConnectionTrait, Packet, RadioLinkStatistics};
use tokio::net::UdpSocket;
use tokio::sync::watch;

use super::packets::{CrtpPacket, MAX_PAYLOAD};

/// CrazySim's first port; drone `k` listens on this plus `k`.
pub const DEFAULT_PORT: u16 = 19850;

/// Why a `udp://` URI could not be used.
#[derive(Debug, thiserror::Error)]
pub enum UdpError {
    /// Not of the form `udp://host:port`.
    #[error("`{uri}` is not a UDP URI: {reason}")]
    BadUri {
        /// The URI.
        uri: String,
        /// What is wrong.
        reason: String,
    },
    /// The socket could not be opened or connected.
    #[error("cannot open a UDP socket to {addr}: {source}")]
    Socket {
        /// The peer.
        addr: SocketAddr,
        /// The operating system's error.
        source: std::io::Error,
    },
}

/// Parses `udp://host:port` (the port defaults to [`DEFAULT_PORT`]); `host` is an IP address,
/// `[v6]`, or a name such as `localhost`.
pub fn parse_udp_uri(uri: &str) -> Result<SocketAddr, UdpError> {
    let bad = |reason: &str| UdpError::BadUri {
        uri: uri.to_owned(),
        reason: reason.to_owned(),
    };
    let rest = uri
        .strip_prefix("udp://")
        .ok_or_else(|| bad("it does not start with `udp://`"))?;
    let rest = rest.trim_end_matches('/');
    if rest.is_empty() {
        return Err(bad("the host is missing (e.g. `udp://127.0.0.1:19850`)"));
    }
    if rest.contains('/') || rest.contains('?') {
        return Err(bad("only `udp://host:port` is understood"));
    }
    let has_port = match rest.rfind(']') {
        Some(close) => rest[close..].contains(':'),
        None => rest.matches(':').count() == 1,
    };
    let with_port = if has_port {
        rest.to_owned()
    } else if rest.contains(':') && !rest.starts_with('[') {
        // A bare IPv6 address.
        format!("[{rest}]:{DEFAULT_PORT}")
    } else {
        format!("{rest}:{DEFAULT_PORT}")
    };
    let mut addrs = with_port
        .to_socket_addrs()
        .map_err(|e| bad(&format!("cannot resolve it: {e}")))?;
    addrs.next().ok_or_else(|| bad("the host has no address"))
}

/// A [`ConnectionTrait`] over one connected UDP socket.
#[derive(Debug)]
pub struct UdpConnection {
    socket: UdpSocket,
    peer: SocketAddr,
    /// `true` once closed, by [`close`](ConnectionTrait::close) or by a socket error.
    closed: watch::Sender<bool>,
    status: Mutex<ConnectionStatus>,
}

impl UdpConnection {
    /// Opens a socket on an ephemeral local port and connects it to `peer`, so datagrams from
    /// anyone else are dropped by the operating system.
    pub async fn open(peer: SocketAddr) -> Result<Self, UdpError> {
        let local: SocketAddr = if peer.is_ipv4() {
            ([0, 0, 0, 0], 0).into()
        } else {
            (std::net::Ipv6Addr::UNSPECIFIED, 0).into()
        };
        let err = |source| UdpError::Socket { addr: peer, source };
        let socket = UdpSocket::bind(local).await.map_err(err)?;
        socket.connect(peer).await.map_err(err)?;
        Ok(UdpConnection {
            socket,
            peer,
            closed: watch::Sender::new(false),
            // No handshake exists, so the link counts as connected at once.
            status: Mutex::new(ConnectionStatus::Connected),
        })
    }

    /// [`open`](UdpConnection::open) with a `udp://host:port` URI.
    pub async fn open_uri(uri: &str) -> Result<Self, UdpError> {
        UdpConnection::open(parse_udp_uri(uri)?).await
    }

    /// The peer's address.
    pub fn peer_addr(&self) -> SocketAddr {
        self.peer
    }

    /// The local address datagrams are sent from.
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// Wraps the link as the [`crazyflie_link::Connection`] that crazyflie-lib takes.
    pub fn into_connection(self) -> crazyflie_link::Connection {
        crazyflie_link::Connection::new(Box::new(self))
    }

    fn shut(&self, reason: String) {
        if let Ok(mut s) = self.status.lock()
            && !matches!(*s, ConnectionStatus::Disconnected(_))
        {
            *s = ConnectionStatus::Disconnected(reason);
        }
        self.closed.send_replace(true);
    }

    fn is_closed(&self) -> bool {
        *self.closed.borrow()
    }

    fn reason(&self) -> String {
        match self.status.lock().map(|s| s.clone()) {
            Ok(ConnectionStatus::Disconnected(r)) => r,
            Ok(_) => "still connected".to_owned(),
            Err(_) => "unknown (status lock poisoned)".to_owned(),
        }
    }

    async fn wait_closed(&self) {
        let mut rx = self.closed.subscribe();
        // Errors only if the sender is gone, which cannot happen while `self` lives.
        let _ = rx.wait_for(|closed| *closed).await;
    }
}

fn disconnected() -> crazyflie_link::Error {
    crazyflie_link::Error::ChannelRecvError(flume::RecvError::Disconnected)
}

#[async_trait]
impl ConnectionTrait for UdpConnection {
    async fn wait_close(&self) -> String {
        self.wait_closed().await;
        self.reason()
    }

    async fn close(&self) {
        self.shut("closed by the ground station".to_owned());
    }

    async fn status(&self) -> ConnectionStatus {
        match self.status.lock() {
            Ok(s) => s.clone(),
            Err(_) => ConnectionStatus::Disconnected("status lock poisoned".to_owned()),
        }
    }

    async fn wait_disconnect(&self) {
        self.wait_closed().await;
    }

    async fn send_packet(&self, packet: Packet) -> crazyflie_link::error::Result<()> {
        if self.is_closed() {
            return Err(disconnected());
        }
        if packet.get_data().len() > MAX_PAYLOAD {
            return Err(crazyflie_link::Error::InvalidData);
        }
        let mut wire = Vec::with_capacity(1 + packet.get_data().len());
        wire.push(packet.get_header());
        wire.extend_from_slice(packet.get_data());
        match self.socket.send(&wire).await {
            Ok(_) => Ok(()),
            Err(e) => {
                self.shut(format!("cannot send to {}: {e}", self.peer));
                Err(disconnected())
            }
        }
    }

    async fn recv_packet(&self) -> crazyflie_link::error::Result<Packet> {
        let mut closed = self.closed.subscribe();
        // Larger than any CRTP packet, so an oversized datagram is seen whole and dropped.
        let mut buf = [0u8; 64];
        loop {
            if *closed.borrow_and_update() {
                return Err(disconnected());
            }
            tokio::select! {
                r = self.socket.recv(&mut buf) => match r {
                    Ok(n) => match buf.get(..n).map(CrtpPacket::from_wire) {
                        Some(Ok(p)) => return Ok(p.to_link()),
                        // Not a CRTP packet (empty or too long): drop it, as the radio
                        // drops a corrupt frame.
                        _ => continue,
                    },
                    Err(e) => {
                        let reason = if e.kind() == std::io::ErrorKind::ConnectionRefused {
                            format!("nothing listens on {} (is the simulator running?)", self.peer)
                        } else {
                            format!("cannot receive from {}: {e}", self.peer)
                        };
                        self.shut(reason);
                        return Err(disconnected());
                    }
                },
                _ = closed.changed() => {}
            }
        }
    }

    async fn link_statistics(&self) -> Option<RadioLinkStatistics> {
        None
    }
}

impl Drop for UdpConnection {
    fn drop(&mut self) {
        self.closed.send_replace(true);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uris() {
        assert_eq!(
            parse_udp_uri("udp://127.0.0.1:19851").unwrap(),
            "127.0.0.1:19851".parse().unwrap()
        );
        assert_eq!(
            parse_udp_uri("udp://127.0.0.1").unwrap(),
            "127.0.0.1:19850".parse().unwrap()
        );
        assert_eq!(
            parse_udp_uri("udp://[::1]:19852/").unwrap(),
            "[::1]:19852".parse().unwrap()
        );
        assert_eq!(
            parse_udp_uri("udp://::1").unwrap(),
            "[::1]:19850".parse().unwrap()
        );
        assert!(parse_udp_uri("radio://0/80/2M/E7E7E7E7E7").is_err());
        assert!(parse_udp_uri("udp://").is_err());
        assert!(parse_udp_uri("udp://127.0.0.1:x").is_err());
        assert!(parse_udp_uri("udp://127.0.0.1:19850/a").is_err());
    }
}
