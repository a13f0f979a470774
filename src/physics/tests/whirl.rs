//! Whirl: a rotating string with a mass imbalance reaching the wall precesses forward with low wall friction and
//! backward with high wall friction (the rig's rubber skins, §6.4.1).

use crate::physics::*;

/// Rotor-like string: 2 m of 10 mm steel rod with a 50 mm holder (contact element) at midspan, in a 60 mm bore;
/// pinned ends, top driven at `speed` (rad/s), imbalance on the holder. Returns (mean whirl rate (x·ẏ − y·ẋ)/r² of the
/// holder times the sign of the spin, rad/s; fraction of samples in wall contact; time average of the raw
/// x·ẏ − y·ẋ times the sign of the spin, m²/s).
fn run_whirl(mu: f64, speed: f64, duration: f64) -> (f64, f64, f64) {
    let w = run_whirl_orbit(mu, speed, duration);
    (w.rate, w.contact, w.raw)
}

/// Averages over the second half of a [`run_whirl`] run.
struct Orbit {
    /// Mean whirl rate × sign of spin (rad/s).
    rate: f64,
    /// Fraction of samples in contact.
    contact: f64,
    /// Mean raw x·ẏ − y·ẋ × sign of spin (m²/s).
    raw: f64,
    /// Mean orbit radius of the holder centre (m).
    radius: f64,
    /// Mean spin rate of the holder (rad/s).
    spin: f64,
    /// Over the samples in wall contact: mean whirl rate (x·ẏ − y·ẋ)/r² (rad/s, signed) and mean
    /// pure-rolling rate −ω·R_c/r of the same samples (rad/s).
    contact_rate: f64,
    rolling_rate: f64,
}

fn run_whirl_orbit(mu: f64, speed: f64, duration: f64) -> Orbit {
    let steel = Material::steel();
    let rod = Element::tube(ElementKind::DrillPipe, 1.0 / 3.0, 0.005, 0.0, steel).unwrap();
    let holder = Element::tube(ElementKind::DrillCollar, 0.1, 0.025, 0.0, steel).unwrap();
    let well = Wellbore {
        radius: 0.030,
        contact: ContactParams {
            stiffness: 1e5,
            damping: 20.0,
            friction: StribeckFriction {
                static_coefficient: mu * 1.2,
                kinetic_coefficient: mu,
                breakaway_velocity: 0.02,
                viscous: 0.0,
            },
        },
    };
    let top = EndBc {
        lateral: LateralBc::Pinned { stiffness: 1e6, damping: None },
        axial: AxialBc::Spring { stiffness: None, damping: None },
        torsion: TorsionBc::Speed { speed, stiffness: None, damping: None },
    };
    let bottom = EndBc {
        lateral: LateralBc::Pinned { stiffness: 1e6, damping: None },
        axial: AxialBc::Free,
        torsion: TorsionBc::Free,
    };
    let s = DrillString::builder()
        .repeat(3, rod.clone())
        .element(holder)
        .repeat(3, rod)
        .top(top)
        .bottom(bottom)
        .well(well)
        .structural_damping(0.02)
        .build()
        .unwrap();
    let mid = 3;
    let mut st = modal::static_equilibrium(&s).unwrap();
    st.set_spin_rate(speed);
    let params = IntegrationParams { output_rate: 500.0, ..Default::default() };
    let mut sim = Simulator::new(s, params).unwrap();
    sim.set_state(st).unwrap();
    let mut imb = MassImbalance { segment: mid, mass_eccentricity: 0.01, phase: 0.0 };
    let (mut sum, mut raw, mut n, mut touching) = (0.0, 0.0, 0usize, 0usize);
    let (mut radius, mut spin) = (0.0, 0.0);
    let (mut c_rate, mut c_roll) = (0.0, 0.0);
    let t_avg = duration / 2.0;
    sim.simulate(duration, &mut imb, |s| {
        if s.time() >= t_avg {
            let g = s.state().segment(mid);
            let r2 = (g.q[DOF_X] * g.q[DOF_X] + g.q[DOF_Y] * g.q[DOF_Y]).max(1e-12);
            let h = g.q[DOF_X] * g.v[DOF_Y] - g.q[DOF_Y] * g.v[DOF_X];
            sum += h / r2;
            raw += h;
            radius += r2.sqrt();
            spin += g.v[DOF_SPIN];
            n += 1;
            if s.string().contact_force(s.state(), mid).normal > 0.0 {
                touching += 1;
                c_rate += h / r2;
                c_roll += -g.v[DOF_SPIN] * 0.025 / r2.sqrt();
            }
        }
    })
    .unwrap();
    let n = n as f64;
    Orbit {
        rate: sum / n * speed.signum(),
        contact: touching as f64 / n,
        raw: raw / n * speed.signum(),
        radius: radius / n,
        spin: spin / n,
        contact_rate: c_rate / touching.max(1) as f64,
        rolling_rate: c_roll / touching.max(1) as f64,
    }
}

#[test]
fn low_friction_forward_whirl_high_friction_backward_whirl() {
    let (fwd, contact_lo, fwd_raw) = run_whirl(0.02, 15.0, 6.0);
    assert!(fwd_raw > 0.0, "sign of mean(x·ẏ − y·ẋ) relative to spin: {fwd_raw}");
    assert!(contact_lo > 0.2, "imbalance must bring the holder to the wall (contact fraction {contact_lo})");
    // Synchronous forward whirl: the imbalance force turns with the spin, so the steady orbit turns at
    // the spin rate (15 rad/s; measured 15.10). What is left over is the decaying free lateral
    // vibration (ζ = 0.02) in the averaging window; 2 % is a judgement for it, not derived.
    assert!((fwd - 15.0).abs() < 0.02 * 15.0, "low friction: expected forward synchronous whirl, got {fwd} rad/s");
    let o = run_whirl_orbit(0.6, 15.0, 6.0);
    let (bwd, contact_hi, bwd_raw) = (o.rate, o.contact, o.raw);
    assert!(bwd_raw < 0.0, "sign of mean(x·ẏ − y·ẋ) relative to spin: {bwd_raw}");
    assert!(contact_hi > 0.2, "contact fraction {contact_hi}");
    // Backward rolling whirl. No slip at the contact point (centre at radius r turning at Ω, point
    // R_c = 25 mm further out spinning at ω): Ω·r + ω·R_c = 0, so Ω = −ω·R_c/r, sample by sample
    // over the contact samples. The slip the model allows is the regularised friction's: the tanh
    // term reaches its Coulomb value within a few v_Coul = v_brk/10 = 2 mm/s, against a contact
    // speed ω·R_c = 375 mm/s, so ≤ 5 mm/s of slip is ≤ 1.3 %: asserted within 1.5 % (measured 1e-5).
    // With r = c = 5 mm (no penetration) the rate would be −75 rad/s; the contact spring lets the
    // holder press 0.5 mm into the wall, so |Ω| stays below ω·R_c/c.
    assert!(o.contact > 0.99, "rolling needs permanent contact: {}", o.contact);
    assert!(
        (o.contact_rate / o.rolling_rate - 1.0).abs() < 0.015,
        "whirl {} vs rolling {} rad/s",
        o.contact_rate,
        o.rolling_rate
    );
    assert!(o.radius > 0.005, "orbit radius {} inside the clearance while in contact", o.radius);
    assert!(bwd < 0.0 && -bwd < 15.0 * 0.025 / 0.005, "backward whirl {bwd} rad/s vs the no-penetration bound −75");
    assert!((o.spin / 15.0 - 1.0).abs() < 0.01, "holder spin {}", o.spin);
    // reversing the spin reverses the precession sense of the same physics
    let (fwd_rev, _, _) = run_whirl(0.02, -15.0, 6.0);
    assert!((fwd_rev - 15.0).abs() < 1.5, "reversed spin, low friction: {fwd_rev}");
}

/// A stabilizer (Table 5.1 element, 8.375-in blades) pressed against an 8.5-in wall with 10 kN.
/// At 60 rpm (sliding) the friction torque equals μ_k·N·r_c within 2 %. Turning at 0.02 rad/s (slip ≈ v_Coul, the
/// stiff part of the regularised Stribeck law) the run is stable and smooth, the torque stays within the breakaway
/// bound μ_s·N·r_c, and the capped (default) friction agrees with the plain explicit law within 1 % (it does not
/// bias the resolved physics).
fn stabilizer_contact(w: f64, implicit_friction: bool) -> Result<(f64, f64, f64)> {
    let steel = Material::steel();
    let collar = Element::tube(ElementKind::DrillCollar, 2.35, 0.08255, 0.0357, steel).unwrap();
    let stab = Element::tube(ElementKind::Stabilizer, 1.5, 0.08255, 0.0357, steel)
        .unwrap()
        .with_contact_radius(0.10635)
        .with_compliance(Compliances::table_5_1_stabilizer());
    let well = Wellbore {
        radius: 0.2159 / 2.0,
        contact: ContactParams {
            stiffness: 1e7,
            damping: 2e4,
            friction: StribeckFriction {
                static_coefficient: 0.35,
                kinetic_coefficient: 0.25,
                breakaway_velocity: 0.02,
                viscous: 0.0,
            },
        },
    };
    let top = EndBc { torsion: TorsionBc::Speed { speed: w, stiffness: None, damping: None }, ..EndBc::pinned_fixed() };
    let s = DrillString::builder()
        .repeat(2, collar.clone())
        .element(stab)
        .repeat(2, collar)
        .top(top)
        .bottom(EndBc {
            lateral: LateralBc::Pinned { stiffness: 1e8, damping: None },
            axial: AxialBc::Free,
            torsion: TorsionBc::Free,
        })
        .well(well)
        .gravity(0.0)
        .build()
        .unwrap();
    let mut st = s.zero_state();
    st.set_spin_rate(w);
    let push = 1e4;
    let mut sim =
        Simulator::new(s, IntegrationParams { output_rate: 100.0, implicit_friction, ..Default::default() }).unwrap();
    sim.set_state(st).unwrap();
    let mut load = LoadFn(move |_t: f64, _s: &StringState, f: &mut Forces| f.add_force(2, [push, 0.0, 0.0]));
    let (mut n_sum, mut t_sum, mut t2_sum, mut k) = (0.0, 0.0, 0.0, 0usize);
    sim.simulate(4.0, &mut load, |s| {
        if s.time() > 2.0 {
            let c = s.string().contact_force(s.state(), 2);
            n_sum += c.normal;
            t_sum += c.torque;
            t2_sum += c.torque * c.torque;
            k += 1;
        }
    })?;
    let kf = k as f64;
    Ok((n_sum / kf, t_sum / kf, (t2_sum / kf - (t_sum / kf).powi(2)).max(0.0).sqrt()))
}

#[test]
fn hard_stabilizer_contact_is_stable_and_gives_coulomb_torque() {
    let r_c = 0.10635;
    let (n, t, _) = stabilizer_contact(2.0 * std::f64::consts::PI, true).unwrap();
    assert!(n > 5e3, "normal force {n}");
    let expected = -0.25 * n * r_c;
    assert!((t - expected).abs() < 0.02 * expected.abs(), "friction torque {t} vs μ_k·N·r_c = {expected}");
    let (n, t, sd) = stabilizer_contact(0.02, true).unwrap();
    let (_, t_x, sd_x) = stabilizer_contact(0.02, false).unwrap();
    assert!(n > 5e3, "normal force {n}");
    assert!(t < 0.0 && t.abs() <= 1.05 * 0.35 * n * r_c, "near-stick torque {t}, bound {}", 0.35 * n * r_c);
    assert!(sd < 0.01 * t.abs() && sd_x < 0.01 * t_x.abs(), "torque fluctuation {sd} / {sd_x}");
    assert!((t - t_x).abs() < 0.01 * t_x.abs(), "implicit {t} vs explicit {t_x}");
}
