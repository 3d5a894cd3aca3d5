//! Decoding arbitrary bytes into the inputs of a case, as a fuzz target would.

use super::*;

/// Reads numbers from the fuzz input; past its end every byte is 0.
pub struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    /// A reader from the start of `bytes`.
    pub fn new(bytes: &'a [u8]) -> Self {
        Self { bytes, pos: 0 }
    }

    pub fn u8(&mut self) -> u8 {
        let b = self.bytes.get(self.pos).copied().unwrap_or(0);
        self.pos += 1;
        b
    }
    pub fn u16(&mut self) -> u16 {
        u16::from_le_bytes([self.u8(), self.u8()])
    }
    pub fn u64(&mut self) -> u64 {
        u64::from_le_bytes(std::array::from_fn(|_| self.u8()))
    }
    pub fn bit(&mut self) -> bool {
        self.u8() & 1 == 1
    }
    /// Uniform in [0, 1].
    pub fn unit(&mut self) -> f64 {
        f64::from(self.u16()) / f64::from(u16::MAX)
    }
    pub fn pick<T: Copy>(&mut self, items: &[T]) -> T {
        items[usize::from(self.u8()) % items.len()]
    }
    /// Any 64-bit pattern: NaN, infinities, subnormals, huge and tiny values.
    pub fn raw(&mut self) -> f64 {
        f64::from_bits(self.u64())
    }
    /// Mostly in [lo, hi], sometimes any value.
    pub fn number(&mut self, lo: f64, hi: f64) -> f64 {
        match self.u8() % 16 {
            0 => self.raw(),
            1 => lo,
            2 => hi,
            _ => lo + (hi - lo) * self.unit(),
        }
    }
}

/// A value in [min, max]: log-uniform over wide positive (or negative) ranges.
pub fn within(min: f64, max: f64, u: f64) -> f64 {
    if min > 0.0 && max / min > 1e3 {
        (min.ln() + u * (max.ln() - min.ln())).exp().clamp(min, max)
    } else if max < 0.0 && min / max > 1e3 {
        -within(-max, -min, 1.0 - u)
    } else if min == 0.0 && u < 0.5 {
        within(max * 1e-6, max, 2.0 * u)
    } else {
        min + u * (max - min)
    }
}

pub fn field_value(r: &mut Reader, info: &FieldInfo) -> f64 {
    let (min, max) = (info.rule.min, info.rule.max);
    match r.u8() % 16 {
        0 => info.default,
        1 => r.raw(),
        2 => min,
        3 => max,
        4 => min.next_down(),
        5 => max.next_up(),
        6..=13 => within(min, max, r.unit()),
        _ => info.default * (0.25 + 3.75 * r.unit()),
    }
}

/// A parameter set: a shipped valve file with a few fields changed, or every field drawn.
pub fn decode_params(r: &mut Reader) -> Params {
    let base = match r.u8() % 6 {
        i @ 0..=3 => Params::preset(VALVE_PRESETS[usize::from(i)].0).expect("shipped valve files are valid"),
        _ => Params::default(),
    };
    let mut p = base;
    match r.u8() % 8 {
        0..=5 => {
            for _ in 0..r.u8() % 8 {
                let info = &FIELDS[usize::from(r.u8()) % FIELDS.len()];
                p.set(info.name, field_value(r, info)).unwrap();
            }
        }
        6 => {
            for info in FIELDS {
                if r.bit() {
                    p.set(info.name, within(info.rule.min, info.rule.max, r.unit())).unwrap();
                }
            }
        }
        _ => {
            for info in FIELDS {
                p.set(info.name, field_value(r, info)).unwrap();
            }
        }
    }
    p
}

pub fn decode_kind(r: &mut Reader) -> ControllerKind {
    r.pick(&[
        ControllerKind::Bif,
        ControllerKind::NoBif,
        ControllerKind::Pid,
        ControllerKind::BifIlc,
        ControllerKind::None,
    ])
}

pub fn decode_substeps(r: &mut Reader) -> usize {
    match r.u8() % 32 {
        0 => 0,
        1 => MAX_SUBSTEPS + 1,
        2 => usize::from(r.u16()) % MAX_SUBSTEPS + 1,
        3 => MAX_SUBSTEPS,
        _ => 1 + usize::from(r.u8() % 12),
    }
}

pub fn decode_sensors(r: &mut Reader) -> SensorConfig {
    if r.u8() % 4 != 0 {
        return SensorConfig::default();
    }
    let mut channel = |scale: f64| Channel { noise_std: r.number(0.0, scale), quantum: r.number(0.0, scale) };
    SensorConfig { lift: channel(1e-5), p_b: channel(1e4), p_c: channel(1e4), p_d: channel(1e4), spool: channel(0.05) }
}

/// The estimator and seat logic: usually the defaults, sometimes any kind
/// with settings mostly in range.
pub fn decode_options(r: &mut Reader) -> ControllerOptions {
    if r.u8() % 2 == 0 {
        return ControllerOptions::default();
    }
    let estimator = EstimatorConfig {
        kind: r.pick(&EstimatorKind::ALL),
        cutoff_hz: r.number(1.0, 25_000.0),
        pressure_correction: r.number(0.0, 1e6),
    };
    ControllerOptions { estimator, seat_logic: r.bit(), ..ControllerOptions::default() }
}

pub fn decode_rpm(r: &mut Reader) -> f64 {
    match r.u8() % 8 {
        0 => r.raw(),
        1 => RPM_RANGE[0],
        2 => RPM_RANGE[1],
        3..=5 => within(RPM_RANGE[0], RPM_RANGE[1], r.unit()),
        _ => 1200.0,
    }
}

pub fn decode_cycle(r: &mut Reader) -> CycleSpec {
    let mut spec = CycleSpec::paper(decode_rpm(r), r.number(1e-3, 0.016));
    if r.u8() % 4 == 0 {
        spec.duration_deg = r.number(100.0, 400.0);
        spec.ramp_deg = r.number(10.0, 120.0);
        spec.open_angle_deg = r.number(0.0, 300.0);
    }
    spec
}

pub fn decode_scenario(r: &mut Reader) -> Scenario {
    match r.u8() % 8 {
        0..=2 => Scenario::Steady { rpm: decode_rpm(r), lift_mm: r.number(1.0, 16.0) },
        3 => Scenario::random(),
        4 => Scenario::Random {
            rpm: [decode_rpm(r), decode_rpm(r)],
            lift_mm: [r.number(1.0, 16.0), r.number(1.0, 16.0)],
            duration_deg: [r.number(160.0, 400.0), r.number(160.0, 400.0)],
        },
        5 => Scenario::TransientLift,
        6 => Scenario::TransientSpeed,
        _ => {
            let n = if r.u8() == 255 { MAX_SCHEDULE_CYCLES + 1 } else { 1 + usize::from(r.u8() % 6) };
            Scenario::Schedule { cycles: (0..n).map(|_| decode_cycle(r)).collect() }
        }
    }
}

/// A valve command of the closed loop (or residual on top of a baseline).
pub fn decode_command(r: &mut Reader) -> f64 {
    match r.u8() % 16 {
        0 => r.raw(),
        1 => r.pick(&[f64::NAN, f64::INFINITY, f64::NEG_INFINITY, f64::MAX, -f64::MAX, 1e3, -1e3]),
        _ => -12.0 + 24.0 * r.unit(),
    }
}

pub fn decode_action(r: &mut Reader) -> f64 {
    match r.u8() % 32 {
        0 => r.raw(),
        1 => r.pick(&[f64::NAN, f64::INFINITY, -1e300, 1e300]),
        _ => -1.5 + 3.0 * r.unit(),
    }
}
