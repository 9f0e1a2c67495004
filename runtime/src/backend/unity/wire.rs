//! The ROS-TCP-Endpoint wire format: frames, syscommands and the handshake.
//!
//! Every message in either direction is one frame: a little-endian `u32` length, that many
//! bytes of destination (a topic, a service, or a syscommand starting with `__`), another
//! little-endian `u32` length, and that many bytes of payload. A topic's payload is the
//! serialized ROS message (in ROS 2 mode, CDR behind its 4-byte encapsulation header); a
//! syscommand's payload is JSON.
//!
//! Unity in ROS 2 mode writes its strings CDR-style, with a trailing NUL counted in the length,
//! so [`read_frame`] strips one trailing NUL from the destination and [`json_text`] strips one
//! from a syscommand's JSON. Flock sends both without a NUL, as the Python endpoint does.

use std::io::{self, Read};

use serde::{Deserialize, Serialize};

/// The longest destination accepted, in bytes. Topic names are a few dozen bytes; anything
/// longer means the stream is not speaking this protocol.
pub const MAX_DESTINATION_BYTES: usize = 4096;

/// The longest payload accepted, in bytes (16 MiB): far above any pose or command message,
/// small enough that a corrupt length cannot exhaust memory.
pub const MAX_PAYLOAD_BYTES: usize = 16 << 20;

/// The endpoint version Flock announces; Unity's connector 0.7 requires the prefix `v0.7.`.
pub const ENDPOINT_VERSION: &str = "v0.7.0";

/// The syscommand Flock sends first on every connection.
pub const HANDSHAKE: &str = "__handshake";

/// One frame: where it goes and what it carries.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Frame {
    /// A topic or service name, a syscommand (`__subscribe`, …), or empty for a keepalive.
    pub destination: String,
    /// The serialized message or the syscommand's JSON.
    pub payload: Vec<u8>,
}

impl Frame {
    /// Whether this is a keepalive (empty destination and payload), which both sides ignore.
    #[cfg(test)]
    pub fn is_keepalive(&self) -> bool {
        self.destination.is_empty() && self.payload.is_empty()
    }

    /// Whether the destination is a syscommand (starts with `__`).
    pub fn is_syscommand(&self) -> bool {
        self.destination.starts_with("__")
    }
}

/// Why a frame could not be read.
#[derive(Debug, thiserror::Error)]
pub enum FrameError {
    /// The peer closed the connection between frames.
    #[error("connection closed")]
    Closed,
    /// The peer closed the connection in the middle of a frame.
    #[error("connection closed in the middle of a frame")]
    Truncated,
    /// A length field is over its limit; the stream cannot be trusted after this.
    #[error("{what} of {len} bytes is over the limit of {limit} bytes")]
    TooLong {
        /// `destination` or `payload`.
        what: &'static str,
        /// The length the frame announced.
        len: u64,
        /// The limit ([`MAX_DESTINATION_BYTES`] or [`MAX_PAYLOAD_BYTES`]).
        limit: usize,
    },
    /// The destination is not UTF-8.
    #[error("destination is not UTF-8")]
    BadDestination,
    /// The socket failed.
    #[error("{0}")]
    Io(#[from] io::Error),
}

impl FrameError {
    /// Whether the stream is still aligned on a frame boundary after this error (only
    /// [`FrameError::BadDestination`]: its payload was read in full).
    pub fn recoverable(&self) -> bool {
        matches!(self, FrameError::BadDestination)
    }
}

/// Reads one length-prefixed field of at most `limit` bytes. The buffer grows with the bytes
/// that actually arrive, so a large announced length costs nothing until it is sent.
fn read_field(
    r: &mut impl Read,
    what: &'static str,
    limit: usize,
    first: bool,
) -> Result<Vec<u8>, FrameError> {
    let mut len = [0u8; 4];
    let mut got = 0;
    while got < 4 {
        match r.read(&mut len[got..]) {
            Ok(0) if first && got == 0 => return Err(FrameError::Closed),
            Ok(0) => return Err(FrameError::Truncated),
            Ok(n) => got += n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e.into()),
        }
    }
    let len = u32::from_le_bytes(len) as u64;
    if len > limit as u64 {
        return Err(FrameError::TooLong { what, len, limit });
    }
    let mut buf = Vec::with_capacity((len as usize).min(64 * 1024));
    Read::take(&mut *r, len).read_to_end(&mut buf)?;
    if (buf.len() as u64) < len {
        return Err(FrameError::Truncated);
    }
    Ok(buf)
}

/// Removes one trailing NUL, which Unity's ROS 2 string serializer adds.
pub fn strip_nul(bytes: &[u8]) -> &[u8] {
    bytes.strip_suffix(&[0]).unwrap_or(bytes)
}

/// Reads one frame, stripping one trailing NUL from the destination. Lengths over
/// [`MAX_DESTINATION_BYTES`] or [`MAX_PAYLOAD_BYTES`] are errors before anything is allocated.
pub fn read_frame(r: &mut impl Read) -> Result<Frame, FrameError> {
    let destination = read_field(r, "destination", MAX_DESTINATION_BYTES, true)?;
    let payload = read_field(r, "payload", MAX_PAYLOAD_BYTES, false)?;
    let destination = String::from_utf8(strip_nul(&destination).to_vec())
        .map_err(|_| FrameError::BadDestination)?;
    Ok(Frame {
        destination,
        payload,
    })
}

/// One frame as bytes, ready to write. Callers keep within the limits; Flock's own frames are
/// small.
pub fn encode_frame(destination: &str, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(8 + destination.len() + payload.len());
    out.extend_from_slice(&(destination.len() as u32).to_le_bytes());
    out.extend_from_slice(destination.as_bytes());
    out.extend_from_slice(&(payload.len() as u32).to_le_bytes());
    out.extend_from_slice(payload);
    out
}

/// Writes one frame (no NUL after the destination).
#[cfg(test)]
pub fn write_frame(w: &mut impl io::Write, destination: &str, payload: &[u8]) -> io::Result<()> {
    w.write_all(&encode_frame(destination, payload))
}

/// The 8 zero bytes of a keepalive frame.
pub const KEEPALIVE: [u8; 8] = [0; 8];

/// A syscommand's JSON text: the payload without Unity's trailing NUL.
pub fn json_text(payload: &[u8]) -> &[u8] {
    strip_nul(payload)
}

/// The payload of the `__handshake` frame: the endpoint version, and metadata that is itself
/// a JSON string naming the protocol (`ROS2` or `ROS1`), exactly as the Python endpoint sends
/// it.
pub fn handshake_payload(protocol: &str) -> Vec<u8> {
    // Written out rather than through serde_json so the bytes match the endpoint's whatever
    // map order serde_json is built with; only Flock's own protocol names are passed in.
    let protocol: String = protocol
        .chars()
        .filter(char::is_ascii_alphanumeric)
        .collect();
    format!(r#"{{"version":"{ENDPOINT_VERSION}","metadata":"{{\"protocol\": \"{protocol}\"}}"}}"#)
        .into_bytes()
}

/// `__subscribe`, `__ros_service`, `__unity_service`: a topic and its type.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct TopicCommand {
    /// The topic or service name.
    pub topic: String,
    /// The type as Unity names it, `package/Type` (or `package/msg/Type`).
    pub message_name: String,
}

/// `__publish`: Unity will publish on a topic.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct PublishCommand {
    /// The topic.
    pub topic: String,
    /// The type, `package/Type`.
    pub message_name: String,
    /// The ROS queue size Unity asked for (not used: Flock keeps only the newest message).
    #[serde(default)]
    pub queue_size: i64,
    /// Whether the topic is latched (not used).
    #[serde(default)]
    pub latch: bool,
}

/// A `__remove_*` command: only the topic.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RemoveCommand {
    /// The topic or service that goes away.
    pub topic: String,
}

/// `__request`/`__response`: the next frame is a service request or response.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ServiceId {
    /// Pairs a request with its response.
    pub srv_id: i64,
}

/// The `{"text": …}` payload of `__log`, `__warn` and `__error`.
pub fn log_payload(text: &str) -> Vec<u8> {
    serde_json::json!({ "text": text }).to_string().into_bytes()
}

/// The reply to `__topic_list`: `{"topics": […], "types": […]}`.
pub fn topic_list_payload(topics: &[(String, String)]) -> Vec<u8> {
    let names: Vec<&str> = topics.iter().map(|(t, _)| t.as_str()).collect();
    let types: Vec<&str> = topics.iter().map(|(_, m)| m.as_str()).collect();
    serde_json::json!({ "topics": names, "types": types })
        .to_string()
        .into_bytes()
}

/// Splits a message name, `package/Type` or `package/msg/Type`, into package and type.
pub fn split_message_name(name: &str) -> Option<(&str, &str)> {
    let mut parts = name.split('/').filter(|s| !s.is_empty());
    let package = parts.next()?;
    let mut last = parts.next()?;
    for p in parts {
        last = p;
    }
    Some((package, last))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_is_its_destination_length_destination_payload_length_and_payload() {
        let bytes = encode_frame("/cf1/pose", &[0, 1, 0, 0]);
        assert_eq!(&bytes[..4], &9u32.to_le_bytes());
        let frame = read_frame(&mut bytes.as_slice()).unwrap();
        assert_eq!(frame.destination, "/cf1/pose");
        assert_eq!(frame.payload, [0, 1, 0, 0]);
    }

    fn raw(dest: &[u8], payload: &[u8]) -> Vec<u8> {
        let mut v = (dest.len() as u32).to_le_bytes().to_vec();
        v.extend_from_slice(dest);
        v.extend((payload.len() as u32).to_le_bytes());
        v.extend_from_slice(payload);
        v
    }

    #[test]
    fn frames_round_trip_and_lose_one_nul() {
        let bytes = raw(b"/cf1/pose\0", b"\0\x01\0\0abc");
        let f = read_frame(&mut bytes.as_slice()).unwrap();
        assert_eq!(f.destination, "/cf1/pose");
        assert_eq!(f.payload, b"\0\x01\0\0abc");
        // Only one NUL goes.
        let bytes = raw(b"x\0\0", b"");
        assert_eq!(
            read_frame(&mut bytes.as_slice()).unwrap().destination,
            "x\0"
        );
        // What Flock writes has none.
        let out = encode_frame("/cf1/cmd_vel", b"12");
        assert_eq!(out, raw(b"/cf1/cmd_vel", b"12"));
        let mut sink = Vec::new();
        write_frame(&mut sink, "/cf1/cmd_vel", b"12").unwrap();
        assert_eq!(sink, out);
    }

    #[test]
    fn keepalive_is_eight_zero_bytes() {
        let f = read_frame(&mut KEEPALIVE.as_slice()).unwrap();
        assert!(f.is_keepalive());
        assert_eq!(encode_frame("", &[]), KEEPALIVE);
    }

    #[test]
    fn two_frames_in_a_row() {
        let mut bytes = raw(b"__publish\0", b"{}\0");
        bytes.extend(raw(b"", b""));
        let mut r = bytes.as_slice();
        let a = read_frame(&mut r).unwrap();
        assert!(a.is_syscommand());
        assert_eq!(json_text(&a.payload), b"{}");
        assert!(read_frame(&mut r).unwrap().is_keepalive());
        assert!(matches!(read_frame(&mut r), Err(FrameError::Closed)));
    }

    #[test]
    fn absurd_lengths_are_rejected_before_allocating() {
        let bytes = u32::MAX.to_le_bytes();
        let err = read_frame(&mut bytes.as_slice()).unwrap_err();
        assert!(
            matches!(
                err,
                FrameError::TooLong {
                    what: "destination",
                    ..
                }
            ),
            "{err}"
        );
        let mut bytes = raw(b"/t", b"");
        bytes.truncate(6);
        bytes.extend(((MAX_PAYLOAD_BYTES + 1) as u32).to_le_bytes());
        let err = read_frame(&mut bytes.as_slice()).unwrap_err();
        assert!(!err.recoverable());
        assert_eq!(
            err.to_string(),
            "payload of 16777217 bytes is over the limit of 16777216 bytes"
        );
        // A length at the limit with no bytes behind it is truncated, not a huge allocation.
        let mut bytes = raw(b"/t", b"");
        bytes.truncate(6);
        bytes.extend((MAX_PAYLOAD_BYTES as u32).to_le_bytes());
        assert!(matches!(
            read_frame(&mut bytes.as_slice()),
            Err(FrameError::Truncated)
        ));
    }

    #[test]
    fn truncated_and_non_utf8_frames() {
        let bytes = raw(b"/cf1/pose", b"12345");
        for cut in 1..bytes.len() {
            assert!(
                matches!(read_frame(&mut &bytes[..cut]), Err(FrameError::Truncated)),
                "cut at {cut}"
            );
        }
        let bytes = raw(b"\xff\xfe", b"x");
        let err = read_frame(&mut bytes.as_slice()).unwrap_err();
        assert!(err.recoverable());
    }

    #[test]
    fn handshake_matches_the_endpoint() {
        let bytes = handshake_payload("ROS2");
        assert_eq!(
            String::from_utf8(bytes.clone()).unwrap(),
            r#"{"version":"v0.7.0","metadata":"{\"protocol\": \"ROS2\"}"}"#
        );
        let v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
        assert_eq!(v["version"], "v0.7.0");
        let meta: serde_json::Value =
            serde_json::from_str(v["metadata"].as_str().unwrap()).unwrap();
        assert_eq!(meta["protocol"], "ROS2");
    }

    #[test]
    fn commands_parse() {
        let p: PublishCommand = serde_json::from_slice(json_text(
            br#"{"topic":"/cf1/pose","message_name":"geometry_msgs/PoseStamped","queue_size":10,"latch":false}"#,
        ))
        .unwrap();
        assert_eq!(p.topic, "/cf1/pose");
        assert_eq!(p.queue_size, 10);
        let s: TopicCommand = serde_json::from_slice(json_text(
            b"{\"topic\":\"/cf1/cmd_vel\",\"message_name\":\"geometry_msgs/Twist\"}\0",
        ))
        .unwrap();
        assert_eq!(s.message_name, "geometry_msgs/Twist");
        assert_eq!(
            split_message_name("geometry_msgs/msg/Twist"),
            Some(("geometry_msgs", "Twist"))
        );
        assert_eq!(
            split_message_name("crazyflie_interfaces/VelocityWorld"),
            Some(("crazyflie_interfaces", "VelocityWorld"))
        );
        assert_eq!(split_message_name("Twist"), None);
        let list: serde_json::Value = serde_json::from_slice(&topic_list_payload(&[(
            "/cf1/pose".into(),
            "geometry_msgs/PoseStamped".into(),
        )]))
        .unwrap();
        assert_eq!(list["topics"][0], "/cf1/pose");
        assert_eq!(list["types"][0], "geometry_msgs/PoseStamped");
    }
}
