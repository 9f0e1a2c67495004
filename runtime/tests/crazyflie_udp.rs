//! The Crazyflie back end over UDP: packet bytes, the UDP link, and the whole back end driven
//! against a minimal fake Crazyflie firmware.
#![cfg(feature = "crazyflie")]

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crazyflie_lib::crazyflie_link::ConnectionTrait;
use flock_runtime::backend::crazyflie::packets::{self, CrtpPacket, VelocityWorld};
use flock_runtime::backend::crazyflie::udp::UdpConnection;
use flock_runtime::backend::crazyflie::{CrazyflieBackend, CrazyflieConfig, dry_run_line};
use flock_runtime::backend::{Backend, BackendError, Setpoint};
use flock_runtime::nalgebra::Vector3;

mod common;

/// The firmware's `velocityPacket_s { float vx, vy, vz, yawrate } packed`, laid out by hand.
fn firmware_velocity_struct(v: [f32; 4]) -> Vec<u8> {
    let mut out = Vec::new();
    for f in v {
        out.extend_from_slice(&f.to_le_bytes());
    }
    out
}

#[test]
fn velocity_packet_is_the_firmware_struct_after_the_type_byte() {
    for v in [
        [0.0, 0.0, 0.0, 0.0],
        [0.3, -0.25, 0.1, 0.0],
        [-1.0, 2.5, -0.75, 45.0],
        [f32::MIN_POSITIVE, -0.0, 1e-3, -90.0],
    ] {
        let p = packets::velocity_world(VelocityWorld::new(v[0], v[1], v[2], v[3])).unwrap();
        let wire = p.to_wire();
        assert_eq!(wire.len(), 18);
        assert_eq!(wire[0], 0x70, "port 7 channel 0");
        assert_eq!(wire[1], 8, "generic setpoint type 8");
        assert_eq!(&wire[2..], &firmware_velocity_struct(v)[..]);
        let back = packets::decode_velocity_world(&CrtpPacket::from_wire(&wire).unwrap()).unwrap();
        assert_eq!(back, VelocityWorld::new(v[0], v[1], v[2], v[3]));
    }
}

#[test]
fn dry_run_lines_show_the_bytes_and_refuse_nan() {
    let line = dry_run_line("udp://127.0.0.1:19850", [1.0, 0.0, 0.0]);
    assert!(
        line.starts_with(
            "udp://127.0.0.1:19850 <- 70 08 00 00 80 3f 00 00 00 00 00 00 00 00 00 00 00 00"
        ),
        "{line}"
    );
    let line = dry_run_line("radio://0/80/2M/E7E7E7E7E7", [0.0, f64::NAN, 0.0]);
    assert!(line.contains("nothing"), "{line}");
    assert!(!line.contains("70 08"), "{line}");
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap()
}

#[test]
fn udp_link_sends_and_receives_exact_datagrams() {
    let peer = UdpSocket::bind("127.0.0.1:0").unwrap();
    peer.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    let peer_addr = peer.local_addr().unwrap();
    runtime().block_on(async {
        let link = UdpConnection::open(peer_addr).await.unwrap();
        assert_eq!(link.peer_addr(), peer_addr);
        let ours = link.local_addr().unwrap();

        // Out: each packet is one datagram, header byte first.
        let sent = [
            packets::velocity_world(VelocityWorld::new(0.5, -0.5, 0.25, 0.0)).unwrap(),
            packets::notify_setpoint_stop(0),
            packets::takeoff(1.0, None, 2.0, 0).unwrap(),
            packets::emergency_stop(),
        ];
        let mut buf = [0u8; 128];
        for p in &sent {
            link.send_packet(p.to_link()).await.unwrap();
            let (n, from) = peer.recv_from(&mut buf).unwrap();
            assert_eq!(from.port(), ours.port());
            assert_eq!(&buf[..n], &p.to_wire()[..]);
        }
        // Too long for CRTP: refused, not truncated.
        let long = crazyflie_lib::crazyflie_link::Packet::new(7, 0, vec![0; 31]);
        assert!(link.send_packet(long).await.is_err());

        // In: a version answer, an empty datagram and an oversized one (both dropped), then
        // a log packet with cflib's legacy header bits.
        let to = ours;
        peer.send_to(&[0xd1, 0x00, 12], to).unwrap();
        peer.send_to(&[], to).unwrap();
        peer.send_to(&[0x52; 40], to).unwrap();
        peer.send_to(&[0x5e, 1, 2, 3], to).unwrap();
        let a = link.recv_packet().await.unwrap();
        assert_eq!((a.get_port(), a.get_channel()), (13, 1));
        assert_eq!(a.get_data(), &vec![0u8, 12]);
        let b = link.recv_packet().await.unwrap();
        assert_eq!((b.get_port(), b.get_channel()), (5, 2));
        assert_eq!(b.get_data(), &vec![1u8, 2, 3]);

        // Closing ends both directions and says why.
        link.close().await;
        assert!(link.recv_packet().await.is_err());
        assert!(
            link.send_packet(packets::stop_setpoint().to_link())
                .await
                .is_err()
        );
        assert!(link.wait_close().await.contains("closed"));
    });
}

#[test]
fn udp_link_reports_a_missing_peer() {
    // Bind and drop a socket to get a port nobody listens on.
    let addr = UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap();
    runtime().block_on(async {
        let link = UdpConnection::open(addr).await.unwrap();
        link.send_packet(packets::stop_setpoint().to_link())
            .await
            .unwrap();
        let r = tokio::time::timeout(Duration::from_secs(2), link.recv_packet()).await;
        assert!(matches!(r, Ok(Err(_))), "{r:?}");
        assert!(link.wait_close().await.contains("nothing listens"));
    });
}

// ---------------------------------------------------------------------------------------
// A minimal fake Crazyflie firmware on UDP: enough of the platform, log, parameter and
// memory protocols for crazyflie-lib to connect, a state-estimate log block, and a point
// mass that follows velocity setpoints and high-level take-off and landing.

#[derive(Debug, Default)]
struct FirmwareRecord {
    /// Every datagram received, as is.
    received: Vec<Vec<u8>>,
    /// Every velocity setpoint, decoded.
    velocities: Vec<VelocityWorld>,
}

struct FakeCrazyflie {
    addr: SocketAddr,
    record: Arc<Mutex<FirmwareRecord>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

const LOG_TOC: [&str; 3] = ["x", "y", "z"];
const PROTOCOL_VERSION: u8 = 12;

impl FakeCrazyflie {
    fn start(position: [f32; 3]) -> Self {
        let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
        socket
            .set_read_timeout(Some(Duration::from_millis(2)))
            .unwrap();
        let addr = socket.local_addr().unwrap();
        let record = Arc::new(Mutex::new(FirmwareRecord::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let (r, s) = (record.clone(), stop.clone());
        let thread = std::thread::spawn(move || firmware(socket, position, r, s));
        FakeCrazyflie {
            addr,
            record,
            stop,
            thread: Some(thread),
        }
    }

    fn uri(&self) -> String {
        format!("udp://{}", self.addr)
    }

    fn received(&self) -> Vec<Vec<u8>> {
        self.record.lock().unwrap().received.clone()
    }

    /// Received datagrams on `port`, in order.
    fn on_port(&self, port: u8) -> Vec<Vec<u8>> {
        self.received()
            .into_iter()
            .filter(|d| d.first().map(|h| h >> 4) == Some(port))
            .collect()
    }

    fn velocities(&self) -> Vec<VelocityWorld> {
        self.record.lock().unwrap().velocities.clone()
    }

    fn shut_down(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            t.join().unwrap();
        }
    }
}

impl Drop for FakeCrazyflie {
    fn drop(&mut self) {
        self.shut_down();
    }
}

fn f32_at(d: &[u8], at: usize) -> f32 {
    f32::from_le_bytes([d[at], d[at + 1], d[at + 2], d[at + 3]])
}

fn firmware(
    socket: UdpSocket,
    start: [f32; 3],
    record: Arc<Mutex<FirmwareRecord>>,
    stop: Arc<AtomicBool>,
) {
    let t0 = Instant::now();
    let mut client: Option<SocketAddr> = None;
    let mut pos = start;
    let mut vel = [0.0f32; 3];
    let mut last_setpoint = t0;
    // (from z, to z, start, duration) of a high-level move.
    let mut high_level: Option<(f32, f32, Instant, f32)> = None;
    // (block id, period, next sample due)
    let mut log_block: Option<(u8, Duration, Instant)> = None;
    let mut last_step = t0;
    let mut buf = [0u8; 256];
    // Distinct, as on a real Crazyflie: crazyflie-lib's table cache is keyed by CRC alone.
    let (log_crc, param_crc) = (0x1234_5678u32.to_le_bytes(), 0x9abc_def0u32.to_le_bytes());
    while !stop.load(Ordering::Relaxed) {
        let mut replies: Vec<(u8, u8, Vec<u8>)> = Vec::new();
        if let Ok((n, from)) = socket.recv_from(&mut buf) {
            client = Some(from);
            let bytes = buf[..n].to_vec();
            record.lock().unwrap().received.push(bytes.clone());
            let Ok(p) = CrtpPacket::from_wire(&bytes) else {
                continue;
            };
            let d = p.payload().to_vec();
            match (p.port(), p.channel(), d.as_slice()) {
                (13, 1, [0, ..]) => replies.push((13, 1, vec![0, PROTOCOL_VERSION])),
                (5, 0, [3, ..]) => {
                    let mut r = vec![3, LOG_TOC.len() as u8, 0];
                    r.extend_from_slice(&log_crc);
                    replies.push((5, 0, r));
                }
                (5, 0, [2, lo, hi, ..]) => {
                    let i = usize::from(*lo) | usize::from(*hi) << 8;
                    let mut r = vec![2, *lo, *hi, 7];
                    r.extend_from_slice(b"stateEstimate\0");
                    r.extend_from_slice(LOG_TOC[i].as_bytes());
                    r.push(0);
                    replies.push((5, 0, r));
                }
                (2, 0, [3, ..]) => {
                    let mut r = vec![3, 0, 0];
                    r.extend_from_slice(&param_crc);
                    replies.push((2, 0, r));
                }
                (4, 0, [1, ..]) => replies.push((4, 0, vec![1, 0])),
                (5, 1, [5, ..]) => replies.push((5, 1, vec![5, 0, 0])),
                (5, 1, [cmd @ (2 | 4 | 6 | 7), id, ..]) => replies.push((5, 1, vec![*cmd, *id, 0])),
                (5, 1, [3, id, period, ..]) => {
                    let period = Duration::from_millis(10 * u64::from(*period));
                    log_block = Some((*id, period, Instant::now()));
                    replies.push((5, 1, vec![3, *id, 0]));
                }
                (7, 0, [8, ..]) => {
                    if let Ok(v) = packets::decode_velocity_world(&p) {
                        record.lock().unwrap().velocities.push(v);
                        vel = [v.vx_mps, v.vy_mps, v.vz_mps];
                        last_setpoint = Instant::now();
                        high_level = None;
                    }
                }
                (7, 1, [0, ..]) => vel = [0.0; 3],
                (8, 0, [7 | 8, _group, ..]) if d.len() == 15 => {
                    let height = f32_at(&d, 2);
                    let duration = f32_at(&d, 11);
                    high_level = Some((pos[2], height, Instant::now(), duration));
                    vel = [0.0; 3];
                }
                _ => {}
            }
        }
        let now = Instant::now();
        let dt = (now - last_step).as_secs_f32();
        last_step = now;
        if let Some((from, to, since, dur)) = high_level {
            let a = ((now - since).as_secs_f32() / dur).clamp(0.0, 1.0);
            pos[2] = from + (to - from) * a;
        } else if now - last_setpoint < Duration::from_millis(500) {
            for k in 0..3 {
                pos[k] += vel[k] * dt;
            }
        }
        if let Some((id, period, due)) = log_block.as_mut()
            && now >= *due
        {
            *due += *period;
            let ms = (now - t0).as_millis() as u32;
            let mut r = vec![*id];
            r.extend_from_slice(&ms.to_le_bytes()[..3]);
            for x in pos {
                r.extend_from_slice(&x.to_le_bytes());
            }
            replies.push((5, 2, r));
        }
        if let Some(to) = client {
            for (port, channel, payload) in replies {
                let p = CrtpPacket::new(port, channel, payload).unwrap();
                let _ = socket.send_to(&p.to_wire(), to);
            }
        }
    }
}

fn wait_for(what: &str, timeout: Duration, mut done: impl FnMut() -> bool) {
    let t = Instant::now();
    while !done() {
        assert!(t.elapsed() < timeout, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn crazyflie_lib_sends_exactly_our_bytes() {
    let fake = FakeCrazyflie::start([0.0; 3]);
    let uri = fake.uri();
    runtime().block_on(async {
        let link = UdpConnection::open_uri(&uri)
            .await
            .unwrap()
            .into_connection();
        let cf = tokio::time::timeout(
            Duration::from_secs(10),
            crazyflie_lib::Crazyflie::connect_from_link(link, crazyflie_lib::NoTocCache),
        )
        .await
        .expect("connect timed out")
        .expect("connect failed");
        assert_eq!(cf.log.names().len(), 3);
        cf.commander
            .setpoint_velocity_world(0.3, -0.2, 0.1, 0.0)
            .await
            .unwrap();
        cf.commander.notify_setpoint_stop(0).await.unwrap();
        cf.commander.setpoint_stop().await.unwrap();
        cf.high_level_commander
            .take_off(1.25, None, 2.5, None)
            .await
            .unwrap();
        cf.high_level_commander
            .land(0.0, None, 3.0, None)
            .await
            .unwrap();
        cf.high_level_commander.stop(None).await.unwrap();
        cf.supervisor.send_arming_request(true).await.unwrap();
        cf.supervisor.send_emergency_stop().await.unwrap();
        let expected: Vec<Vec<u8>> = vec![
            packets::velocity_world(VelocityWorld::new(0.3, -0.2, 0.1, 0.0))
                .unwrap()
                .to_wire(),
            packets::notify_setpoint_stop(0).to_wire(),
            packets::stop_setpoint().to_wire(),
            packets::takeoff(1.25, None, 2.5, 0).unwrap().to_wire(),
            packets::land(0.0, None, 3.0, 0).unwrap().to_wire(),
            packets::high_level_stop(0).to_wire(),
            packets::arming_request(true).to_wire(),
            packets::emergency_stop().to_wire(),
        ];
        let commands = |fake: &FakeCrazyflie| -> Vec<Vec<u8>> {
            fake.received()
                .into_iter()
                .filter(|d| matches!(d.first().map(|h| h >> 4), Some(7..=9)))
                .collect()
        };
        let t = Instant::now();
        while commands(&fake).len() < expected.len() && t.elapsed() < Duration::from_secs(2) {
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
        assert_eq!(commands(&fake), expected);
        cf.disconnect().await;
    });
}

fn connect(fakes: &[&FakeCrazyflie], rate_hz: f64) -> CrazyflieBackend {
    let mut config = CrazyflieConfig::new(fakes.iter().map(|f| f.uri()));
    config.max_setpoint_rate_hz = rate_hz;
    config.connect_timeout_s = 10.0;
    CrazyflieBackend::connect(&config).expect("connect to the fake firmware")
}

#[test]
fn the_backend_flies_fake_firmware_over_udp() {
    let a = FakeCrazyflie::start([0.0, 0.0, 0.0]);
    let b = FakeCrazyflie::start([1.0, 0.0, 0.0]);
    let mut backend = connect(&[&a, &b], 100.0);
    assert_eq!(backend.name(), "crazyflie");
    assert_eq!(backend.drones(), &[a.uri(), b.uri()]);
    assert!(backend.has_high_level_commander());

    // Poses arrive from the state-estimate log, stamped on the back end's clock.
    wait_for("poses", Duration::from_secs(3), || {
        backend.poses().unwrap().iter().all(|p| p.is_some())
    });
    let p = backend.poses().unwrap();
    let (pa, pb) = (p[0].unwrap(), p[1].unwrap());
    assert!((pb.position_m[0] - 1.0).abs() < 1e-6, "{pb:?}");
    assert!(pa.stamp_s >= 0.0 && pa.stamp_s <= backend.now_s());

    // Take-off through the high-level commander.
    backend.takeoff(&[0, 1], 0.5, 0.2).unwrap();
    wait_for("take-off packets", Duration::from_secs(2), || {
        !a.on_port(8).is_empty() && !b.on_port(8).is_empty()
    });
    let takeoff = packets::takeoff(0.5, None, 0.2, 0).unwrap().to_wire();
    assert_eq!(a.on_port(8), vec![takeoff.clone()]);
    assert_eq!(b.on_port(8), vec![takeoff]);
    std::thread::sleep(Duration::from_millis(300));

    // Stream velocities to drone 0 only; drone 1 is idle and gets nothing.
    let before_b = b.on_port(7).len();
    let t0 = backend.now_s();
    for k in 0..25 {
        backend
            .send(&[
                Setpoint::Velocity(Vector3::new(0.4, 0.0, 0.0)),
                Setpoint::Idle,
            ])
            .unwrap();
        backend.sleep_until(t0 + 0.02 * (k + 1) as f64);
    }
    wait_for("setpoints", Duration::from_secs(2), || {
        a.velocities().len() >= 20
    });
    assert!(
        a.velocities()
            .iter()
            .all(|v| *v == VelocityWorld::new(0.4, 0.0, 0.0, 0.0))
    );
    assert_eq!(b.on_port(7).len(), before_b, "an idle drone gets nothing");
    // Every type-8 packet on the wire is exactly the 18 bytes we expect.
    let expected = packets::velocity_world(VelocityWorld::new(0.4, 0.0, 0.0, 0.0))
        .unwrap()
        .to_wire();
    assert!(a.on_port(7).iter().all(|d| *d == expected));
    // The fake moved, and the back end saw it.
    wait_for("drone 0 to move", Duration::from_secs(2), || {
        backend.poses().unwrap()[0].is_some_and(|p| p.position_m[0] > 0.1)
    });
    assert!(backend.setpoints_sent()[0] >= 20);
    assert_eq!(backend.setpoints_sent()[1], 0);

    // A NaN is refused for that drone, and nothing is sent to it; the other still gets its
    // setpoint.
    let sent_a = a.velocities().len();
    let sent_b = b.velocities().len();
    let r = backend.send(&[
        Setpoint::Velocity(Vector3::new(f64::NAN, 0.0, 0.0)),
        Setpoint::Velocity(Vector3::new(0.0, 0.1, 0.0)),
    ]);
    assert!(
        matches!(r, Err(BackendError::Drone { index: 0, .. })),
        "{r:?}"
    );
    wait_for("drone 1's setpoint", Duration::from_secs(2), || {
        b.velocities().len() > sent_b
    });
    std::thread::sleep(Duration::from_millis(50));
    assert_eq!(a.velocities().len(), sent_a);
    assert!(a.velocities().iter().all(|v| v.vx_mps.is_finite()));
    // A finite f64 too large for an f32 is refused too.
    let r = backend.send(&[
        Setpoint::Velocity(Vector3::new(1e300, 0.0, 0.0)),
        Setpoint::Idle,
    ]);
    assert!(
        matches!(r, Err(BackendError::Drone { index: 0, .. })),
        "{r:?}"
    );

    // Landing hands control back first, then lands.
    let hl_before = a.on_port(8).len();
    backend.land(&[0], 1.0).unwrap();
    wait_for("landing packets", Duration::from_secs(2), || {
        a.on_port(8).len() > hl_before
    });
    let after_stream: Vec<Vec<u8>> = a
        .received()
        .into_iter()
        .filter(|d| matches!(d.first(), Some(0x71 | 0x80)))
        .collect();
    let n = after_stream.len();
    assert_eq!(
        &after_stream[n - 2..],
        &[
            packets::notify_setpoint_stop(0).to_wire(),
            packets::land(0.0, None, 1.0, 0).unwrap().to_wire(),
        ]
    );

    // Bad arguments are refused before anything is sent.
    assert!(backend.takeoff(&[0], f64::NAN, 1.0).is_err());
    assert!(backend.land(&[1], 0.0).is_err());
    // One setpoint per drone is the engine's check, made once for every back end.

    // Emergency stop reaches every drone through the supervisor.
    backend.emergency_stop().unwrap();
    assert!(backend.emergency_stopped());
    let stop = packets::emergency_stop().to_wire();
    wait_for("emergency stops", Duration::from_secs(2), || {
        a.received().contains(&stop) && b.received().contains(&stop)
    });
    let r = backend.send(&[Setpoint::Velocity(Vector3::zeros()), Setpoint::Idle]);
    assert!(r.is_err(), "nothing flies after an emergency stop");
}

#[test]
fn setpoints_are_rate_limited_newest_first() {
    let a = FakeCrazyflie::start([0.0; 3]);
    let mut backend = connect(&[&a], 10.0);
    // A burst far faster than 10 Hz: only a few go out, and the last one is the newest.
    let t = Instant::now();
    for k in 0..50 {
        backend
            .send(&[Setpoint::Velocity(Vector3::new(0.01 * k as f64, 0.0, 0.0))])
            .unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
    let burst_s = t.elapsed().as_secs_f64();
    std::thread::sleep(Duration::from_millis(400));
    let v = a.velocities();
    // One at once, then at most one per 0.1 s of the burst.
    let allowed = 2 + (burst_s * 10.0).floor() as usize;
    assert!(
        !v.is_empty() && v.len() <= allowed.min(10),
        "{} setpoints went out in a {burst_s:.3} s burst",
        v.len()
    );
    assert_eq!(v.last().map(|v| v.vx_mps), Some(0.49));
}

#[test]
fn a_dead_link_is_reported_for_that_drone_only() {
    let a = FakeCrazyflie::start([0.0; 3]);
    let mut b = FakeCrazyflie::start([1.0, 0.0, 0.0]);
    let mut backend = connect(&[&a, &b], 100.0);
    b.shut_down();
    // The next datagram to the dead port comes back as "connection refused".
    let t = Instant::now();
    let mut last = Ok(());
    while t.elapsed() < Duration::from_secs(3) {
        last = backend.send(&[Setpoint::Velocity(Vector3::zeros()); 2]);
        if last.is_err() {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    match last {
        Err(BackendError::Drone { index, name, .. }) => {
            assert_eq!(index, 1);
            assert_eq!(name, b.uri());
        }
        other => panic!("expected a drone error, got {other:?}"),
    }
    // Drone 0 is fine: poses keep coming and an idle dead drone is not an error.
    assert!(backend.poses().is_ok());
    assert!(
        backend
            .send(&[Setpoint::Velocity(Vector3::zeros()), Setpoint::Idle])
            .is_ok()
    );
}

#[test]
fn connecting_to_nothing_fails_cleanly() {
    let addr = UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap();
    let mut config = CrazyflieConfig::new([format!("udp://{addr}")]);
    config.connect_timeout_s = 2.0;
    let t = Instant::now();
    let r = CrazyflieBackend::connect(&config);
    assert!(matches!(r, Err(BackendError::Connect { .. })), "{r:?}");
    assert!(t.elapsed() < Duration::from_secs(4));

    for bad in [
        CrazyflieConfig::new(Vec::<String>::new()),
        CrazyflieConfig::new(["tcp://1.2.3.4:5"]),
        CrazyflieConfig::new(["udp://127.0.0.1:19850", "udp://127.0.0.1:19850"]),
        CrazyflieConfig {
            max_setpoint_rate_hz: f64::NAN,
            ..CrazyflieConfig::new(["udp://127.0.0.1:19850"])
        },
    ] {
        assert!(matches!(
            CrazyflieBackend::connect(&bad),
            Err(BackendError::Config { .. })
        ));
    }
}

#[test]
fn high_level_commands_keep_their_order_with_setpoints() {
    let a = FakeCrazyflie::start([0.0; 3]);
    let mut backend = connect(&[&a], 50.0);
    // A setpoint, then at once a landing: the setpoint may go out or be dropped, but never
    // after the landing.
    backend
        .send(&[Setpoint::Velocity(Vector3::new(0.2, 0.0, 0.0))])
        .unwrap();
    backend.land(&[0], 1.0).unwrap();
    // A take-off, then at once a setpoint: the take-off goes first.
    backend.takeoff(&[0], 0.5, 1.0).unwrap();
    backend
        .send(&[Setpoint::Velocity(Vector3::new(0.0, 0.3, 0.0))])
        .unwrap();
    wait_for("every packet", Duration::from_secs(2), || {
        a.velocities()
            .iter()
            .any(|v| *v == VelocityWorld::new(0.0, 0.3, 0.0, 0.0))
    });
    let order: Vec<u8> = a
        .received()
        .iter()
        .filter_map(|d| match d.as_slice() {
            [0x70, 8, rest @ ..] if f32_at(rest, 4) > 0.0 => Some(b'Y'),
            [0x70, 8, ..] => Some(b'X'),
            [0x71, 0, ..] => Some(b'n'),
            [0x80, 8, ..] => Some(b'L'),
            [0x80, 7, ..] => Some(b'T'),
            _ => None,
        })
        .collect();
    let order = String::from_utf8(order).unwrap();
    assert!(order == "XnLTY" || order == "nLTY", "{order}");
}

#[test]
fn the_engine_forms_a_sphere_with_four_fake_crazyflies() {
    use common::{ball, ball_shape, log_phases, quick_options};

    let fakes: Vec<FakeCrazyflie> = [[-0.6, -0.6], [0.6, -0.6], [-0.6, 0.6], [0.6, 0.6]]
        .iter()
        .map(|&[x, y]| FakeCrazyflie::start([x, y, 0.0]))
        .collect();
    let refs: Vec<&FakeCrazyflie> = fakes.iter().collect();
    let mut backend = connect(&refs, 100.0);
    let ball = ball(1.2, 0.6);
    let mut options = quick_options(0.5, 20.0);
    options.takeoff_duration_s = 1.0;
    options.land_duration_s = 1.0;
    let report = flock_runtime::engine::fly(
        &mut backend,
        &[ball_shape(&ball)],
        &options,
        &AtomicBool::new(false),
        &mut [&mut log_phases],
    )
    .expect("the flight over UDP");
    eprintln!("{report:?}");
    let shape = &report.shapes[0];
    assert!(shape.time_to_form_s.is_some(), "not formed: {report:?}");
    assert!(report.lost.is_empty(), "{report:?}");
    for f in &fakes {
        // Take-off, landing, and type-8 setpoints in between, all decoded by the firmware.
        assert!(f.on_port(8).len() >= 2);
        assert!(f.velocities().len() > 20);
        assert!(f.velocities().iter().all(|v| v.vx_mps.is_finite()
            && v.vy_mps.is_finite()
            && v.vz_mps.is_finite()
            && v.yawrate_dps == 0.0));
    }
}
