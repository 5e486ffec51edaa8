//! Current limits as a decorator: every command to the wrapped bus is clamped into its motor's
//! fixed range, and a non-finite command is refused before it reaches the wire.

use crate::{DeviceError, DeviceErrorKind, MotorState, TendonMotorBus};

/// Wraps any [`TendonMotorBus`] so that no commanded current ever leaves its motor's
/// `[min, max]` (A).
#[derive(Debug)]
pub struct CurrentLimiter<B> {
    inner: B,
    ranges: Vec<(f64, f64)>,
    scratch: Vec<f64>,
    clamped: u64,
}

impl<B: TendonMotorBus> CurrentLimiter<B> {
    /// Limits every motor of `inner` to `[min, max]` amperes; fails unless `min ≤ max`, both
    /// finite.
    pub fn new(inner: B, min: f64, max: f64) -> Result<Self, DeviceError> {
        // Checked here too: with no motors, `per_motor` has no range to check.
        check_range(min, max, None)?;
        let ranges = vec![(min, max); inner.ids().len()];
        Self::per_motor(inner, ranges)
    }

    /// Limits motor k of `inner` to `ranges[k]` (A): motors of different models, spools or
    /// winding directions need different ranges for the same tensions.
    pub fn per_motor(inner: B, ranges: Vec<(f64, f64)>) -> Result<Self, DeviceError> {
        let ids = inner.ids();
        if ranges.len() != ids.len() {
            return Err(DeviceError::new(
                DeviceErrorKind::Request,
                format!("{} current ranges for {} motors", ranges.len(), ids.len()),
            ));
        }
        for (&id, &(min, max)) in ids.iter().zip(&ranges) {
            check_range(min, max, Some(id))?;
        }
        Ok(Self {
            scratch: Vec::with_capacity(ids.len()),
            inner,
            ranges,
            clamped: 0,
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

    /// Motor k's range `[min, max]` (A).
    pub fn ranges(&self) -> &[(f64, f64)] {
        &self.ranges
    }

    /// How many individual commands were clamped so far.
    pub fn clamped(&self) -> u64 {
        self.clamped
    }
}

/// Fails unless `[min, max]` is a range of finite amperes, naming the motor it is for.
fn check_range(min: f64, max: f64, motor: Option<u8>) -> Result<(), DeviceError> {
    if min.is_finite() && max.is_finite() && min <= max {
        return Ok(());
    }
    let whose = motor.map_or_else(String::new, |id| format!("motor {id}: "));
    Err(DeviceError::new(
        DeviceErrorKind::Request,
        format!("current limits must be finite with min <= max ({whose}min {min} A, max {max} A)"),
    ))
}

impl<B: TendonMotorBus> TendonMotorBus for CurrentLimiter<B> {
    fn ids(&self) -> &[u8] {
        self.inner.ids()
    }

    fn set_torque(&mut self, on: bool) -> Result<(), DeviceError> {
        self.inner.set_torque(on)
    }

    fn command_currents(&mut self, amps: &[f64]) -> Result<(), DeviceError> {
        let ids = self.inner.ids();
        if amps.len() != ids.len() {
            return Err(DeviceError::new(
                DeviceErrorKind::Request,
                format!("{} currents for {} motors", amps.len(), ids.len()),
            ));
        }
        if let Some(k) = amps.iter().position(|a| !a.is_finite()) {
            return Err(DeviceError::new(
                DeviceErrorKind::Request,
                format!("current for motor {} is {} (not finite)", ids[k], amps[k]),
            ));
        }
        self.scratch.clear();
        for (&a, &(min, max)) in amps.iter().zip(&self.ranges) {
            let c = a.clamp(min, max);
            if c != a {
                self.clamped += 1;
            }
            self.scratch.push(c);
        }
        let Self { inner, scratch, .. } = self;
        inner.command_currents(scratch)
    }

    fn sent_current(&self, k: usize, amps: f64) -> f64 {
        let limited = self
            .ranges
            .get(k)
            .map_or(amps, |&(min, max)| amps.clamp(min, max));
        self.inner.sent_current(k, limited)
    }

    fn read_states(&mut self, out: &mut [MotorState]) -> Result<(), DeviceError> {
        self.inner.read_states(out)
    }

    fn check_hardware(&mut self) -> Result<(), DeviceError> {
        self.inner.check_hardware()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    struct Recording {
        ids: Vec<u8>,
        sent: Vec<Vec<f64>>,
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
        fn read_states(&mut self, _out: &mut [MotorState]) -> Result<(), DeviceError> {
            Ok(())
        }
        fn check_hardware(&mut self) -> Result<(), DeviceError> {
            Ok(())
        }
    }

    proptest! {
        /// No command that reaches the motors ever leaves the range, whatever was asked.
        #[test]
        fn no_command_exceeds_the_limits(
            lo in -2.0f64..1.0, width in 0.0f64..2.0,
            asks in proptest::collection::vec(
                proptest::collection::vec(prop_oneof![-1e6f64..1e6, Just(f64::NAN), Just(f64::INFINITY)], 4), 1..20)
        ) {
            let hi = lo + width;
            let bus = Recording { ids: vec![1, 2, 3, 4], sent: vec![] };
            let mut limited = CurrentLimiter::new(bus, lo, hi).expect("valid");
            for ask in &asks {
                let r = limited.command_currents(ask);
                prop_assert_eq!(r.is_err(), ask.iter().any(|a| !a.is_finite()));
            }
            for sent in &limited.inner().sent {
                prop_assert!(sent.iter().all(|&a| lo <= a && a <= hi), "{sent:?} outside [{lo}, {hi}]");
            }
            // A record of what was sent says what reached the bus.
            for ask in asks.iter().filter(|a| a.iter().all(|x| x.is_finite())) {
                limited.command_currents(ask).expect("finite");
                let last = limited.inner().sent.last().expect("sent").clone();
                for (k, &a) in ask.iter().enumerate() {
                    prop_assert_eq!(limited.sent_current(k, a), last[k]);
                }
            }
        }
    }

    #[test]
    fn wrong_count_and_bad_range_are_refused() {
        let bus = Recording {
            ids: vec![1, 2],
            sent: vec![],
        };
        assert!(
            CurrentLimiter::new(
                Recording {
                    ids: vec![],
                    sent: vec![]
                },
                1.0,
                0.0
            )
            .is_err()
        );
        let mut limited = CurrentLimiter::new(bus, 0.0, 1.0).expect("valid");
        let e = limited
            .command_currents(&[0.1])
            .expect_err("one current for two motors");
        assert_eq!(e.kind, DeviceErrorKind::Request);
        assert!(limited.inner().sent.is_empty());
    }
}
