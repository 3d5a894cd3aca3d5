//! The closed loop: plant + proportional valve + sensors + controller +
//! reference, stepped one 20 us control tick at a time with no heap
//! allocation per tick. Cloning a [`ClosedLoop`] snapshots it completely
//! (plant, valve, controller, noise stream, metrics); assigning the clone back
//! restores it.

use serde::{Deserialize, Serialize};

use crate::closed_loop::metrics::{CycleAccumulator, CycleMetrics, ValveEventSpec};
use crate::control::{AnyController, Controller};
use crate::error::{count_range, require_finite, Error, Result};
use crate::physics::ode::{Method, OdeSystem};
use crate::physics::params::Params;
use crate::physics::plant::{
    project_onto_stops, HeldSubsteps, Model, PlantOverSubstep, PlantState, SpoolOverSubstep, MAX_PIECE_BOUNDS,
    STATE_DIM,
};
use crate::physics::sensors::{Readings, SensorConfig, Sensors};
use crate::physics::valve::ProportionalValve;
use crate::reference::{deg_per_second, CycleAt, LiftSchedule};

/// Substeps per control tick of the default integrator (RK4); chosen by the
/// accuracy comparison in `tests/integrator_accuracy.rs` (docs/performance.md).
pub const DEFAULT_SUBSTEPS: usize = 8;
/// The most substeps per control tick (the accuracy reference of
/// `tests/integrator_accuracy.rs` uses 256).
pub const MAX_SUBSTEPS: usize = 1024;

/// How the loop is simulated.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Integration method for the plant.
    pub method: Method,
    /// Integration substeps per control tick, in [1, [`MAX_SUBSTEPS`]].
    pub substeps: usize,
    /// Seed of the sensor-noise stream, its only use. Also read as `seed`, so
    /// that configurations and snapshots written with that name read the same.
    #[serde(alias = "seed")]
    pub noise_seed: u64,
    pub sensors: SensorConfig,
    /// Integrate substeps in which the valve stays on its seat with the
    /// cheaper held-valve step (docs/performance.md, Integrator); off, every substep
    /// integrates the full plant.
    pub held_shortcut: bool,
    /// The valve-event spec each cycle's metrics are judged by.
    pub spec: ValveEventSpec,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            method: Method::Rk4,
            substeps: DEFAULT_SUBSTEPS,
            noise_seed: 0,
            sensors: SensorConfig::default(),
            held_shortcut: true,
            spec: ValveEventSpec::default(),
        }
    }
}

/// What one tick produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickReport {
    /// Time at the end of the tick \[s\].
    pub time: f64,
    /// True plant state at the end of the tick.
    pub state: PlantState,
    /// Spool position at the end of the tick \[valve units\].
    pub spool: f64,
    /// Untuned reference x_1d at the end of the tick \[m\].
    pub reference: f64,
    /// Sensor readings the controller used (start of the tick).
    pub readings: Readings,
    /// The baseline controller's command and the applied command (with the
    /// residual, clipped to the valve range) \[valve units\].
    pub baseline_command: f64,
    pub command: f64,
    /// Landing speed if the valve reached its seat in this tick \[m/s\].
    pub landing: Option<f64>,
    /// The metrics of the engine cycle that ended with this tick.
    pub completed_cycle: Option<CycleMetrics>,
}

/// What a tick's start decided: the readings and the commands.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct TickStart {
    readings: Readings,
    baseline: f64,
    command: f64,
}

/// What a tick's substeps share: the held-valve weights and the hardest landing so far.
#[derive(Default, Clone)]
pub(crate) struct TickProgress {
    held: HeldSubsteps,
    landing: Option<f64>,
}

impl TickProgress {
    fn land(&mut self, speed: f64) {
        self.landing = Some(self.landing.map_or(speed, |w| w.max(speed)));
    }
}

/// A substep after [`ClosedLoop::prepare_substep`].
pub(crate) enum Substep {
    /// Taken (the valve stayed on its seat): the state at its end.
    Done(PlantState),
    /// The full plant still to integrate over these pieces.
    Integrate(Pieces),
}

/// The spool's motion over a substep and the smooth pieces between its kinks.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Pieces {
    pub(crate) motion: SpoolOverSubstep,
    bounds: [f64; MAX_PIECE_BOUNDS],
    count: usize,
}

impl Pieces {
    /// Whether the substep is one smooth piece (no spool stop or dead-band
    /// edge inside it).
    pub(crate) fn is_whole(&self) -> bool {
        self.count == 2
    }
}

/// The closed-loop simulation, generic over the controller: the shipped
/// ones ([`AnyController`], the default) or any type implementing
/// [`Controller`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ClosedLoop<C: Controller = AnyController> {
    /// The plant's true parameters (the controller holds its nominal set).
    pub(crate) model: Model,
    config: SimConfig,
    schedule: LiftSchedule,
    controller: C,
    pub(crate) state: PlantState,
    pub(crate) valve: ProportionalValve,
    sensors: Sensors,
    tick: u64,
    dt: f64,
    cycle: CycleAccumulator,
    /// The numerical failure that stopped the loop: (tick, time \[s\], state).
    failure: Option<(u64, f64, String)>,
}

impl<C: Controller> ClosedLoop<C> {
    /// The loop as given, its controller not fitted: [`ClosedLoop::new`]
    /// (`closed_loop::lifted`) builds it and fits a norm-optimal ILC's model.
    pub(crate) fn assemble(params: Params, controller: C, schedule: LiftSchedule, config: SimConfig) -> Result<Self> {
        let model = Model::new(params)?;
        if !(1..=MAX_SUBSTEPS).contains(&config.substeps) {
            return Err(Error::InvalidInput {
                name: "substeps",
                value: config.substeps as f64,
                allowed: count_range(MAX_SUBSTEPS),
            });
        }
        Ok(Self {
            state: PlantState::at_rest(&params),
            valve: ProportionalValve::new(&params, config.substeps),
            sensors: Sensors::new(config.sensors, config.noise_seed)?,
            dt: params.control_period(),
            cycle: CycleAccumulator::new(schedule.cycle_at(0.0)),
            tick: 0,
            failure: None,
            model,
            config,
            schedule,
            controller,
        })
    }

    /// Back to the start: plant at rest, controller reset, noise reseeded.
    pub fn reset(&mut self, noise_seed: u64) {
        self.state = PlantState::at_rest(self.model.params());
        self.valve = ProportionalValve::new(self.model.params(), self.config.substeps);
        self.sensors.reseed(noise_seed);
        self.controller.reset();
        self.tick = 0;
        self.cycle = CycleAccumulator::new(self.schedule.cycle_at(0.0));
        self.failure = None;
    }

    pub fn params(&self) -> &Params {
        self.model.params()
    }
    pub fn config(&self) -> &SimConfig {
        &self.config
    }
    pub fn schedule(&self) -> &LiftSchedule {
        &self.schedule
    }
    pub fn state(&self) -> &PlantState {
        &self.state
    }
    pub fn spool(&self) -> f64 {
        self.valve.spool
    }
    pub fn controller(&self) -> &C {
        &self.controller
    }
    /// For changing gains between ticks.
    pub fn controller_mut(&mut self) -> &mut C {
        &mut self.controller
    }
    pub fn time(&self) -> f64 {
        self.tick as f64 * self.dt
    }
    /// The time since the reference of the current cycle returned to 0 \[s\];
    /// None before it has.
    pub fn reference_closed_s(&self) -> Option<f64> {
        self.cycle.reference_closed_at().map(|closed| self.time() - closed)
    }

    /// [`Self::reference_closed_s`] in crank angle \[deg CA\].
    pub fn late_closing_deg(&self) -> Option<f64> {
        let rpm = self.cycle.cycle().spec.rpm;
        self.reference_closed_s().map(|closed_s| closed_s * deg_per_second(rpm))
    }

    /// The engine cycle of the current time, as the cycle metrics track it.
    pub fn current_cycle(&self) -> &CycleAt {
        self.cycle.cycle()
    }

    /// The crank angle of one control tick in the current cycle \[deg CA\].
    pub fn tick_deg(&self) -> f64 {
        self.dt * deg_per_second(self.cycle.cycle().spec.rpm)
    }

    pub fn ticks(&self) -> u64 {
        self.tick
    }

    /// One control tick with `residual` added to the baseline command. After
    /// a numerical failure every further tick returns the same error.
    pub fn tick(&mut self, residual: f64) -> Result<TickReport> {
        let (start, mut progress) = self.begin_tick(residual)?;
        for _ in 0..self.config.substeps {
            let after = match self.prepare_substep(&mut progress) {
                Substep::Done(after) => after,
                Substep::Integrate(pieces) => self.integrate_pieces(&pieces, &mut progress),
            };
            self.complete_substep(after, &mut progress);
        }
        self.finish_tick(start, &progress)
    }

    /// The tick's start: the readings, the controller's command and the valve's.
    pub(crate) fn begin_tick(&mut self, residual: f64) -> Result<(TickStart, TickProgress)> {
        if let Some((tick, time, state)) = &self.failure {
            return Err(Error::NumericalFailure { tick: *tick, time: *time, state: state.clone() });
        }
        require_finite("residual", residual)?;
        let t = self.time();
        let readings = self.sensors.sample(&self.state, self.valve.spool);
        let baseline = self.controller.command(t, &readings, &self.schedule);
        let command = (baseline + residual).clamp(-self.model.params().spool_limit, self.model.params().spool_limit);
        if !command.is_finite() {
            let state = format!("controller returned a non-finite command {baseline} from readings {readings:?}");
            return Err(self.fail(state));
        }
        self.controller.applied(command);
        self.valve.push_command(command);
        Ok((TickStart { readings, baseline, command }, TickProgress::default()))
    }

    /// The substep's length \[s\].
    #[inline(always)]
    pub(crate) fn substep_length(&self) -> f64 {
        self.dt / self.config.substeps as f64
    }

    /// Moves the valve over the next substep and takes the substep if the
    /// held-valve shortcut applies; otherwise says what to integrate.
    #[inline(always)]
    pub(crate) fn prepare_substep(&mut self, progress: &mut TickProgress) -> Substep {
        let h = self.substep_length();
        let motion = SpoolOverSubstep::new(0.0, h, self.valve.advance_substep());
        let ode = PlantOverSubstep::new(&self.model, motion);
        let mut bounds = [0.0; MAX_PIECE_BOUNDS];
        let count = ode.smooth_pieces(&mut bounds);
        if self.config.held_shortcut {
            let held = ode.held_on_seat(&self.state, &bounds[..count], h, self.config.method, &mut progress.held);
            if let Some(after) = held {
                return Substep::Done(after);
            }
        }
        Substep::Integrate(Pieces { motion, bounds, count })
    }

    /// The full plant over the substep's smooth pieces, by the loop's method.
    #[inline(always)]
    pub(crate) fn integrate_pieces(&self, pieces: &Pieces, progress: &mut TickProgress) -> PlantState {
        let h = self.substep_length();
        let method = self.config.method;
        let ode = PlantOverSubstep::new(&self.model, pieces.motion);
        let mut x = self.state.to_array();
        for w in pieces.bounds[..pieces.count].windows(2) {
            let (t0, dt) = (w[0] * h, (w[1] - w[0]) * h);
            let next = method.step(&ode, t0, &x, dt);
            x = self.settle_piece(&ode, t0, &x, dt, next, progress);
        }
        PlantState::from_array(&x)
    }

    /// A piece's end as the method gave it, unless the Rosenbrock method
    /// stepped through the seat: then its contact is located
    /// ([`step_through_seat`]) and the landing recorded.
    #[inline(always)]
    pub(crate) fn settle_piece(
        &self,
        ode: &PlantOverSubstep<'_>,
        t0: f64,
        x: &[f64; STATE_DIM],
        dt: f64,
        next: [f64; STATE_DIM],
        progress: &mut TickProgress,
    ) -> [f64; STATE_DIM] {
        let method = self.config.method;
        if method == Method::Ros2 && x[0] > 0.0 && next[0] < 0.0 {
            let (x_end, v) = step_through_seat(ode, method, t0, x, dt, &next);
            progress.land(v);
            x_end
        } else {
            next
        }
    }

    /// The substep's end state, put back on the stops.
    #[inline(always)]
    pub(crate) fn complete_substep(&mut self, mut after: PlantState, progress: &mut TickProgress) {
        if let Some(v) = project_onto_stops(&self.state, &mut after, self.model.params()) {
            progress.land(v);
        }
        self.state = after;
    }

    /// The tick's end: the failure check, the clock, the cycle's metrics.
    pub(crate) fn finish_tick(&mut self, start: TickStart, progress: &TickProgress) -> Result<TickReport> {
        if !self.state.is_finite() {
            return Err(self.fail(format!("non-finite plant state {:?}", self.state)));
        }
        let TickStart { readings, baseline, command } = start;
        let landing = progress.landing;
        self.tick += 1;
        let t_end = self.time();
        let cycle = self.schedule.cycle_at(t_end);
        let completed_cycle = if cycle.index != self.cycle.cycle().index {
            let finished = self.cycle.finish(&self.config.spec);
            self.cycle = CycleAccumulator::new(cycle);
            Some(finished)
        } else {
            None
        };
        let reference = cycle.sample(t_end).lift;
        self.cycle.observe(t_end, self.state.lift, reference, command, landing);
        Ok(TickReport {
            time: t_end,
            state: self.state,
            spool: self.valve.spool,
            reference,
            readings,
            baseline_command: baseline,
            command,
            landing,
            completed_cycle,
        })
    }

    /// Stops the loop: this and every further tick report the failure.
    fn fail(&mut self, state: String) -> Error {
        self.failure = Some((self.tick, self.time(), state.clone()));
        Error::NumericalFailure { tick: self.tick, time: self.time(), state }
    }

    /// Runs `ticks` ticks without residual, optionally recording, and returns
    /// the metrics of the cycles that completed.
    pub fn run(&mut self, ticks: u64, mut recorder: Option<&mut Trajectory>) -> Result<Vec<CycleMetrics>> {
        let mut completed = Vec::new();
        for _ in 0..ticks {
            let report = self.tick(0.0)?;
            if let Some(rec) = recorder.as_deref_mut() {
                rec.record(&report);
            }
            completed.extend(report.completed_cycle);
        }
        Ok(completed)
    }

    /// Runs until `cycles` more engine cycles have completed.
    pub fn run_cycles(&mut self, cycles: u64, recorder: Option<&mut Trajectory>) -> Result<Vec<CycleMetrics>> {
        self.run(self.ticks_for_cycles(cycles), recorder)
    }

    /// The ticks [`Self::run_cycles`] runs for `cycles` more engine cycles:
    /// up to the first tick of the cycle after them, whose end closes the last.
    pub fn ticks_for_cycles(&self, cycles: u64) -> u64 {
        let current = self.schedule.cycle_at(self.time()).index;
        let end = self.schedule.cycle_start(current + cycles);
        ((end - self.time()) / self.dt).round() as u64 + 1
    }
}

/// Recorded trajectories, one sample every `every` ticks. Reserve capacity
/// with [`Trajectory::with_capacity`] to keep the loop allocation-free.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Trajectory {
    pub every: u64,
    seen: u64,
    pub time: Vec<f64>,
    pub lift: Vec<f64>,
    pub velocity: Vec<f64>,
    pub p_b: Vec<f64>,
    pub p_c: Vec<f64>,
    pub p_d: Vec<f64>,
    pub spool: Vec<f64>,
    pub reference: Vec<f64>,
    pub command: Vec<f64>,
    pub baseline_command: Vec<f64>,
}

impl Trajectory {
    /// The names of the recorded channels, in the order of [`Self::into_channels`].
    pub const CHANNEL_NAMES: [&'static str; 10] =
        ["time", "lift", "velocity", "p_b", "p_c", "p_d", "spool", "reference", "command", "baseline_command"];

    /// The recorded channels with their names ([`Self::CHANNEL_NAMES`]).
    pub fn into_channels(self) -> [(&'static str, Vec<f64>); 10] {
        let channels = [
            self.time,
            self.lift,
            self.velocity,
            self.p_b,
            self.p_c,
            self.p_d,
            self.spool,
            self.reference,
            self.command,
            self.baseline_command,
        ];
        let mut names = Self::CHANNEL_NAMES.into_iter();
        channels.map(|values| (names.next().expect("one name per channel"), values))
    }

    pub fn with_capacity(samples: usize, every: u64) -> Self {
        let v = || Vec::with_capacity(samples);
        Self {
            every: every.max(1),
            seen: 0,
            time: v(),
            lift: v(),
            velocity: v(),
            p_b: v(),
            p_c: v(),
            p_d: v(),
            spool: v(),
            reference: v(),
            command: v(),
            baseline_command: v(),
        }
    }

    pub fn len(&self) -> usize {
        self.time.len()
    }

    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }

    pub fn record(&mut self, r: &TickReport) {
        self.seen += 1;
        if (self.seen - 1) % self.every != 0 {
            return;
        }
        self.time.push(r.time);
        self.lift.push(r.state.lift);
        self.velocity.push(r.state.velocity);
        self.p_b.push(r.state.p_b);
        self.p_c.push(r.state.p_c);
        self.p_d.push(r.state.p_d);
        self.spool.push(r.spool);
        self.reference.push(r.reference);
        self.command.push(r.command);
        self.baseline_command.push(r.baseline_command);
    }
}

/// A step of `method` from lift `x[0] > 0` that ended below the seat
/// (`through`): the step is cut at the contact, found by the secant method
/// on the lift, the valve lands there (the seat is inelastic: its velocity
/// becomes 0, eq. 1's seat reaction then holds it), and the rest of the step
/// is integrated from the seated state. Projecting the step's end back onto
/// the seat instead is first order in h, which the second-order Rosenbrock
/// method cannot afford on P_C at 2-3 substeps. Returns the state at the
/// step's end and the landing speed \[m/s, positive\].
pub(crate) fn step_through_seat<S: OdeSystem<STATE_DIM>>(
    ode: &S,
    method: Method,
    t0: f64,
    x: &[f64; STATE_DIM],
    h: f64,
    through: &[f64; STATE_DIM],
) -> ([f64; STATE_DIM], f64) {
    let (mut low, mut high) = (0.0, 1.0);
    let (mut lift_low, mut lift_high) = (x[0], through[0]);
    let mut contact = *through;
    let mut fraction = 1.0;
    for _ in 0..CONTACT_ITERATIONS {
        fraction = (low + (high - low) * lift_low / (lift_low - lift_high)).clamp(low, high);
        contact = method.step(ode, t0, x, fraction * h);
        if contact[0].abs() <= CONTACT_TOLERANCE {
            break;
        }
        if contact[0] > 0.0 {
            (low, lift_low) = (fraction, contact[0]);
        } else {
            (high, lift_high) = (fraction, contact[0]);
        }
    }
    let landing = (-contact[1]).max(0.0);
    contact[0] = 0.0;
    contact[1] = contact[1].max(0.0);
    let rest = (1.0 - fraction) * h;
    let end = if rest > 0.0 { method.step(ode, t0 + fraction * h, &contact, rest) } else { contact };
    (end, landing)
}

/// The secant iterations of [`step_through_seat`], and the lift it accepts as
/// the contact \[m\] (a nanometre: far below the 20 um seated threshold).
const CONTACT_ITERATIONS: usize = 6;
const CONTACT_TOLERANCE: f64 = 1e-9;
