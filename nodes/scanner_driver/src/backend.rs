//! The hardware interface between the node and a scanner: the simulator implements it, and a real
//! AMCW device backend can replace it without touching the node.

use crate::error::ScannerError;
use crate::motion::AttitudePush;
use crate::sim::{Frame, PlatformAttitude, Simulator};

/// A source of range frames.
pub trait ScannerBackend: Send {
    /// Human-readable backend name for diagnostics (e.g. `simulation:docking_approach.yaml`).
    fn name(&self) -> String;

    /// Acquire the frame whose scan starts at `t_start_s` on the backend clock \[s\] (seconds since the
    /// node started). A hardware backend blocks until its frame is complete.
    fn acquire(&mut self, t_start_s: f64) -> Result<Frame, ScannerError>;

    /// Feed a platform attitude sample (`odom ← base_link`, quaternion x y z w, body rate \[rad/s\]) at
    /// `t_s` on the backend clock. Backends that do not use it ignore it (and return
    /// [`AttitudePush::Appended`]); [`AttitudePush::Restarted`] says the sample restarted the
    /// attitude track (a clock jump), which the node reports.
    fn platform_attitude(
        &mut self,
        t_s: f64,
        xyzw: [f64; 4],
        rate_rad_s: [f64; 3],
    ) -> Result<AttitudePush, ScannerError>;

    /// Whether the backend produces simulation truth (target odometry, labels).
    fn has_truth(&self) -> bool;
}

/// The simulator as a backend.
pub struct SimulatedScanner {
    sim: Simulator,
}

impl SimulatedScanner {
    /// Wrap a simulator.
    pub fn new(sim: Simulator) -> SimulatedScanner {
        SimulatedScanner { sim }
    }

    /// The simulator.
    pub fn simulator(&self) -> &Simulator {
        &self.sim
    }
}

impl ScannerBackend for SimulatedScanner {
    fn name(&self) -> String {
        format!("simulation:{}", self.sim.scenario().source.display())
    }

    fn acquire(&mut self, t_start_s: f64) -> Result<Frame, ScannerError> {
        Ok(self.sim.generate(t_start_s))
    }

    fn platform_attitude(
        &mut self,
        t_s: f64,
        xyzw: [f64; 4],
        rate_rad_s: [f64; 3],
    ) -> Result<AttitudePush, ScannerError> {
        match self.sim.platform_attitude_mut() {
            PlatformAttitude::External(track) => track
                .push(t_s, xyzw, rate_rad_s)
                .map_err(|e| ScannerError::Backend(e.to_string())),
            PlatformAttitude::Profile(_) => Ok(AttitudePush::Appended),
        }
    }

    fn has_truth(&self) -> bool {
        true
    }
}
