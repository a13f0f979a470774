//! The digital twin of one run: a [`ScenarioSample`] wired into the [`physics`](crate::physics) mechanics.
//!
//! [`TwinLoads`] implements [`ExternalLoads`] and combines, every step:
//! - the top drive ([`TopDrive`]: PI speed loop + DC motor) as a torque on the top segment, whose
//!   [`TopDriveParams::output_inertia`] is added to the top element's polar inertia;
//! - the hoist ([`Hoist`]: lab platform or field hook load) as an axial force on the top segment;
//! - the bottom contact: a unilateral penalty spring between the bit face and a bottom profile (flat,
//!   the lab cam [`CamProfile`], or the field [`FormationExcitation`]); its force is the WOB;
//! - the bit–rock law ([`StribeckBit`]) as a resisting torque on the bit segment, driven by that WOB;
//! - a rotating mass imbalance ([`MassImbalance`]) on the whirl segment.
//!
//! [`Twin`] owns the simulator and the loads and records [`TwinRecord`]s (dense truth at the
//! simulator's output rate). Library code: no I/O.

use crate::physics::{
    AxialKind, DOF_SPIN, DOF_X, DOF_Y, DOF_Z, DrillString, ElementKind, ExternalLoads, Forces, IntegrationParams,
    InterfaceLoads, MassImbalance, PhysicsError, Simulator, StringSpec, StringState, TorsionKind, check_energy,
};

use super::bit_rock::StribeckBit;
use super::error::ScenarioError;
use super::excitation::{BottomProfile, CamProfile, FormationExcitation};
use super::hoist::{Hoist, HoistMode};
use super::spec::{Rig, ScenarioSample};
use super::top_drive::{TopDrive, TopDriveParams};

/// Why a twin could not be built or run.
#[derive(Debug, thiserror::Error)]
pub enum TwinError {
    /// The mechanics rejected the string or diverged (NaN, speed or energy limit).
    #[error("physics: {0}")]
    Physics(#[from] PhysicsError),
    /// A scenario-layer model rejected its parameters.
    #[error("scenario: {0}")]
    Scenario(#[from] ScenarioError),
    /// The string definition does not fit the twin (e.g. no bit element).
    #[error("string: {0}")]
    String(String),
}

/// The bottom the bit rests on.
#[derive(Debug, Clone)]
pub enum Bottom {
    /// Flat bottom (height 0).
    Flat,
    /// Lab rig cam profile.
    Cam(CamProfile),
    /// Field formation profile.
    Formation(FormationExcitation),
}

impl Bottom {
    fn contact_force(&self, angle: f64, omega: f64, elevation: f64, vel_up: f64, k: f64, c: f64) -> f64 {
        match self {
            Bottom::Flat => {
                CamProfile { lift: 0.0, ..CamProfile::lab_rig() }.contact_force(angle, omega, elevation, vel_up, k, c)
            }
            Bottom::Cam(p) => p.contact_force(angle, omega, elevation, vel_up, k, c),
            Bottom::Formation(p) => p.contact_force(angle, omega, elevation, vel_up, k, c),
        }
    }
}

/// Settings of the twin that are not part of a scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct TwinSettings {
    /// Effective bit radius for the friction torque (m); `None` = 2/3 of the bit's outer radius
    /// (uniform pressure on a flat face).
    pub bit_radius: Option<f64>,
    /// Bottom contact stiffness (N/m); `None` = the string's `bottom.axial_stiffness`, else 1e6.
    pub bottom_stiffness: Option<f64>,
    /// Damping ratio of the bottom contact on the bit mass (–).
    pub bottom_damping_ratio: f64,
    /// Formation roughness RMS as a fraction of the lobe amplitude (–).
    pub formation_roughness: f64,
    /// Top-drive parameters; `None` = [`TopDriveParams::lab_rig`] or [`TopDriveParams::field`] by rig.
    pub top_drive: Option<TopDriveParams>,
    /// Field hoist line stiffness (N/m).
    pub line_stiffness: f64,
    /// Field auto-driller gain (1/s) holding the hook load at W_b − WOB_set during the warm-up (see
    /// [`HoistMode`]); the brake is locked when recording starts.
    pub autodriller_rate: f64,
    /// Lab platform spring stiffness (N/m): soft, so the WOB is set by the spring compression.
    pub platform_stiffness: f64,
    /// Length (s) of the start-up settling phase at the beginning of the warm-up (see [`Settle`]); 0 = none.
    pub settle_s: f64,
    /// Natural frequency (rad/s) the settling dampers critically damp; about the lowest torsional mode.
    pub settle_omega_n: f64,
    /// Segment (0 = top) carrying the mass imbalance and whose lateral motion is the whirl truth;
    /// `None` = the lowest drill collar, else the segment above the bit. The thesis's §3.3 case
    /// study puts the imbalance on element 11 of 22.
    pub imbalance_segment: Option<usize>,
    /// Start from rest, the drive's integrators at zero, instead of spinning at the setpoint in
    /// steady state. A velocity-weakening bit can be bistable: steady rotation is then stable
    /// against small disturbances while a stick-slip limit cycle coexists, and a run started
    /// on the steady state never leaves it. A real rig starts from rest and passes through the
    /// sticking region on its way up, so it settles on the limit cycle where there is one;
    /// `calibrate` starts its runs that way to reproduce what the rig does.
    pub start_from_rest: bool,
}

impl Default for TwinSettings {
    fn default() -> Self {
        Self {
            bit_radius: None,
            bottom_stiffness: None,
            bottom_damping_ratio: 0.3,
            formation_roughness: 0.2,
            top_drive: None,
            line_stiffness: 1e6,
            autodriller_rate: 4.0,
            platform_stiffness: 2e4,
            settle_s: 0.5,
            settle_omega_n: 30.0,
            imbalance_segment: None,
            start_from_rest: false,
        }
    }
}

/// The external loads of one run (see the module docs).
#[derive(Debug, Clone)]
pub struct TwinLoads {
    /// Top drive (torque on segment 0).
    pub top_drive: TopDrive,
    /// Hoist (axial force on segment 0).
    pub hoist: Hoist,
    /// Bit–rock friction law at the bit segment.
    pub bit: StribeckBit,
    /// Largest bit-torque slope (N·m·s/rad) the explicit step integrates stably on the bit
    /// segment: |T_bit| ≤ this · |ω_bit| (0.5 J/h).
    pub max_bit_damping: f64,
    /// Bottom profile under the bit.
    pub bottom: Bottom,
    /// Bottom contact stiffness (N/m) and damping (N·s/m).
    pub bottom_stiffness: f64,
    /// Bottom contact damping (N·s/m).
    pub bottom_damping: f64,
    /// Rotating imbalance (segment, m_u·e), if any.
    pub imbalance: Option<MassImbalance>,
    /// Index of the bit segment.
    pub bit_segment: usize,
    /// WOB (N, compression positive) at the last force evaluation.
    pub wob: f64,
    /// Bit torque (N·m, resisting, signed like the bit speed) at the last force evaluation.
    pub bit_torque: f64,
    /// Cutting-torque ripple of the bit, if any.
    pub ripple: Option<TorqueRipple>,
    /// Start-up settling dampers, active until their end time.
    pub settle: Option<Settle>,
    t_prev: f64,
}

/// Periodic fluctuation of the bit torque with bit angle φ: T_b ← T_b (1 + a sin(n φ)). Models the
/// lab bit's cam flanks and cutter engagement (and heterogeneous rock in the field) as a torque that
/// varies `lobes` times per revolution; it forces torsional oscillation of the bit without the string
/// having to be unstable, which is what the low and medium stick-slip conditions are (SSI < 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueRipple {
    /// Relative amplitude a (–), 0 ≤ a < 1.
    pub amplitude: f64,
    /// Fluctuations per revolution n.
    pub lobes: u32,
}

/// Start-up settling: viscous dampers on every segment's spin (relative to the setpoint speed) and
/// axial velocity, critically damping the string's lowest modes, applied for the first part of the
/// warm-up. The run starts from an unstrained string spinning at the setpoint; without settling it
/// winds up under the bit torque (and the lab coupling shortens under twist and lifts the bit) in a
/// torsional transient that rings for seconds in the lightly damped rig and would pass for stick-slip.
/// The dampers vanish at equilibrium (every segment at the setpoint speed, no axial motion), so they
/// leave the operating point unchanged; genuine instabilities (stick-slip, whirl) grow from it once
/// they are released.
#[derive(Debug, Clone, PartialEq)]
pub struct Settle {
    /// Time (s) at which the dampers are released.
    pub until: f64,
    /// Spin speed (rad/s) the segments are damped towards.
    pub omega: f64,
    /// Spin damping per segment (N·m·s/rad).
    pub c_spin: Vec<f64>,
    /// Axial damping per segment (N·s/m).
    pub c_axial: Vec<f64>,
}

impl Settle {
    /// Dampers tuned to critically damp a mode of `omega_n` (rad/s) on each segment's own inertia.
    pub fn critical(string: &DrillString, until: f64, omega: f64, omega_n: f64) -> Self {
        let seg = string.segments();
        Self {
            until,
            omega,
            c_spin: seg.iter().map(|s| 2.0 * s.polar_inertia * omega_n).collect(),
            c_axial: seg.iter().map(|s| 2.0 * s.mass * omega_n).collect(),
        }
    }

    fn apply(&self, state: &StringState, forces: &mut Forces) {
        for (i, (cs, ca)) in self.c_spin.iter().zip(&self.c_axial).enumerate() {
            forces.add_torque(i, -cs * (state.vel(i, DOF_SPIN) - self.omega));
            forces.add(i, DOF_Z, -ca * state.vel(i, DOF_Z));
        }
    }
}

impl ExternalLoads for TwinLoads {
    fn apply(&mut self, t: f64, state: &StringState, forces: &mut Forces) {
        forces.add_torque(0, self.top_drive.torque(&self.top_drive.state));
        if let Some(settle) = &self.settle
            && t < settle.until
        {
            settle.apply(state, forces);
        }
        forces.add_force(0, [0.0, 0.0, self.hoist.top_force(state.pos(0, DOF_Z))]);
        let b = self.bit_segment;
        // z is downward positive; the bottom profile works with elevations (upward positive).
        let (angle, omega) = (state.pos(b, DOF_SPIN), state.vel(b, DOF_SPIN));
        let w = self.bottom.contact_force(
            angle,
            omega,
            -state.pos(b, DOF_Z),
            -state.vel(b, DOF_Z),
            self.bottom_stiffness,
            self.bottom_damping,
        );
        let mut tb =
            self.bit.torque(omega, w).clamp(-self.max_bit_damping * omega.abs(), self.max_bit_damping * omega.abs());
        if let Some(r) = &self.ripple {
            tb *= 1.0 + r.amplitude * (r.lobes as f64 * angle).sin();
        }
        forces.add_force(b, [0.0, 0.0, -w]);
        forces.add_torque(b, -tb);
        if let Some(m) = &mut self.imbalance {
            m.apply(t, state, forces);
        }
        self.wob = w;
        self.bit_torque = tb;
    }

    fn accept(&mut self, state: &StringState) {
        let dt = state.t - self.t_prev;
        if dt > 0.0 {
            self.top_drive.step(dt, state.vel(0, DOF_SPIN));
            self.hoist.step(dt, state.pos(0, DOF_Z));
        }
        self.t_prev = state.t;
    }
}

/// One dense sample of a run's truth.
#[derive(Debug, Clone, PartialEq)]
pub struct TwinRecord {
    /// Time (s).
    pub t: f64,
    /// Armature current (A).
    pub motor_current: f64,
    /// Top-segment spin angle (rad) and speed (rad/s).
    pub top_angle: f64,
    /// Top-segment spin speed (rad/s).
    pub top_speed: f64,
    /// Top-segment axial velocity (m/s, downward positive).
    pub top_axial_velocity: f64,
    /// Hook load (N): upward force the hoist carries (negative = platform pushing down).
    pub hook_load: f64,
    /// Torque in the interface below the top segment (N·m).
    pub surface_torque: f64,
    /// Bit spin speed (rad/s).
    pub bit_speed: f64,
    /// WOB (N).
    pub wob: f64,
    /// Bit torque (N·m).
    pub bit_torque: f64,
    /// Lateral displacement of the whirl segment, x and y (m).
    pub lateral: [f64; 2],
    /// Any segment in wall contact.
    pub contact: bool,
    /// The whirl segment in wall contact (the whirl truth: on a long field string some pipe segment is
    /// almost always touching the wall, so "any contact" says nothing about BHA whirl).
    pub whirl_contact: bool,
    /// Loads at the requested interfaces, in request order.
    pub loads: Vec<InterfaceLoads>,
}

/// A ready-to-run twin: simulator, loads and the segment roles.
#[derive(Debug, Clone)]
pub struct Twin {
    /// The mechanics.
    pub sim: Simulator,
    /// The external loads.
    pub loads: TwinLoads,
    /// Segment whose lateral motion is the whirl truth (the imbalance segment).
    pub whirl_segment: usize,
}

impl Twin {
    /// Build the twin of `sample` on string `spec`: the top becomes torque-driven (torsion free, the top
    /// drive's inertia added), axially free (the hoist pushes), the bottom axially free (the bottom
    /// contact pushes back), wall friction and mud from the sample. The start state spins at the setpoint
    /// with the top drive in steady state against the kinetic bit torque.
    pub fn build(
        spec: &StringSpec,
        sample: &ScenarioSample,
        settings: &TwinSettings,
        params: IntegrationParams,
    ) -> Result<Twin, TwinError> {
        let mut spec = spec.clone();
        let td_params = settings.top_drive.unwrap_or(match sample.rig {
            Rig::LabRig => TopDriveParams::lab_rig(),
            Rig::FieldString => TopDriveParams::field(),
        });
        td_params.check()?;
        let bottom_stiffness = settings.bottom_stiffness.or(spec.bottom.axial_stiffness).unwrap_or(1e6);
        spec.top.torsion = TorsionKind::Free;
        spec.top.speed_rpm = None;
        spec.top.torsion_stiffness = None;
        spec.top.torsion_damping = None;
        spec.top.axial = AxialKind::Free;
        spec.bottom.axial = AxialKind::Free;
        if let Some(w) = spec.well.as_mut() {
            let f = w.friction.get_or_insert(crate::physics::StribeckFriction {
                static_coefficient: sample.wall_friction,
                kinetic_coefficient: sample.wall_friction,
                breakaway_velocity: 0.02,
                viscous: 0.0,
            });
            let ratio = if f.kinetic_coefficient > 0.0 { f.static_coefficient / f.kinetic_coefficient } else { 1.0 };
            f.kinetic_coefficient = sample.wall_friction;
            f.static_coefficient = sample.wall_friction * ratio.max(1.0);
        }
        if let Some(fl) = spec.fluid.as_mut() {
            fl.density = sample.mud_density_kg_m3;
            fl.consistency = sample.mud_viscosity_pa_s;
        }
        // The top segment's inertia: its own (from the spec or geometry) plus the drive's output
        // inertia. The first element line may repeat (`count`, e.g. the field string's 150 pipe
        // elements): the drive sits on the top one only, so that line is split into the top element
        // and the rest. (Setting the whole line's inertia gave every pipe element the 2900 kg·m² of
        // the field drive, and torsional waves crawled up the pipe at ≈ 60 m/s.)
        let probe = spec.build()?;
        let top_j = probe.segments()[0].polar_inertia;
        let first = spec.elements.first_mut().ok_or_else(|| TwinError::String("no elements".into()))?;
        let mut top = first.clone();
        if let Some(count) = first.count.filter(|&c| c > 1) {
            first.count = Some(count - 1);
            top.count = None;
            top.polar_inertia = Some(top_j + td_params.output_inertia());
            spec.elements.insert(0, top);
        } else {
            first.polar_inertia = Some(top_j + td_params.output_inertia());
        }
        let string = spec.build()?;
        let n = string.n_segments();
        let kinds: Vec<ElementKind> = string.elements().iter().map(|e| e.kind).collect();
        if kinds.len() != n {
            return Err(TwinError::String(format!("{} elements but {n} segments", kinds.len())));
        }
        let bit_segment = n - 1;
        let bit_el = &string.elements()[bit_segment];
        let bit_radius = settings.bit_radius.unwrap_or(2.0 / 3.0 * bit_el.outer_radius);
        // Whirl segment: the lowest collar (lab rig: the coupling holder), else the segment above the bit.
        let whirl_segment = match settings.imbalance_segment {
            Some(i) if i < n => i,
            Some(i) => return Err(TwinError::String(format!("imbalance segment {i} out of range (string has {n})"))),
            None => kinds
                .iter()
                .rposition(|k| matches!(k, ElementKind::DrillCollar))
                .unwrap_or(bit_segment.saturating_sub(1)),
        };
        // the hoist carries the axial part of the weight (equal to the net weight in a vertical hole)
        let weight: f64 = string.segments().iter().map(|s| s.axial_weight).sum();
        let hoist_mode = match sample.rig {
            Rig::LabRig => {
                // Static WOB = weight + k_p (c − z_top). The platform springs are soft (k_p below) so the
                // WOB hardly depends on where the top settles: at the bottom penetration W/k_b plus the
                // string's own axial shortening under W (series interface compliances, coupling included).
                let k = settings.platform_stiffness;
                let string_compliance: f64 = string
                    .interfaces()
                    .iter()
                    .filter(|it| it.upper.is_some() && it.lower.is_some() && it.k_axial > 0.0)
                    .map(|it| 1.0 / it.k_axial)
                    .sum();
                let settle = sample.wob_n / bottom_stiffness + sample.wob_n * string_compliance;
                let c = ((sample.wob_n - weight) / k + settle).max(0.0);
                HoistMode::Platform { stiffness: k, compression: c, string_weight: weight.max(0.0) }
            }
            Rig::FieldString => HoistMode::HookLoad {
                buoyed_weight: weight.max(0.0),
                wob_setpoint: sample.wob_n,
                line_stiffness: settings.line_stiffness,
                feed_rate: 0.0,
                hold_rate: settings.autodriller_rate,
            },
        };
        let hoist = Hoist::new(hoist_mode)?;
        let mut sim = Simulator::new(string, params)?;
        let dt = sim.dt();
        let bit_j = sim.string().segments()[bit_segment].polar_inertia;
        let bit_mass = sim.string().segments()[bit_segment].mass;
        // Regularisation speed: the friction slope W r μ_s/ω_reg must be a stable explicit damper
        // on the bit segment (c·h/J ≤ 0.25 at three times the nominal WOB) and ω_reg ≪ the
        // Stribeck speed. On a heavy string with a light bit segment (field: 100 kN on a 1.5 m
        // collar) the first bound exceeds the second by far (≈ 6.6 rad/s against a 1–2 rad/s
        // Stribeck speed), which would turn the velocity-weakening bit into a viscous damper and
        // suppress stick-slip. So ω_reg takes the smaller of the two, at most ω_s/4, and the
        // bit torque is capped at the damping the step can integrate stably (`max_bit_damping`,
        // c·h/J = 0.5), which only binds in the band around zero speed.
        let w_max = 3.0 * sample.wob_n.max(1.0);
        let reg =
            (4.0 * w_max * bit_radius * sample.mu_static * dt / bit_j).min(sample.stribeck_speed_rad_s / 4.0).max(0.02);
        let bit = sample.stribeck_bit(bit_radius, reg)?;
        let bottom = match (sample.cam_profile(), sample.formation(settings.formation_roughness)?) {
            (Some(c), _) => Bottom::Cam(c),
            (None, Some(f)) => Bottom::Formation(f),
            (None, None) => Bottom::Flat,
        };
        let omega = sample.rpm_rad_s();
        let mut top_drive = TopDrive::new(td_params, omega)?;
        if !settings.start_from_rest {
            top_drive.state = top_drive.steady_state(bit.torque(omega, sample.wob_n));
        }
        let imbalance = (sample.imbalance_kg_m > 0.0).then_some(MassImbalance {
            segment: whirl_segment,
            mass_eccentricity: sample.imbalance_kg_m,
            phase: 0.0,
        });
        if !settings.start_from_rest {
            let mut start = sim.state().clone();
            start.set_spin_rate(omega);
            if sample.rig == Rig::FieldString {
                wind_up(&mut start, sim.string(), bit.torque(omega, sample.wob_n));
            }
            sim.set_state(start)?;
        }
        let loads = TwinLoads {
            top_drive,
            hoist,
            bit,
            max_bit_damping: 0.5 * bit_j / dt,
            bottom,
            bottom_stiffness,
            bottom_damping: 2.0 * settings.bottom_damping_ratio * (bottom_stiffness * bit_mass).sqrt(),
            imbalance,
            bit_segment,
            wob: 0.0,
            bit_torque: 0.0,
            ripple: (sample.bit_torque_ripple > 0.0)
                .then_some(TorqueRipple { amplitude: sample.bit_torque_ripple, lobes: sample.bit_torque_lobes }),
            settle: (settings.settle_s > 0.0).then(|| {
                let (until, omega_n) = match sample.rig {
                    Rig::LabRig => (settings.settle_s, settings.settle_omega_n),
                    Rig::FieldString => field_settling(sim.string(), settings),
                };
                Settle::critical(sim.string(), sim.state().t + until, omega, omega_n)
            }),
            t_prev: 0.0,
        };
        Ok(Twin { sim, loads, whirl_segment })
    }

    /// Advance `warmup` seconds without recording, then record `duration` seconds at the simulator's
    /// output rate, with loads at `interfaces`. Errors (divergence) abort the run.
    pub fn run(&mut self, warmup: f64, duration: f64, interfaces: &[usize]) -> Result<Vec<TwinRecord>, TwinError> {
        for &i in interfaces {
            if i >= self.sim.string().n_interfaces() {
                return Err(TwinError::String(format!(
                    "interface {i} out of range (string has {})",
                    self.sim.string().n_interfaces()
                )));
            }
        }
        if let Some(settle) = &mut self.loads.settle {
            // Never let the settling dampers reach into the recorded window.
            settle.until = settle.until.min(self.sim.state().t + warmup);
        }
        self.sim.advance(warmup, &mut self.loads)?;
        // The driller sets the WOB during the warm-up (auto-driller on the hook load), then locks
        // the brake: the recorded dynamics see a fixed block, as before the WOB was set.
        self.loads.hoist.lock_brake();
        let rate = self.sim.params().output_rate;
        let n_samples = (duration * rate - 1e-9).ceil().max(0.0) as usize;
        let steps = self.sim.plan().steps_per_sample;
        let masses: Vec<f64> = self.sim.string().segments().iter().map(|s| s.mass).collect();
        let ws = self.whirl_segment;
        let n = self.sim.string().n_segments();
        let top_interface = 1.min(self.sim.string().n_interfaces() - 1);
        let mut out = Vec::with_capacity(n_samples);
        for _ in 0..n_samples {
            for _ in 0..steps {
                self.sim.step(&mut self.loads)?;
            }
            let s = &self.sim;
            let st = s.state();
            if s.params().max_energy.is_some() {
                check_energy(s.energy().total(), st, &masses, s.params())?;
            }
            let contact = (0..n).any(|i| s.string().contact_force(st, i).penetration > 0.0);
            let loads_at = interfaces.iter().map(|&i| s.interface_loads(i)).collect::<Result<Vec<_>, _>>()?;
            let z_top = st.pos(0, DOF_Z);
            out.push(TwinRecord {
                t: st.t,
                motor_current: self.loads.top_drive.state.current,
                top_angle: st.pos(0, DOF_SPIN),
                top_speed: st.vel(0, DOF_SPIN),
                top_axial_velocity: st.vel(0, DOF_Z),
                hook_load: self.loads.hoist.hook_load(z_top),
                surface_torque: s.interface_loads(top_interface)?.torque,
                bit_speed: st.vel(n - 1, DOF_SPIN),
                wob: self.loads.wob,
                bit_torque: self.loads.bit_torque,
                lateral: [st.pos(ws, DOF_X), st.pos(ws, DOF_Y)],
                contact,
                whirl_contact: s.string().contact_force(st, ws).penetration > 0.0,
                loads: loads_at,
            });
        }
        Ok(out)
    }
}

/// Start-up settling of a long string: (length s, natural frequency rad/s). The default settling
/// (0.5 s critically damping 30 rad/s) is tuned to the lab rig, whose first torsional mode is
/// 4.1 Hz; the field string's is ≈ 0.5 Hz and its structural damping leaves that mode at
/// ζ ≈ 0.3 % (measured: a start transient of ±4.7 rad/s of bit speed decayed to ±3.8 rad/s in
/// 18 s), so any mismatch of the initial state rang through the whole recording. The dampers are
/// tuned to the string's lowest elastic torsional mode and held for [`FIELD_SETTLE_S`] (capped by
/// the warm-up, [`Twin::run`]): e^(−ω₁·t) ≈ 1e-6 at 0.5 Hz.
fn field_settling(string: &DrillString, settings: &TwinSettings) -> (f64, f64) {
    let first = crate::physics::modal::natural_frequencies(string, crate::physics::modal::Family::Torsional)
        .ok()
        .and_then(|f| f.into_iter().find(|&f| f > 1e-3))
        .map(|f| std::f64::consts::TAU * f);
    match first {
        Some(w) => (FIELD_SETTLE_S.max(settings.settle_s), w.min(settings.settle_omega_n)),
        None => (settings.settle_s, settings.settle_omega_n),
    }
}

/// Settling time of a field run (s): long enough for the ≈ 0.5 Hz first torsional mode.
pub const FIELD_SETTLE_S: f64 = 4.0;

/// Twists the string into its steady state under a bit torque `torque` (N·m): every linear
/// torsional spring between two segments carries `torque`, so segment `l` below interface `i`
/// lags the segment above by `torque / k_i`. The field string's first torsional mode (≈ 0.5 Hz)
/// is far below what the start-up settling damps (30 rad/s, 0.5 s; the lab rig's is 4.1 Hz):
/// started unstrained, the 1.5 km of pipe rang at ±4 rad/s of bit speed for the whole run. A
/// flexible coupling (nonlinear law) is left to the settling, as on the lab rig.
fn wind_up(state: &mut crate::physics::StringState, string: &DrillString, torque: f64) {
    for it in string.interfaces() {
        if let (Some(u), Some(l), None) = (it.upper, it.lower, &it.coupling)
            && it.k_torsion > 0.0
        {
            *state.pos_mut(l, DOF_SPIN) = state.pos(u, DOF_SPIN) - torque / it.k_torsion;
        }
    }
}

/// The interface index of a named location on `string` (interface `i` joins segments `i − 1` and `i`):
///
/// - `bit_sub`: the interface just above the bit (the lowest segment);
/// - `coupling`: the interface below the flexible coupling (lab rig);
/// - `pipe_mid`: the interface at the top of the median drill-pipe segment;
/// - `collar_connection_k` (k = 1…5): the top of collar k counted upward from the bit, collars being
///   groups of four consecutive collar segments (the field string's 5 × 4 lumping);
/// - `pipe_tool_joint`: the interface at the top of the lowest drill-pipe (or tool-joint) segment,
///   i.e. the first pipe joint above the BHA.
///
/// `None` when the string has no such location.
pub fn named_interface(string: &DrillString, name: &str) -> Option<usize> {
    let kinds: Vec<ElementKind> = string.elements().iter().map(|e| e.kind).collect();
    let n = kinds.len();
    let pipe: Vec<usize> = (0..n).filter(|&i| matches!(kinds[i], ElementKind::DrillPipe)).collect();
    match name {
        "bit_sub" => (n >= 2).then_some(n - 1),
        "coupling" => kinds.iter().position(|k| matches!(k, ElementKind::FlexibleCoupling)).map(|i| i + 1),
        "pipe_mid" => pipe.get(pipe.len() / 2).copied().filter(|&i| i > 0),
        "pipe_tool_joint" => (0..n)
            .rev()
            .find(|&i| matches!(kinds[i], ElementKind::DrillPipe | ElementKind::ToolJoint))
            .filter(|&i| i > 0),
        _ => {
            let k: usize = name.strip_prefix("collar_connection_")?.parse().ok()?;
            let collars: Vec<usize> = (0..n).filter(|&i| matches!(kinds[i], ElementKind::DrillCollar)).collect();
            if k == 0 || collars.len() < 4 * k {
                return None;
            }
            // Collar k from the bit: segments collars[len − 4k .. len − 4(k−1)]; its top interface.
            Some(collars[collars.len() - 4 * k])
        }
    }
}
