//! Hoist / WOB control: hook load (field rig) or a spring-mounted movable platform (lab rig).
//!
//! Sign convention: axial positions and forces are **downward positive** (z grows with depth), and
//! the hoist acts on the top element of the string. In static equilibrium of a string of buoyed weight
//! W_b, the forces on the string are W_b (down), the top force F_top (down positive) and the bit
//! reaction −WOB, so WOB = W_b + F_top. For a hanging field string F_top < 0 (the hook holds it up)
//! and the hook load is H = −F_top = W_b − WOB; on the lab rig the platform pushes down and
//! WOB = W_b + k_platform·compression.

use serde::{Deserialize, Serialize};

use super::error::{Result, ScenarioError, require_non_negative, require_positive};

/// WOB from hook load: WOB = W_b − H (N). `buoyed_weight` W_b and `hook_load` H in N.
pub fn wob_from_hook_load(buoyed_weight: f64, hook_load: f64) -> f64 {
    buoyed_weight - hook_load
}

/// Buoyed weight W_b = m g (1 − ρ_mud/ρ_steel) (N) of a string of mass `mass` (kg), mud density
/// `mud_density` and steel density `steel_density` (kg/m³), g = 9.81 m/s².
pub fn buoyed_weight(mass: f64, mud_density: f64, steel_density: f64) -> f64 {
    mass * 9.81 * (1.0 - mud_density / steel_density)
}

/// WOB from the lab rig's spring-mounted platform: k_platform × compression (N), plus the weight of
/// the string below the platform `string_weight` (N). `stiffness` in N/m, `compression` in m.
pub fn platform_wob(stiffness: f64, compression: f64, string_weight: f64) -> f64 {
    stiffness * compression.max(0.0) + string_weight
}

/// How the hoist sets the WOB.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum HoistMode {
    /// Field rig: the hook holds back W_b − WOB_set through a drill line of finite stiffness.
    HookLoad {
        /// Buoyed string weight W_b (N).
        buoyed_weight: f64,
        /// Target WOB (N).
        wob_setpoint: f64,
        /// Drill-line + derrick axial stiffness (N/m).
        line_stiffness: f64,
        /// Block feed rate, i.e. rate of penetration (m/s, downward positive).
        feed_rate: f64,
        /// Auto-driller gain (1/s): on top of the feed, the block moves so that the hook load
        /// returns to W_b − WOB_set, cancelling the mean top-force error at this rate, as an
        /// auto-driller in WOB mode does. Without it the static WOB is set by where the string's
        /// top settles against the drill line, not by the setpoint. Well below the string's
        /// axial modes, so vibration passes through. 0 = brake locked.
        hold_rate: f64,
    },
    /// Lab rig: the motor platform, on springs, is lowered to compress them.
    Platform {
        /// Platform spring stiffness k_platform (N/m).
        stiffness: f64,
        /// Initial spring compression (m) at zero top displacement.
        compression: f64,
        /// Weight of the string hanging below the platform (N).
        string_weight: f64,
    },
}

/// Hoist state: the block (or platform) position relative to its initial position (m, down positive).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct HoistState {
    /// Block / platform displacement (m, downward positive).
    pub block_position: f64,
}

/// Hoist with parameters and state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Hoist {
    /// WOB control mode and its parameters.
    pub mode: HoistMode,
    /// State.
    pub state: HoistState,
}

impl Hoist {
    /// Checked constructor, block at its initial position.
    pub fn new(mode: HoistMode) -> Result<Self> {
        match mode {
            HoistMode::HookLoad { buoyed_weight, wob_setpoint, line_stiffness, feed_rate, hold_rate } => {
                require_non_negative("buoyed_weight", buoyed_weight)?;
                require_non_negative("wob_setpoint", wob_setpoint)?;
                require_positive("line_stiffness", line_stiffness)?;
                require_non_negative("hold_rate", hold_rate)?;
                if !feed_rate.is_finite() {
                    return Err(ScenarioError::InvalidParameter {
                        name: "feed_rate".into(),
                        value: feed_rate,
                        reason: "must be finite (negative means pulling out of hole)".into(),
                    });
                }
            }
            HoistMode::Platform { stiffness, compression, string_weight } => {
                require_positive("stiffness", stiffness)?;
                require_non_negative("compression", compression)?;
                require_non_negative("string_weight", string_weight)?;
            }
        }
        Ok(Self { mode, state: HoistState::default() })
    }

    /// Downward force on the top element (N) when the top element has moved `top_displacement` (m,
    /// down positive) from its initial position: F₀ + k (z_block − z_top), where F₀ makes the static
    /// WOB equal to the setpoint (hook load) or to k·compression (platform) at z_top = z_block.
    pub fn top_force(&self, top_displacement: f64) -> f64 {
        let rel = self.state.block_position - top_displacement;
        match self.mode {
            HoistMode::HookLoad { buoyed_weight, wob_setpoint, line_stiffness, .. } => {
                (wob_setpoint - buoyed_weight) + line_stiffness * rel
            }
            HoistMode::Platform { stiffness, compression, .. } => {
                // Springs only push: a platform lifted clear exerts nothing.
                (stiffness * (compression + rel)).max(0.0)
            }
        }
    }

    /// Hook load H (N, upward force the hook carries) = −top force. On the lab rig this is the
    /// negative of the platform thrust.
    pub fn hook_load(&self, top_displacement: f64) -> f64 {
        -self.top_force(top_displacement)
    }

    /// Quasi-static WOB (N) = W_b + F_top at the given top displacement (m): what the driller infers
    /// from the hook load, exact when the string is at rest.
    pub fn static_wob(&self, top_displacement: f64) -> f64 {
        let w = match self.mode {
            HoistMode::HookLoad { buoyed_weight, .. } => buoyed_weight,
            HoistMode::Platform { string_weight, .. } => string_weight,
        };
        w + self.top_force(top_displacement)
    }

    /// Locks the brake: the auto-driller stops (hold rate 0) and the block only moves at its feed
    /// rate from here on. No effect on the platform.
    pub fn lock_brake(&mut self) {
        if let HoistMode::HookLoad { hold_rate, .. } = &mut self.mode {
            *hold_rate = 0.0;
        }
    }

    /// Advance the block over `dt` (s) by its feed rate and the auto-driller's correction for the
    /// top force at the top element's displacement `top_displacement` (m); the platform does not move.
    pub fn step(&mut self, dt: f64, top_displacement: f64) {
        if let HoistMode::HookLoad { buoyed_weight, wob_setpoint, line_stiffness, feed_rate, hold_rate } = self.mode {
            let error = self.top_force(top_displacement) - (wob_setpoint - buoyed_weight);
            self.state.block_position += feed_rate * dt - hold_rate * error / line_stiffness * dt;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn hook_load_mode_balances() {
        let mut h = Hoist::new(HoistMode::HookLoad {
            buoyed_weight: 1.2e6,
            wob_setpoint: 100e3,
            line_stiffness: 5e6,
            feed_rate: 10.0 / 3600.0,
            hold_rate: 0.0,
        })
        .unwrap();
        assert_relative_eq!(h.hook_load(0.0), 1.1e6);
        assert_relative_eq!(wob_from_hook_load(1.2e6, h.hook_load(0.0)), 100e3);
        assert_relative_eq!(h.static_wob(0.0), 100e3);
        // Bit drills slower than the block feeds → WOB builds up through the line stiffness.
        h.step(3600.0, 0.0);
        assert_relative_eq!(h.static_wob(0.0), 100e3 + 5e6 * 10.0);
        assert_relative_eq!(h.static_wob(10.0), 100e3, max_relative = 1e-9);
    }

    #[test]
    fn auto_driller_restores_the_setpoint_wob_at_its_rate() {
        // The top has settled 5 cm lower than the block was set for: with the brake locked the
        // line unloads by k·0.05 = 50 kN of WOB. The auto-driller removes the error as e^(−g t).
        let k = 1e6;
        let mode = |hold_rate| HoistMode::HookLoad {
            buoyed_weight: 1.2e6,
            wob_setpoint: 100e3,
            line_stiffness: k,
            feed_rate: 0.0,
            hold_rate,
        };
        let mut locked = Hoist::new(mode(0.0)).unwrap();
        let mut held = Hoist::new(mode(0.5)).unwrap();
        let dt = 1e-3;
        for _ in 0..4000 {
            locked.step(dt, 0.05);
            held.step(dt, 0.05);
        }
        assert_relative_eq!(locked.static_wob(0.05), 50e3, max_relative = 1e-12);
        // After 4 s at g = 0.5/s the remaining error is 50 kN · e^(−2) (explicit Euler: (1 − g dt)^4000).
        let expected = 100e3 - 50e3 * (1.0 - 0.5 * dt).powi(4000);
        assert_relative_eq!(held.static_wob(0.05), expected, max_relative = 1e-9);
        assert_relative_eq!((1.0 - 0.5 * dt).powi(4000), (-2.0f64).exp(), max_relative = 2e-3);
    }

    #[test]
    fn platform_mode() {
        let h = Hoist::new(HoistMode::Platform { stiffness: 50e3, compression: 0.01, string_weight: 50.0 }).unwrap();
        assert_relative_eq!(h.static_wob(0.0), 550.0);
        assert_relative_eq!(platform_wob(50e3, 0.01, 50.0), 550.0);
        // Bit bounces up 4 mm → less compression → WOB falls.
        assert_relative_eq!(h.static_wob(-0.004), 50e3 * 0.014 + 50.0);
        assert_relative_eq!(h.top_force(0.02), 0.0);
    }

    #[test]
    fn buoyancy() {
        assert_relative_eq!(buoyed_weight(1000.0, 1200.0, 8000.0), 9810.0 * 0.85, max_relative = 1e-12);
    }

    #[test]
    fn invalid_hoist() {
        let e = Hoist::new(HoistMode::Platform { stiffness: 0.0, compression: 0.01, string_weight: 0.0 }).unwrap_err();
        assert!(e.to_string().contains("stiffness"));
        let e = Hoist::new(HoistMode::HookLoad {
            buoyed_weight: 1.0,
            wob_setpoint: -1.0,
            line_stiffness: 1.0,
            feed_rate: 0.0,
            hold_rate: 0.0,
        })
        .unwrap_err();
        assert!(e.to_string().contains("wob_setpoint"));
    }
}
