//! A back end that flies the simulator and prints what a real back end would have sent.
//!
//! `flockc fly --backend crazyswarm2 --dry-run` runs the whole flight on [`SimBackend`]
//! (or any other back end) while a formatter from the real back end turns each setpoint into
//! the message it would publish: a topic and its fields, or CRTP bytes. Nothing leaves the
//! machine. Printing every setpoint at 20 Hz would drown the terminal, so one tick in every
//! [`DryRun::every_s`] seconds is printed in full.
//!
//! [`SimBackend`]: super::sim::SimBackend
//!
//! ```
//! use flock_runtime::backend::dry_run::DryRun;
//! use flock_runtime::backend::sim::SimBackend;
//! use flock_runtime::backend::{Backend, Setpoint};
//! use flock_runtime::nalgebra::{Point3, Vector3};
//! use flock_runtime::vehicle::sim::SimParams;
//!
//! let sim = SimBackend::new(SimParams::default(), vec![Point3::origin()]);
//! let mut out = Vec::new();
//! {
//!     let mut dry = DryRun::new(
//!         sim,
//!         vec!["cf1".into()],
//!         Box::new(|name: &str, v: Vector3<f64>| format!("/{name}/cmd_velocity_world vx={:.2}", v.x)),
//!         &mut out,
//!     );
//!     dry.send(&[Setpoint::Velocity(Vector3::new(0.25, 0.0, 0.0))]).unwrap();
//! }
//! assert!(String::from_utf8(out).unwrap().contains("/cf1/cmd_velocity_world vx=0.25"));
//! ```

use super::{Backend, BackendError, PoseSample, Setpoint};
use nalgebra::Vector3;
use std::io::Write;

/// Turns a drone's name and a velocity into the message a real back end would send.
pub type Describe<'a> = Box<dyn Fn(&str, Vector3<f64>) -> String + 'a>;

/// Flies `inner` and prints what a real back end would have sent; see the [module docs](self).
pub struct DryRun<'a, B: Backend> {
    inner: B,
    names: Vec<String>,
    describe: Describe<'a>,
    out: &'a mut dyn Write,
    /// Print one tick in full every this many seconds (default 1 s).
    pub every_s: f64,
    last_print_s: f64,
    high_level: Option<bool>,
}

impl<'a, B: Backend> DryRun<'a, B> {
    /// Wraps `inner`, presenting its drones under `names` (the real back end's names; if the
    /// counts differ, `inner`'s own names are kept).
    pub fn new(
        inner: B,
        names: Vec<String>,
        describe: Describe<'a>,
        out: &'a mut dyn Write,
    ) -> Self {
        let names = if names.len() == inner.drones().len() {
            names
        } else {
            inner.drones().to_vec()
        };
        DryRun {
            inner,
            names,
            describe,
            out,
            every_s: 1.0,
            last_print_s: f64::NEG_INFINITY,
            high_level: None,
        }
    }

    /// Presents the real back end's answer to [`Backend::has_high_level_commander`], so the
    /// dry run takes off and lands the way the real flight would.
    pub fn with_high_level_commander(mut self, has: bool) -> Self {
        self.high_level = Some(has);
        self
    }

    /// The wrapped back end.
    pub fn inner(&self) -> &B {
        &self.inner
    }

    fn say(&mut self, line: &str) {
        // A closed stdout must not stop a flight.
        let _ = writeln!(self.out, "[dry-run t={:7.2}] {line}", self.inner.now_s());
    }

    fn list(&self, drones: &[usize]) -> String {
        drones
            .iter()
            .filter_map(|&i| self.names.get(i).map(String::as_str))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

impl<B: Backend> Backend for DryRun<'_, B> {
    fn name(&self) -> &str {
        "dry-run"
    }

    fn drones(&self) -> &[String] {
        &self.names
    }

    fn now_s(&self) -> f64 {
        self.inner.now_s()
    }

    fn poses(&mut self) -> Result<Vec<Option<PoseSample>>, BackendError> {
        self.inner.poses()
    }

    fn send(&mut self, setpoints: &[Setpoint]) -> Result<(), BackendError> {
        let now = self.inner.now_s();
        if now - self.last_print_s >= self.every_s {
            let lines: Vec<String> = setpoints
                .iter()
                .zip(&self.names)
                .filter_map(|(s, name)| match s {
                    Setpoint::Velocity(v) => Some((self.describe)(name, *v)),
                    Setpoint::Idle => None,
                })
                .collect();
            if !lines.is_empty() {
                self.last_print_s = now;
                for l in lines {
                    self.say(&l);
                }
            }
        }
        self.inner.send(setpoints)
    }

    fn has_high_level_commander(&self) -> bool {
        self.high_level
            .unwrap_or_else(|| self.inner.has_high_level_commander())
    }

    fn takeoff(
        &mut self,
        drones: &[usize],
        height_m: f64,
        duration_s: f64,
    ) -> Result<(), BackendError> {
        let who = self.list(drones);
        self.say(&format!(
            "take off [{who}] to {height_m:.2} m in {duration_s:.1} s"
        ));
        self.inner.takeoff(drones, height_m, duration_s)
    }

    fn land(&mut self, drones: &[usize], duration_s: f64) -> Result<(), BackendError> {
        let who = self.list(drones);
        self.say(&format!(
            "notify setpoints stop, then land [{who}] in {duration_s:.1} s"
        ));
        self.inner.land(drones, duration_s)
    }

    fn emergency_stop(&mut self) -> Result<(), BackendError> {
        self.say("EMERGENCY STOP (all motors off)");
        self.inner.emergency_stop()
    }

    fn sleep_until(&mut self, t_s: f64) {
        self.inner.sleep_until(t_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::sim::SimBackend;
    use crate::engine::mission::{ShapeSpec, takeoff_grid};
    use crate::engine::{self, EngineOptions};
    use crate::field::{Aabb, Sphere};
    use crate::vehicle::sim::SimParams;
    use std::sync::atomic::AtomicBool;

    #[test]
    fn a_dry_run_flight_prints_each_kind_of_command() {
        let ball = Sphere::new([0.0, 0.0, 2.0], 0.6);
        let shape = ShapeSpec {
            name: "ball",
            field: &ball,
            bounds: Aabb::new([-0.6, -0.6, 1.4], [0.6, 0.6, 2.6]),
        };
        let sim = SimBackend::new(SimParams::default(), takeoff_grid(4, 0.6));
        let names: Vec<String> = (1..=4).map(|i| format!("cf{i}")).collect();
        let mut out = Vec::new();
        let mut dry = DryRun::new(
            sim,
            names,
            Box::new(|n: &str, v: Vector3<f64>| {
                format!("{n} <- v=({:.2},{:.2},{:.2})", v[0], v[1], v[2])
            }),
            &mut out,
        );
        let mut options = EngineOptions::default();
        options.fly.hold_s = 1.0;
        let r = engine::fly(
            &mut dry,
            &[shape],
            &options,
            &AtomicBool::new(false),
            &mut [],
        )
        .unwrap();
        assert!(r.shapes[0].time_to_form_s.is_some());
        drop(dry);
        let text = String::from_utf8(out).unwrap();
        assert!(
            text.contains("take off [cf1, cf2, cf3, cf4] to 1.00 m"),
            "{text}"
        );
        assert!(text.contains("then land [cf1, cf2, cf3, cf4]"), "{text}");
        assert!(text.contains("cf3 <- v=("), "{text}");
        // Throttled: about one tick per second of flight, four drones each.
        let lines = text.lines().filter(|l| l.contains("<- v=")).count();
        assert!(lines <= 4 * (r.duration_s.ceil() as usize + 1), "{lines}");
    }
}
