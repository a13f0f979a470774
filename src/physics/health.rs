//! Numerical health checks: non-finite state and blow-up are reported as [`PhysicsError`], never returned as data.

use super::error::PhysicsError;
use super::params::IntegrationParams;
use super::state::{DOF_PER_SEGMENT, StringState};

/// Check every position and velocity for NaN/∞ and for speeds beyond the configured limits.
pub fn check_state(state: &StringState, params: &IntegrationParams) -> Result<(), PhysicsError> {
    let (vl, wl) = (params.max_speed, params.max_angular_speed);
    for (seg, (q, v)) in state.q.chunks_exact(DOF_PER_SEGMENT).zip(state.v.chunks_exact(DOF_PER_SEGMENT)).enumerate() {
        // fast path: NaN fails every comparison
        let ok = q.iter().all(|x| x.is_finite())
            && v[0].abs() <= vl
            && v[1].abs() <= vl
            && v[2].abs() <= vl
            && v[3].abs() <= wl
            && v[4].abs() <= wl
            && v[5].abs() <= wl;
        if ok {
            continue;
        }
        for dof in 0..DOF_PER_SEGMENT {
            if !(q[dof].is_finite() && v[dof].is_finite()) {
                return Err(PhysicsError::NonFinite { segment: seg, dof, time: state.t });
            }
        }
        for (dof, vd) in v.iter().enumerate() {
            let limit = if dof < 3 { vl } else { wl };
            if vd.abs() > limit {
                return Err(PhysicsError::Diverged {
                    segment: seg,
                    time: state.t,
                    reason: format!("|velocity| of dof {dof} = {:.3e} exceeds limit {limit:.3e}", vd.abs()),
                });
            }
        }
    }
    Ok(())
}

/// Check the total energy against `params.max_energy`; the segment reported is the one with the largest kinetic energy.
pub fn check_energy(
    total: f64,
    state: &StringState,
    masses: &[f64],
    params: &IntegrationParams,
) -> Result<(), PhysicsError> {
    let Some(limit) = params.max_energy else { return Ok(()) };
    if total.is_finite() && total <= limit {
        return Ok(());
    }
    let segment = (0..state.n_segments())
        .max_by(|&a, &b| {
            let ka = masses[a] * state.vel(a, 0).powi(2);
            let kb = masses[b] * state.vel(b, 0).powi(2);
            ka.total_cmp(&kb)
        })
        .unwrap_or(0);
    Err(PhysicsError::Diverged {
        segment,
        time: state.t,
        reason: format!("total energy {total:.3e} J exceeds max_energy {limit:.3e} J"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_is_reported_with_segment_and_time() {
        let mut s = StringState::zeros(3);
        s.t = 1.5;
        *s.vel_mut(2, 4) = f64::NAN;
        let e = check_state(&s, &IntegrationParams::default()).unwrap_err();
        assert_eq!(e, PhysicsError::NonFinite { segment: 2, dof: 4, time: 1.5 });
        *s.vel_mut(2, 4) = 0.0;
        *s.vel_mut(1, 0) = 1e6;
        assert!(matches!(
            check_state(&s, &IntegrationParams::default()),
            Err(PhysicsError::Diverged { segment: 1, .. })
        ));
    }
}
