//! The rig: the real (or emulated) tendon-driven arm as an [`ilc::Plant`], and the device
//! emulators coupled to the simulator.
//!
//! - [`Rig`]: the timed trial loop over any [`hardware::TendonMotorBus`] and
//!   [`hardware::OrientationSensor`]: state estimation ([`Estimator`]), `v` → tensions →
//!   currents ([`TendonDrive`], [`MotorModel`]), safety (limiter, envelope, torque off).
//! - [`Emulator`]: four XD430-T350-R motors and a BNO055 on pseudo-terminals, answering from
//!   an [`EmulatedArm`] (the simulated true plant) in real time.
//!
//! docs/rig.md gives the wiring, frames, calibration, motor model and safety behaviour.

mod arm;
mod emulator;
mod estimate;
mod motor;
mod runner;
mod setup;

pub use arm::{EmulatedArm, ImuMounting, Push};
pub use emulator::{Emulator, EmulatorConfig, EmulatorStats, Pusher};
pub use estimate::{
    Calibration, EstimateError, Estimator, VelocityFilter, central_differences, rotation,
};
pub use motor::{MotorModel, TendonGeometry};
pub use runner::{
    Envelope, Rig, RigConfig, RigError, RigLog, Sample, TendonDrive, TrialTiming, calibrate,
    rest_elongation,
};
pub use setup::{Devices, RigPorts, open_devices, tendon_geometry};
#[cfg(test)]
mod tests;

/// Locks the process's memory, now and from now on (`mlockall`), as real-time control
/// processes do: a page the kernel dropped (proactive reclaim pages out code untouched for a
/// second or two) costs a fault from disk when touched again, and such faults stalled trials
/// on the emulators by 100–130 ms, past the motors' 100 ms watchdog. An error (no
/// `CAP_IPC_LOCK`, `ulimit -l` too low) says so; the caller runs on and notes it.
pub fn lock_memory() -> Result<(), String> {
    use nix::sys::mman::{MlockAllFlags, mlockall};
    mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE).map_err(|e| {
        format!(
            "memory not locked (mlockall: {e}): a page fault can stall a trial; allow it with CAP_IPC_LOCK or a higher `ulimit -l`"
        )
    })
}
