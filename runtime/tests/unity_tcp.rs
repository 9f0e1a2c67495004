//! The Unity back end against a fake Unity written from the protocol description: a
//! ROS-TCP-Connector 0.7 client in ROS 2 mode, with toy first-order drone dynamics.
#![cfg(feature = "unity")]

use std::collections::HashMap;
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use flock_runtime::backend::msgs::{
    Header, NamedPose, NamedPoseArray, Pose, PoseStamped, Quaternion, RosMessage, Time, Twist,
    VelocityWorld,
};
use flock_runtime::backend::unity::{
    Coordinates, Protocol, UnityBackend, UnityConfig, UnityDrones, UnityServer,
};
use flock_runtime::backend::{Backend, BackendError, Setpoint};
use flock_runtime::nalgebra::Vector3;

mod common;

// ---- The wire, as Unity writes and reads it (deliberately not the crate's own framing). ----

/// Unity in ROS 2 mode: the destination carries a trailing NUL counted in its length.
fn unity_frame(destination: &str, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    out.extend(((destination.len() + 1) as u32).to_le_bytes());
    out.extend(destination.as_bytes());
    out.push(0);
    out.extend((payload.len() as u32).to_le_bytes());
    out.extend(payload);
    out
}

/// A syscommand: its JSON is a CDR-style string too, NUL included.
fn unity_command(destination: &str, json: &str) -> Vec<u8> {
    let mut payload = json.as_bytes().to_vec();
    payload.push(0);
    unity_frame(destination, &payload)
}

fn read_exact(r: &mut impl Read, n: usize) -> std::io::Result<Vec<u8>> {
    let mut buf = vec![0; n];
    r.read_exact(&mut buf)?;
    Ok(buf)
}

/// One frame from the server, which sends strings without a NUL.
fn read_server_frame(r: &mut impl Read) -> std::io::Result<(String, Vec<u8>)> {
    let len = u32::from_le_bytes(read_exact(r, 4)?.try_into().unwrap()) as usize;
    assert!(len < 4096, "destination length {len}");
    let dest = String::from_utf8(read_exact(r, len)?).expect("utf-8 destination");
    assert!(!dest.ends_with('\0'), "server sent a NUL in {dest:?}");
    let len = u32::from_le_bytes(read_exact(r, 4)?.try_into().unwrap()) as usize;
    assert!(len < 1 << 20, "payload length {len}");
    Ok((dest, read_exact(r, len)?))
}

fn connect(addr: SocketAddr) -> TcpStream {
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        match TcpStream::connect(addr) {
            Ok(s) => return s,
            Err(e) if Instant::now() < deadline => {
                let _ = e;
                std::thread::sleep(Duration::from_millis(10));
            }
            Err(e) => panic!("cannot connect to {addr}: {e}"),
        }
    }
}

/// Connects and checks the handshake, as `ROSConnection` does.
fn connect_and_handshake(addr: SocketAddr) -> TcpStream {
    connect_and_handshake_as(addr, "ROS2")
}

fn connect_and_handshake_as(addr: SocketAddr, protocol: &str) -> TcpStream {
    let mut s = connect(addr);
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let (dest, payload) = read_server_frame(&mut s).expect("handshake frame");
    assert_eq!(dest, "__handshake", "the first frame must be the handshake");
    let v: serde_json::Value = serde_json::from_slice(&payload).expect("handshake JSON");
    let version = v["version"].as_str().expect("version string");
    assert!(version.starts_with("v0.7."), "{version}");
    let meta: serde_json::Value =
        serde_json::from_str(v["metadata"].as_str().expect("metadata is a JSON string")).unwrap();
    assert_eq!(meta["protocol"], protocol);
    s
}

/// On a free local port, waiting at most 10 s for the swarm.
fn local(config: UnityConfig) -> UnityConfig {
    UnityConfig {
        bind: "127.0.0.1:0".parse().unwrap(),
        wait_timeout_s: config.wait_timeout_s.min(10.0),
        ..config
    }
}

// ---- A fake Unity scene: drones with first-order velocity tracking. ----

#[derive(Clone, Copy, Debug, PartialEq)]
enum Poses {
    /// `/<name>/pose`, geometry_msgs/PoseStamped.
    PerDrone,
    /// `/poses`, motion_capture_tracking_interfaces/NamedPoseArray.
    Array,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Velocities {
    /// `/<name>/cmd_velocity_world`, crazyflie_interfaces/VelocityWorld.
    World,
    /// `/<name>/cmd_vel`, geometry_msgs/Twist.
    Twist,
}

#[derive(Clone, Debug)]
struct Scene {
    names: Vec<String>,
    start: Vec<[f64; 3]>,
    poses: Poses,
    velocities: Velocities,
    /// Send and expect Unity's own coordinates (x right, y up, z forward).
    unity_frame: bool,
    /// Send `__publish`/`__subscribe` (a reconnecting client may rely on the server keeping
    /// them).
    register: bool,
}

impl Scene {
    fn new(n: usize, spacing_m: f64) -> Self {
        Scene {
            names: (1..=n).map(|i| format!("cf{i}")).collect(),
            start: flock_runtime::engine::mission::takeoff_grid(n, spacing_m)
                .into_iter()
                .map(Into::into)
                .collect(),
            poses: Poses::PerDrone,
            velocities: Velocities::World,
            unity_frame: false,
            register: true,
        }
    }
}

/// What the fake Unity saw.
#[derive(Debug, Default)]
struct Seen {
    positions: Vec<[f64; 3]>,
    commands: Vec<[f64; 3]>,
    velocity_frames: usize,
    keepalives: usize,
    logs: Vec<(String, String)>,
    closed_by_server: bool,
}

struct FakeUnity {
    stop: Arc<AtomicBool>,
    seen: Arc<Mutex<Seen>>,
    handle: Option<JoinHandle<()>>,
}

impl FakeUnity {
    fn start(addr: SocketAddr, scene: Scene) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let seen = Arc::new(Mutex::new(Seen {
            positions: scene.start.clone(),
            commands: vec![[0.0; 3]; scene.names.len()],
            ..Seen::default()
        }));
        let (s, v) = (stop.clone(), seen.clone());
        let handle = std::thread::spawn(move || run_scene(addr, scene, &s, &v));
        FakeUnity {
            stop,
            seen,
            handle: Some(handle),
        }
    }

    fn seen(&self) -> std::sync::MutexGuard<'_, Seen> {
        self.seen.lock().unwrap()
    }

    /// Disconnects (the scene stops) and returns where the drones were.
    fn quit(mut self) -> Vec<[f64; 3]> {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(h) = self.handle.take() {
            h.join().expect("fake Unity panicked");
        }
        self.seen().positions.clone()
    }
}

impl Drop for FakeUnity {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

fn unity_to_flu(u: [f64; 3]) -> [f64; 3] {
    [u[2], -u[0], u[1]]
}

fn flu_to_unity(p: [f64; 3]) -> [f64; 3] {
    [-p[1], p[2], p[0]]
}

fn run_scene(addr: SocketAddr, scene: Scene, stop: &AtomicBool, seen: &Mutex<Seen>) {
    let mut stream = connect_and_handshake(addr);
    let n = scene.names.len();
    let vel_topic = |name: &str| match scene.velocities {
        Velocities::World => format!("/{name}/cmd_velocity_world"),
        Velocities::Twist => format!("/{name}/cmd_vel"),
    };
    let vel_type = match scene.velocities {
        Velocities::World => "crazyflie_interfaces/VelocityWorld",
        Velocities::Twist => "geometry_msgs/Twist",
    };
    let by_topic: HashMap<String, usize> = scene
        .names
        .iter()
        .enumerate()
        .map(|(i, name)| (vel_topic(name), i))
        .collect();

    // Reader: velocities, logs, keepalives.
    let rx = stream.try_clone().unwrap();
    rx.set_read_timeout(Some(Duration::from_millis(50)))
        .unwrap();
    let reader_seen: &Mutex<Seen> = seen;
    std::thread::scope(|scope| {
        scope.spawn(|| {
            let mut rx = rx;
            while !stop.load(Ordering::SeqCst) {
                let mut first = [0u8; 1];
                match rx.peek(&mut first) {
                    Ok(0) => {
                        reader_seen.lock().unwrap().closed_by_server = true;
                        return;
                    }
                    Ok(_) => {}
                    Err(_) => continue,
                }
                rx.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
                let Ok((dest, payload)) = read_server_frame(&mut rx) else {
                    reader_seen.lock().unwrap().closed_by_server = true;
                    return;
                };
                rx.set_read_timeout(Some(Duration::from_millis(50)))
                    .unwrap();
                let mut s = reader_seen.lock().unwrap();
                if dest.is_empty() && payload.is_empty() {
                    s.keepalives += 1;
                } else if let Some(&i) = by_topic.get(&dest) {
                    let v = match scene.velocities {
                        Velocities::World => {
                            let m = VelocityWorld::from_cdr(&payload).expect("VelocityWorld");
                            assert_eq!(m.header.frame_id, "world");
                            [m.vel.x, m.vel.y, m.vel.z]
                        }
                        Velocities::Twist => {
                            let m = Twist::from_cdr(&payload).expect("Twist");
                            [m.linear.x, m.linear.y, m.linear.z]
                        }
                    };
                    assert!(v.iter().all(|x| x.is_finite()), "non-finite velocity");
                    s.commands[i] = if scene.unity_frame {
                        unity_to_flu(v)
                    } else {
                        v
                    };
                    s.velocity_frames += 1;
                } else {
                    let text = String::from_utf8_lossy(&payload).into_owned();
                    s.logs.push((dest, text));
                }
            }
        });

        // Registrations, as the scene's scripts make them on Start().
        if scene.register {
            let mut reg = Vec::new();
            match scene.poses {
                Poses::PerDrone => {
                    for name in &scene.names {
                        reg.extend(unity_command(
                            "__publish",
                            &format!(
                                r#"{{"topic":"/{name}/pose","message_name":"geometry_msgs/PoseStamped","queue_size":10,"latch":false}}"#
                            ),
                        ));
                    }
                }
                Poses::Array => reg.extend(unity_command(
                    "__publish",
                    r#"{"topic":"/poses","message_name":"motion_capture_tracking_interfaces/NamedPoseArray","queue_size":10,"latch":false}"#,
                )),
            }
            for name in &scene.names {
                reg.extend(unity_command(
                    "__subscribe",
                    &format!(
                        r#"{{"topic":"{}","message_name":"{vel_type}"}}"#,
                        vel_topic(name)
                    ),
                ));
            }
            stream.write_all(&reg).unwrap();
        }

        // 50 Hz physics and pose publishing; first-order velocity tracking (tau 0.1 s).
        let dt = 0.02;
        let tau = 0.1;
        let mut vel = vec![[0.0f64; 3]; n];
        let mut next = Instant::now();
        let mut last_keepalive = Instant::now();
        let mut t = 0.0;
        while !stop.load(Ordering::SeqCst) {
            let mut out = Vec::new();
            {
                let mut s = seen.lock().unwrap();
                if s.closed_by_server {
                    break;
                }
                let Seen {
                    positions,
                    commands,
                    ..
                } = &mut *s;
                for ((p, v), c) in positions.iter_mut().zip(&mut vel).zip(commands.iter()) {
                    for a in 0..3 {
                        v[a] += (c[a] - v[a]) * dt / tau;
                        p[a] += v[a] * dt;
                    }
                    p[2] = p[2].max(0.0);
                }
                let stamp = Time::from_secs_f64(t);
                let wire = |p: [f64; 3]| {
                    if scene.unity_frame {
                        flu_to_unity(p)
                    } else {
                        p
                    }
                };
                match scene.poses {
                    Poses::PerDrone => {
                        for (i, name) in scene.names.iter().enumerate() {
                            let msg = PoseStamped {
                                header: Header {
                                    stamp,
                                    frame_id: "world".into(),
                                },
                                pose: Pose {
                                    position: wire(s.positions[i]).into(),
                                    orientation: Quaternion::default(),
                                },
                            };
                            out.extend(unity_frame(
                                &format!("/{name}/pose"),
                                &msg.to_cdr().unwrap(),
                            ));
                        }
                    }
                    Poses::Array => {
                        let msg = NamedPoseArray {
                            header: Header {
                                stamp,
                                frame_id: "world".into(),
                            },
                            poses: scene
                                .names
                                .iter()
                                .enumerate()
                                .map(|(i, name)| NamedPose {
                                    name: name.clone(),
                                    pose: Pose {
                                        position: wire(s.positions[i]).into(),
                                        orientation: Quaternion::default(),
                                    },
                                })
                                .collect(),
                        };
                        out.extend(unity_frame("/poses", &msg.to_cdr().unwrap()));
                    }
                }
            }
            if last_keepalive.elapsed() > Duration::from_secs(1) {
                out.extend([0u8; 8]);
                last_keepalive = Instant::now();
            }
            if stream.write_all(&out).is_err() {
                break;
            }
            t += dt;
            next += Duration::from_secs_f64(dt);
            if let Some(wait) = next.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
        }
        stop.store(true, Ordering::SeqCst);
        let _ = stream.shutdown(std::net::Shutdown::Both);
    });
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// A plain proportional loop to `goals` for `seconds`, at 20 Hz.
/// Flies towards `goals` for `seconds`, and on (up to 10 s more) until every drone is within
/// 3 cm of its goal: the fake scene integrates on its own wall-clock thread, which a loaded
/// machine slows down.
fn fly_to(backend: &mut UnityBackend, goals: &[[f64; 3]], seconds: f64) {
    let t0 = backend.now_s();
    let mut t = t0;
    loop {
        let poses = backend.poses().unwrap();
        let arrived = poses.iter().zip(goals).all(|(p, g)| {
            p.as_ref()
                .is_some_and(|p| dist(p.position_m.into(), *g) < 0.03)
        });
        if t - t0 >= seconds && (arrived || t - t0 >= seconds + 10.0) {
            break;
        }
        let setpoints: Vec<Setpoint> = poses
            .iter()
            .zip(goals)
            .map(|(p, g)| {
                let p = p.expect("every drone has a pose").position_m;
                let v = [0, 1, 2].map(|a| (1.5 * (g[a] - p[a])).clamp(-1.0, 1.0));
                Setpoint::Velocity(v.into())
            })
            .collect();
        backend.send(&setpoints).unwrap();
        t += 0.05;
        backend.sleep_until(t);
    }
}

// ---- Tests. ----

#[test]
fn discovered_drones_fly_in_unity_coordinates_with_twist_and_pose_arrays() {
    let server = UnityServer::bind(&local(UnityConfig {
        frame: Coordinates::Unity,
        ..UnityConfig::with_count(3)
    }))
    .unwrap();
    let mut scene = Scene::new(3, 0.6);
    scene.names = vec!["cf10".into(), "cf2".into(), "cf1".into()];
    scene.poses = Poses::Array;
    scene.velocities = Velocities::Twist;
    scene.unity_frame = true;
    let unity = FakeUnity::start(server.local_addr(), scene);
    let mut backend = server.accept_swarm().unwrap();
    assert_eq!(backend.name(), "unity");
    assert!(!backend.has_high_level_commander());
    // Natural order, whatever order Unity registered them in.
    assert_eq!(backend.drones(), ["cf1", "cf2", "cf10"]);

    let first = backend.poses().unwrap();
    assert!(
        first
            .iter()
            .all(|p| p.is_some_and(|p| p.position_m[2].abs() < 1e-9))
    );
    let goals = [[0.5, 0.0, 1.0], [-0.5, 0.5, 1.5], [0.0, -0.5, 0.8]];
    fly_to(&mut backend, &goals, 3.0);
    let poses = backend.poses().unwrap();
    for (p, g) in poses.iter().zip(&goals) {
        let p = p.unwrap();
        assert!(dist(p.position_m.into(), *g) < 0.05, "{p:?} vs {g:?}");
        assert!(p.stamp_s > first[0].unwrap().stamp_s);
        assert!(backend.now_s() - p.stamp_s < 0.2, "stale pose {p:?}");
    }

    // Emergency stop: zero velocity to all, and an error in Unity's console.
    backend.emergency_stop().unwrap();
    backend
        .send(&[Setpoint::Velocity(Vector3::x()); 3])
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let seen = unity.seen();
    assert!(
        seen.commands.iter().all(|v| *v == [0.0; 3]),
        "{:?}",
        seen.commands
    );
    assert!(
        seen.logs
            .iter()
            .any(|(d, t)| d == "__error" && t.contains("emergency stop")),
        "{:?}",
        seen.logs
    );
}

#[test]
fn the_engine_forms_a_sphere_through_the_unity_protocol() {
    use common::{ball, ball_shape, quick_options};
    use flock_runtime::engine::FlightEvent;

    let server = UnityServer::bind(&local(UnityConfig::with_count(6))).unwrap();
    let unity = FakeUnity::start(server.local_addr(), Scene::new(6, 0.6));
    let mut backend = server.accept_swarm().unwrap();
    assert_eq!(backend.drones().len(), 6);

    let ball = ball(1.4, 0.8);
    let mut options = quick_options(0.5, 15.0);
    options.fly.takeoff_altitude_m = 0.4;
    let stop = AtomicBool::new(false);
    let mut link_errors = Vec::new();
    let mut watch = |e: &FlightEvent<'_>| {
        if let FlightEvent::LinkError { message, .. } = e {
            link_errors.push(message.to_string());
        }
    };
    let report = flock_runtime::engine::fly(
        &mut backend,
        &[ball_shape(&ball)],
        &options,
        &stop,
        &mut [&mut watch],
    )
    .unwrap();
    assert!(link_errors.is_empty(), "{link_errors:?}");
    assert!(report.lost.is_empty(), "{:?}", report.lost);
    assert!(report.shapes[0].time_to_form_s.is_some(), "{report:?}");
    assert!(report.shapes[0].final_max_abs_sdf_m < 0.15, "{report:?}");
    let seen = unity.seen();
    assert!(seen.velocity_frames > 100);
    // Landed.
    assert!(
        seen.positions.iter().all(|p| p[2] < 0.2),
        "{:?}",
        seen.positions
    );
}

#[test]
fn malformed_frames_get_errors_and_the_server_keeps_alive() {
    let server = UnityServer::bind(&local(UnityConfig {
        keepalive_s: 0.1,
        ..UnityConfig::with_count(1)
    }))
    .unwrap();
    let mut s = connect_and_handshake(server.local_addr());
    let expect = |s: &mut TcpStream, want_dest: &str, want_text: &str| {
        let deadline = Instant::now() + Duration::from_secs(3);
        while Instant::now() < deadline {
            let (dest, payload) = read_server_frame(s).expect("a reply");
            if dest.is_empty() {
                continue; // keepalive
            }
            let text = String::from_utf8_lossy(&payload).into_owned();
            assert_eq!(dest, want_dest, "{text}");
            assert!(text.contains(want_text), "{text:?} lacks {want_text:?}");
            return text;
        }
        panic!("no {want_dest} frame");
    };

    // The server's keepalive when idle: 8 zero bytes.
    let mut eight = [1u8; 8];
    s.read_exact(&mut eight).unwrap();
    assert_eq!(eight, [0; 8]);

    // Keepalives from Unity are ignored; nothing comes back but the server's own.
    s.write_all(&[0; 8]).unwrap();
    s.write_all(&unity_command("__publish", "{not json"))
        .unwrap();
    expect(&mut s, "__error", "bad JSON in `__publish`");
    s.write_all(&unity_command("__frobnicate", "{}")).unwrap();
    expect(&mut s, "__error", "unknown syscommand `__frobnicate`");
    s.write_all(&unity_frame("/cf9/pose", &[0, 1, 0, 0]))
        .unwrap();
    expect(
        &mut s,
        "__error",
        "`/cf9/pose` is not a registered publisher",
    );

    // Accepted and ignored.
    for (cmd, json) in [
        (
            "__unity_service",
            r#"{"topic":"/reset","message_name":"std_srvs/Empty"}"#,
        ),
        ("__remove_publisher", r#"{"topic":"/nothing"}"#),
        ("__remove_subscriber", r#"{"topic":"/nothing"}"#),
        ("__remove_ros_service", r#"{"topic":"/nothing"}"#),
        ("__remove_unity_service", r#"{"topic":"/nothing"}"#),
    ] {
        s.write_all(&unity_command(cmd, json)).unwrap();
    }
    s.write_all(&unity_command(
        "__ros_service",
        r#"{"topic":"/takeoff","message_name":"crazyflie_interfaces/Takeoff"}"#,
    ))
    .unwrap();
    expect(&mut s, "__warn", "no ROS services");

    // A registered topic with a garbage payload.
    s.write_all(&unity_command(
        "__publish",
        r#"{"topic":"/cf1/pose","message_name":"geometry_msgs/PoseStamped","queue_size":10,"latch":false}"#,
    ))
    .unwrap();
    s.write_all(&unity_command(
        "__subscribe",
        r#"{"topic":"/cf1/cmd_velocity_world","message_name":"crazyflie_interfaces/VelocityWorld"}"#,
    ))
    .unwrap();
    s.write_all(&unity_frame("/cf1/pose", &[0, 1, 0, 0, 9]))
        .unwrap();
    expect(&mut s, "__error", "cannot read `/cf1/pose`");

    // The topic list holds what was registered.
    s.write_all(&unity_command("__topic_list", "{}")).unwrap();
    let list = expect(&mut s, "__topic_list", "/cf1/pose");
    let list: serde_json::Value = serde_json::from_str(&list).unwrap();
    assert_eq!(list["topics"].as_array().unwrap().len(), 2);
    assert!(list["types"][0].is_string());

    // A length of 1 GiB: refused with a clear error, then the connection closes.
    s.write_all(&(1u32 << 30).to_le_bytes()).unwrap();
    expect(&mut s, "__error", "over the limit");
    let mut rest = Vec::new();
    let n = s.read_to_end(&mut rest).unwrap_or(0);
    assert!(rest[..n].chunks(8).all(|c| c.iter().all(|b| *b == 0)));

    // The server still accepts the next client.
    let _again = connect_and_handshake(server.local_addr());
}

#[test]
fn a_dropped_connection_is_a_link_error_and_a_reconnect_resumes() {
    let names: Vec<String> = vec!["cf1".into(), "cf2".into()];
    let server = UnityServer::bind(&local(UnityConfig {
        drones: UnityDrones::Names(names.clone()),
        ..UnityConfig::default()
    }))
    .unwrap();
    let addr = server.local_addr();
    let mut scene = Scene::new(2, 0.6);
    let unity = FakeUnity::start(addr, scene.clone());
    let mut backend = server.accept_swarm().unwrap();
    assert_eq!(backend.drones(), names.as_slice());
    fly_to(&mut backend, &[[0.0, 0.0, 0.5], [0.6, 0.0, 0.5]], 1.0);

    // Unity goes away: `send` fails with a link error, and quickly.
    let positions = unity.quit();
    let deadline = Instant::now() + Duration::from_secs(2);
    let err = loop {
        match backend.send(&[Setpoint::Velocity(Vector3::zeros()); 2]) {
            Err(e) => break e,
            Ok(()) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(10)),
            Ok(()) => panic!("send kept succeeding after the disconnect"),
        }
    };
    assert!(matches!(err, BackendError::Link(_)), "{err}");
    assert!(!backend.is_connected());
    let t = Instant::now();
    for _ in 0..100 {
        assert!(backend.send(&[Setpoint::Idle; 2]).is_err());
    }
    assert!(t.elapsed() < Duration::from_millis(100), "send blocked");

    // Unity comes back (without registering again: the server kept the registrations).
    scene.start = positions;
    scene.register = false;
    let unity = FakeUnity::start(addr, scene.clone());
    let deadline = Instant::now() + Duration::from_secs(5);
    while !backend.is_connected() {
        assert!(Instant::now() < deadline, "no reconnect");
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(backend.connections_accepted(), 2);
    fly_to(&mut backend, &[[0.0, 0.0, 1.0], [0.6, 0.0, 1.0]], 2.0);
    let poses = backend.poses().unwrap();
    assert!(
        dist(poses[0].unwrap().position_m.into(), [0.0, 0.0, 1.0]) < 0.08,
        "{poses:?}"
    );

    // A third client replaces the second, which the server closes.
    scene.register = true;
    let third = FakeUnity::start(addr, scene);
    let deadline = Instant::now() + Duration::from_secs(5);
    while !unity.seen().closed_by_server {
        assert!(Instant::now() < deadline, "the old client was not closed");
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(backend.connections_accepted(), 3);
    backend
        .send(&[Setpoint::Velocity(Vector3::zeros()); 2])
        .unwrap();
    drop(third);
}

#[test]
fn waiting_for_a_swarm_that_never_shows_says_what_is_missing() {
    let server = UnityServer::bind(&local(UnityConfig {
        wait_timeout_s: 0.5,
        ..UnityConfig::with_count(3)
    }))
    .unwrap();
    let _unity = FakeUnity::start(server.local_addr(), Scene::new(2, 0.6));
    let err = server.accept_swarm().unwrap_err().to_string();
    assert!(err.contains("only 2 of 3 drones seen (cf1, cf2)"), "{err}");
}

#[test]
fn a_silent_client_is_dropped_after_the_idle_timeout() {
    let server = UnityServer::bind(&local(UnityConfig {
        idle_timeout_s: 0.3,
        wait_timeout_s: 1.0,
        ..UnityConfig::with_count(1)
    }))
    .unwrap();
    let mut s = connect_and_handshake(server.local_addr());
    let t = Instant::now();
    // Only the server's keepalives arrive, then the end of the stream.
    let mut rest = Vec::new();
    let _ = s.read_to_end(&mut rest);
    assert!(rest.iter().all(|b| *b == 0));
    assert!(t.elapsed() < Duration::from_secs(3), "{:?}", t.elapsed());
    let err = server.accept_swarm().unwrap_err().to_string();
    assert!(err.contains("nothing from Unity for"), "{err}");
}

/// Unity in ROS 1 mode writes strings without a NUL.
fn ros1_frame(destination: &str, payload: &[u8]) -> Vec<u8> {
    let mut out = (destination.len() as u32).to_le_bytes().to_vec();
    out.extend(destination.as_bytes());
    out.extend((payload.len() as u32).to_le_bytes());
    out.extend(payload);
    out
}

/// `llm_swarm_nav/Vector3StampedArray` in ROS 1 serialization, as the seed scene sends it.
fn ros1_vector3_array(seq: u32, v: &[[f64; 3]]) -> Vec<u8> {
    let mut out = Vec::new();
    out.extend(seq.to_le_bytes());
    out.extend([0u8; 8]); // stamp
    out.extend(3u32.to_le_bytes());
    out.extend(b"map");
    out.extend((v.len() as u32).to_le_bytes());
    for p in v {
        for x in p {
            out.extend(x.to_le_bytes());
        }
    }
    out
}

fn parse_ros1_vector3_array(b: &[u8]) -> Vec<[f64; 3]> {
    let u32_at = |i: usize| u32::from_le_bytes(b[i..i + 4].try_into().unwrap()) as usize;
    let frame_len = u32_at(12);
    let mut at = 16 + frame_len;
    let n = u32_at(at);
    at += 4;
    assert_eq!(b.len(), at + 24 * n, "trailing or missing bytes");
    (0..n)
        .map(|k| {
            [0, 1, 2].map(|a| {
                let i = at + 24 * k + 8 * a;
                f64::from_le_bytes(b[i..i + 8].try_into().unwrap())
            })
        })
        .collect()
}

/// The seed paper's scene: ROS 1 mode, one `swarm/poses` and one `swarm/cmd_vel` message of
/// `llm_swarm_nav/Vector3StampedArray` for all drones, named `drone_0`, `drone_1`, … by order.
#[test]
fn the_seed_scenes_swarm_topics_in_ros1_mode() {
    let server = UnityServer::bind(&local(UnityConfig {
        protocol: Protocol::Ros1,
        ..UnityConfig::with_count(4)
    }))
    .unwrap();
    let addr = server.local_addr();
    let stop = Arc::new(AtomicBool::new(false));
    let final_positions = Arc::new(Mutex::new(Vec::new()));
    let (stop2, fin) = (stop.clone(), final_positions.clone());
    let scene = std::thread::spawn(move || {
        let mut s = connect_and_handshake_as(addr, "ROS1");
        let mut reg = ros1_frame(
            "__subscribe",
            br#"{"topic":"swarm/cmd_vel","message_name":"llm_swarm_nav/Vector3StampedArray"}"#,
        );
        reg.extend(ros1_frame(
            "__publish",
            br#"{"topic":"swarm/poses","message_name":"llm_swarm_nav/Vector3StampedArray","queue_size":10,"latch":false}"#,
        ));
        reg.extend(ros1_frame(
            "__subscribe",
            br#"{"topic":"/tf","message_name":"tf2_msgs/TFMessage"}"#,
        ));
        s.write_all(&reg).unwrap();
        let mut positions: Vec<[f64; 3]> = flock_runtime::engine::mission::takeoff_grid(4, 0.5)
            .into_iter()
            .map(Into::into)
            .collect();
        let cmd = Arc::new(Mutex::new(vec![[0.0; 3]; 4]));
        let mut rx = s.try_clone().unwrap();
        let c = cmd.clone();
        let stop3 = stop2.clone();
        std::thread::spawn(move || {
            while let Ok((dest, payload)) = read_server_frame(&mut rx) {
                if dest == "swarm/cmd_vel" {
                    let v = parse_ros1_vector3_array(&payload);
                    assert_eq!(v.len(), 4);
                    *c.lock().unwrap() = v;
                }
                if stop3.load(Ordering::SeqCst) {
                    break;
                }
            }
        });
        let mut seq = 0;
        while !stop2.load(Ordering::SeqCst) {
            let c = cmd.lock().unwrap().clone();
            for (p, v) in positions.iter_mut().zip(&c) {
                for a in 0..3 {
                    p[a] += v[a] * 0.02;
                }
            }
            seq += 1;
            let frame = ros1_frame("swarm/poses", &ros1_vector3_array(seq, &positions));
            if s.write_all(&frame).is_err() {
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        *fin.lock().unwrap() = positions;
    });
    let mut backend = server.accept_swarm().unwrap();
    assert_eq!(
        backend.drones(),
        ["drone_0", "drone_1", "drone_2", "drone_3"]
    );
    let goals = [
        [0.0, 0.0, 1.0],
        [1.0, 0.0, 1.0],
        [0.0, 1.0, 1.0],
        [1.0, 1.0, 1.5],
    ];
    fly_to(&mut backend, &goals, 2.5);
    stop.store(true, Ordering::SeqCst);
    scene.join().unwrap();
    let end = final_positions.lock().unwrap().clone();
    for (p, g) in end.iter().zip(&goals) {
        assert!(dist(*p, *g) < 0.08, "{p:?} vs {g:?}");
    }
}
