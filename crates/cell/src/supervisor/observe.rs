//! The supervisor's bookkeeping between cycles: what a check needs from the last cycle (the
//! end-effector's speed from successive poses, the wrench's rate, the refused-sample counters'
//! rise, the raw sensor sequence's gaps), kept here so that it is tested without shared memory.
//! The process hands each topic's newest message to an [`Observer`], which calls the core's
//! checks.

use dq::UnitDualQuat;

use super::{SupervisorCore, Watched};

/// The angle (rad) of the rotation from `a` to `b`, the double cover folded (`r` and `-r` are
/// one rotation).
#[must_use]
pub fn rotation_angle(a: &UnitDualQuat, b: &UnitDualQuat) -> f64 {
    let phi = (a.rotation().inverse() * b.rotation()).angle();
    phi.min(2.0 * core::f64::consts::PI - phi).abs()
}

/// The gap rule of a sensor's sequence read in batches off a bounded buffer: a jump inside a
/// batch is samples the sensor lost; a jump between the last batch's last sample and this one's
/// first is too, unless this batch filled the buffer (then the buffer may have overflowed, and
/// the loss is the reader's own, not the sensor's).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SequenceGaps {
    last: Option<u64>,
    boundary: u64,
    missing: u64,
    batch: usize,
}

impl SequenceGaps {
    /// A new batch.
    pub fn begin(&mut self) {
        self.boundary = 0;
        self.missing = 0;
        self.batch = 0;
    }

    /// The next sample's sequence.
    pub fn sample(&mut self, sequence: u64) {
        if let Some(l) = self.last
            && sequence > l + 1
        {
            if self.batch == 0 {
                self.boundary = sequence - l - 1;
            } else {
                self.missing += sequence - l - 1;
            }
        }
        self.batch += 1;
        self.last = Some(sequence);
    }

    /// The batch is read (`buffer`: the reader's buffer size): the samples the sensor lost.
    #[must_use]
    pub fn end(&mut self, buffer: usize) -> u64 {
        if self.batch < buffer {
            self.missing += self.boundary;
        }
        self.missing
    }
}

/// The supervisor's memory of the last cycle, feeding the core's checks.
#[derive(Clone, Debug)]
pub struct Observer {
    servo_period: f64,
    prev_state: Option<(u64, UnitDualQuat)>,
    prev_wrench: Option<(u64, [f64; 6])>,
    refused_before: Option<(u64, u32)>,
    /// The raw F/T samples' sequence.
    pub raw: SequenceGaps,
}

impl Observer {
    /// An observer of a cell whose servo runs every `servo_period` s (the robot state's and the
    /// wrench state's sequences count servo cycles).
    #[must_use]
    pub fn new(servo_period: f64) -> Observer {
        Observer {
            servo_period,
            prev_state: None,
            prev_wrench: None,
            refused_before: None,
            raw: SequenceGaps::default(),
        }
    }

    /// The robot's newest state (servo cycle `sequence`): its limits, then the end-effector's
    /// linear and angular speed from the last state's pose.
    pub fn state(
        &mut self,
        core: &mut SupervisorCore,
        sequence: u64,
        (q, qd, tau): (&[f64], &[f64], &[f64]),
        pose: &UnitDualQuat,
    ) {
        let p = pose.translation();
        core.check_state(q, qd, tau, &[p[0], p[1], p[2]]);
        if let Some((k0, x0)) = self.prev_state
            && sequence > k0
        {
            let dt = (sequence - k0) as f64 * self.servo_period;
            let v = (p - x0.translation()).norm() / dt;
            let w = rotation_angle(&x0, pose) / dt;
            core.check_cartesian_speed(v, w);
        }
        self.prev_state = Some((sequence, *pose));
    }

    /// The newest valid reference: how far the admittance has bent `x_d` into `x_c`.
    pub fn reference(&mut self, core: &mut SupervisorCore, x_c: &UnitDualQuat, x_d: &UnitDualQuat) {
        core.check_deviation(
            (x_c.translation() - x_d.translation()).norm(),
            rotation_angle(x_c, x_d),
        );
    }

    /// The newest wrench state (servo cycle `sequence`): the samples the pipeline refused since
    /// the last one (a non-finite one is a broken sensor), then, when `valid`, the compensated
    /// wrench's magnitude and its rate since the last valid one.
    pub fn wrench(
        &mut self,
        core: &mut SupervisorCore,
        sequence: u64,
        valid: bool,
        compensated: &[f64; 6],
        (invalid_samples, not_finite_samples): (u64, u32),
    ) {
        let (delta, nan) = self.refused_before.map_or((0, 0), |(b, nb)| {
            (
                invalid_samples.saturating_sub(b),
                not_finite_samples.saturating_sub(nb),
            )
        });
        if nan > 0 {
            core.not_finite(Watched::RawWrench as u32);
        }
        core.refused_samples(delta);
        self.refused_before = Some((invalid_samples, not_finite_samples));
        if valid {
            core.check_wrench(compensated);
            if let Some((k0, w0)) = self.prev_wrench
                && sequence > k0
            {
                let dt = (sequence - k0) as f64 * self.servo_period;
                core.check_wrench_rate(&w0, compensated, dt);
            }
            self.prev_wrench = Some((sequence, *compensated));
        }
    }
}
