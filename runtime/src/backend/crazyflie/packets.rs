//! CRTP packets for the commands Flock sends, built byte for byte.
//!
//! These are pure functions, independent of crazyflie-lib: they define what goes on the wire, so
//! the dry run can show it, the tests can check crazyflie-lib against it, and a fake firmware
//! can decode it. A CRTP packet is one header byte, `port << 4 | channel`, followed by at most
//! [`MAX_PAYLOAD`] payload bytes; every number is little-endian.
//!
//! Layouts, from the firmware (`crtp_commander_generic.c`, `crtp_commander_high_level.c`,
//! `supervisor.c`) and crazyflie-lib 0.8.2 (`commander.rs`, `high_level_commander.rs`,
//! `supervisor.rs`):
//!
//! | packet | port / channel | payload |
//! |---|---|---|
//! | [`velocity_world`] | 7 / 0 | `u8 8`, `f32` vx, vy, vz (m/s, world), yaw rate (deg/s) |
//! | [`stop_setpoint`] | 7 / 0 | `u8 0` |
//! | [`notify_setpoint_stop`] | 7 / 1 | `u8 0`, `u32` remain-valid (ms) |
//! | [`takeoff`] | 8 / 0 | `u8 7`, `u8` group mask, `f32` height (m), `f32` yaw (rad), `u8` use current yaw, `f32` duration (s) |
//! | [`land`] | 8 / 0 | `u8 8`, then as take-off |
//! | [`high_level_stop`] | 8 / 0 | `u8 3`, `u8` group mask |
//! | [`emergency_stop`] | 9 / 1 | `u8 3` |
//! | [`arming_request`] | 9 / 1 | `u8 1`, `u8` arm (1) or disarm (0) |
//!
//! Every builder that takes a number refuses a non-finite one: no NaN is ever put on the wire.
//!
//! ```
//! use flock_runtime::backend::crazyflie::packets::{velocity_world, VelocityWorld};
//!
//! let p = velocity_world(VelocityWorld::new(1.0, 0.0, 0.0, 0.0)).unwrap();
//! assert_eq!(p.hex(), "70 08 00 00 80 3f 00 00 00 00 00 00 00 00 00 00 00 00");
//! assert!(velocity_world(VelocityWorld::new(f32::NAN, 0.0, 0.0, 0.0)).is_err());
//! ```

use std::fmt::Write as _;

/// The most payload bytes a CRTP packet carries (`CRTP_MAX_DATA_SIZE` in the firmware).
pub const MAX_PAYLOAD: usize = 30;

/// The generic setpoint port (velocity, position, hover, ... setpoints and meta commands).
pub const PORT_GENERIC_SETPOINT: u8 = 7;
/// The high-level commander port (take-off, land, go-to, trajectories).
pub const PORT_HIGH_LEVEL: u8 = 8;
/// The supervisor port (arming, crash recovery, emergency stop).
pub const PORT_SUPERVISOR: u8 = 9;

/// The generic setpoint port's channel for setpoints.
pub const CHANNEL_SETPOINT: u8 = 0;
/// The generic setpoint port's channel for meta commands.
pub const CHANNEL_META: u8 = 1;
/// The supervisor port's command channel.
pub const CHANNEL_SUPERVISOR_COMMAND: u8 = 1;

/// Generic setpoint type: stop (motors off).
pub const TYPE_STOP: u8 = 0;
/// Generic setpoint type: world-frame velocity (`velocityWorldType`).
pub const TYPE_VELOCITY_WORLD: u8 = 8;
/// Meta command: hand control back to lower-priority setpoints (the high-level commander).
pub const META_NOTIFY_SETPOINT_STOP: u8 = 0;
/// High-level command: stop (motors off).
pub const HL_STOP: u8 = 3;
/// High-level command: take off (`COMMAND_TAKEOFF_2`).
pub const HL_TAKEOFF_2: u8 = 7;
/// High-level command: land (`COMMAND_LAND_2`).
pub const HL_LAND_2: u8 = 8;
/// Supervisor command: emergency stop (motors off, locked until reboot).
pub const SUPERVISOR_EMERGENCY_STOP: u8 = 3;
/// Supervisor command: arm or disarm (needed on the Crazyflie 2.1 Brushless).
pub const SUPERVISOR_ARM: u8 = 1;
/// The high-level commander's group mask meaning "every drone".
pub const ALL_GROUPS: u8 = 0;

/// The payload length of a velocity-world setpoint: the type byte and four `f32`.
pub const VELOCITY_WORLD_PAYLOAD: usize = 17;

/// Why a packet could not be built or decoded.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PacketError {
    /// A number that would go on the wire is NaN or infinite.
    #[error("`{field}` is {value}, not a finite number; nothing was sent")]
    NonFinite {
        /// Which value.
        field: &'static str,
        /// The value (NaN or ±inf).
        value: f32,
    },
    /// A number is finite but outside what the command accepts.
    #[error("`{field}` is {value}, but {expected}")]
    OutOfRange {
        /// Which value.
        field: &'static str,
        /// The value.
        value: f32,
        /// What it should be.
        expected: &'static str,
    },
    /// More than [`MAX_PAYLOAD`] payload bytes.
    #[error("a CRTP payload holds at most {MAX_PAYLOAD} bytes, not {0}")]
    TooLong(usize),
    /// A port above 15 or a channel above 3.
    #[error("no CRTP port {port} channel {channel} (ports are 0-15, channels 0-3)")]
    BadAddress {
        /// The port.
        port: u8,
        /// The channel.
        channel: u8,
    },
    /// Zero bytes: not even a header.
    #[error("an empty datagram is not a CRTP packet")]
    Empty,
    /// The packet is not the kind being decoded.
    #[error("expected {expected}, found {found}")]
    Unexpected {
        /// What was expected.
        expected: &'static str,
        /// What the packet is.
        found: String,
    },
}

/// One CRTP packet: port, channel and payload.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CrtpPacket {
    port: u8,
    channel: u8,
    payload: Vec<u8>,
}

impl CrtpPacket {
    /// A packet, checking the port (0-15), channel (0-3) and payload length.
    pub fn new(port: u8, channel: u8, payload: Vec<u8>) -> Result<Self, PacketError> {
        if port > 15 || channel > 3 {
            return Err(PacketError::BadAddress { port, channel });
        }
        if payload.len() > MAX_PAYLOAD {
            return Err(PacketError::TooLong(payload.len()));
        }
        Ok(CrtpPacket {
            port,
            channel,
            payload,
        })
    }

    /// Parses a packet as it travels on a link: the header byte, then the payload. Bits 2-3 of
    /// the header (link flow control; cflib sets them, giving `0x7C` for `0x70`) are ignored.
    pub fn from_wire(bytes: &[u8]) -> Result<Self, PacketError> {
        let (&header, payload) = bytes.split_first().ok_or(PacketError::Empty)?;
        CrtpPacket::new(header >> 4, header & 0x03, payload.to_vec())
    }

    /// The port (0-15).
    pub fn port(&self) -> u8 {
        self.port
    }

    /// The channel (0-3).
    pub fn channel(&self) -> u8 {
        self.channel
    }

    /// The payload, after the header.
    pub fn payload(&self) -> &[u8] {
        &self.payload
    }

    /// The header byte, `port << 4 | channel`.
    pub fn header(&self) -> u8 {
        (self.port << 4) | self.channel
    }

    /// The header and the payload, as sent.
    pub fn to_wire(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(1 + self.payload.len());
        out.push(self.header());
        out.extend_from_slice(&self.payload);
        out
    }

    /// The wire bytes in lower-case hex, separated by spaces: `70 08 00 ...`.
    pub fn hex(&self) -> String {
        let mut s = String::with_capacity(3 * (1 + self.payload.len()));
        for (i, b) in self.to_wire().iter().enumerate() {
            if i > 0 {
                s.push(' ');
            }
            // Writing to a String cannot fail.
            let _ = write!(s, "{b:02x}");
        }
        s
    }

    /// The packet in the form crazyflie-link sends.
    pub fn to_link(&self) -> crazyflie_link::Packet {
        crazyflie_link::Packet::new(self.port, self.channel, self.payload.clone())
    }

    /// A packet crazyflie-link received or is about to send.
    pub fn from_link(packet: &crazyflie_link::Packet) -> Result<Self, PacketError> {
        CrtpPacket::new(
            packet.get_port(),
            packet.get_channel(),
            packet.get_data().clone(),
        )
    }
}

/// A world-frame velocity setpoint, as the firmware's `velocityPacket_s` holds it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VelocityWorld {
    /// Velocity along x, m/s.
    pub vx_mps: f32,
    /// Velocity along y, m/s.
    pub vy_mps: f32,
    /// Velocity along z (up), m/s.
    pub vz_mps: f32,
    /// Yaw rate, degrees per second (type 8 takes it as is; the legacy type 1 negated it).
    pub yawrate_dps: f32,
}

impl VelocityWorld {
    /// A setpoint from its four numbers.
    pub fn new(vx_mps: f32, vy_mps: f32, vz_mps: f32, yawrate_dps: f32) -> Self {
        VelocityWorld {
            vx_mps,
            vy_mps,
            vz_mps,
            yawrate_dps,
        }
    }

    /// A setpoint from a velocity in m/s with yaw rate zero. A value too large for an `f32`
    /// becomes infinite here, and [`velocity_world`] then refuses it.
    pub fn from_mps(v: [f64; 3]) -> Self {
        VelocityWorld::new(v[0] as f32, v[1] as f32, v[2] as f32, 0.0)
    }

    fn fields(&self) -> [(&'static str, f32); 4] {
        [
            ("vx", self.vx_mps),
            ("vy", self.vy_mps),
            ("vz", self.vz_mps),
            ("yawrate", self.yawrate_dps),
        ]
    }

    /// The first non-finite value, as an error.
    pub fn check_finite(&self) -> Result<(), PacketError> {
        for (field, value) in self.fields() {
            finite(field, value)?;
        }
        Ok(())
    }
}

fn finite(field: &'static str, value: f32) -> Result<f32, PacketError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(PacketError::NonFinite { field, value })
    }
}

fn packet(port: u8, channel: u8, payload: Vec<u8>) -> CrtpPacket {
    // Only called with constant, valid addresses and short payloads.
    CrtpPacket {
        port,
        channel,
        payload,
    }
}

/// A velocity-world setpoint (generic setpoint type 8): 17 payload bytes, 18 on the wire.
/// Refuses non-finite values.
pub fn velocity_world(v: VelocityWorld) -> Result<CrtpPacket, PacketError> {
    v.check_finite()?;
    let mut payload = Vec::with_capacity(VELOCITY_WORLD_PAYLOAD);
    payload.push(TYPE_VELOCITY_WORLD);
    for (_, value) in v.fields() {
        payload.extend_from_slice(&value.to_le_bytes());
    }
    Ok(packet(PORT_GENERIC_SETPOINT, CHANNEL_SETPOINT, payload))
}

/// Decodes a velocity-world setpoint; the inverse of [`velocity_world`]. Values are returned
/// as found, NaN included, so a test firmware can see what a faulty sender sent.
pub fn decode_velocity_world(p: &CrtpPacket) -> Result<VelocityWorld, PacketError> {
    let found = || {
        format!(
            "port {} channel {} with {} payload bytes{}",
            p.port,
            p.channel,
            p.payload.len(),
            p.payload
                .first()
                .map(|t| format!(" of type {t}"))
                .unwrap_or_default()
        )
    };
    let expected = "a velocity-world setpoint (port 7 channel 0, type 8, 17 bytes)";
    if p.port != PORT_GENERIC_SETPOINT
        || p.channel != CHANNEL_SETPOINT
        || p.payload.len() != VELOCITY_WORLD_PAYLOAD
        || p.payload[0] != TYPE_VELOCITY_WORLD
    {
        return Err(PacketError::Unexpected {
            expected,
            found: found(),
        });
    }
    let f = |k: usize| {
        let at = 1 + 4 * k;
        let mut b = [0u8; 4];
        b.copy_from_slice(&p.payload[at..at + 4]);
        f32::from_le_bytes(b)
    };
    Ok(VelocityWorld::new(f(0), f(1), f(2), f(3)))
}

/// The stop setpoint (generic setpoint type 0): the firmware cuts the motors.
pub fn stop_setpoint() -> CrtpPacket {
    packet(PORT_GENERIC_SETPOINT, CHANNEL_SETPOINT, vec![TYPE_STOP])
}

/// Notify-setpoint-stop (meta command 0): streamed setpoints stay valid for `remain_valid_ms`
/// more milliseconds, then lower-priority setpoints (the high-level commander) take over.
pub fn notify_setpoint_stop(remain_valid_ms: u32) -> CrtpPacket {
    let mut payload = Vec::with_capacity(5);
    payload.push(META_NOTIFY_SETPOINT_STOP);
    payload.extend_from_slice(&remain_valid_ms.to_le_bytes());
    packet(PORT_GENERIC_SETPOINT, CHANNEL_META, payload)
}

fn high_level_move(
    command: u8,
    height_m: f32,
    yaw_rad: Option<f32>,
    duration_s: f32,
    group_mask: u8,
) -> Result<CrtpPacket, PacketError> {
    finite("height", height_m)?;
    finite("duration", duration_s)?;
    if let Some(yaw) = yaw_rad {
        finite("yaw", yaw)?;
    }
    if height_m < 0.0 {
        return Err(PacketError::OutOfRange {
            field: "height",
            value: height_m,
            expected: "a height is at least 0 m",
        });
    }
    if duration_s <= 0.0 {
        return Err(PacketError::OutOfRange {
            field: "duration",
            value: duration_s,
            expected: "a duration is more than 0 s",
        });
    }
    let mut payload = Vec::with_capacity(15);
    payload.push(command);
    payload.push(group_mask);
    payload.extend_from_slice(&height_m.to_le_bytes());
    payload.extend_from_slice(&yaw_rad.unwrap_or(0.0).to_le_bytes());
    payload.push(u8::from(yaw_rad.is_none()));
    payload.extend_from_slice(&duration_s.to_le_bytes());
    Ok(packet(PORT_HIGH_LEVEL, 0, payload))
}

/// High-level take-off (`COMMAND_TAKEOFF_2`) to the absolute `height_m` over `duration_s`,
/// to `yaw_rad` or keeping the current yaw (`None`).
pub fn takeoff(
    height_m: f32,
    yaw_rad: Option<f32>,
    duration_s: f32,
    group_mask: u8,
) -> Result<CrtpPacket, PacketError> {
    high_level_move(HL_TAKEOFF_2, height_m, yaw_rad, duration_s, group_mask)
}

/// High-level landing (`COMMAND_LAND_2`) to the absolute `height_m` over `duration_s`.
pub fn land(
    height_m: f32,
    yaw_rad: Option<f32>,
    duration_s: f32,
    group_mask: u8,
) -> Result<CrtpPacket, PacketError> {
    high_level_move(HL_LAND_2, height_m, yaw_rad, duration_s, group_mask)
}

/// High-level stop (`COMMAND_STOP`): the planner stops and the motors are cut.
pub fn high_level_stop(group_mask: u8) -> CrtpPacket {
    packet(PORT_HIGH_LEVEL, 0, vec![HL_STOP, group_mask])
}

/// The supervisor's emergency stop: motors off now, locked until the Crazyflie is rebooted.
pub fn emergency_stop() -> CrtpPacket {
    packet(
        PORT_SUPERVISOR,
        CHANNEL_SUPERVISOR_COMMAND,
        vec![SUPERVISOR_EMERGENCY_STOP],
    )
}

/// The supervisor's arming request: arm (`true`) or disarm the motors.
pub fn arming_request(arm: bool) -> CrtpPacket {
    packet(
        PORT_SUPERVISOR,
        CHANNEL_SUPERVISOR_COMMAND,
        vec![SUPERVISOR_ARM, u8::from(arm)],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The firmware's `struct velocityPacket_s { float vx, vy, vz, yawrate; } __attribute__((packed))`,
    /// laid out independently of the builder.
    fn firmware_velocity_struct(vx: f32, vy: f32, vz: f32, yawrate: f32) -> Vec<u8> {
        [vx, vy, vz, yawrate]
            .iter()
            .flat_map(|f| f.to_le_bytes())
            .collect()
    }

    #[test]
    fn velocity_world_matches_the_firmware_struct() {
        let (vx, vy, vz, yr) = (0.25_f32, -1.5_f32, 0.125_f32, 0.0_f32);
        let p = velocity_world(VelocityWorld::new(vx, vy, vz, yr)).unwrap();
        let wire = p.to_wire();
        assert_eq!(wire.len(), 18);
        assert_eq!(wire[0], 0x70);
        assert_eq!(wire[1], 8);
        assert_eq!(&wire[2..], &firmware_velocity_struct(vx, vy, vz, yr)[..]);
        assert_eq!(p.payload().len(), VELOCITY_WORLD_PAYLOAD);
    }

    #[test]
    fn known_bytes() {
        // 1.0f32 = 0x3f800000, -0.5f32 = 0xbf000000, 90.0f32 = 0x42b40000.
        let p = velocity_world(VelocityWorld::new(1.0, -0.5, 0.0, 90.0)).unwrap();
        assert_eq!(
            p.hex(),
            "70 08 00 00 80 3f 00 00 00 bf 00 00 00 00 00 00 b4 42"
        );
        assert_eq!(notify_setpoint_stop(0).hex(), "71 00 00 00 00 00");
        assert_eq!(notify_setpoint_stop(100).hex(), "71 00 64 00 00 00");
        assert_eq!(stop_setpoint().hex(), "70 00");
        assert_eq!(emergency_stop().hex(), "91 03");
        assert_eq!(arming_request(true).hex(), "91 01 01");
        assert_eq!(high_level_stop(ALL_GROUPS).hex(), "80 03 00");
    }

    #[test]
    fn takeoff_and_land_layout() {
        let t = takeoff(1.0, None, 2.0, ALL_GROUPS).unwrap();
        // 07 | group 00 | height 1.0 | yaw 0.0 | use-current-yaw 1 | duration 2.0
        assert_eq!(t.hex(), "80 07 00 00 00 80 3f 00 00 00 00 01 00 00 00 40");
        let l = land(0.0, Some(1.0), 3.0, 2).unwrap();
        assert_eq!(l.hex(), "80 08 02 00 00 00 00 00 00 80 3f 00 00 00 40 40");
        assert!(matches!(
            takeoff(1.0, None, 0.0, 0),
            Err(PacketError::OutOfRange { .. })
        ));
        assert!(matches!(
            land(f32::NAN, None, 1.0, 0),
            Err(PacketError::NonFinite {
                field: "height",
                ..
            })
        ));
        assert!(takeoff(1.0, Some(f32::INFINITY), 1.0, 0).is_err());
    }

    #[test]
    fn non_finite_values_are_refused() {
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            for k in 0..4 {
                let mut v = [0.0_f32; 4];
                v[k] = bad;
                let r = velocity_world(VelocityWorld::new(v[0], v[1], v[2], v[3]));
                assert!(matches!(r, Err(PacketError::NonFinite { .. })), "{r:?}");
            }
        }
        // Finite as f64, infinite as f32.
        let v = VelocityWorld::from_mps([1e300, 0.0, 0.0]);
        assert!(velocity_world(v).is_err());
    }

    #[test]
    fn decode_round_trips_and_checks() {
        let v = VelocityWorld::new(0.3, -0.2, 0.1, 5.0);
        let p = velocity_world(v).unwrap();
        assert_eq!(decode_velocity_world(&p).unwrap(), v);
        let wire = p.to_wire();
        assert_eq!(
            decode_velocity_world(&CrtpPacket::from_wire(&wire).unwrap()).unwrap(),
            v
        );
        // cflib's header with the legacy bits set decodes the same.
        let mut legacy = wire.clone();
        legacy[0] = 0x7c;
        assert_eq!(
            decode_velocity_world(&CrtpPacket::from_wire(&legacy).unwrap()).unwrap(),
            v
        );
        assert!(decode_velocity_world(&stop_setpoint()).is_err());
        assert!(decode_velocity_world(&notify_setpoint_stop(0)).is_err());
        assert!(decode_velocity_world(&CrtpPacket::from_wire(&wire[..17]).unwrap()).is_err());
    }

    #[test]
    fn wire_parsing_limits() {
        assert_eq!(CrtpPacket::from_wire(&[]), Err(PacketError::Empty));
        assert!(CrtpPacket::from_wire(&[0x70; 31]).is_ok());
        assert_eq!(
            CrtpPacket::from_wire(&[0x70; 32]),
            Err(PacketError::TooLong(31))
        );
        assert!(CrtpPacket::new(16, 0, vec![]).is_err());
        assert!(CrtpPacket::new(0, 4, vec![]).is_err());
        let p = CrtpPacket::from_wire(&[0xff]).unwrap();
        assert_eq!((p.port(), p.channel(), p.payload().len()), (15, 3, 0));
    }

    #[test]
    fn link_packets_agree() {
        let p = velocity_world(VelocityWorld::new(0.5, 0.0, -0.5, 0.0)).unwrap();
        let l = p.to_link();
        assert_eq!(l.get_header(), p.header());
        assert_eq!(Vec::<u8>::from(l.clone()), p.to_wire());
        assert_eq!(CrtpPacket::from_link(&l).unwrap(), p);
    }
}
