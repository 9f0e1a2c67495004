//! The connection to Unity: the accept loop, one reader and one writer thread per client, and
//! the state they share with the [`UnityBackend`](super::UnityBackend).
//!
//! The control loop never touches the socket. [`Connection::set_velocities`] replaces the
//! batch of velocity frames waiting for the writer (a newer batch makes an unsent older one
//! worthless), and log frames wait in a short bounded queue; the writer thread blocks on the
//! socket (with a write timeout) so the caller never does.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::io::{self, Read};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use super::super::{PoseSample, WallClock};
use super::codec::{PoseType, VelocityType, decode_positions};
use super::wire::{self, Frame, FrameError};
use super::{Coordinates, Protocol, to_flock};

/// Log frames waiting for the writer beyond this are dropped (Unity only shows them).
const MAX_QUEUED_LOGS: usize = 64;
/// Topics Unity may register before further registrations are refused.
const MAX_TOPICS: usize = 4096;
/// Longest drone name taken from a topic or a `NamedPoseArray`.
const MAX_NAME_BYTES: usize = 256;
/// The same complaint about the same thing goes to Unity at most this often.
const REPEAT_INTERVAL: Duration = Duration::from_secs(1);
/// How long a blocked write may take before the client counts as gone.
const WRITE_TIMEOUT: Duration = Duration::from_secs(2);
/// How often a blocked read looks up to see whether it should stop.
const READ_POLL: Duration = Duration::from_millis(100);

/// Locks a mutex, carrying on with the data if another thread panicked while holding it (the
/// state stays consistent between statements, and a dead link must not take the engine down).
pub(super) fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// What Flock does with a topic Unity publishes.
#[derive(Clone, Debug, PartialEq, Eq)]
enum Inbound {
    /// Positions: of one drone (`/<name>/pose`), or of many (`/poses` by name,
    /// `swarm/poses` in drone order).
    Positions {
        /// The drone, for a per-drone topic.
        drone: Option<String>,
        /// The message type.
        ty: PoseType,
    },
    /// Accepted and dropped: not a topic Flock reads.
    Ignored,
}

/// The name of the drone at `index` in an ordered swarm message (`swarm/poses`), as the seed
/// paper's scene names its drones.
pub(super) fn swarm_name(index: usize) -> String {
    format!("drone_{index}")
}

/// The index of a drone named as in [`swarm_name`].
pub(super) fn swarm_index(name: &str) -> Option<usize> {
    let digits = name.strip_prefix("drone_")?;
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

/// The last segment of a topic name.
fn leaf(topic: &str) -> &str {
    topic.rsplit('/').next().unwrap_or(topic)
}

/// A topic Unity registered, with its type as Unity named it.
#[derive(Clone, Debug)]
struct Registration<T> {
    message_name: String,
    kind: T,
}

/// A topic Unity subscribed to that carries velocities.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(super) struct VelocityTopic {
    /// The topic exactly as Unity spelled it (Unity dispatches on the exact string).
    pub topic: String,
    /// The drone it commands, or `None` for every drone at once (`swarm/cmd_vel`).
    pub drone: Option<String>,
    /// Its encoding.
    pub ty: VelocityType,
}

/// The drone name in `/<name>/<leaf>` (the leading slash optional).
fn drone_of<'a>(topic: &'a str, leaf: &str) -> Option<&'a str> {
    let rest = topic.strip_prefix('/').unwrap_or(topic);
    let (name, tail) = rest.split_once('/')?;
    (tail == leaf && valid_name(name)).then_some(name)
}

fn valid_name(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= MAX_NAME_BYTES
        && !name.contains('/')
        && !name.chars().any(char::is_control)
}

/// Everything the threads and the backend share, behind one mutex.
#[derive(Debug)]
pub(super) struct State {
    /// Accepted drone names: preset, or in discovery order until `fixed`.
    pub names: Vec<String>,
    /// No more names are admitted.
    pub fixed: bool,
    /// How many drones discovery waits for.
    pub expected: usize,
    /// The newest pose of each admitted drone, stamped on arrival.
    pub poses: HashMap<String, PoseSample>,
    publishers: BTreeMap<String, Registration<Inbound>>,
    subscribers: BTreeMap<String, Registration<Option<VelocityTopic>>>,
    /// The client now connected, if any.
    pub connection: Option<Arc<Connection>>,
    /// Why the last connection ended.
    pub last_close: Option<String>,
    /// Names seen but not admitted (discovery full, or not in the configured list).
    pub turned_away: Vec<String>,
    complained: HashMap<String, Instant>,
}

impl State {
    /// Fresh state; `names` non-empty means the set is fixed from the start.
    pub fn new(names: Vec<String>, expected: usize) -> Self {
        State {
            fixed: !names.is_empty(),
            names,
            expected,
            poses: HashMap::new(),
            publishers: BTreeMap::new(),
            subscribers: BTreeMap::new(),
            connection: None,
            last_close: None,
            turned_away: Vec::new(),
            complained: HashMap::new(),
        }
    }

    /// Whether `name` is one of the drones, admitting it if discovery is still open.
    fn admit(&mut self, name: &str) -> bool {
        if self.names.iter().any(|n| n == name) {
            return true;
        }
        if !self.fixed && self.names.len() < self.expected {
            self.names.push(name.to_owned());
            return true;
        }
        if self.turned_away.len() < 64 && !self.turned_away.iter().any(|n| n == name) {
            self.turned_away.push(name.to_owned());
        }
        false
    }

    /// Every velocity topic of the admitted drones.
    pub fn velocity_topics(&self) -> impl Iterator<Item = &VelocityTopic> {
        self.subscribers.values().filter_map(|r| r.kind.as_ref())
    }

    /// Whether `drone` has at least one velocity topic.
    pub fn has_velocity_topic(&self, drone: &str) -> bool {
        self.velocity_topics().any(|v| match &v.drone {
            Some(d) => d == drone,
            None => swarm_index(drone).is_some(),
        })
    }

    /// Every registered topic and its type, for `__topic_list`.
    fn topic_list(&self) -> Vec<(String, String)> {
        let mut all: BTreeMap<&str, &str> = BTreeMap::new();
        for (t, r) in &self.publishers {
            all.insert(t, &r.message_name);
        }
        for (t, r) in &self.subscribers {
            all.insert(t, &r.message_name);
        }
        all.into_iter()
            .map(|(t, m)| (t.to_owned(), m.to_owned()))
            .collect()
    }

    /// Whether a complaint about `key` may go out now (at most one per [`REPEAT_INTERVAL`]).
    fn may_complain(&mut self, key: &str) -> bool {
        let now = Instant::now();
        if let Some(t) = self.complained.get(key)
            && now.duration_since(*t) < REPEAT_INTERVAL
        {
            return false;
        }
        if self.complained.len() > MAX_TOPICS {
            self.complained.clear();
        }
        self.complained.insert(key.to_owned(), now);
        true
    }
}

/// Settings the threads need.
#[derive(Clone, Copy, Debug)]
pub(super) struct LinkSettings {
    /// How positions arrive.
    pub coordinates: Coordinates,
    /// The serialization Unity uses.
    pub protocol: Protocol,
    /// Send a keepalive after this long without sending anything.
    pub keepalive: Duration,
    /// A client silent for this long is taken for gone.
    pub idle_timeout: Duration,
}

/// What the acceptor, the connections and the backend share.
#[derive(Debug)]
pub(super) struct Shared {
    /// The state.
    pub state: Mutex<State>,
    /// The backend's clock, which stamps poses.
    pub clock: WallClock,
    /// Set when the backend goes away.
    pub shutdown: AtomicBool,
    /// Connections accepted so far.
    pub accepted: AtomicU64,
    /// Settings.
    pub settings: LinkSettings,
}

#[derive(Debug, Default)]
struct Outbox {
    /// The newest batch of velocity frames, already encoded.
    velocities: Option<Vec<u8>>,
    /// Log and reply frames, already encoded.
    logs: VecDeque<Vec<u8>>,
    /// Stop after sending what is queued.
    closing: bool,
}

/// One connected Unity client.
#[derive(Debug)]
pub(super) struct Connection {
    /// Who it is.
    pub peer: SocketAddr,
    stream: TcpStream,
    outbox: Mutex<Outbox>,
    wake: Condvar,
    alive: AtomicBool,
    why_closed: Mutex<Option<String>>,
}

impl Connection {
    /// Whether the client is still there.
    pub fn is_alive(&self) -> bool {
        self.alive.load(Ordering::Acquire)
    }

    /// Why the connection ended, if it did.
    pub fn why_closed(&self) -> Option<String> {
        lock(&self.why_closed).clone()
    }

    /// Ends the connection now; both threads stop.
    pub fn close(&self, why: &str) {
        self.mark_dead(why);
        lock(&self.outbox).closing = true;
        self.wake.notify_all();
        let _ = self.stream.shutdown(Shutdown::Both);
    }

    fn mark_dead(&self, why: &str) {
        if self.alive.swap(false, Ordering::AcqRel) {
            *lock(&self.why_closed) = Some(why.to_owned());
        }
    }

    /// Replaces the velocity batch waiting to be written.
    pub fn set_velocities(&self, frames: Vec<u8>) {
        lock(&self.outbox).velocities = Some(frames);
        self.wake.notify_all();
    }

    /// Queues a `__log`, `__warn` or `__error` frame (dropped if the queue is full).
    pub fn log(&self, level: &str, text: &str) {
        self.queue(wire::encode_frame(level, &wire::log_payload(text)));
    }

    fn queue(&self, frame: Vec<u8>) {
        let mut out = lock(&self.outbox);
        if out.logs.len() < MAX_QUEUED_LOGS {
            out.logs.push_back(frame);
        }
        drop(out);
        self.wake.notify_all();
    }

    /// Sends what is queued, then closes (after a protocol error that desynchronised the
    /// stream).
    fn close_after_flush(&self, why: &str) {
        self.mark_dead(why);
        lock(&self.outbox).closing = true;
        self.wake.notify_all();
    }
}

/// Accepts clients until shutdown; a new client replaces the old one.
pub(super) fn accept_loop(listener: TcpListener, shared: Arc<Shared>) {
    if listener.set_nonblocking(true).is_err() {
        return;
    }
    while !shared.shutdown.load(Ordering::Acquire) {
        match listener.accept() {
            Ok((stream, peer)) => start_connection(stream, peer, &shared),
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(20));
            }
            Err(_) => std::thread::sleep(Duration::from_millis(100)),
        }
    }
}

fn start_connection(stream: TcpStream, peer: SocketAddr, shared: &Arc<Shared>) {
    // Accepted sockets need not inherit the listener's mode on every platform.
    let setup = stream
        .set_nonblocking(false)
        .and_then(|_| stream.set_nodelay(true))
        .and_then(|_| stream.set_read_timeout(Some(READ_POLL)))
        .and_then(|_| stream.set_write_timeout(Some(WRITE_TIMEOUT)))
        .and_then(|_| stream.try_clone());
    let Ok(reader) = setup else {
        let _ = stream.shutdown(Shutdown::Both);
        return;
    };
    let Ok(writer) = reader.try_clone() else {
        let _ = stream.shutdown(Shutdown::Both);
        return;
    };
    let conn = Arc::new(Connection {
        peer,
        stream,
        outbox: Mutex::new(Outbox::default()),
        wake: Condvar::new(),
        alive: AtomicBool::new(true),
        why_closed: Mutex::new(None),
    });
    let old = lock(&shared.state).connection.replace(conn.clone());
    if let Some(old) = old {
        old.close(&format!("replaced by a new connection from {peer}"));
    }
    shared.accepted.fetch_add(1, Ordering::AcqRel);

    let w = conn.clone();
    let (keepalive, protocol) = (shared.settings.keepalive, shared.settings.protocol);
    let spawned_writer = std::thread::Builder::new()
        .name("flock-unity-writer".into())
        .spawn(move || write_loop(writer, &w, keepalive, protocol));
    let r = conn.clone();
    let s = shared.clone();
    let spawned_reader = std::thread::Builder::new()
        .name("flock-unity-reader".into())
        .spawn(move || read_loop(reader, &r, &s));
    if spawned_writer.is_err() || spawned_reader.is_err() {
        conn.close("could not start the connection's threads");
    }
}

fn write_loop(mut stream: TcpStream, conn: &Connection, keepalive: Duration, protocol: Protocol) {
    use std::io::Write;
    let mut send = |bytes: &[u8]| stream.write_all(bytes).and_then(|_| stream.flush());
    if let Err(e) = send(&wire::encode_frame(
        wire::HANDSHAKE,
        &wire::handshake_payload(protocol.name()),
    )) {
        conn.close(&format!("handshake failed: {e}"));
        return;
    }
    loop {
        let mut out = lock(&conn.outbox);
        let deadline = Instant::now() + keepalive;
        while out.logs.is_empty() && out.velocities.is_none() && !out.closing {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            out = match conn.wake.wait_timeout(out, left) {
                Ok((g, _)) => g,
                Err(e) => e.into_inner().0,
            };
        }
        let logs: Vec<Vec<u8>> = out.logs.drain(..).collect();
        let velocities = out.velocities.take();
        let closing = out.closing;
        drop(out);
        let mut result = Ok(());
        for frame in logs.iter().chain(velocities.iter()) {
            result = result.and_then(|_| send(frame));
        }
        if logs.is_empty() && velocities.is_none() && !closing {
            result = send(&wire::KEEPALIVE);
        }
        if let Err(e) = result {
            conn.close(&format!("cannot write to Unity: {e}"));
            return;
        }
        if closing {
            let _ = conn.stream.shutdown(Shutdown::Both);
            return;
        }
    }
}

/// A reader that waits through the socket's short read timeouts, but gives up when the
/// connection is closed or the client has been silent for the idle timeout.
struct PatientReader<'a> {
    stream: &'a TcpStream,
    conn: &'a Connection,
    shared: &'a Shared,
    last_byte: Instant,
}

impl Read for PatientReader<'_> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        loop {
            match (&mut &*self.stream).read(buf) {
                Ok(n) => {
                    self.last_byte = Instant::now();
                    return Ok(n);
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                    ) =>
                {
                    if !self.conn.is_alive() || self.shared.shutdown.load(Ordering::Acquire) {
                        return Err(io::Error::new(io::ErrorKind::ConnectionAborted, "closed"));
                    }
                    let idle = self.last_byte.elapsed();
                    if idle > self.shared.settings.idle_timeout {
                        return Err(io::Error::new(
                            io::ErrorKind::TimedOut,
                            format!("nothing from Unity for {:.1} s", idle.as_secs_f64()),
                        ));
                    }
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
    }
}

/// What the next frame is, after `__request` or `__response`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Expect {
    Message,
    ServiceRequest,
    ServiceResponse,
}

fn read_loop(stream: TcpStream, conn: &Connection, shared: &Shared) {
    let mut reader = PatientReader {
        stream: &stream,
        conn,
        shared,
        last_byte: Instant::now(),
    };
    let mut expect = Expect::Message;
    loop {
        match wire::read_frame(&mut reader) {
            Ok(frame) => {
                expect = handle_frame(frame, expect, conn, shared);
            }
            Err(e) if e.recoverable() => conn.log("__error", &format!("Flock: bad frame: {e}")),
            Err(FrameError::Closed) => {
                conn.close("Unity closed the connection");
                break;
            }
            Err(e @ FrameError::TooLong { .. }) => {
                conn.log(
                    "__error",
                    &format!("Flock: {e}; closing the connection (the stream is out of step)"),
                );
                conn.close_after_flush(&format!("protocol error: {e}"));
                break;
            }
            Err(e) => {
                conn.close(&format!("reading from Unity failed: {e}"));
                break;
            }
        }
        if !conn.is_alive() {
            break;
        }
    }
    let mut state = lock(&shared.state);
    if let Some(current) = &state.connection
        && std::ptr::eq(Arc::as_ptr(current), conn)
    {
        state.last_close = conn.why_closed();
    }
}

fn handle_frame(frame: Frame, expect: Expect, conn: &Connection, shared: &Shared) -> Expect {
    match expect {
        Expect::ServiceRequest => {
            conn.log(
                "__error",
                &format!(
                    "Flock offers no ROS services; request to `{}` not answered",
                    frame.destination
                ),
            );
            return Expect::Message;
        }
        Expect::ServiceResponse => return Expect::Message,
        Expect::Message => {}
    }
    if frame.destination.is_empty() {
        return Expect::Message; // keepalive
    }
    if frame.is_syscommand() {
        return syscommand(&frame, conn, shared);
    }
    topic_message(&frame, conn, shared);
    Expect::Message
}

fn parse<T: serde::de::DeserializeOwned>(frame: &Frame, conn: &Connection) -> Option<T> {
    match serde_json::from_slice(wire::json_text(&frame.payload)) {
        Ok(v) => Some(v),
        Err(e) => {
            conn.log(
                "__error",
                &format!("Flock: bad JSON in `{}`: {e}", frame.destination),
            );
            None
        }
    }
}

fn syscommand(frame: &Frame, conn: &Connection, shared: &Shared) -> Expect {
    match frame.destination.as_str() {
        "__publish" => {
            if let Some(cmd) = parse::<wire::PublishCommand>(frame, conn) {
                register_publisher(cmd.topic, cmd.message_name, conn, shared);
            }
        }
        "__subscribe" => {
            if let Some(cmd) = parse::<wire::TopicCommand>(frame, conn) {
                register_subscriber(cmd.topic, cmd.message_name, conn, shared);
            }
        }
        "__remove_publisher" => {
            if let Some(cmd) = parse::<wire::RemoveCommand>(frame, conn) {
                lock(&shared.state).publishers.remove(&cmd.topic);
            }
        }
        "__remove_subscriber" => {
            if let Some(cmd) = parse::<wire::RemoveCommand>(frame, conn) {
                lock(&shared.state).subscribers.remove(&cmd.topic);
            }
        }
        "__ros_service" => {
            if let Some(cmd) = parse::<wire::TopicCommand>(frame, conn) {
                conn.log(
                    "__warn",
                    &format!(
                        "Flock offers no ROS services; `{}` will not answer",
                        cmd.topic
                    ),
                );
            }
        }
        "__unity_service" | "__remove_ros_service" | "__remove_unity_service" | "__handshake" => {}
        "__topic_list" => {
            let topics = lock(&shared.state).topic_list();
            conn.queue(wire::encode_frame(
                "__topic_list",
                &wire::topic_list_payload(&topics),
            ));
        }
        "__request" => {
            if parse::<wire::ServiceId>(frame, conn).is_some() {
                return Expect::ServiceRequest;
            }
        }
        "__response" => {
            if parse::<wire::ServiceId>(frame, conn).is_some() {
                return Expect::ServiceResponse;
            }
        }
        other => conn.log("__error", &format!("Flock: unknown syscommand `{other}`")),
    }
    Expect::Message
}

fn register_publisher(topic: String, message_name: String, conn: &Connection, shared: &Shared) {
    let ty = wire::split_message_name(&message_name);
    let mut state = lock(&shared.state);
    if !state.publishers.contains_key(&topic) && state.publishers.len() >= MAX_TOPICS {
        drop(state);
        conn.log(
            "__error",
            &format!("Flock: too many topics; `{topic}` refused"),
        );
        return;
    }
    let pose_type = match ty {
        Some(("geometry_msgs", "PoseStamped")) => Some(PoseType::PoseStamped),
        Some(("geometry_msgs", "Pose")) => Some(PoseType::Pose),
        Some(("motion_capture_tracking_interfaces", "NamedPoseArray")) => {
            Some(PoseType::NamedPoseArray)
        }
        Some(("llm_swarm_nav", "Vector3StampedArray")) => Some(PoseType::Vector3StampedArray),
        _ => None,
    };
    let mut warning = None;
    let kind = if leaf(&topic) == "poses" {
        match pose_type {
            Some(ty @ (PoseType::NamedPoseArray | PoseType::Vector3StampedArray)) => {
                Inbound::Positions { drone: None, ty }
            }
            _ => {
                warning = Some(format!(
                    "Flock reads `{topic}` only as motion_capture_tracking_interfaces/\
                     NamedPoseArray or llm_swarm_nav/Vector3StampedArray, not \
                     `{message_name}`; ignored"
                ));
                Inbound::Ignored
            }
        }
    } else if let Some(name) = drone_of(&topic, "pose") {
        match pose_type {
            Some(ty @ (PoseType::PoseStamped | PoseType::Pose)) => {
                if state.admit(name) {
                    Inbound::Positions {
                        drone: Some(name.to_owned()),
                        ty,
                    }
                } else {
                    warning = Some(format!(
                        "Flock is not flying a drone `{name}`; `{topic}` ignored"
                    ));
                    Inbound::Ignored
                }
            }
            _ => {
                warning = Some(format!(
                    "Flock reads `{topic}` only as geometry_msgs/PoseStamped or \
                     geometry_msgs/Pose, not `{message_name}`; ignored"
                ));
                Inbound::Ignored
            }
        }
    } else {
        Inbound::Ignored
    };
    state
        .publishers
        .insert(topic, Registration { message_name, kind });
    drop(state);
    if let Some(w) = warning {
        conn.log("__warn", &w);
    }
}

fn register_subscriber(topic: String, message_name: String, conn: &Connection, shared: &Shared) {
    let mut state = lock(&shared.state);
    if !state.subscribers.contains_key(&topic) && state.subscribers.len() >= MAX_TOPICS {
        drop(state);
        conn.log(
            "__error",
            &format!("Flock: too many topics; `{topic}` refused"),
        );
        return;
    }
    let drone = drone_of(&topic, "cmd_velocity_world").or_else(|| drone_of(&topic, "cmd_vel"));
    let vel_type = VelocityType::from_message_name(&message_name);
    let mut warning = None;
    let kind = match (drone, vel_type) {
        _ if vel_type == Some(VelocityType::Vector3StampedArray) && leaf(&topic) == "cmd_vel" => {
            Some(VelocityTopic {
                topic: topic.clone(),
                drone: None,
                ty: VelocityType::Vector3StampedArray,
            })
        }
        (Some(_), Some(VelocityType::Vector3StampedArray)) => {
            warning = Some(format!(
                "Flock sends llm_swarm_nav/Vector3StampedArray only on a swarm topic \
                 (`swarm/cmd_vel`), not on `{topic}`"
            ));
            None
        }
        (Some(name), Some(ty)) => {
            if state.admit(name) {
                Some(VelocityTopic {
                    topic: topic.clone(),
                    drone: Some(name.to_owned()),
                    ty,
                })
            } else {
                warning = Some(format!(
                    "Flock is not flying a drone `{name}`; nothing will be sent on `{topic}`"
                ));
                None
            }
        }
        (Some(_), None) => {
            warning = Some(format!(
                "Flock cannot send `{message_name}` on `{topic}`: use \
                 crazyflie_interfaces/VelocityWorld, geometry_msgs/Twist, \
                 geometry_msgs/TwistStamped, geometry_msgs/Vector3 or (on `swarm/cmd_vel`) \
                 llm_swarm_nav/Vector3StampedArray"
            ));
            None
        }
        (None, _) => {
            warning = Some(format!("Flock publishes nothing on `{topic}`"));
            None
        }
    };
    state
        .subscribers
        .insert(topic, Registration { message_name, kind });
    drop(state);
    if let Some(w) = warning {
        conn.log("__warn", &w);
    }
}

fn topic_message(frame: &Frame, conn: &Connection, shared: &Shared) {
    let topic = frame.destination.as_str();
    let mut state = lock(&shared.state);
    let Some(reg) = state.publishers.get(topic) else {
        let complain = state.may_complain(topic);
        drop(state);
        if complain {
            conn.log(
                "__error",
                &format!(
                    "Flock: `{topic}` is not a registered publisher; register it \
                     (`__publish`) before sending on it"
                ),
            );
        }
        return;
    };
    let Inbound::Positions { drone, ty } = reg.kind.clone() else {
        return;
    };
    let settings = shared.settings;
    let complaint = match decode_positions(settings.protocol, ty, &frame.payload) {
        Err(e) => Some(format!("Flock: cannot read `{topic}`: {e}")),
        Ok(positions) => {
            let now = shared.clock.now_s();
            let mut trouble = None;
            for (i, (name, p)) in positions.into_iter().enumerate() {
                let name = match (&drone, name) {
                    (Some(d), _) => d.clone(),
                    (None, Some(n)) => n,
                    (None, None) => swarm_name(i),
                };
                let p = to_flock(settings.coordinates, p);
                if !valid_name(&name) {
                    continue;
                }
                if !p.iter().all(|x| x.is_finite()) {
                    trouble = Some(format!("Flock: non-finite position for `{name}` dropped"));
                } else if state.admit(&name) {
                    state.poses.insert(name, PoseSample::at(p.into(), now));
                }
            }
            trouble
        }
    };
    if let Some(text) = complaint
        && state.may_complain(topic)
    {
        drop(state);
        conn.log("__error", &text);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drone_names_from_topics() {
        assert_eq!(drone_of("/cf1/pose", "pose"), Some("cf1"));
        assert_eq!(drone_of("cf1/pose", "pose"), Some("cf1"));
        assert_eq!(drone_of("/cf1/pose/x", "pose"), None);
        assert_eq!(drone_of("//pose", "pose"), None);
        assert_eq!(drone_of("/cf7/cmd_vel", "cmd_vel"), Some("cf7"));
        assert_eq!(leaf("swarm/poses"), "poses");
        assert_eq!(swarm_index(&swarm_name(12)), Some(12));
        assert_eq!(swarm_index("drone_"), None);
        assert_eq!(swarm_index("drone_1x"), None);
        assert_eq!(
            VelocityType::from_message_name("crazyflie_interfaces/msg/VelocityWorld"),
            Some(VelocityType::VelocityWorld)
        );
        assert_eq!(VelocityType::from_message_name("std_msgs/String"), None);
    }

    #[test]
    fn discovery_admits_up_to_the_count() {
        let mut s = State::new(Vec::new(), 2);
        assert!(s.admit("cf2"));
        assert!(s.admit("cf1"));
        assert!(s.admit("cf2"));
        assert!(!s.admit("cf3"));
        assert_eq!(s.names, ["cf2", "cf1"]);
        assert_eq!(s.turned_away, ["cf3"]);
        let mut s = State::new(vec!["a".into()], 5);
        assert!(!s.admit("b"));
    }
}
