//! Top drive: a geared DC motor with armature dynamics under a cascaded PI speed controller.
//!
//! ```text
//!  ω_set ─►(+)─ e ─► PI speed (k_p, k_i) ─► T_cmd ─► clamp ±T_max ─► i_ref = T_cmd/(n k_t)
//!           ▲−                                                              │
//!           │          ┌─────── PI current (L ω_c, R ω_c) + back-EMF feed-forward ◄┘
//!           │          ▼
//!           │     V = clamp(k_e n ω + K_c (i_ref − i) + K_ci ∫(i_ref − i), ±V_max)
//!           │          ▼
//!           │     L di/dt = V − R i − k_e n ω         T_string = n k_t i
//!           └──────────────────────────────────────── ω (measured top-element speed)
//! ```
//!
//! The motor shaft is rigidly geared to the top element of the string (ratio n = motor/output speed),
//! so the rotor does not get its own degree of freedom: its reflected inertia n²·J_m (plus any
//! gearbox/quill inertia) must be **added to the top element** of the mechanics — see
//! [`TopDriveParams::output_inertia`]. The struct only integrates the electrical and controller states
//! and returns the torque applied to the string, so it embeds in any integrator: call
//! [`TopDrive::derivatives`] inside the caller's RK stages, or [`TopDrive::step`] once per outer step
//! (zero-order hold on ω). The armature current is the surface "motor current" channel.
//!
//! With the current-loop PI tuned by pole–zero cancellation (K_c = L ω_c, K_ci = R ω_c) and back-EMF
//! feed-forward, the unsaturated current loop is exactly i/i_ref = ω_c/(s + ω_c). For ω_c well above the
//! speed-loop bandwidth, a rigid inertia J obeys J s² + k_p s + k_i = 0: ω_n = √(k_i/J),
//! ζ = k_p/(2√(k_i J)). Anti-windup is conditional integration: an integrator is frozen while its
//! output is saturated and its error would push further into saturation.

use std::f64::consts::TAU;

use serde::{Deserialize, Serialize};

use super::error::{Result, require_non_negative, require_positive};

/// Geared DC motor parameters (armature-controlled, constant field).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DcMotor {
    /// Armature resistance R (Ω).
    pub resistance: f64,
    /// Armature inductance L (H).
    pub inductance: f64,
    /// Torque constant k_t (N·m/A), motor side.
    pub torque_constant: f64,
    /// Back-EMF constant k_e (V·s/rad), motor side (= k_t in SI for an ideal machine).
    pub back_emf_constant: f64,
    /// Rotor inertia J_m (kg·m²), motor side.
    pub rotor_inertia: f64,
    /// Gear ratio n = motor speed / output speed (–), ≥ 1 for a reduction.
    pub gear_ratio: f64,
    /// Supply voltage limit V_max (V); the drive saturates at ±V_max.
    pub max_voltage: f64,
    /// Armature current limit I_max (A); sets the torque limit n k_t I_max.
    pub max_current: f64,
}

/// Cascaded PI speed controller gains (output side).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeedController {
    /// Proportional gain k_p (N·m·s/rad): torque per unit speed error.
    pub kp: f64,
    /// Integral gain k_i (N·m/rad): torque per unit integrated speed error (angle).
    pub ki: f64,
    /// Closed-loop current bandwidth ω_c (rad/s) of the inner PI current loop.
    pub current_bandwidth: f64,
}

impl SpeedController {
    /// Pole placement on a rigid inertia: k_i = ω_n² J, k_p = 2 ζ ω_n J.
    ///
    /// `inertia` J: total rotating inertia at the output (kg·m²); `natural_frequency` ω_n (rad/s);
    /// `damping_ratio` ζ (–); `current_bandwidth` (rad/s), keep ≥ 10 ω_n.
    pub fn pole_placement(inertia: f64, natural_frequency: f64, damping_ratio: f64, current_bandwidth: f64) -> Self {
        Self {
            kp: 2.0 * damping_ratio * natural_frequency * inertia,
            ki: natural_frequency * natural_frequency * inertia,
            current_bandwidth,
        }
    }

    /// "SoftTorque" tuning (REFERENCE P10): k_p = 4 Z_t, k_i = (2π f₀)² J_TD with f₀ = `tuning_frequency_hz`
    /// (0.2 Hz in the reference).
    ///
    /// Why: seen from the string, the top drive's impedance is J_TD s + k_p + k_i/s. Choosing
    /// k_i = ω₀² J_TD cancels the inertial and integral reactances at ω₀, so near the stick-slip
    /// frequency the top drive acts as a pure damper k_p, which absorbs the torsional waves coming up the
    /// pipe (a matched termination would be k_p = Z_t; SoftTorque uses 4 Z_t to keep some speed
    /// stiffness). `pipe_impedance` Z_t (N·m·s/rad) from [`torsional_impedance`]; `inertia` J_TD (kg·m²).
    pub fn soft_torque(inertia: f64, pipe_impedance: f64, tuning_frequency_hz: f64, current_bandwidth: f64) -> Self {
        let w0 = TAU * tuning_frequency_hz;
        Self { kp: 4.0 * pipe_impedance, ki: w0 * w0 * inertia, current_bandwidth }
    }

    /// Closed-loop (ω_n (rad/s), ζ (–)) of the speed loop on a rigid inertia `inertia` (kg·m²),
    /// ideal current loop.
    pub fn closed_loop(&self, inertia: f64) -> (f64, f64) {
        let wn = (self.ki / inertia).sqrt();
        (wn, self.kp / (2.0 * (self.ki * inertia).sqrt()))
    }
}

/// Torsional characteristic impedance of a pipe Z_t = J_p √(G ρ) (N·m·s/rad).
///
/// `polar_moment` J_p (m⁴), `shear_modulus` G (Pa), `density` ρ (kg/m³). A 5-in pipe
/// (r_o 0.0635 m, r_i 0.0540 m; G 77 GPa, ρ 8000) gives ≈ 302 N·m·s/rad.
pub fn torsional_impedance(polar_moment: f64, shear_modulus: f64, density: f64) -> f64 {
    polar_moment * (shear_modulus * density).sqrt()
}

/// Complete top-drive parameter set.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TopDriveParams {
    /// Motor and gearbox.
    pub motor: DcMotor,
    /// Speed controller.
    pub controller: SpeedController,
    /// Output-side inertia besides the reflected rotor (gearbox, quill, rotary table) (kg·m²).
    pub gearbox_inertia: f64,
}

impl TopDriveParams {
    /// Lab rig gear motor (thesis §6.4; the thesis gives no motor data, these are typical of a 24 V
    /// brushed gear motor): R = 2 Ω, L = 2 mH, k_t = k_e = 0.05, J_m = 1e-5 kg·m², n = 30, 24 V, 6 A
    /// (≈ 9 N·m peak, ≈ 4 N·m continuous at 120 rpm where the back-EMF uses most of the supply).
    /// Output inertia 0.01 kg·m². Speed loop: pole placement ω_n = 2π·2 Hz, ζ = 0.7 on 0.05 kg·m²
    /// (rotary table + string top); current bandwidth 2000 rad/s.
    pub fn lab_rig() -> Self {
        let motor = DcMotor {
            resistance: 2.0,
            inductance: 2e-3,
            torque_constant: 0.05,
            back_emf_constant: 0.05,
            rotor_inertia: 1e-5,
            gear_ratio: 30.0,
            max_voltage: 24.0,
            max_current: 6.0,
        };
        Self { motor, controller: SpeedController::pole_placement(0.05, TAU * 2.0, 0.7, 2000.0), gearbox_inertia: 1e-3 }
    }

    /// Field top drive with the Aarsnes–Shor gains (REFERENCE P10): J_TD = 2900 kg·m² (= 8²·30 rotor +
    /// 980 gearbox/quill), k_p = 38 kN·m·s/rad, k_i = 100 kN·m/rad (ω_n ≈ 5.9 rad/s, ζ ≈ 1.12:
    /// a stiff, slightly overdamped speed loop that reflects torsional waves). Motor: one equivalent
    /// DC machine, R = 0.02 Ω, L = 2 mH, k_t = k_e = 5 V·s/rad, n = 8, 750 V, 1500 A (60 kN·m);
    /// current bandwidth 1000 rad/s (≈ 100× the speed-loop poles at 3.6 and 9.5 rad/s).
    pub fn field() -> Self {
        let motor = DcMotor {
            resistance: 0.02,
            inductance: 2e-3,
            torque_constant: 5.0,
            back_emf_constant: 5.0,
            rotor_inertia: 30.0,
            gear_ratio: 8.0,
            max_voltage: 750.0,
            max_current: 1500.0,
        };
        Self {
            motor,
            controller: SpeedController { kp: 38e3, ki: 100e3, current_bandwidth: 1000.0 },
            gearbox_inertia: 980.0,
        }
    }

    /// Field top drive with SoftTorque gains for a 5-in drill pipe (Z_t ≈ 302 N·m·s/rad):
    /// k_p ≈ 1.21 kN·m·s/rad, k_i = (2π·0.2)²·2900 ≈ 4.58 kN·m/rad.
    pub fn field_soft_torque() -> Self {
        let base = Self::field();
        let jp = std::f64::consts::FRAC_PI_2 * (0.0635f64.powi(4) - 0.054f64.powi(4));
        let zt = torsional_impedance(jp, 77e9, 8000.0);
        Self { controller: SpeedController::soft_torque(base.output_inertia(), zt, 0.2, 1000.0), ..base }
    }

    /// Validate every parameter (positive except the gearbox inertia, which may be 0).
    pub fn check(&self) -> Result<()> {
        let m = &self.motor;
        require_positive("motor.resistance", m.resistance)?;
        require_positive("motor.inductance", m.inductance)?;
        require_positive("motor.torque_constant", m.torque_constant)?;
        require_positive("motor.back_emf_constant", m.back_emf_constant)?;
        require_non_negative("motor.rotor_inertia", m.rotor_inertia)?;
        require_positive("motor.gear_ratio", m.gear_ratio)?;
        require_positive("motor.max_voltage", m.max_voltage)?;
        require_positive("motor.max_current", m.max_current)?;
        require_non_negative("controller.kp", self.controller.kp)?;
        require_non_negative("controller.ki", self.controller.ki)?;
        require_positive("controller.current_bandwidth", self.controller.current_bandwidth)?;
        require_non_negative("gearbox_inertia", self.gearbox_inertia)?;
        Ok(())
    }

    /// Inertia the mechanics must add to the top element (kg·m²): n² J_m + gearbox inertia.
    pub fn output_inertia(&self) -> f64 {
        self.motor.gear_ratio.powi(2) * self.motor.rotor_inertia + self.gearbox_inertia
    }

    /// Output torque per ampere n k_t (N·m/A).
    pub fn torque_per_amp(&self) -> f64 {
        self.motor.gear_ratio * self.motor.torque_constant
    }

    /// Torque limit n k_t I_max (N·m).
    pub fn max_torque(&self) -> f64 {
        self.torque_per_amp() * self.motor.max_current
    }
}

/// Integrated state of the top drive.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TopDriveState {
    /// Armature current i (A).
    pub current: f64,
    /// Integral of the speed error ∫(ω_set − ω) dt (rad).
    pub speed_error_integral: f64,
    /// Integral of the current error ∫(i_ref − i) dt (A·s).
    pub current_error_integral: f64,
}

/// Time derivatives of [`TopDriveState`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TopDriveRates {
    /// di/dt (A/s).
    pub current: f64,
    /// d/dt of the speed-error integral (rad/s).
    pub speed_error_integral: f64,
    /// d/dt of the current-error integral (A).
    pub current_error_integral: f64,
}

impl TopDriveState {
    /// `self + h·rates` (for the caller's RK stages); `h` in s.
    pub fn add_scaled(&self, rates: &TopDriveRates, h: f64) -> Self {
        Self {
            current: self.current + h * rates.current,
            speed_error_integral: self.speed_error_integral + h * rates.speed_error_integral,
            current_error_integral: self.current_error_integral + h * rates.current_error_integral,
        }
    }
}

/// Top drive: parameters, speed setpoint and state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TopDrive {
    /// Parameters (checked by [`TopDrive::new`]).
    pub params: TopDriveParams,
    /// Speed setpoint at the output (rad/s).
    pub setpoint: f64,
    /// Current state.
    pub state: TopDriveState,
}

impl TopDrive {
    /// Checked constructor, starting at rest with zero current. `setpoint` in rad/s.
    pub fn new(params: TopDriveParams, setpoint: f64) -> Result<Self> {
        params.check()?;
        Ok(Self { params, setpoint, state: TopDriveState::default() })
    }

    /// The state that holds the setpoint against a steady load torque `load_torque` (N·m) with zero
    /// speed error (use it to start a simulation in equilibrium). Independent of the speed itself
    /// because the back-EMF is fed forward.
    pub fn steady_state(&self, load_torque: f64) -> TopDriveState {
        let p = &self.params;
        let i = load_torque / p.torque_per_amp();
        TopDriveState {
            current: i,
            speed_error_integral: if p.controller.ki > 0.0 { load_torque / p.controller.ki } else { 0.0 },
            // V = k_e n ω + K_ci y must equal R i + k_e n ω  ⇒  y = R i/(R ω_c) = i/ω_c.
            current_error_integral: i / p.controller.current_bandwidth,
        }
    }

    /// Torque applied to the string (N·m) for `state`: n k_t i (ideal gearbox).
    pub fn torque(&self, state: &TopDriveState) -> f64 {
        self.params.torque_per_amp() * state.current
    }

    /// Armature voltage (V) the drive applies in `state` at top speed `omega` (rad/s), after saturation.
    pub fn voltage(&self, state: &TopDriveState, omega: f64) -> f64 {
        self.control(state, omega).0
    }

    /// (voltage V, current reference A, torque-command saturated?, voltage saturated?).
    fn control(&self, s: &TopDriveState, omega: f64) -> (f64, f64, bool, bool) {
        let p = &self.params;
        let m = &p.motor;
        let c = &p.controller;
        let e = self.setpoint - omega;
        let t_raw = c.kp * e + c.ki * s.speed_error_integral;
        let t_max = p.max_torque();
        let t_cmd = t_raw.clamp(-t_max, t_max);
        let i_ref = t_cmd / p.torque_per_amp();
        let ei = i_ref - s.current;
        let v_raw = m.back_emf_constant * m.gear_ratio * omega
            + m.inductance * c.current_bandwidth * ei
            + m.resistance * c.current_bandwidth * s.current_error_integral;
        let v = v_raw.clamp(-m.max_voltage, m.max_voltage);
        (v, i_ref, t_raw != t_cmd, v_raw != v)
    }

    /// Time derivatives of `state` at top-element speed `omega` (rad/s).
    pub fn derivatives(&self, state: &TopDriveState, omega: f64) -> TopDriveRates {
        let m = &self.params.motor;
        let (v, i_ref, t_sat, v_sat) = self.control(state, omega);
        let di = (v - m.resistance * state.current - m.back_emf_constant * m.gear_ratio * omega) / m.inductance;
        let e = self.setpoint - omega;
        let ei = i_ref - state.current;
        let t_raw = self.params.controller.kp * e + self.params.controller.ki * state.speed_error_integral;
        // Conditional integration: freeze when saturated and the error drives further out.
        let dz = if t_sat && e * t_raw > 0.0 { 0.0 } else { e };
        let v_raw_sign = v.signum();
        let dy = if v_sat && ei * v_raw_sign > 0.0 { 0.0 } else { ei };
        TopDriveRates { current: di, speed_error_integral: dz, current_error_integral: dy }
    }

    /// Largest internal RK4 sub-step (s): half the current-loop time constant 1/(R/L + ω_c).
    pub fn max_substep(&self) -> f64 {
        let m = &self.params.motor;
        0.5 / (m.resistance / m.inductance + self.params.controller.current_bandwidth)
    }

    /// Advance the state by `dt` (s) holding the measured top speed `omega` (rad/s) constant, with
    /// as many RK4 sub-steps as [`max_substep`](Self::max_substep) requires. Returns the torque on the
    /// string (N·m) at the end of the step.
    pub fn step(&mut self, dt: f64, omega: f64) -> f64 {
        let n = (dt / self.max_substep()).ceil().max(1.0) as usize;
        let h = dt / n as f64;
        for _ in 0..n {
            let s = self.state;
            let k1 = self.derivatives(&s, omega);
            let k2 = self.derivatives(&s.add_scaled(&k1, h / 2.0), omega);
            let k3 = self.derivatives(&s.add_scaled(&k2, h / 2.0), omega);
            let k4 = self.derivatives(&s.add_scaled(&k3, h), omega);
            self.state =
                s.add_scaled(&k1, h / 6.0).add_scaled(&k2, h / 3.0).add_scaled(&k3, h / 3.0).add_scaled(&k4, h / 6.0);
        }
        self.torque(&self.state)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::{assert_abs_diff_eq, assert_relative_eq};

    /// Analytic step response of J s² + k_p s + k_i with the PI zero: y(t) = 1 − L⁻¹[s/(s² + 2σ s + ω_n²)].
    fn analytic(kp: f64, ki: f64, j: f64, t: f64) -> f64 {
        let wn = (ki / j).sqrt();
        let sigma = kp / (2.0 * j);
        if sigma < wn {
            let wd = (wn * wn - sigma * sigma).sqrt();
            1.0 - (-sigma * t).exp() * ((wd * t).cos() - sigma / wd * (wd * t).sin())
        } else {
            let r = (sigma * sigma - wn * wn).sqrt();
            let (p1, p2) = (sigma - r, sigma + r);
            1.0 - (p2 * (-p2 * t).exp() - p1 * (-p1 * t).exp()) / (p2 - p1)
        }
    }

    /// Closed loop on a rigid inertia: J_tot ω̇ = T_drive − T_load. RK4 on (ω, drive state).
    fn simulate(
        td: &mut TopDrive,
        j_load: f64,
        load: f64,
        omega0: f64,
        new_setpoint: f64,
        t_end: f64,
        dt: f64,
    ) -> (Vec<f64>, Vec<f64>) {
        let j = j_load + td.params.output_inertia();
        td.state = td.steady_state(load);
        td.setpoint = new_setpoint;
        let mut w = omega0;
        let mut ts = vec![];
        let mut ws = vec![];
        let n = (t_end / dt) as usize;
        let f = |td: &TopDrive, s: &TopDriveState, w: f64| ((td.torque(s) - load) / j, td.derivatives(s, w));
        for i in 0..=n {
            ts.push(i as f64 * dt);
            ws.push(w);
            let s = td.state;
            let (a1, r1) = f(td, &s, w);
            let (a2, r2) = f(td, &s.add_scaled(&r1, dt / 2.0), w + dt / 2.0 * a1);
            let (a3, r3) = f(td, &s.add_scaled(&r2, dt / 2.0), w + dt / 2.0 * a2);
            let (a4, r4) = f(td, &s.add_scaled(&r3, dt), w + dt * a3);
            w += dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
            td.state = s
                .add_scaled(&r1, dt / 6.0)
                .add_scaled(&r2, dt / 3.0)
                .add_scaled(&r3, dt / 3.0)
                .add_scaled(&r4, dt / 6.0);
        }
        (ts, ws)
    }

    #[allow(clippy::too_many_arguments)] // test helper: one line per step case reads best
    fn check_step(params: TopDriveParams, j_load: f64, load: f64, rpm0: f64, rpm1: f64, t_end: f64, dt: f64, tol: f64) {
        let w0 = rpm0 * TAU / 60.0;
        let w1 = rpm1 * TAU / 60.0;
        let mut td = TopDrive::new(params, w0).unwrap();
        let (t, w) = simulate(&mut td, j_load, load, w0, w1, t_end, dt);
        let j = j_load + params.output_inertia();
        let c = params.controller;
        let mut max_err: f64 = 0.0;
        for (ti, wi) in t.iter().zip(&w) {
            let y = (wi - w0) / (w1 - w0);
            max_err = max_err.max((y - analytic(c.kp, c.ki, j, *ti)).abs());
        }
        assert!(max_err < tol, "max normalised deviation from the 2nd-order response: {max_err}");
        eprintln!("step {rpm0}->{rpm1} rpm, J = {j} kg m^2, kp = {}: max |y - y_2nd| = {max_err:.4}", c.kp);
        // Overshoot against the analytic one.
        let peak = w.iter().cloned().fold(f64::MIN, f64::max);
        let peak_an = t.iter().map(|&ti| analytic(c.kp, c.ki, j, ti)).fold(f64::MIN, f64::max);
        assert_abs_diff_eq!((peak - w0) / (w1 - w0), peak_an, epsilon = tol);
        // Steady state: speed = setpoint, current = load/(n k_t).
        assert_relative_eq!(*w.last().unwrap(), w1, max_relative = 1e-4);
        assert_relative_eq!(td.state.current, load / params.torque_per_amp(), max_relative = 1e-4);
        assert_relative_eq!(td.torque(&td.state), load, max_relative = 1e-4);
    }

    #[test]
    fn lab_rig_step_matches_closed_loop_poles() {
        let p = TopDriveParams::lab_rig();
        let j_load = 0.05 - p.output_inertia();
        // ζ = 0.7 → analytic overshoot with the PI zero ≈ 20 %; the 2000 rad/s current loop adds < 2 %.
        let (wn, zeta) = p.controller.closed_loop(0.05);
        assert_relative_eq!(wn, TAU * 2.0, max_relative = 1e-12);
        assert_relative_eq!(zeta, 0.7, max_relative = 1e-12);
        check_step(p, j_load, 1.5, 60.0, 66.0, 3.0, 2e-5, 0.02);
    }

    #[test]
    fn field_step_matches_closed_loop_poles() {
        let p = TopDriveParams::field();
        assert_relative_eq!(p.output_inertia(), 2900.0);
        let (_, zeta) = p.controller.closed_loop(2900.0 + 100.0);
        assert!(zeta > 1.0);
        // 1 rpm step keeps the voltage unsaturated (a 10 rpm step asks for ~2 kV through L ω_c).
        check_step(p, 100.0, 10e3, 60.0, 61.0, 8.0, 1e-4, 0.02);
    }

    #[test]
    fn soft_torque_tuning() {
        let p = TopDriveParams::field_soft_torque();
        assert_relative_eq!(p.controller.kp, 4.0 * 302.0, max_relative = 0.01);
        assert_relative_eq!(p.controller.ki, (TAU * 0.2f64).powi(2) * 2900.0, max_relative = 1e-12);
        // Reactance cancels at 0.2 Hz.
        let w0 = TAU * 0.2;
        assert_abs_diff_eq!(2900.0 * w0 - p.controller.ki / w0, 0.0, epsilon = 1e-9);
        check_step(p, 100.0, 10e3, 60.0, 61.0, 60.0, 1e-3, 0.03);
    }

    #[test]
    fn saturation_and_anti_windup() {
        // Huge step: torque saturates at n k_t I_max, current never exceeds I_max by much, and the
        // speed reaches the setpoint with a modest overshoot (no windup).
        let p = TopDriveParams::field();
        let mut td = TopDrive::new(p, 0.0).unwrap();
        let (_, w) = simulate(&mut td, 100.0, 0.0, 0.0, 12.0, 20.0, 1e-4);
        let peak = w.iter().cloned().fold(f64::MIN, f64::max);
        assert!(peak < 12.0 * 1.1, "windup overshoot: {peak}");
        assert_relative_eq!(*w.last().unwrap(), 12.0, max_relative = 1e-3);
    }

    #[test]
    fn step_api_holds_current_at_stall() {
        // Locked rotor (ω = 0) with positive setpoint: current limited, torque ≤ max.
        let mut td = TopDrive::new(TopDriveParams::lab_rig(), 10.0).unwrap();
        let mut tq = 0.0;
        for _ in 0..1000 {
            tq = td.step(1e-3, 0.0);
        }
        assert!(tq <= td.params.max_torque() * 1.01 && tq > 0.5 * td.params.max_torque());
        assert!(td.state.current <= td.params.motor.max_current * 1.01);
    }

    /// Embedding in an outer integrator: top drive → top inertia → spring/damper → bit inertia with a
    /// velocity-weakening bit. At low setpoint the bit stick-slips; over whole cycles the mean motor
    /// torque equals the mean bit torque (no net acceleration), so mean current = mean bit torque/(n k_t).
    #[test]
    fn drives_a_stick_slipping_string() {
        use crate::scenario::{StribeckBit, stick_slip_index};
        let p = TopDriveParams::lab_rig();
        let mut td = TopDrive::new(p, 0.5).unwrap();
        let bit = StribeckBit {
            bit_radius: 0.01,
            mu_static: 0.5,
            mu_kinetic: 0.3,
            stribeck_speed: 0.5,
            regularisation_speed: 1e-3,
        };
        let (jt, jb, k, c, wob) = (0.05, 0.1, 10.0, 0.2, 500.0);
        // y = [φ_t, ω_t, φ_b, ω_b]
        let f = |td: &TopDrive, s: &TopDriveState, y: [f64; 4]| {
            let spring = k * (y[0] - y[2]) + c * (y[1] - y[3]);
            let dy = [y[1], (td.torque(s) - spring) / jt, y[3], (spring - bit.torque(y[3], wob)) / jb];
            (dy, td.derivatives(s, y[1]))
        };
        let add =
            |y: [f64; 4], d: [f64; 4], h: f64| [y[0] + h * d[0], y[1] + h * d[1], y[2] + h * d[2], y[3] + h * d[3]];
        let dt = 2e-5;
        let mut y = [0.0; 4];
        let (mut wb, mut cur, mut tb) = (vec![], vec![], vec![]);
        for i in 0..(40.0 / dt) as usize {
            let s = td.state;
            let (d1, r1) = f(&td, &s, y);
            let (d2, r2) = f(&td, &s.add_scaled(&r1, dt / 2.0), add(y, d1, dt / 2.0));
            let (d3, r3) = f(&td, &s.add_scaled(&r2, dt / 2.0), add(y, d2, dt / 2.0));
            let (d4, r4) = f(&td, &s.add_scaled(&r3, dt), add(y, d3, dt));
            for j in 0..4 {
                y[j] += dt / 6.0 * (d1[j] + 2.0 * d2[j] + 2.0 * d3[j] + d4[j]);
            }
            td.state = s
                .add_scaled(&r1, dt / 6.0)
                .add_scaled(&r2, dt / 3.0)
                .add_scaled(&r3, dt / 3.0)
                .add_scaled(&r4, dt / 6.0);
            if i as f64 * dt >= 10.0 {
                wb.push(y[3]);
                cur.push(td.state.current);
                tb.push(bit.torque(y[3], wob));
            }
        }
        let ssi = stick_slip_index(&wb).unwrap();
        assert!(ssi >= 1.0, "bit SSI = {ssi}");
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let (lo, hi) = cur.iter().fold((f64::MAX, f64::MIN), |(l, h), &x| (l.min(x), h.max(x)));
        assert!(hi - lo > 0.1 * mean(&cur), "motor current should fluctuate with stick-slip");
        assert_relative_eq!(mean(&cur), mean(&tb) / p.torque_per_amp(), max_relative = 0.03);
        eprintln!(
            "top drive + string: bit SSI {ssi:.3}, current {lo:.3}..{hi:.3} A, mean {:.4} A vs T_b/(n k_t) {:.4} A",
            mean(&cur),
            mean(&tb) / p.torque_per_amp()
        );
    }

    #[test]
    fn invalid_params() {
        let mut p = TopDriveParams::lab_rig();
        p.motor.inductance = 0.0;
        assert!(TopDrive::new(p, 1.0).unwrap_err().to_string().contains("motor.inductance"));
        let mut p = TopDriveParams::lab_rig();
        p.controller.kp = -1.0;
        assert!(p.check().unwrap_err().to_string().contains("controller.kp"));
    }
}
