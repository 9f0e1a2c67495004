//! A ROS-TCP-Endpoint-compatible server, so that a Unity scene with Unity's ROS-TCP-Connector
//! (0.7, ROS 2 or ROS 1 mode) flies with Flock directly, with no ROS in between.
//!
//! Unity connects to Flock as it would to the Python `ros_tcp_endpoint`. Positions come from
//! the topics Unity publishes: `/<name>/pose` (`geometry_msgs/PoseStamped`), `/poses`
//! (`motion_capture_tracking_interfaces/NamedPoseArray`), or, as in the seed paper's scene,
//! `swarm/poses` (`llm_swarm_nav/Vector3StampedArray`, drone `k` named `drone_k`). Velocities
//! go to the topics Unity subscribed to, in the type it asked for: `/<name>/cmd_velocity_world`
//! (`crazyflie_interfaces/VelocityWorld`), `/<name>/cmd_vel` (`geometry_msgs/Twist`), or
//! `swarm/cmd_vel` (`llm_swarm_nav/Vector3StampedArray`). The wire format is in [`wire`];
//! `docs/backends/unity.md` says how to set up the scene.
//!
//! ```no_run
//! use flock_runtime::backend::Backend;
//! use flock_runtime::backend::unity::{UnityBackend, UnityConfig};
//!
//! // Wait (up to `wait_timeout_s`) for Unity to connect and show six drones.
//! let mut unity = UnityBackend::listen(&UnityConfig::with_count(6)).unwrap();
//! println!("flying {:?}", unity.drones());
//! let poses = unity.poses().unwrap();
//! ```
//!
//! One client at a time: a new connection replaces the old one, and registrations (which
//! topics Unity publishes and subscribes to) survive a reconnect, as they do in the Python
//! endpoint. While no client is connected [`Backend::send`] fails with
//! [`BackendError::Link`]; once Unity reconnects it works again.

mod codec;
mod link;
mod wire;

use std::collections::HashMap;
use std::net::{SocketAddr, TcpListener};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use serde::{Deserialize, Serialize};

use super::{Backend, BackendError, PoseSample, Setpoint, WallClock};
use codec::encode_velocity;
use link::{LinkSettings, Shared, State, lock, swarm_index};

/// The most drones one server accepts.
pub const MAX_DRONES: usize = 1024;

/// How Unity's coordinates relate to Flock's (x, y, z up, right-handed, metres).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Coordinates {
    /// Unity sends ROS coordinates (x forward, y left, z up): the connector's
    /// `To<FLU>()` already converted them. Nothing is changed. The default.
    #[default]
    Ros,
    /// Unity sends its own coordinates (x right, y up, z forward, left-handed); Flock applies
    /// the connector's FLU conversion itself: Flock (x, y, z) = Unity (z, -x, y), and
    /// velocities go back as Unity (x, y, z) = Flock (-y, z, x).
    Unity,
}

impl std::str::FromStr for Coordinates {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "ros" => Ok(Coordinates::Ros),
            "unity" => Ok(Coordinates::Unity),
            _ => Err(format!("unknown frame `{s}`: expected `ros` or `unity`")),
        }
    }
}

/// Which serialization Unity's connector was built for (its `ROS2` scripting define, set by
/// *Robotics > ROS Settings > Protocol*).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Protocol {
    /// ROS 2: CDR payloads behind the 4-byte header, NUL-terminated strings from Unity. The
    /// default.
    #[default]
    Ros2,
    /// ROS 1: little-endian unaligned payloads (what the seed paper's scene, built for ROS
    /// Noetic, uses).
    Ros1,
}

impl Protocol {
    /// The name the handshake announces, `ROS2` or `ROS1`.
    pub fn name(self) -> &'static str {
        match self {
            Protocol::Ros2 => "ROS2",
            Protocol::Ros1 => "ROS1",
        }
    }
}

impl std::str::FromStr for Protocol {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "ros2" => Ok(Protocol::Ros2),
            "ros1" => Ok(Protocol::Ros1),
            _ => Err(format!("unknown protocol `{s}`: expected `ros2` or `ros1`")),
        }
    }
}

/// A position as Unity sent it, in Flock's coordinates.
pub fn to_flock(c: Coordinates, p: [f64; 3]) -> [f64; 3] {
    match c {
        Coordinates::Ros => p,
        Coordinates::Unity => [p[2], -p[0], p[1]],
    }
}

/// A vector in Flock's coordinates, as Unity expects it.
pub fn from_flock(c: Coordinates, v: [f64; 3]) -> [f64; 3] {
    match c {
        Coordinates::Ros => v,
        Coordinates::Unity => [-v[1], v[2], v[0]],
    }
}

/// Which drones to expect.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum UnityDrones {
    /// Exactly these, in this index order; topics of other names are ignored.
    Names(Vec<String>),
    /// This many, named by the topics Unity registers (`/<name>/pose`, …) and the names in
    /// `/poses`, in natural order (`cf2` before `cf10`).
    Count(usize),
}

/// Settings of the Unity server.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct UnityConfig {
    /// Where to listen (default `0.0.0.0:10000`, like the Python endpoint).
    pub bind: SocketAddr,
    /// Which drones to expect (default: discover one).
    pub drones: UnityDrones,
    /// How long [`UnityServer::accept_swarm`] waits for Unity and every drone (default 60 s).
    pub wait_timeout_s: f64,
    /// How Unity's coordinates relate to Flock's (default [`Coordinates::Ros`]).
    pub frame: Coordinates,
    /// The serialization Unity was built for (default [`Protocol::Ros2`]); the handshake
    /// announces it, and Unity refuses a server of the other kind.
    pub protocol: Protocol,
    /// A keepalive goes to Unity after this long without other frames (default 1 s, as
    /// Unity does).
    pub keepalive_s: f64,
    /// A client that sends nothing for this long counts as gone (default 10 s; Unity sends a
    /// keepalive every second when idle).
    pub idle_timeout_s: f64,
}

impl Default for UnityConfig {
    fn default() -> Self {
        UnityConfig {
            bind: SocketAddr::from(([0, 0, 0, 0], 10000)),
            drones: UnityDrones::Count(1),
            wait_timeout_s: 60.0,
            frame: Coordinates::Ros,
            protocol: Protocol::Ros2,
            keepalive_s: 1.0,
            idle_timeout_s: 10.0,
        }
    }
}

impl UnityConfig {
    /// The defaults, discovering `count` drones.
    pub fn with_count(count: usize) -> Self {
        UnityConfig {
            drones: UnityDrones::Count(count),
            ..UnityConfig::default()
        }
    }

    /// The defaults, with these drones.
    pub fn with_names(names: Vec<String>) -> Self {
        UnityConfig {
            drones: UnityDrones::Names(names),
            ..UnityConfig::default()
        }
    }

    /// Checks the configuration as [`UnityServer::bind`] does before it listens (the dry run
    /// checks the same); returns the drones' names and how many Unity must report.
    pub(crate) fn check(&self) -> Result<(Vec<String>, usize), BackendError> {
        let bad = |reason: String| BackendError::Config {
            source_name: "unity".into(),
            reason,
        };
        let seconds = |what: &str, v: f64, min: f64| {
            if v.is_finite() && v >= min {
                Ok(())
            } else {
                Err(bad(format!("`{what}` must be at least {min} s, not {v}")))
            }
        };
        seconds("wait_timeout_s", self.wait_timeout_s, 0.0)?;
        seconds("keepalive_s", self.keepalive_s, 0.01)?;
        seconds("idle_timeout_s", self.idle_timeout_s, 0.1)?;
        match &self.drones {
            UnityDrones::Names(names) => {
                if names.is_empty() || names.len() > MAX_DRONES {
                    return Err(bad(format!(
                        "between 1 and {MAX_DRONES} drone names needed, not {}",
                        names.len()
                    )));
                }
                for (i, n) in names.iter().enumerate() {
                    if n.is_empty() || n.contains('/') || n.chars().any(char::is_whitespace) {
                        return Err(bad(format!("bad drone name `{n}`")));
                    }
                    if names[..i].contains(n) {
                        return Err(bad(format!("drone `{n}` named twice")));
                    }
                }
                Ok((names.clone(), names.len()))
            }
            UnityDrones::Count(n) => {
                if *n == 0 || *n > MAX_DRONES {
                    return Err(bad(format!(
                        "between 1 and {MAX_DRONES} drones needed, not {n}"
                    )));
                }
                Ok((Vec::new(), *n))
            }
        }
    }
}

/// What [`UnityBackend`] would send for one velocity, for `--dry-run`: the topic, the type
/// and the (finite) velocity.
pub fn dry_run_line(drone: &str, velocity_mps: [f64; 3]) -> String {
    let v = finite_or_zero(velocity_mps);
    format!(
        "unity {drone}: /{drone}/cmd_velocity_world crazyflie_interfaces/VelocityWorld \
         vel=[{:.3}, {:.3}, {:.3}] m/s",
        v[0], v[1], v[2]
    )
}

/// A velocity that is safe to send: a non-finite component makes the whole vector zero.
fn finite_or_zero(v: [f64; 3]) -> [f64; 3] {
    if v.iter().all(|x| x.is_finite()) {
        v
    } else {
        [0.0; 3]
    }
}

/// The listening socket and its threads; stops them when dropped.
#[derive(Debug)]
struct Server {
    shared: Arc<Shared>,
    addr: SocketAddr,
    acceptor: Option<JoinHandle<()>>,
}

impl Drop for Server {
    fn drop(&mut self) {
        self.shared.shutdown.store(true, Ordering::Release);
        if let Some(conn) = lock(&self.shared.state).connection.take() {
            conn.close("Flock stopped");
        }
        if let Some(handle) = self.acceptor.take() {
            let _ = handle.join();
        }
    }
}

/// A server that is listening but has not yet seen the whole swarm. Bind first to learn the
/// address (port 0 picks a free one), then [`accept_swarm`](UnityServer::accept_swarm).
#[derive(Debug)]
pub struct UnityServer {
    server: Server,
    wait: Duration,
    protocol: Protocol,
}

impl UnityServer {
    /// Listens on `config.bind`; returns at once.
    pub fn bind(config: &UnityConfig) -> Result<Self, BackendError> {
        let (names, expected) = config.check()?;
        let target = config.bind.to_string();
        let listener = TcpListener::bind(config.bind).map_err(|e| match e.kind() {
            std::io::ErrorKind::AddrInUse => BackendError::Config {
                source_name: format!("--bind {target}"),
                reason: format!(
                    "port {} is in use: another ROS-TCP-Endpoint, or an earlier flockc, is listening there\nhint: stop it (`ss -ltnp 'sport = :{}'` names it), or listen elsewhere with `--bind 0.0.0.0:10001` and set that port in Unity's Robotics > ROS Settings",
                    config.bind.port(),
                    config.bind.port()
                ),
            },
            _ => BackendError::Connect {
                target: target.clone(),
                reason: e.to_string(),
            },
        })?;
        let addr = listener.local_addr().map_err(|e| BackendError::Connect {
            target,
            reason: e.to_string(),
        })?;
        let shared = Arc::new(Shared {
            state: Mutex::new(State::new(names, expected)),
            clock: WallClock::start(),
            shutdown: AtomicBool::new(false),
            accepted: AtomicU64::new(0),
            settings: LinkSettings {
                coordinates: config.frame,
                protocol: config.protocol,
                keepalive: Duration::from_secs_f64(config.keepalive_s),
                idle_timeout: Duration::from_secs_f64(config.idle_timeout_s),
            },
        });
        let s = shared.clone();
        let acceptor = std::thread::Builder::new()
            .name("flock-unity-accept".into())
            .spawn(move || link::accept_loop(listener, s))
            .map_err(|e| BackendError::Connect {
                target: addr.to_string(),
                reason: format!("cannot start the accept thread: {e}"),
            })?;
        Ok(UnityServer {
            server: Server {
                shared,
                addr,
                acceptor: Some(acceptor),
            },
            wait: Duration::from_secs_f64(config.wait_timeout_s.min(86_400.0)),
            protocol: config.protocol,
        })
    }

    /// The address the server listens on.
    pub fn local_addr(&self) -> SocketAddr {
        self.server.addr
    }

    /// Waits until Unity is connected and every drone has a name, a first pose and a velocity
    /// topic; fails with [`BackendError::Connect`] saying what is missing after the wait
    /// timeout.
    pub fn accept_swarm(self) -> Result<UnityBackend, BackendError> {
        let shared = &self.server.shared;
        let deadline = std::time::Instant::now() + self.wait;
        loop {
            let missing = {
                let mut state = lock(&shared.state);
                let missing = missing(&state);
                if missing.is_none() {
                    if !state.fixed {
                        state.names.sort_by(|a, b| natural_order(a, b));
                        state.fixed = true;
                    }
                    let names = state.names.clone();
                    drop(state);
                    let index: HashMap<String, usize> = names
                        .iter()
                        .enumerate()
                        .map(|(i, n)| (n.clone(), i))
                        .collect();
                    // Slot k of a swarm message is `drone_k`.
                    let slots = names.iter().filter_map(|n| swarm_index(n)).max();
                    let mut swarm_slots = vec![None; slots.map_or(0, |k| k + 1)];
                    for (n, &i) in &index {
                        if let Some(k) = swarm_index(n) {
                            swarm_slots[k] = Some(i);
                        }
                    }
                    return Ok(UnityBackend {
                        server: self.server,
                        names,
                        index,
                        swarm_slots,
                        protocol: self.protocol,
                        stopped: false,
                    });
                }
                missing
            };
            if std::time::Instant::now() >= deadline {
                return Err(BackendError::Connect {
                    target: self.server.addr.to_string(),
                    reason: format!(
                        "{} after {:.1} s",
                        missing.unwrap_or_default(),
                        self.wait.as_secs_f64()
                    ),
                });
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

/// What the swarm still lacks before it can fly, or `None` if nothing.
fn missing(state: &State) -> Option<String> {
    match &state.connection {
        None => return Some("no connection from Unity".into()),
        Some(c) if !c.is_alive() => {
            let why = c.why_closed().or_else(|| state.last_close.clone());
            return Some(format!(
                "Unity is not connected (last connection: {})",
                why.unwrap_or_else(|| "closed".into())
            ));
        }
        Some(_) => {}
    }
    if state.names.len() < state.expected {
        let mut s = format!(
            "only {} of {} drones seen ({}); Unity must publish `/<name>/pose` or `/poses`",
            state.names.len(),
            state.expected,
            state.names.join(", ")
        );
        if !state.turned_away.is_empty() {
            s += &format!("; ignored: {}", state.turned_away.join(", "));
        }
        return Some(s);
    }
    let no_pose: Vec<&str> = state
        .names
        .iter()
        .filter(|n| !state.poses.contains_key(*n))
        .map(String::as_str)
        .collect();
    if !no_pose.is_empty() {
        return Some(format!("no pose yet from {}", no_pose.join(", ")));
    }
    let no_topic: Vec<&str> = state
        .names
        .iter()
        .filter(|n| !state.has_velocity_topic(n))
        .map(String::as_str)
        .collect();
    if !no_topic.is_empty() {
        return Some(format!(
            "Unity has not subscribed to a velocity topic (`/<name>/cmd_velocity_world` or \
             `/<name>/cmd_vel`) for {}",
            no_topic.join(", ")
        ));
    }
    None
}

/// `cf2` before `cf10`: runs of digits compare as numbers.
fn natural_order(a: &str, b: &str) -> std::cmp::Ordering {
    fn chunks(s: &str) -> Vec<(bool, &str)> {
        let mut out = Vec::new();
        let mut start = 0;
        let bytes = s.as_bytes();
        for i in 1..=bytes.len() {
            if i == bytes.len() || bytes[i].is_ascii_digit() != bytes[start].is_ascii_digit() {
                out.push((bytes[start].is_ascii_digit(), &s[start..i]));
                start = i;
            }
        }
        out
    }
    let (ca, cb) = (chunks(a), chunks(b));
    for (x, y) in ca.iter().zip(&cb) {
        let o = match (x, y) {
            ((true, x), (true, y)) => {
                let (x, y) = (x.trim_start_matches('0'), y.trim_start_matches('0'));
                x.len().cmp(&y.len()).then_with(|| x.cmp(y))
            }
            ((_, x), (_, y)) => x.cmp(y),
        };
        if o.is_ne() {
            return o;
        }
    }
    ca.len().cmp(&cb.len()).then_with(|| a.cmp(b))
}

/// The Unity scene as a [`Backend`]: positions from the topics Unity publishes, velocities to
/// the topics it subscribed to.
#[derive(Debug)]
pub struct UnityBackend {
    server: Server,
    names: Vec<String>,
    index: HashMap<String, usize>,
    /// For swarm messages: slot k holds the index of `drone_k`.
    swarm_slots: Vec<Option<usize>>,
    protocol: Protocol,
    stopped: bool,
}

impl UnityBackend {
    /// Listens on `config.bind` and waits for Unity and the swarm (see
    /// [`UnityServer::accept_swarm`]).
    pub fn listen(config: &UnityConfig) -> Result<Self, BackendError> {
        UnityServer::bind(config)?.accept_swarm()
    }

    /// The address the server listens on.
    pub fn local_addr(&self) -> SocketAddr {
        self.server.addr
    }

    /// Whether a Unity client is connected now.
    pub fn is_connected(&self) -> bool {
        lock(&self.server.shared.state)
            .connection
            .as_ref()
            .is_some_and(|c| c.is_alive())
    }

    /// How many connections have been accepted so far (a reconnect counts again).
    pub fn connections_accepted(&self) -> u64 {
        self.server.shared.accepted.load(Ordering::Acquire)
    }

    /// Sends a `__log`, `__warn` or `__error` text to Unity's console, if connected.
    pub fn log_to_unity(&self, level: LogLevel, text: &str) {
        if let Some(conn) = self.live_connection() {
            conn.log(level.syscommand(), text);
        }
    }

    fn live_connection(&self) -> Option<Arc<link::Connection>> {
        lock(&self.server.shared.state)
            .connection
            .clone()
            .filter(|c| c.is_alive())
    }

    fn link_down(&self) -> BackendError {
        let state = lock(&self.server.shared.state);
        let why = state
            .connection
            .as_ref()
            .and_then(|c| c.why_closed().map(|w| format!("{w} ({})", c.peer)))
            .or_else(|| state.last_close.clone())
            .unwrap_or_else(|| "no connection".into());
        BackendError::Link(format!("Unity is not connected: {why}"))
    }

    /// Encodes one velocity per drone (`None`: send nothing) into one batch of frames.
    fn batch(&self, velocities: &[Option<[f64; 3]>]) -> Vec<u8> {
        let shared = &self.server.shared;
        let stamp = shared.clock.now_s();
        let coordinates = shared.settings.coordinates;
        let state = lock(&shared.state);
        let mut frames = Vec::new();
        let velocity = |i: usize| velocities.get(i).copied().flatten();
        let to_unity = |v: [f64; 3]| from_flock(coordinates, finite_or_zero(v));
        for topic in state.velocity_topics() {
            let values: Vec<[f64; 3]> = match &topic.drone {
                Some(drone) => {
                    let Some(v) = self.index.get(drone).and_then(|&i| velocity(i)) else {
                        continue;
                    };
                    vec![to_unity(v)]
                }
                // Every slot gets a value: an idle drone is held at zero.
                None => self
                    .swarm_slots
                    .iter()
                    .map(|slot| to_unity(slot.and_then(velocity).unwrap_or([0.0; 3])))
                    .collect(),
            };
            if values.is_empty() {
                continue;
            }
            if let Some(payload) = encode_velocity(self.protocol, topic.ty, &values, stamp) {
                frames.extend(wire::encode_frame(&topic.topic, &payload));
            }
        }
        frames
    }
}

/// The severity of a message to Unity's console.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LogLevel {
    /// `__log`.
    Info,
    /// `__warn`.
    Warn,
    /// `__error`.
    Error,
}

impl LogLevel {
    fn syscommand(self) -> &'static str {
        match self {
            LogLevel::Info => "__log",
            LogLevel::Warn => "__warn",
            LogLevel::Error => "__error",
        }
    }
}

impl Backend for UnityBackend {
    fn name(&self) -> &str {
        "unity"
    }

    fn drones(&self) -> &[String] {
        &self.names
    }

    fn now_s(&self) -> f64 {
        self.server.shared.clock.now_s()
    }

    fn poses(&mut self) -> Result<Vec<Option<PoseSample>>, BackendError> {
        let state = lock(&self.server.shared.state);
        Ok(self
            .names
            .iter()
            .map(|n| state.poses.get(n).copied())
            .collect())
    }

    fn send(&mut self, setpoints: &[Setpoint]) -> Result<(), BackendError> {
        // The engine sends exactly one setpoint per drone; extra ones are ignored.
        let setpoints = &setpoints[..setpoints.len().min(self.names.len())];
        let Some(conn) = self.live_connection() else {
            return Err(self.link_down());
        };
        let velocities: Vec<Option<[f64; 3]>> = setpoints
            .iter()
            .map(|s| match s {
                // After an emergency stop every drone is held at zero velocity.
                Setpoint::Velocity(_) if self.stopped => Some([0.0; 3]),
                Setpoint::Velocity(v) => Some((*v).into()),
                Setpoint::Idle => None,
            })
            .collect();
        conn.set_velocities(self.batch(&velocities));
        Ok(())
    }

    fn has_high_level_commander(&self) -> bool {
        false
    }

    fn emergency_stop(&mut self) -> Result<(), BackendError> {
        self.stopped = true;
        let Some(conn) = self.live_connection() else {
            return Err(self.link_down());
        };
        let zeros = vec![Some([0.0; 3]); self.names.len()];
        conn.log(
            "__error",
            "Flock: emergency stop; every drone is told zero velocity",
        );
        conn.set_velocities(self.batch(&zeros));
        Ok(())
    }

    fn sleep_until(&mut self, t_s: f64) {
        self.server.shared.clock.sleep_until(t_s);
    }
}

#[cfg(test)]
mod tests {
    use super::codec::VelocityType;
    use super::*;

    #[test]
    fn coordinates_round_trip() {
        let p = [1.0, 2.0, 3.0];
        assert_eq!(to_flock(Coordinates::Ros, p), p);
        // Unity: x right, y up, z forward; Flock (FLU): x forward, y left, z up.
        assert_eq!(
            to_flock(Coordinates::Unity, [0.0, 2.0, 0.0]),
            [0.0, 0.0, 2.0]
        );
        assert_eq!(
            to_flock(Coordinates::Unity, [1.0, 0.0, 0.0]),
            [0.0, -1.0, 0.0]
        );
        assert_eq!(
            to_flock(Coordinates::Unity, [0.0, 0.0, 1.0]),
            [1.0, 0.0, 0.0]
        );
        for c in [Coordinates::Ros, Coordinates::Unity] {
            assert_eq!(to_flock(c, from_flock(c, p)), p);
        }
        assert_eq!("unity".parse::<Coordinates>(), Ok(Coordinates::Unity));
        assert!("enu".parse::<Coordinates>().is_err());
    }

    #[test]
    fn natural_order_sorts_numbers() {
        let mut v = vec!["cf10", "cf2", "cf1", "b", "a7", "cf02"];
        v.sort_by(|a, b| natural_order(a, b));
        assert_eq!(v, ["a7", "b", "cf1", "cf02", "cf2", "cf10"]);
    }

    #[test]
    fn dry_run_lines_are_finite() {
        assert_eq!(
            dry_run_line("cf1", [0.5, 0.0, -0.25]),
            "unity cf1: /cf1/cmd_velocity_world crazyflie_interfaces/VelocityWorld \
             vel=[0.500, 0.000, -0.250] m/s"
        );
        assert!(dry_run_line("cf1", [f64::NAN, 1.0, 0.0]).contains("[0.000, 0.000, 0.000]"));
    }

    #[test]
    fn velocities_encode_in_every_type() {
        use super::super::msgs::{RosMessage, Twist, Vector3};
        for protocol in [Protocol::Ros2, Protocol::Ros1] {
            for ty in [
                VelocityType::VelocityWorld,
                VelocityType::Twist,
                VelocityType::TwistStamped,
                VelocityType::Vector3,
                VelocityType::Vector3StampedArray,
            ] {
                let bytes = encode_velocity(protocol, ty, &[[0.5, -1.0, 0.25]], 3.5).unwrap();
                assert_eq!(bytes.starts_with(&[0, 1, 0, 0]), protocol == Protocol::Ros2);
            }
        }
        let bytes = encode_velocity(
            Protocol::Ros2,
            VelocityType::Twist,
            &[[0.5, -1.0, 0.25]],
            0.0,
        )
        .unwrap();
        let t = Twist::from_cdr(&bytes).unwrap();
        assert_eq!(t.linear, Vector3::from([0.5, -1.0, 0.25]));
        assert_eq!("ROS1".parse::<Protocol>(), Ok(Protocol::Ros1));
    }

    #[test]
    fn a_port_in_use_is_one_plain_message_with_the_fix() {
        let taken = TcpListener::bind("127.0.0.1:0").unwrap();
        let mut c = UnityConfig::with_names(vec!["cf1".into()]);
        c.bind = taken.local_addr().unwrap();
        let Err(err) = UnityServer::bind(&c) else {
            panic!("the port is taken, yet the server listens");
        };
        assert!(matches!(err, BackendError::Config { .. }), "{err:?}");
        let text = err.to_string();
        let port = c.bind.port();
        assert!(text.contains(&format!("port {port} is in use")), "{text}");
        assert!(text.contains("hint: stop it"), "{text}");
    }

    #[test]
    fn bad_configs_are_refused() {
        let mut c = UnityConfig::with_names(vec!["cf1".into(), "cf1".into()]);
        assert!(matches!(
            UnityServer::bind(&c),
            Err(BackendError::Config { .. })
        ));
        c.drones = UnityDrones::Count(0);
        assert!(UnityServer::bind(&c).is_err());
        c.drones = UnityDrones::Count(2);
        c.wait_timeout_s = f64::NAN;
        assert!(UnityServer::bind(&c).is_err());
    }

    #[test]
    fn nobody_connecting_times_out_with_a_reason() {
        let c = UnityConfig {
            bind: "127.0.0.1:0".parse().unwrap(),
            wait_timeout_s: 0.1,
            ..UnityConfig::with_count(2)
        };
        let err = UnityBackend::listen(&c).unwrap_err().to_string();
        assert!(err.contains("no connection from Unity"), "{err}");
    }
}
