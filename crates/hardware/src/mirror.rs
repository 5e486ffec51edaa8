//! Motors mounted mirrored, as a decorator: a motor whose positive rotation unwinds its tendon
//! gets its commanded current and its read position, velocity and current negated, so that
//! everything above sees every motor wind its tendon in with positive current and position.

use crate::{DeviceError, DeviceErrorKind, MotorState, TendonMotorBus};

/// Wraps any [`TendonMotorBus`]; `signs[k]` (`+1` or `−1`) is motor k's winding direction.
#[derive(Debug)]
pub struct Mirrored<B> {
    inner: B,
    signs: Vec<f64>,
    scratch: Vec<f64>,
}

impl<B: TendonMotorBus> Mirrored<B> {
    /// Mirrors the motors of `inner` whose sign is `−1`; fails unless there is one sign per
    /// motor, each `±1`.
    pub fn new(inner: B, signs: Vec<f64>) -> Result<Self, DeviceError> {
        let ids = inner.ids();
        if signs.len() != ids.len() || signs.iter().any(|s| s.abs() != 1.0) {
            return Err(DeviceError::new(
                DeviceErrorKind::Request,
                format!(
                    "winding signs {signs:?} for motors {ids:?}: one sign, +1 or -1, per motor"
                ),
            ));
        }
        Ok(Self {
            scratch: Vec::with_capacity(ids.len()),
            inner,
            signs,
        })
    }

    /// The wrapped bus.
    pub fn inner(&self) -> &B {
        &self.inner
    }

    /// The wrapped bus, mutably.
    pub fn inner_mut(&mut self) -> &mut B {
        &mut self.inner
    }

    /// The wrapped bus, unwrapped.
    pub fn into_inner(self) -> B {
        self.inner
    }

    /// The winding signs, one per motor.
    pub fn signs(&self) -> &[f64] {
        &self.signs
    }
}

impl<B: TendonMotorBus> TendonMotorBus for Mirrored<B> {
    fn ids(&self) -> &[u8] {
        self.inner.ids()
    }

    fn set_torque(&mut self, on: bool) -> Result<(), DeviceError> {
        self.inner.set_torque(on)
    }

    fn command_currents(&mut self, amps: &[f64]) -> Result<(), DeviceError> {
        self.scratch.clear();
        self.scratch
            .extend(amps.iter().zip(&self.signs).map(|(a, s)| a * s));
        // A length mismatch is the inner bus's to report, naming both counts.
        self.scratch.extend(amps.iter().skip(self.signs.len()));
        let Self { inner, scratch, .. } = self;
        inner.command_currents(scratch)
    }

    fn sent_current(&self, k: usize, amps: f64) -> f64 {
        let sign = self.signs.get(k).copied().unwrap_or(1.0);
        sign * self.inner.sent_current(k, amps * sign)
    }

    fn read_states(&mut self, out: &mut [MotorState]) -> Result<(), DeviceError> {
        self.inner.read_states(out)?;
        for (state, s) in out.iter_mut().zip(&self.signs) {
            state.position *= s;
            state.velocity *= s;
            state.current *= s;
        }
        Ok(())
    }

    fn check_hardware(&mut self) -> Result<(), DeviceError> {
        self.inner.check_hardware()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug)]
    struct Recording {
        ids: Vec<u8>,
        sent: Vec<Vec<f64>>,
        state: MotorState,
    }

    impl TendonMotorBus for Recording {
        fn ids(&self) -> &[u8] {
            &self.ids
        }
        fn set_torque(&mut self, _on: bool) -> Result<(), DeviceError> {
            Ok(())
        }
        fn command_currents(&mut self, amps: &[f64]) -> Result<(), DeviceError> {
            self.sent.push(amps.to_vec());
            Ok(())
        }
        fn read_states(&mut self, out: &mut [MotorState]) -> Result<(), DeviceError> {
            out.fill(self.state);
            Ok(())
        }
        fn check_hardware(&mut self) -> Result<(), DeviceError> {
            Ok(())
        }
        /// Whole amperes, rounded down: a resolution that is not symmetric about zero.
        fn sent_current(&self, _k: usize, amps: f64) -> f64 {
            amps.floor()
        }
    }

    #[test]
    fn a_mirrored_motor_sees_its_signs_flipped_both_ways() {
        let state = MotorState {
            position: 2.0,
            velocity: -0.5,
            current: 0.3,
        };
        let inner = Recording {
            ids: vec![11, 12, 13],
            sent: Vec::new(),
            state,
        };
        let mut bus = Mirrored::new(inner, vec![1.0, -1.0, 1.0]).expect("signs");
        bus.command_currents(&[0.1, 0.2, 0.3]).expect("command");
        assert_eq!(bus.inner().sent, [vec![0.1, -0.2, 0.3]]);
        // What was sent, in the caller's signs: the mirrored motor's −0.2 A became −1 A.
        let sent: Vec<f64> = (0..3)
            .map(|k| bus.sent_current(k, [0.1, 0.2, 0.3][k]))
            .collect();
        assert_eq!(sent, [0.0, 1.0, 0.0]);
        let mut out = [MotorState::default(); 3];
        bus.read_states(&mut out).expect("read");
        assert_eq!(out[0], state);
        assert_eq!(
            (out[1].position, out[1].velocity, out[1].current),
            (-2.0, 0.5, -0.3)
        );
        let inner = Recording {
            ids: vec![1, 2],
            sent: Vec::new(),
            state,
        };
        let err = Mirrored::new(inner, vec![1.0, 0.5])
            .expect_err("not a sign")
            .to_string();
        assert!(err.contains("+1 or -1"), "{err}");
    }
}
