//! The messages Flock reads and writes through Unity, in either of the connector's two
//! serializations: ROS 2 (CDR behind the 4-byte encapsulation header, through [`msgs`]) and
//! ROS 1 (little-endian, unaligned, `u32`-length strings without NUL, headers with a `seq`).
//!
//! Besides the Crazyswarm2 types, this covers `llm_swarm_nav/Vector3StampedArray` (a header and
//! a `geometry_msgs/Vector3[]`), which the seed paper's Unity scene uses for every drone's
//! position (`swarm/poses`) and velocity (`swarm/cmd_vel`) at once, in drone order.
//!
//! [`msgs`]: super::super::msgs

use serde::{Deserialize, Serialize};

use super::super::msgs::{
    Header, NamedPoseArray, Pose, PoseStamped, RosMessage, Time, Twist, Vector3, VelocityWorld,
};
use super::Protocol;

/// `geometry_msgs/msg/TwistStamped`, which `msgs` does not have.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub(super) struct TwistStamped {
    header: Header,
    twist: Twist,
}

impl RosMessage for TwistStamped {
    const PACKAGE: &'static str = "geometry_msgs";
    const NAME: &'static str = "TwistStamped";
    const TYPE_NAME: &'static str = "geometry_msgs/msg/TwistStamped";
}

/// `llm_swarm_nav/msg/Vector3StampedArray`, the seed paper's message for a whole swarm.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub(super) struct Vector3StampedArray {
    header: Header,
    vector: Vec<Vector3>,
}

impl RosMessage for Vector3StampedArray {
    const PACKAGE: &'static str = "llm_swarm_nav";
    const NAME: &'static str = "Vector3StampedArray";
    const TYPE_NAME: &'static str = "llm_swarm_nav/msg/Vector3StampedArray";
}

/// How a velocity topic's messages are encoded, from the `message_name` of `__subscribe`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum VelocityType {
    /// `crazyflie_interfaces/VelocityWorld`.
    VelocityWorld,
    /// `geometry_msgs/Twist`.
    Twist,
    /// `geometry_msgs/TwistStamped`.
    TwistStamped,
    /// `geometry_msgs/Vector3`.
    Vector3,
    /// `llm_swarm_nav/Vector3StampedArray`: every drone in one message.
    Vector3StampedArray,
}

impl VelocityType {
    /// The type Unity named, if Flock can send it.
    pub fn from_message_name(name: &str) -> Option<Self> {
        match super::wire::split_message_name(name)? {
            ("crazyflie_interfaces", "VelocityWorld") => Some(VelocityType::VelocityWorld),
            ("geometry_msgs", "Twist") => Some(VelocityType::Twist),
            ("geometry_msgs", "TwistStamped") => Some(VelocityType::TwistStamped),
            ("geometry_msgs", "Vector3") => Some(VelocityType::Vector3),
            ("llm_swarm_nav", "Vector3StampedArray") => Some(VelocityType::Vector3StampedArray),
            _ => None,
        }
    }
}

fn ros2_header(stamp_s: f64) -> Header {
    Header {
        stamp: Time::from_secs_f64(stamp_s),
        frame_id: "world".into(),
    }
}

/// One velocity message: `v` holds one vector, or one per drone for
/// [`VelocityType::Vector3StampedArray`].
pub(super) fn encode_velocity(
    protocol: Protocol,
    ty: VelocityType,
    v: &[[f64; 3]],
    stamp_s: f64,
) -> Option<Vec<u8>> {
    let first = *v.first()?;
    match protocol {
        Protocol::Ros2 => {
            let twist = Twist {
                linear: Vector3::from(first),
                angular: Vector3::default(),
            };
            let header = ros2_header(stamp_s);
            match ty {
                VelocityType::VelocityWorld => VelocityWorld {
                    header,
                    vel: Vector3::from(first),
                    yaw_rate: 0.0,
                }
                .to_cdr(),
                VelocityType::Twist => twist.to_cdr(),
                VelocityType::TwistStamped => TwistStamped { header, twist }.to_cdr(),
                VelocityType::Vector3 => Vector3::from(first).to_cdr(),
                VelocityType::Vector3StampedArray => Vector3StampedArray {
                    header,
                    vector: v.iter().map(|x| Vector3::from(*x)).collect(),
                }
                .to_cdr(),
            }
            .ok()
        }
        Protocol::Ros1 => {
            let mut w = Ros1Writer::default();
            match ty {
                VelocityType::VelocityWorld => {
                    w.header(stamp_s);
                    w.vec3(first);
                    w.0.extend(0f32.to_le_bytes());
                }
                VelocityType::Twist => {
                    w.vec3(first);
                    w.vec3([0.0; 3]);
                }
                VelocityType::TwistStamped => {
                    w.header(stamp_s);
                    w.vec3(first);
                    w.vec3([0.0; 3]);
                }
                VelocityType::Vector3 => w.vec3(first),
                VelocityType::Vector3StampedArray => {
                    w.header(stamp_s);
                    w.0.extend((v.len() as u32).to_le_bytes());
                    for x in v {
                        w.vec3(*x);
                    }
                }
            }
            Some(w.0)
        }
    }
}

/// What a position topic carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum PoseType {
    /// `geometry_msgs/PoseStamped`.
    PoseStamped,
    /// `geometry_msgs/Pose`.
    Pose,
    /// `motion_capture_tracking_interfaces/NamedPoseArray` (ROS 2 only).
    NamedPoseArray,
    /// `llm_swarm_nav/Vector3StampedArray`, positions in drone order.
    Vector3StampedArray,
}

/// One position in a message, with the drone's name if the message carries names.
pub(super) type NamedPosition = (Option<String>, [f64; 3]);

/// The positions in a message: `(name, position)` for named poses, `(None, position)` in order
/// for the rest.
pub(super) fn decode_positions(
    protocol: Protocol,
    ty: PoseType,
    bytes: &[u8],
) -> Result<Vec<NamedPosition>, String> {
    let xyz = |p: &Pose| [p.position.x, p.position.y, p.position.z];
    match protocol {
        Protocol::Ros2 => {
            let e = |e: super::super::msgs::CdrError| e.to_string();
            Ok(match ty {
                PoseType::PoseStamped => {
                    vec![(None, xyz(&PoseStamped::from_cdr(bytes).map_err(e)?.pose))]
                }
                PoseType::Pose => vec![(None, xyz(&Pose::from_cdr(bytes).map_err(e)?))],
                PoseType::NamedPoseArray => NamedPoseArray::from_cdr(bytes)
                    .map_err(e)?
                    .poses
                    .into_iter()
                    .map(|p| (Some(p.name), xyz(&p.pose)))
                    .collect(),
                PoseType::Vector3StampedArray => Vector3StampedArray::from_cdr(bytes)
                    .map_err(e)?
                    .vector
                    .into_iter()
                    .map(|v| (None, [v.x, v.y, v.z]))
                    .collect(),
            })
        }
        Protocol::Ros1 => {
            let mut r = Ros1Reader(bytes);
            let out = match ty {
                PoseType::PoseStamped => {
                    r.header()?;
                    let p = r.vec3()?;
                    r.skip(32)?; // the orientation
                    vec![(None, p)]
                }
                PoseType::Pose => {
                    let p = r.vec3()?;
                    r.skip(32)?;
                    vec![(None, p)]
                }
                PoseType::NamedPoseArray => {
                    r.header()?;
                    let n = r.count(4 + 56)?;
                    let mut out = Vec::with_capacity(n);
                    for _ in 0..n {
                        let name = r.string()?;
                        let p = r.vec3()?;
                        r.skip(32)?;
                        out.push((Some(name), p));
                    }
                    out
                }
                PoseType::Vector3StampedArray => {
                    r.header()?;
                    let n = r.count(24)?;
                    let mut out = Vec::with_capacity(n);
                    for _ in 0..n {
                        out.push((None, r.vec3()?));
                    }
                    out
                }
            };
            Ok(out)
        }
    }
}

/// ROS 1 serialization: little-endian, no padding.
#[derive(Default)]
struct Ros1Writer(Vec<u8>);

impl Ros1Writer {
    fn header(&mut self, stamp_s: f64) {
        let t = Time::from_secs_f64(stamp_s.max(0.0));
        self.0.extend(0u32.to_le_bytes()); // seq
        self.0.extend((t.sec.max(0) as u32).to_le_bytes());
        self.0.extend(t.nanosec.to_le_bytes());
        self.0.extend(5u32.to_le_bytes());
        self.0.extend(b"world");
    }

    fn vec3(&mut self, v: [f64; 3]) {
        for x in v {
            self.0.extend(x.to_le_bytes());
        }
    }
}

/// A bounds-checked ROS 1 reader.
struct Ros1Reader<'a>(&'a [u8]);

impl Ros1Reader<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], String> {
        if self.0.len() < n {
            return Err(format!(
                "ROS 1 message ends early ({n} bytes wanted, {} left)",
                self.0.len()
            ));
        }
        let (a, b) = self.0.split_at(n);
        self.0 = b;
        Ok(a)
    }

    fn skip(&mut self, n: usize) -> Result<(), String> {
        self.take(n).map(|_| ())
    }

    fn u32(&mut self) -> Result<u32, String> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    fn f64(&mut self) -> Result<f64, String> {
        let b = self.take(8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(f64::from_le_bytes(a))
    }

    fn vec3(&mut self) -> Result<[f64; 3], String> {
        Ok([self.f64()?, self.f64()?, self.f64()?])
    }

    fn string(&mut self) -> Result<String, String> {
        let n = self.u32()? as usize;
        let b = self.take(n)?;
        String::from_utf8(b.to_vec()).map_err(|_| "string is not UTF-8".to_string())
    }

    /// An array length, checked against the bytes left (each element at least `min_size`).
    fn count(&mut self, min_size: usize) -> Result<usize, String> {
        let n = self.u32()? as usize;
        if n.saturating_mul(min_size) > self.0.len() {
            return Err(format!("array of {n} elements in {} bytes", self.0.len()));
        }
        Ok(n)
    }

    /// `std_msgs/Header` of ROS 1: seq, stamp, frame_id.
    fn header(&mut self) -> Result<(), String> {
        self.skip(12)?;
        self.string().map(|_| ())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vector3_stamped_array_in_both_protocols() {
        let v = [[1.0, 2.0, 3.0], [-1.0, 0.5, 0.0]];
        for p in [Protocol::Ros1, Protocol::Ros2] {
            let bytes = encode_velocity(p, VelocityType::Vector3StampedArray, &v, 1.5).unwrap();
            let back = decode_positions(p, PoseType::Vector3StampedArray, &bytes).unwrap();
            let back: Vec<[f64; 3]> = back.into_iter().map(|(_, x)| x).collect();
            assert_eq!(back, v);
        }
        // ROS 1 layout: seq, secs, nsecs, "world" with a u32 length, count, 6 f64s.
        let bytes =
            encode_velocity(Protocol::Ros1, VelocityType::Vector3StampedArray, &v, 1.5).unwrap();
        assert_eq!(bytes.len(), 4 + 8 + 4 + 5 + 4 + 48);
        assert_eq!(&bytes[16..21], b"world");
    }

    #[test]
    fn ros1_pose_stamped_and_garbage() {
        let mut w = Ros1Writer::default();
        w.header(2.0);
        w.vec3([0.5, -0.5, 1.25]);
        w.vec3([0.0; 3]);
        w.0.extend(1f64.to_le_bytes());
        let got = decode_positions(Protocol::Ros1, PoseType::PoseStamped, &w.0).unwrap();
        assert_eq!(got, vec![(None, [0.5, -0.5, 1.25])]);
        for cut in 0..w.0.len() {
            assert!(decode_positions(Protocol::Ros1, PoseType::PoseStamped, &w.0[..cut]).is_err());
        }
        // A huge array count is refused before allocating.
        let mut w = Ros1Writer::default();
        w.header(0.0);
        w.0.extend(u32::MAX.to_le_bytes());
        assert!(decode_positions(Protocol::Ros1, PoseType::Vector3StampedArray, &w.0).is_err());
    }
}
