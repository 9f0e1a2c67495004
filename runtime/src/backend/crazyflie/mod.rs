//! Crazyflies over the radio or UDP.
//!
//! [`CrazyflieBackend`] flies real Crazyflies through a Crazyradio (`radio://…`, or `usb://…`
//! for a cable) and simulated ones through CrazySim's software-in-the-loop firmware
//! (`udp://127.0.0.1:19850`, one port per drone), all with crazyflie-lib 0.8.2. Each drone gets
//! two tasks on a tokio runtime the back end owns:
//!
//! * a **command task** that sends, in the order they were asked for, world-frame velocity
//!   setpoints (generic setpoint type 8, at most [`CrazyflieConfig::max_setpoint_rate_hz`] per
//!   drone, the newest winning) and take-off and landing with the on-board high-level
//!   commander (a landing first sends notify-setpoint-stop, so the high-level commander gets
//!   control back);
//! * a **pose task** that reads the on-board state estimate (`stateEstimate.x/y/z`) from a log
//!   block and stamps each sample with the back end's [`WallClock`] when it arrives.
//!
//! The [`Backend`] methods only queue and read, so they never block the engine's loop; a drone
//! whose link fails is reported as [`BackendError::Drone`] while the others fly on. Nothing is
//! ever re-sent on the engine's behalf: if the engine stops sending, the firmware's own 2 s
//! setpoint timeout takes over, as it should. [`packets`] builds every packet byte for byte,
//! [`udp`] is the UDP link, and [`dry_run_line`] shows what a setpoint looks like on the wire.
//!
//! ```
//! use flock_runtime::backend::crazyflie::dry_run_line;
//!
//! let line = dry_run_line("radio://0/80/2M/E7E7E7E7E7", [0.0, 0.0, 0.5]);
//! assert!(line.contains("70 08 00 00 00 00 00 00 00 00 00 00 00 3f 00 00 00 00"));
//! ```

pub mod packets;
pub mod udp;

use std::collections::{HashMap, HashSet};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use crazyflie_lib::crazyflie_link::LinkContext;
use crazyflie_lib::subsystems::log::{LogPeriod, LogStream};
use crazyflie_lib::{Crazyflie, TocCache};
use tokio::sync::{mpsc, watch};

use self::packets::{PacketError, VelocityWorld};
use super::{Backend, BackendError, PoseSample, Setpoint, WallClock};

/// The log variables read for the position, in x, y, z order.
pub const STATE_ESTIMATE_VARIABLES: [&str; 3] =
    ["stateEstimate.x", "stateEstimate.y", "stateEstimate.z"];

/// How many commands may wait for one drone before its link counts as stalled.
const QUEUE_DEPTH: usize = 32;

/// How long [`Backend::emergency_stop`] waits for the stop packets to be queued.
const EMERGENCY_TIMEOUT: Duration = Duration::from_millis(500);

/// Where a drone's position comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum PositionSource {
    /// The on-board state estimate (`stateEstimate.x/y/z`), streamed by a log block every
    /// `period_ms` milliseconds (20-50 ms, i.e. 50-20 Hz, is the useful range; 10-100 ms is
    /// accepted). It is only meaningful with a positioning system: Lighthouse, Loco, or
    /// motion capture sent to the drone.
    StateEstimate {
        /// The log period in milliseconds.
        period_ms: u64,
    },
}

impl Default for PositionSource {
    fn default() -> Self {
        PositionSource::StateEstimate { period_ms: 20 }
    }
}

/// How to reach the swarm.
#[derive(Clone, Debug, PartialEq)]
pub struct CrazyflieConfig {
    /// One link URI per drone: `radio://0/80/2M/E7E7E7E7E7`, `usb://0`, or
    /// `udp://127.0.0.1:19850`. The URIs are also the drones' names.
    pub uris: Vec<String>,
    /// At most this many velocity setpoints per second go to one drone (1-500 Hz); when the
    /// engine sends faster, the newest setpoint wins.
    pub max_setpoint_rate_hz: f64,
    /// Where positions come from.
    pub position_source: PositionSource,
    /// How long connecting to every drone may take, in seconds (a Crazyflie's parameter and
    /// log tables take a few seconds to download over the radio).
    pub connect_timeout_s: f64,
    /// Send an arming request before each take-off (the Crazyflie 2.1 Brushless needs it;
    /// other Crazyflies arm themselves).
    pub arm_before_takeoff: bool,
}

impl Default for CrazyflieConfig {
    fn default() -> Self {
        CrazyflieConfig {
            uris: Vec::new(),
            max_setpoint_rate_hz: 100.0,
            position_source: PositionSource::default(),
            connect_timeout_s: 30.0,
            arm_before_takeoff: false,
        }
    }
}

impl CrazyflieConfig {
    /// A configuration for these URIs, everything else default.
    pub fn new<S: Into<String>>(uris: impl IntoIterator<Item = S>) -> Self {
        CrazyflieConfig {
            uris: uris.into_iter().map(Into::into).collect(),
            ..CrazyflieConfig::default()
        }
    }

    /// Checks every field; the error names the one at fault.
    pub fn validate(&self) -> Result<(), BackendError> {
        let bad = |field: &str, reason: String| BackendError::Config {
            source_name: format!("crazyflie config `{field}`"),
            reason,
        };
        if self.uris.is_empty() {
            return Err(bad("uris", "no drone URI given".into()));
        }
        let mut seen = HashSet::new();
        for uri in &self.uris {
            if !["radio://", "usb://", "udp://"]
                .iter()
                .any(|s| uri.starts_with(s))
            {
                return Err(bad(
                    "uris",
                    format!("`{uri}` is not a `radio://`, `usb://` or `udp://` URI"),
                ));
            }
            if uri.starts_with("udp://") {
                udp::parse_udp_uri(uri).map_err(|e| bad("uris", e.to_string()))?;
            }
            if !seen.insert(uri.as_str()) {
                return Err(bad("uris", format!("`{uri}` is listed twice")));
            }
        }
        let r = self.max_setpoint_rate_hz;
        if !(r.is_finite() && (1.0..=500.0).contains(&r)) {
            return Err(bad(
                "max_setpoint_rate_hz",
                format!("{r} is not between 1 and 500 Hz"),
            ));
        }
        let PositionSource::StateEstimate { period_ms } = self.position_source;
        if !(10..=100).contains(&period_ms) {
            return Err(bad(
                "position_source",
                format!("a log period of {period_ms} ms is not between 10 and 100 ms"),
            ));
        }
        let t = self.connect_timeout_s;
        if !(t.is_finite() && t > 0.0 && t <= 600.0) {
            return Err(bad(
                "connect_timeout_s",
                format!("{t} is not between 0 and 600 s"),
            ));
        }
        Ok(())
    }
}

/// The bytes a velocity setpoint to `uri` would put on the wire, as one line of text:
/// `URI <- 70 08 … (velocity world …)`, or why nothing would be sent.
pub fn dry_run_line(uri: &str, velocity_mps: [f64; 3]) -> String {
    let v = VelocityWorld::from_mps(velocity_mps);
    match packets::velocity_world(v) {
        Ok(p) => format!(
            "{uri} <- {} (port 7 channel 0, velocity world {:.3} {:.3} {:.3} m/s, yaw rate 0 deg/s)",
            p.hex(),
            v.vx_mps,
            v.vy_mps,
            v.vz_mps
        ),
        Err(e) => format!("{uri} <- nothing: {e}"),
    }
}

/// One thing the command task is asked to do, in order.
#[derive(Clone, Copy, Debug)]
enum Command {
    Takeoff { height_m: f32, duration_s: f32 },
    Land { duration_s: f32 },
}

/// What a drone's tasks report back.
#[derive(Debug, Default)]
struct Shared {
    state: Mutex<DroneState>,
    /// Set by the emergency stop: nothing more is sent.
    stopped: AtomicBool,
}

#[derive(Debug, Default)]
struct DroneState {
    pose: Option<PoseSample>,
    error: Option<String>,
    setpoints_sent: u64,
}

impl Shared {
    fn fail(&self, reason: String) {
        if let Ok(mut s) = self.state.lock() {
            s.error.get_or_insert(reason);
        }
    }

    fn error(&self) -> Option<String> {
        match self.state.lock() {
            Ok(s) => s.error.clone(),
            Err(_) => Some("internal state lock poisoned".into()),
        }
    }

    fn stopped(&self) -> bool {
        self.stopped.load(Ordering::Relaxed)
    }
}

struct Drone {
    cf: Arc<Crazyflie>,
    commands: mpsc::Sender<Command>,
    setpoint: watch::Sender<Option<VelocityWorld>>,
    shared: Arc<Shared>,
}

/// Log and parameter tables shared between drones: Crazyflies on the same firmware have the
/// same tables (same CRC), so only the first drone downloads them.
#[derive(Clone, Default)]
struct MemoryTocCache(Arc<Mutex<HashMap<Vec<u8>, String>>>);

impl TocCache for MemoryTocCache {
    fn get_toc(&self, key: &[u8]) -> Option<String> {
        self.0.lock().ok()?.get(key).cloned()
    }

    fn store_toc(&self, key: &[u8], toc: &str) {
        if let Ok(mut m) = self.0.lock() {
            m.insert(key.to_vec(), toc.to_owned());
        }
    }
}

/// Crazyflies behind the [`Backend`] trait.
pub struct CrazyflieBackend {
    runtime: Option<tokio::runtime::Runtime>,
    clock: WallClock,
    names: Vec<String>,
    drones: Vec<Drone>,
    emergency: bool,
}

impl std::fmt::Debug for CrazyflieBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CrazyflieBackend")
            .field("drones", &self.names)
            .field("emergency", &self.emergency)
            .finish_non_exhaustive()
    }
}

async fn open_one(
    ctx: &LinkContext,
    uri: &str,
    cache: MemoryTocCache,
    period: LogPeriod,
) -> Result<(Crazyflie, LogStream), String> {
    let link = if uri.starts_with("udp://") {
        udp::UdpConnection::open_uri(uri)
            .await
            .map_err(|e| e.to_string())?
            .into_connection()
    } else {
        ctx.open_link(uri)
            .await
            .map_err(|e| format!("cannot open the link: {e}"))?
    };
    let cf = Crazyflie::connect_from_link(link, cache)
        .await
        .map_err(|e| format!("cannot connect: {e}"))?;
    let mut block = cf
        .log
        .create_block()
        .await
        .map_err(|e| format!("cannot create a log block: {e}"))?;
    for name in STATE_ESTIMATE_VARIABLES {
        block
            .add_variable(name)
            .await
            .map_err(|e| format!("cannot log `{name}`: {e}"))?;
    }
    let stream = block
        .start(period)
        .await
        .map_err(|e| format!("cannot start the state-estimate log: {e}"))?;
    Ok((cf, stream))
}

async fn pose_task(stream: LogStream, shared: Arc<Shared>, clock: WallClock) {
    loop {
        match stream.next().await {
            Ok(sample) => {
                let mut p = [0.0; 3];
                let mut ok = true;
                for (axis, name) in STATE_ESTIMATE_VARIABLES.iter().enumerate() {
                    match sample.data.get(*name).map(|v| v.to_f64_lossy()) {
                        Some(x) if x.is_finite() => p[axis] = x,
                        _ => ok = false,
                    }
                }
                // A sample with a missing or non-finite coordinate is skipped: the stamp
                // then stops advancing and the engine's watchdog sees a stale pose.
                if ok && let Ok(mut s) = shared.state.lock() {
                    s.pose = Some(PoseSample::at(p.into(), clock.now_s()));
                }
            }
            Err(e) => {
                shared.fail(format!("the state-estimate log stopped: {e}"));
                return;
            }
        }
    }
}

/// Sends one high-level command; the error says what failed.
async fn high_level_command(cf: &Crazyflie, command: Command, arm: bool) -> Result<(), String> {
    match command {
        Command::Takeoff {
            height_m,
            duration_s,
        } => {
            if arm {
                cf.supervisor
                    .send_arming_request(true)
                    .await
                    .map_err(|e| format!("cannot arm: {e}"))?;
            }
            cf.high_level_commander
                .take_off(height_m, None, duration_s, None)
                .await
                .map_err(|e| format!("cannot take off: {e}"))
        }
        Command::Land { duration_s } => {
            // Streamed setpoints outrank the high-level commander: hand control back first,
            // or the landing would wait until the setpoints time out.
            cf.commander
                .notify_setpoint_stop(0)
                .await
                .map_err(|e| format!("cannot hand control back for landing: {e}"))?;
            cf.high_level_commander
                .land(0.0, None, duration_s, None)
                .await
                .map_err(|e| format!("cannot land: {e}"))
        }
    }
}

/// Sends what the back end asks for, in order. High-level commands come through `commands`;
/// the newest velocity setpoint waits in `setpoint` (a queue of one, so an engine faster than
/// the rate limit never fills anything up). Queuing a high-level command clears `setpoint`
/// first, so a velocity commanded before it is never sent after it.
async fn command_task(
    cf: Arc<Crazyflie>,
    mut commands: mpsc::Receiver<Command>,
    mut setpoint: watch::Receiver<Option<VelocityWorld>>,
    shared: Arc<Shared>,
    min_interval: Duration,
    arm: bool,
) {
    let mut last_setpoint: Option<tokio::time::Instant> = None;
    loop {
        let result = tokio::select! {
            biased;
            c = commands.recv() => match c {
                Some(c) if !shared.stopped() => high_level_command(&cf, c, arm).await,
                _ => return,
            },
            changed = setpoint.changed() => {
                if changed.is_err() {
                    return;
                }
                if let Some(t) = last_setpoint {
                    tokio::time::sleep_until(t + min_interval).await;
                }
                // Commands queued while waiting go first: they were queued before the
                // setpoint now waiting, which was set after they cleared it.
                let mut r = Ok(());
                while let Ok(c) = commands.try_recv() {
                    if shared.stopped() {
                        return;
                    }
                    r = high_level_command(&cf, c, arm).await;
                    if r.is_err() {
                        break;
                    }
                }
                let newest = *setpoint.borrow_and_update();
                match (r, newest) {
                    (Ok(()), Some(v)) => {
                        if shared.stopped() {
                            return;
                        }
                        last_setpoint = Some(tokio::time::Instant::now());
                        let r = cf
                            .commander
                            .setpoint_velocity_world(v.vx_mps, v.vy_mps, v.vz_mps, v.yawrate_dps)
                            .await;
                        if r.is_ok()
                            && let Ok(mut s) = shared.state.lock()
                        {
                            s.setpoints_sent += 1;
                        }
                        r.map_err(|e| format!("cannot send a setpoint: {e}"))
                    }
                    (r, _) => r,
                }
            }
        };
        if let Err(reason) = result {
            shared.fail(reason);
            return;
        }
    }
}

impl CrazyflieBackend {
    /// Connects to every drone in `config.uris`, starts each one's state-estimate log and its
    /// command task. Fails if any drone cannot be reached within the connect timeout.
    pub fn connect(config: &CrazyflieConfig) -> Result<Self, BackendError> {
        config.validate()?;
        if config.uris.iter().any(|u| u.starts_with("radio://")) {
            // crazyflie-link panics in its radio threads when USB cannot be used; find out
            // first, and say how to fix it.
            probe_crazyradio()?;
        }
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .thread_name("flock-crazyflie")
            .enable_all()
            .build()
            .map_err(|e| BackendError::Connect {
                target: "crazyflie".into(),
                reason: format!("cannot start the tokio runtime: {e}"),
            })?;
        let clock = WallClock::start();
        let PositionSource::StateEstimate { period_ms } = config.position_source;
        let min_interval = Duration::from_secs_f64(1.0 / config.max_setpoint_rate_hz);
        let timeout = Duration::from_secs_f64(config.connect_timeout_s);
        let uris = config.uris.clone();
        let opened = runtime.block_on(async move {
            let ctx = Arc::new(LinkContext::new());
            let cache = MemoryTocCache::default();
            let open = |uri: String| {
                let ctx = ctx.clone();
                let cache = cache.clone();
                async move {
                    let period = LogPeriod::from_millis(period_ms).map_err(|e| e.to_string())?;
                    open_one(&ctx, &uri, cache, period).await
                }
            };
            let all = async {
                let mut out = Vec::with_capacity(uris.len());
                // The first drone fills the table cache; the rest connect together. Each
                // connection runs as its own task, so a panic inside crazyflie-lib (it
                // `expect`s well-formed table entries) fails that drone, not the caller.
                let mut rest = uris.iter();
                if let Some(first) = rest.next() {
                    let r = tokio::spawn(open(first.clone())).await;
                    out.push(r.unwrap_or_else(|_| Err("the connect task panicked".into())));
                }
                let mut set = tokio::task::JoinSet::new();
                for (k, uri) in rest.enumerate() {
                    let f = open(uri.clone());
                    set.spawn(async move { (k, f.await) });
                }
                let mut later: Vec<Option<Result<(Crazyflie, LogStream), String>>> =
                    (0..uris.len().saturating_sub(1)).map(|_| None).collect();
                while let Some(joined) = set.join_next().await {
                    if let Ok((k, r)) = joined
                        && let Some(slot) = later.get_mut(k)
                    {
                        *slot = Some(r);
                    }
                }
                out.extend(
                    later
                        .into_iter()
                        .map(|r| r.unwrap_or_else(|| Err("the connect task panicked".into()))),
                );
                out
            };
            tokio::time::timeout(timeout, all).await
        });
        let opened = opened
            .map_err(|_| BackendError::Connect {
                target: config.uris.join(", "),
                reason: format!(
                    "not every drone answered within {} s (is it on, is the radio plugged in, is the simulator running?)",
                    config.connect_timeout_s
                ),
            })
            .and_then(|all| {
                config
                    .uris
                    .iter()
                    .zip(all)
                    .map(|(uri, r)| {
                        r.map_err(|reason| BackendError::Connect {
                            target: uri.clone(),
                            reason: with_link_hint(uri, reason),
                        })
                    })
                    .collect::<Result<Vec<_>, _>>()
            });
        let opened = match opened {
            Ok(o) => o,
            Err(e) => {
                // Do not wait on links that never answered.
                runtime.shutdown_timeout(Duration::from_millis(500));
                return Err(e);
            }
        };
        let mut drones = Vec::with_capacity(opened.len());
        for (cf, stream) in opened {
            let cf = Arc::new(cf);
            let shared = Arc::new(Shared::default());
            let (tx, rx) = mpsc::channel(QUEUE_DEPTH);
            let (setpoint, setpoint_rx) = watch::channel(None);
            let pose = runtime.spawn(pose_task(stream, shared.clone(), clock));
            let commands = runtime.spawn(command_task(
                cf.clone(),
                rx,
                setpoint_rx,
                shared.clone(),
                min_interval,
                config.arm_before_takeoff,
            ));
            // A panic inside crazyflie-lib (it indexes packets without checking their length)
            // ends only that task; report it as this drone's link failure.
            let s = shared.clone();
            runtime.spawn(async move {
                if pose.await.is_err() {
                    s.fail("the pose task panicked on a malformed log packet".into());
                }
            });
            let s = shared.clone();
            runtime.spawn(async move {
                if commands.await.is_err() {
                    s.fail("the command task panicked".into());
                }
            });
            let s = shared.clone();
            let c = cf.clone();
            runtime.spawn(async move {
                let reason = c.wait_disconnect().await;
                s.fail(format!("link closed: {reason}"));
            });
            drones.push(Drone {
                cf,
                commands: tx,
                setpoint,
                shared,
            });
        }
        Ok(CrazyflieBackend {
            runtime: Some(runtime),
            clock,
            names: config.uris.clone(),
            drones,
            emergency: false,
        })
    }

    /// How many velocity setpoints have gone out to each drone (after rate limiting).
    pub fn setpoints_sent(&self) -> Vec<u64> {
        self.drones
            .iter()
            .map(|d| d.shared.state.lock().map(|s| s.setpoints_sent).unwrap_or(0))
            .collect()
    }

    /// Whether an emergency stop was commanded.
    pub fn emergency_stopped(&self) -> bool {
        self.emergency
    }

    fn drone_error(&self, index: usize, reason: String) -> BackendError {
        BackendError::Drone {
            index,
            name: self.names.get(index).cloned().unwrap_or_default(),
            reason,
        }
    }

    /// Drone `index`, if it can be sent to.
    fn usable(&self, index: usize) -> Result<&Drone, BackendError> {
        let drone = self
            .drones
            .get(index)
            .ok_or_else(|| BackendError::Link(format!("there is no drone {index}")))?;
        if self.emergency {
            return Err(self.drone_error(index, "emergency-stopped; reboot the drone".into()));
        }
        if let Some(reason) = drone.shared.error() {
            return Err(self.drone_error(index, reason));
        }
        Ok(drone)
    }

    /// Makes `v` drone `index`'s newest velocity setpoint.
    fn set_velocity(&self, index: usize, v: VelocityWorld) -> Result<(), BackendError> {
        let drone = self.usable(index)?;
        if drone.commands.is_closed() {
            return Err(self.drone_error(index, "the command task has stopped".into()));
        }
        drone.setpoint.send_replace(Some(v));
        Ok(())
    }

    /// Queues a high-level command for drone `index`, dropping any velocity setpoint not yet
    /// sent, or says why it cannot be.
    fn queue(&self, index: usize, command: Command) -> Result<(), BackendError> {
        let drone = self.usable(index)?;
        drone.setpoint.send_replace(None);
        drone.commands.try_send(command).map_err(|e| {
            let reason = match e {
                mpsc::error::TrySendError::Full(_) => {
                    format!("the link is stalled: {QUEUE_DEPTH} commands are waiting")
                }
                mpsc::error::TrySendError::Closed(_) => "the command task has stopped".into(),
            };
            self.drone_error(index, reason)
        })
    }

    fn high_level(
        &self,
        drones: &[usize],
        command: Command,
        check: Result<packets::CrtpPacket, PacketError>,
    ) -> Result<(), BackendError> {
        check.map_err(|e| BackendError::Config {
            source_name: "high-level command".into(),
            reason: e.to_string(),
        })?;
        let mut first = None;
        for &i in drones {
            if let Err(e) = self.queue(i, command) {
                first.get_or_insert(e);
            }
        }
        first.map_or(Ok(()), Err)
    }
}

impl Backend for CrazyflieBackend {
    fn name(&self) -> &str {
        "crazyflie"
    }

    fn drones(&self) -> &[String] {
        &self.names
    }

    fn now_s(&self) -> f64 {
        self.clock.now_s()
    }

    fn poses(&mut self) -> Result<Vec<Option<PoseSample>>, BackendError> {
        let mut out = Vec::with_capacity(self.drones.len());
        let mut errors = Vec::new();
        for d in &self.drones {
            match d.shared.state.lock() {
                Ok(s) => {
                    out.push(s.pose);
                    if let Some(e) = &s.error {
                        errors.push(e.clone());
                    }
                }
                Err(_) => {
                    out.push(None);
                    errors.push("internal state lock poisoned".into());
                }
            }
        }
        if !self.drones.is_empty() && errors.len() == self.drones.len() {
            return Err(BackendError::Link(format!(
                "every drone's link is down ({})",
                errors.join("; ")
            )));
        }
        Ok(out)
    }

    fn send(&mut self, setpoints: &[Setpoint]) -> Result<(), BackendError> {
        // The engine sends exactly one setpoint per drone; extra ones are ignored.
        let setpoints = &setpoints[..setpoints.len().min(self.drones.len())];
        let mut first = None;
        for (i, s) in setpoints.iter().enumerate() {
            let Setpoint::Velocity(v) = *s else { continue };
            let v = VelocityWorld::from_mps(v.into());
            let r = match v.check_finite() {
                Ok(()) => self.set_velocity(i, v),
                Err(e) => Err(self.drone_error(i, e.to_string())),
            };
            if let Err(e) = r {
                first.get_or_insert(e);
            }
        }
        first.map_or(Ok(()), Err)
    }

    fn has_high_level_commander(&self) -> bool {
        true
    }

    fn takeoff(
        &mut self,
        drones: &[usize],
        height_m: f64,
        duration_s: f64,
    ) -> Result<(), BackendError> {
        let (height_m, duration_s) = (height_m as f32, duration_s as f32);
        let check = packets::takeoff(height_m, None, duration_s, packets::ALL_GROUPS);
        let command = Command::Takeoff {
            height_m,
            duration_s,
        };
        self.high_level(drones, command, check)
    }

    fn land(&mut self, drones: &[usize], duration_s: f64) -> Result<(), BackendError> {
        let duration_s = duration_s as f32;
        let check = packets::land(0.0, None, duration_s, packets::ALL_GROUPS);
        self.high_level(drones, Command::Land { duration_s }, check)
    }

    fn emergency_stop(&mut self) -> Result<(), BackendError> {
        self.emergency = true;
        let Some(runtime) = self.runtime.as_ref() else {
            return Err(BackendError::Link("the runtime has stopped".into()));
        };
        for d in &self.drones {
            d.shared.stopped.store(true, Ordering::Relaxed);
        }
        let cfs: Vec<Arc<Crazyflie>> = self.drones.iter().map(|d| d.cf.clone()).collect();
        // Both packets go straight to crazyflie-lib's uplink, past any queued setpoints: the
        // supervisor's stop locks the motors until reboot; the stop setpoint cuts them too on
        // a firmware that would not know the supervisor command.
        let results = runtime.block_on(async move {
            let mut set = tokio::task::JoinSet::new();
            for (i, cf) in cfs.into_iter().enumerate() {
                set.spawn(async move {
                    let a = cf.supervisor.send_emergency_stop().await;
                    let b = cf.commander.setpoint_stop().await;
                    (i, a.and(b))
                });
            }
            let mut out = Vec::new();
            let _ = tokio::time::timeout(EMERGENCY_TIMEOUT, async {
                while let Some(joined) = set.join_next().await {
                    if let Ok(r) = joined {
                        out.push(r);
                    }
                }
            })
            .await;
            out
        });
        let mut reached = vec![false; self.drones.len()];
        let mut first = None;
        for (i, r) in results {
            match r {
                Ok(()) => {
                    if let Some(slot) = reached.get_mut(i) {
                        *slot = true;
                    }
                }
                Err(e) => {
                    first.get_or_insert(self.drone_error(i, format!("emergency stop: {e}")));
                }
            }
        }
        if let Some(e) = first {
            return Err(e);
        }
        if let Some(i) = reached.iter().position(|r| !r) {
            return Err(self.drone_error(i, "the emergency stop was not queued in time".into()));
        }
        Ok(())
    }

    fn sleep_until(&mut self, t_s: f64) {
        self.clock.sleep_until(t_s);
    }
}

impl Drop for CrazyflieBackend {
    fn drop(&mut self) {
        // Dropping the `Crazyflie`s tells their tasks to stop; give them a moment, then stop
        // the runtime without waiting on a radio that may be gone.
        self.drones.clear();
        if let Some(rt) = self.runtime.take() {
            rt.shutdown_timeout(Duration::from_millis(500));
        }
    }
}

/// Nordic's vendor id and the Crazyradio (PA and 2.0) product id.
const CRAZYRADIO_USB_ID: (u16, u16) = (0x1915, 0x7777);

/// Checks that USB can be used and a Crazyradio is plugged in and may be opened, so that a
/// missing dongle or missing permissions are one plain error with the fix, not panics from
/// the radio threads.
fn probe_crazyradio() -> Result<(), BackendError> {
    use rusb::UsbContext as _;
    let fail = |reason: String| BackendError::Connect {
        target: "the Crazyradio".into(),
        reason,
    };
    let context = rusb::Context::new().map_err(|e| {
        fail(format!(
            "USB cannot be used here ({e})\nhint: run on the machine the Crazyradio is plugged into (in a container, pass the USB device through), or fly CrazySim with `--uri udp://127.0.0.1:19850`"
        ))
    })?;
    let devices = context
        .devices()
        .map_err(|e| fail(format!("cannot list USB devices ({e})")))?;
    let radio = devices.iter().find(|d| {
        d.device_descriptor()
            .is_ok_and(|desc| (desc.vendor_id(), desc.product_id()) == CRAZYRADIO_USB_ID)
    });
    let Some(radio) = radio else {
        return Err(fail(
            "no Crazyradio is plugged in\nhint: plug in the Crazyradio dongle (USB id 1915:7777); `lsusb` should list it".into(),
        ));
    };
    match radio.open() {
        Ok(_) => Ok(()),
        Err(rusb::Error::Access) => Err(fail(
            "no permission to use the Crazyradio\nhint: install Bitcraze's udev rules (docs/backends/crazyflie.md), then unplug and replug the dongle".into(),
        )),
        Err(rusb::Error::Busy) => Err(fail(
            "the Crazyradio is in use by another program (cfclient, a Crazyswarm2 server?)\nhint: close it, or fly through that program's back end".into(),
        )),
        Err(e) => Err(fail(format!("cannot open the Crazyradio ({e})"))),
    }
}

/// A link error with what to check: nothing answers a UDP link when CrazySim is not running.
fn with_link_hint(uri: &str, reason: String) -> String {
    if uri.starts_with("udp://") && reason.to_lowercase().contains("disconnect") {
        format!(
            "{reason}: nothing answered at {uri}\nhint: start CrazySim's firmware (SITL) first, one instance per drone, and check the port"
        )
    } else {
        reason
    }
}
