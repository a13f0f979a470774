//! The time-domain simulator: owns the string, the state and the scratch buffers.

use super::error::Result;
use super::health::{check_energy, check_state};
use super::integrator::{StepPlan, plan_step};
use super::loads::{ExternalLoads, InterfaceLoads};
use super::params::IntegrationParams;
use super::state::{DOF_PER_SEGMENT, Forces, StringState};
use super::string::{DrillString, Energy};

/// Time-domain simulator of one [`DrillString`].
///
/// Each [`Simulator::step`]: 1. kick with the stored acceleration, 2. drift positions, 3. evaluate external loads
/// (the caller's [`ExternalLoads`]) and internal/environmental forces at the new positions, 4. kick,
/// 5. health check (non-finite, speed limits), 6. `ExternalLoads::accept` with the completed state.
#[derive(Debug, Clone)]
pub struct Simulator {
    string: DrillString,
    params: IntegrationParams,
    state: StringState,
    plan: StepPlan,
    inv_mass: Vec<f64>,
    acc: Vec<f64>,
    forces: Forces,
    acc_valid: bool,
    steps: u64,
    t0: f64,
}

impl Simulator {
    /// New simulator starting from the reference configuration at rest (t = 0).
    pub fn new(string: DrillString, params: IntegrationParams) -> Result<Self> {
        params.check()?;
        let plan = plan_step(&string, &params);
        let n = string.n_segments();
        let mut inv_mass = vec![0.0; DOF_PER_SEGMENT * n];
        for (i, s) in string.segments.iter().enumerate() {
            let o = DOF_PER_SEGMENT * i;
            inv_mass[o] = 1.0 / s.mass;
            inv_mass[o + 1] = 1.0 / s.mass;
            inv_mass[o + 2] = 1.0 / s.mass;
            inv_mass[o + 3] = 1.0 / s.transverse_inertia;
            inv_mass[o + 4] = 1.0 / s.transverse_inertia;
            inv_mass[o + 5] = 1.0 / s.polar_inertia;
        }
        Ok(Self {
            state: string.zero_state(),
            string,
            params,
            plan,
            inv_mass,
            acc: vec![0.0; DOF_PER_SEGMENT * n],
            forces: Forces::zeros(n),
            acc_valid: false,
            steps: 0,
            t0: 0.0,
        })
    }

    /// Replace the state (its size must match the string).
    pub fn set_state(&mut self, state: StringState) -> Result<()> {
        if state.q.len() != self.state.q.len() || state.v.len() != self.state.v.len() {
            return Err(super::error::PhysicsError::OutOfRange {
                what: "state dof",
                index: state.q.len(),
                len: self.state.q.len(),
            });
        }
        check_state(&state, &self.params)?;
        self.t0 = state.t;
        self.steps = 0;
        self.state = state;
        self.acc_valid = false;
        Ok(())
    }

    /// Current state.
    pub fn state(&self) -> &StringState {
        &self.state
    }
    /// The string model.
    pub fn string(&self) -> &DrillString {
        &self.string
    }
    /// The integration parameters.
    pub fn params(&self) -> &IntegrationParams {
        &self.params
    }
    /// Step plan (h, steps per sample, ω_max bound).
    pub fn plan(&self) -> StepPlan {
        self.plan
    }
    /// Integration step h (s).
    pub fn dt(&self) -> f64 {
        self.plan.dt
    }
    /// Current time (s).
    pub fn time(&self) -> f64 {
        self.state.t
    }
    /// Internal loads at interface `i` (0 = top boundary, n = bottom boundary).
    pub fn interface_loads(&self, i: usize) -> Result<InterfaceLoads> {
        self.string.interface_loads(&self.state, i)
    }
    /// Mechanical energy of the current state.
    pub fn energy(&self) -> Energy {
        self.string.energy(&self.state)
    }
    /// Generalised forces of the last evaluation (internal + external), 6 per segment.
    pub fn last_forces(&self) -> &Forces {
        &self.forces
    }

    fn eval_acc<L: ExternalLoads + ?Sized>(&mut self, loads: &mut L) {
        self.forces.clear();
        loads.apply(self.state.t, &self.state, &mut self.forces);
        self.string.accumulate_forces_with(
            self.state.t,
            &self.state.q,
            &self.state.v,
            self.params.gyroscopic,
            if self.params.implicit_friction { self.plan.dt } else { 0.0 },
            self.params.stick_friction.then_some(self.plan.dt),
            &mut self.forces.f,
        );
        for ((a, f), im) in self.acc.iter_mut().zip(&self.forces.f).zip(&self.inv_mass) {
            *a = f * im;
        }
    }

    /// Advance one step h with external loads `loads`.
    pub fn step<L: ExternalLoads + ?Sized>(&mut self, loads: &mut L) -> Result<()> {
        if !self.acc_valid {
            self.eval_acc(loads);
            self.acc_valid = true;
        }
        let h = self.plan.dt;
        let hh = 0.5 * h;
        for ((q, v), a) in self.state.q.iter_mut().zip(self.state.v.iter_mut()).zip(&self.acc) {
            *v += hh * a;
            *q += h * *v;
        }
        self.steps += 1;
        self.state.t = self.t0 + self.steps as f64 * h;
        self.eval_acc(loads);
        for (v, a) in self.state.v.iter_mut().zip(&self.acc) {
            *v += hh * a;
        }
        check_state(&self.state, &self.params)?;
        loads.accept(&self.state);
        Ok(())
    }

    /// Advance by (at least) `duration` seconds in whole steps.
    pub fn advance<L: ExternalLoads + ?Sized>(&mut self, duration: f64, loads: &mut L) -> Result<()> {
        let n = (duration / self.plan.dt - 1e-9).ceil().max(0.0) as u64;
        for _ in 0..n {
            self.step(loads)?;
        }
        Ok(())
    }

    /// Simulate `duration` seconds, calling `on_sample` with the simulator at every output time
    /// (multiples of `1/output_rate` after the start, the start itself excluded). Returns the number of samples.
    /// Energy is checked against `max_energy` at each sample.
    pub fn simulate<L, S>(&mut self, duration: f64, loads: &mut L, mut on_sample: S) -> Result<usize>
    where
        L: ExternalLoads + ?Sized,
        S: FnMut(&Simulator),
    {
        let n_samples = (duration * self.params.output_rate - 1e-9).ceil().max(0.0) as usize;
        let masses: Vec<f64> = self.string.segments.iter().map(|s| s.mass).collect();
        for _ in 0..n_samples {
            for _ in 0..self.plan.steps_per_sample {
                self.step(loads)?;
            }
            if self.params.max_energy.is_some() {
                check_energy(self.energy().total(), &self.state, &masses, &self.params)?;
            }
            on_sample(self);
        }
        Ok(n_samples)
    }
}
