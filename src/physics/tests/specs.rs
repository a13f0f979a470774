//! String definitions (`strings/*.toml`): parse, validate, build; invalid specs name the key.
//! In the main crate the files live in `datasets/strings/`: change [`STRINGS_DIR`].

use crate::physics::modal::{Family, natural_frequencies, natural_frequencies_at, static_equilibrium};
use crate::physics::*;

/// Folder of the TOML string definitions, relative to the crate root.
const STRINGS_DIR: &str = "datasets/strings";

fn load(name: &str) -> StringSpec {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(STRINGS_DIR).join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    toml::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn parse(text: &str) -> Result<StringSpec, toml::de::Error> {
    toml::from_str(text)
}

#[test]
fn lab_rig_parses_and_builds() {
    let spec = load("lab_rig.toml");
    spec.check().unwrap();
    let s = spec.build().unwrap();
    assert_eq!(s.n_segments(), 9);
    assert!(s.elements().iter().any(|e| e.kind == ElementKind::FlexibleCoupling && e.coupling.is_some()));
    assert!(s.interfaces().iter().any(|i| i.coupling.is_some()));
    assert!(s.length() > 1.0 && s.length() < 5.0);
    // First torsional mode, by hand (see `LabRigHand`): the lower part on the coupling, the coupling in
    // series with the stiff remainder of the chain. `modal` holds the axial DOFs fixed, so the
    // coupling's shortening kink adds k_a·s'(0)² at full interface axial stiffness.
    let hand = LabRigHand::new();
    let f = natural_frequencies(&s, Family::Torsional).unwrap();
    let want = hand.frequency(hand.k_locked());
    assert!((f[0] / want - 1.0).abs() < 0.01, "lab rig f1 torsional {} vs hand {want} Hz", f[0]);
    assert!((want - 4.14).abs() < 0.02, "hand value {want}");
}

/// The lab rig's first torsional mode from `datasets/strings/lab_rig.toml` and the thesis's
/// eq. 6.5–6.6, by hand (values typed here, not taken from the assembly).
///
/// Coupling at zero twist: eq. 6.6 slope 0.0699 N·m/rad × `torque_scale` 10 = 0.699 N·m/rad, and the
/// |θ| kink of eq. 6.5, slope s'(0) = 0.0005 m/rad, which adds k_ax·s'(0)² (energy ½k_ax s²).
/// Below the coupling (one rigid body at this frequency, its own springs ≥ 500 N·m/rad): bit
/// 2e-3 kg·m² (file), holder ρπr⁴l/2 with r = 22.5 mm, l = 0.12 m, two 16 mm × 0.5 m solid pipes.
/// Above: the coupling is in series with the top spring (200 N·m/rad) and the interfaces up to it
/// (compliance of each interface = half of each neighbouring element's l/GJ); the same for the lower
/// interfaces. Those parts' own frequencies are ≥ 49 Hz, so their inertia is neglected; the
/// resulting error is of order (f1/49 Hz)² ≈ 0.7 % on f1², i.e. < 0.5 % on f1, hence the 1 %.
///
/// The hand value is 4.14 Hz, not the 2–3 Hz once claimed for this file: the kink term
/// k_ax·s'(0)² = 0.98 N·m/rad exceeds the torque slope 0.699. With the axial DOFs free (platform
/// 2e6 and base 1e5 N/m in series) it would fall to 0.02 N·m/rad and f1 to 2.73 Hz, but in the time
/// domain the static tension at the coupling (36 N) times s'(0) is a ±0.018 N·m sign(θ) torque, equal
/// to the elastic torque at 26 mrad, and above ~0.1 rad eq. 6.6's θ² term doubles the stiffness: the
/// rig has no amplitude range where a linear 2–3 Hz mode can be measured, so none is asserted.
struct LabRigHand {
    j_low: f64,
    c_rest: f64,
    k_torque: f64,
    s1: f64,
    k_ax_coupling: f64,
}

impl LabRigHand {
    fn new() -> Self {
        let pi = std::f64::consts::PI;
        let (rho, g, e) = (7850.0, 7.7e10, 2.0e11);
        let j_solid = |od: f64, l: f64| rho * pi * (od / 2.0f64).powi(4) * l / 2.0;
        let c_tors =
            |od: f64, id: f64, l: f64, g: f64| l / (g * pi * ((od / 2.0f64).powi(4) - (id / 2.0f64).powi(4)) / 2.0);
        let c_ax = |od: f64, id: f64, l: f64, e: f64| l / (e * pi * ((od / 2.0f64).powi(2) - (id / 2.0f64).powi(2)));
        let j_low = 2.0e-3 + j_solid(0.045, 0.12) + 2.0 * j_solid(0.016, 0.5);
        let (td, pipe) = (c_tors(0.040, 0.0, 0.10, g), c_tors(0.016, 0.0, 0.5, g));
        let body = c_tors(0.040, 0.010, 0.06, 3.5e7);
        let (holder, bit) = (c_tors(0.045, 0.0, 0.12, g), c_tors(0.050, 0.0, 0.05, g));
        // top spring, td|p, p|p, p|p, p|body; holder|p, p|p, p|bit
        let c_rest = 1.0 / 200.0
            + 0.5 * (td + pipe)
            + 2.0 * pipe
            + 0.5 * (pipe + body)
            + 0.5 * (holder + pipe)
            + pipe
            + 0.5 * (pipe + bit);
        let k_ax_coupling = 2.0 / (c_ax(0.040, 0.010, 0.06, 1.0e8) + c_ax(0.045, 0.0, 0.12, e));
        Self { j_low, c_rest, k_torque: 10.0 * 0.0699, s1: 0.0005, k_ax_coupling }
    }
    /// Coupling stiffness with the axial DOFs held (what `modal` linearises).
    fn k_locked(&self) -> f64 {
        self.k_torque + self.k_ax_coupling * self.s1 * self.s1
    }
    fn frequency(&self, k_coupling: f64) -> f64 {
        let k = 1.0 / (1.0 / k_coupling + self.c_rest);
        (k / self.j_low).sqrt() / (2.0 * std::f64::consts::PI)
    }
}

#[test]
fn ch3_string_parses_and_builds() {
    let s = load("ch3_fluid_string.toml").build().unwrap();
    assert_eq!(s.n_segments(), 22);
    let fl = s.fluid().unwrap();
    assert_eq!(fl.lateral_damping, LateralDampingModel::Eq36);
    // d_min at zero eccentricity = 36.46 mm (Table 3.2 geometry)
    let w = s.well().unwrap();
    assert!((w.radius - s.elements()[0].outer_radius - 0.03646).abs() < 1e-9);
}

#[test]
fn ch5_field_string_parses_and_places_stabilizers() {
    let s = load("ch5_field_string.toml").build().unwrap();
    assert_eq!(s.n_segments(), 150 + 20 + 4 + 2);
    let pipe: f64 = s.elements().iter().filter(|e| e.kind == ElementKind::DrillPipe).map(|e| e.length).sum();
    assert!((pipe - 1491.0).abs() < 0.01, "pipe length {pipe}");
    let bha = s.length() - pipe;
    assert!((bha - 64.4).abs() < 1e-6, "BHA length {bha}");
    // distances from the bit to the bottom of each stabilizer
    let mut below = 0.0;
    let mut d = Vec::new();
    for e in s.elements().iter().rev() {
        if e.kind == ElementKind::Stabilizer {
            d.push(below);
        }
        below += e.length;
    }
    assert_eq!(d.len(), 2);
    assert!((d[0] - 23.32).abs() < 2.35 / 2.0 + 1e-9, "D2 placed at {}", d[0]);
    assert!((d[1] - 61.4).abs() < 2.35 / 2.0 + 1.5, "D1 placed at {}", d[1]);
    assert!(s.elements().iter().filter(|e| e.kind == ElementKind::Stabilizer).all(|e| e.compliance.axial == 1.2e-10));
}

/// Coarser pipe lumping keeps the frequencies of interest: with 50 pipe elements (29.8 m) instead of 150 (9.94 m)
/// the first three axial and torsional frequencies and the first three lateral frequencies (tension-stiffened,
/// about the static equilibrium) agree within 1 %.
#[test]
fn field_string_pipe_lumping_converges() {
    let fine = load("ch5_field_string.toml");
    let mut coarse = fine.clone();
    coarse.elements[0].count = Some(50);
    coarse.elements[0].length = 1491.0 / 50.0;
    let scale = coarse.elements[0].length / fine.elements[0].length;
    let c = coarse.elements[0].compliance.unwrap();
    coarse.elements[0].compliance = Some(Compliances {
        axial: c.axial * scale,
        shear: c.shear * scale,
        bending: c.bending * scale,
        torsional: c.torsional * scale,
    });
    let (sf, sc) = (fine.build().unwrap(), coarse.build().unwrap());
    for fam in [Family::Axial, Family::Torsional] {
        let (a, b) = (natural_frequencies(&sf, fam).unwrap(), natural_frequencies(&sc, fam).unwrap());
        for k in 0..3 {
            assert!((a[k] - b[k]).abs() / a[k] < 0.01, "{fam:?} mode {}: {} vs {}", k + 1, a[k], b[k]);
        }
    }
    let (ef, ec) = (static_equilibrium(&sf).unwrap(), static_equilibrium(&sc).unwrap());
    let (a, b) = (
        natural_frequencies_at(&sf, Family::Lateral, &ef).unwrap(),
        natural_frequencies_at(&sc, Family::Lateral, &ec).unwrap(),
    );
    for k in 0..3 {
        assert!((a[k] - b[k]).abs() / a[k] < 0.01, "lateral mode {}: {} vs {}", k + 1, a[k], b[k]);
    }
}

const MINIMAL: &str = r#"
name = "t"
[materials.steel]
youngs_modulus = 2.0e11
shear_modulus = 7.7e10
density = 7850.0
[top]
lateral = "pinned"
axial = "fixed"
[[elements]]
kind = "drill_pipe"
length = 10.0
outer_diameter = 0.127
inner_diameter = 0.108
material = "steel"
"#;

fn err_key(text: &str) -> String {
    match parse(text).unwrap().check().unwrap_err() {
        PhysicsError::InvalidSpec { key, .. } => key,
        other => panic!("unexpected {other}"),
    }
}

#[test]
fn minimal_spec_is_valid() {
    parse(MINIMAL).unwrap().check().unwrap();
}

#[test]
fn invalid_specs_name_the_key() {
    assert_eq!(err_key(&MINIMAL.replace("length = 10.0", "length = 0.0")), "elements[0].length");
    assert_eq!(err_key(&MINIMAL.replace("length = 10.0", "length = -3.0")), "elements[0].length");
    assert_eq!(
        err_key(&MINIMAL.replace("inner_diameter = 0.108", "inner_diameter = 0.127")),
        "elements[0].inner_diameter"
    );
    assert_eq!(
        err_key(&MINIMAL.replace("inner_diameter = 0.108", "inner_diameter = 0.2")),
        "elements[0].inner_diameter"
    );
    assert_eq!(err_key(&MINIMAL.replace("material = \"steel\"", "material = \"unobtainium\"")), "elements[0].material");
    assert_eq!(
        err_key(&MINIMAL.replace("axial = \"fixed\"", "axial = \"fixed\"\ntorsion = \"speed\"")),
        "top.speed_rpm"
    );
    assert_eq!(
        err_key(&format!("{MINIMAL}\n[well]\ndiameter = 0.1\ncontact_stiffness = 1e6\n")),
        "elements[0].contact_diameter"
    );
    assert_eq!(err_key(&format!("{MINIMAL}\n[well]\ndiameter = -0.3\ncontact_stiffness = 1e6\n")), "well.diameter");
    assert_eq!(
        err_key(&MINIMAL.replace("youngs_modulus = 2.0e11", "youngs_modulus = -1.0")),
        "elements[0].material.youngs_modulus"
    );
}

/// `inclination_deg` is optional (default vertical), converted to radians, and anything outside 0 ≤ inc < 90 or
/// non-finite is rejected naming the key; the builder checks the radian value the same way.
#[test]
fn inclination_deg_is_validated() {
    assert_eq!(parse(MINIMAL).unwrap().build().unwrap().inclination(), 0.0);
    let s = parse(&format!("inclination_deg = 30.0\n{MINIMAL}")).unwrap().build().unwrap();
    assert!((s.inclination() - std::f64::consts::PI / 6.0).abs() < 1e-15);
    let seg = &s.segments()[0];
    assert!((seg.axial_weight - seg.net_weight * 0.75f64.sqrt()).abs() < 1e-9 * seg.net_weight);
    assert!((seg.lateral_weight - 0.5 * seg.net_weight).abs() < 1e-9 * seg.net_weight);
    for bad in ["90.0", "-1.0", "120.0", "nan", "inf"] {
        let text = format!("inclination_deg = {bad}\n{MINIMAL}");
        assert_eq!(err_key(&text), "inclination_deg", "inclination_deg = {bad}");
        let msg = parse(&text).unwrap().check().unwrap_err().to_string();
        assert!(msg.contains("inclination_deg") && msg.contains("90"), "{msg}");
    }
    let e = Element::tube(ElementKind::DrillPipe, 10.0, 0.0635, 0.054, Material::steel()).unwrap();
    for bad in [std::f64::consts::FRAC_PI_2, -0.1, f64::NAN] {
        let r = DrillString::builder().element(e.clone()).inclination(bad).build();
        assert!(matches!(r, Err(PhysicsError::InvalidSpec { ref key, .. }) if key == "inclination"), "{bad}");
    }
}

#[test]
fn unknown_kinds_and_fields_are_rejected_by_the_parser() {
    let e = parse(&MINIMAL.replace("kind = \"drill_pipe\"", "kind = \"drill_banana\"")).unwrap_err().to_string();
    assert!(e.contains("drill_banana") && e.contains("unknown variant"), "{e}");
    let e = parse(&MINIMAL.replace("length = 10.0", "length = 10.0\nlenght = 3.0")).unwrap_err().to_string();
    assert!(e.contains("lenght"), "{e}");
    let e = parse(&MINIMAL.replace("material = \"steel\"", "")).unwrap_err().to_string();
    assert!(e.contains("material"), "{e}");
}

/// Thesis §3.3 scenario on the chapter 3 string: mass imbalance at element 11, lateral impulse at
/// element 10, pinned ends, at 30 rpm ("lower speeds"). §3.3 gives its results only as Fig. 3.19
/// (no tabulated values), so the magnitude cannot be compared; the sign it states is checked:
/// "models with fixed damping constants underestimate the bending moment fluctuation at lower
/// speeds" (§3.5). Its other remark, a "lower decay" with the damping model (Fig. 3.19.a), is
/// not reproduced (equal decay within 0.1 %). The constant model gets ζ = eq. 3.6 at zero eccentricity for this
/// fluid (0.1348, as `pipelines/fluid_study.toml`), so the two differ only through the
/// eccentricity dependence. Fluctuation = √(var M_xz + var M_yz) at interface 11, as the
/// `fluid_study` stage; decay = fluctuation over 3–6 s / over 0.5–3 s.
#[test]
fn ch3_scenario_runs_and_fluid_model_matters() {
    let zeta_centred = zeta_eq36(36.46, 5.0, 1.0, 1375.0, 0.8) / 100.0;
    assert!((zeta_centred - 0.1348).abs() < 5e-5, "{zeta_centred}");
    let run = |model: LateralDampingModel| -> (f64, f64, usize) {
        let mut spec = load("ch3_fluid_string.toml");
        if let Some(f) = spec.fluid.as_mut() {
            f.lateral_damping = model;
            f.constant_damping_ratio = zeta_centred;
        }
        let s = spec.build().unwrap();
        let w = std::f64::consts::PI; // 30 rpm
        let mut st = static_equilibrium(&s).unwrap();
        st.set_spin_rate(w);
        let mut sim = Simulator::new(s, IntegrationParams { output_rate: 200.0, ..Default::default() }).unwrap();
        sim.set_state(st).unwrap();
        let impulse = LoadFn(|t: f64, _s: &StringState, f: &mut Forces| {
            if (0.1..0.12).contains(&t) {
                f.add_force(9, [2.0e4, 0.0, 0.0]);
            }
        });
        let mut loads = (MassImbalance { segment: 10, mass_eccentricity: 2.0, phase: 0.0 }, impulse);
        let mut early = Vec::new();
        let mut late = Vec::new();
        let mut contacts = 0;
        sim.simulate(6.0, &mut loads, |s| {
            let l = s.interface_loads(11).unwrap();
            if (0.5..3.0).contains(&s.time()) {
                early.push((l.bending_xz, l.bending_yz));
            } else if s.time() >= 3.0 {
                late.push((l.bending_xz, l.bending_yz));
            }
            contacts += (0..22).filter(|&i| s.string().contact_force(s.state(), i).normal > 0.0).count();
        })
        .unwrap();
        let fluct = |v: &[(f64, f64)]| {
            let n = v.len() as f64;
            let (mx, my) = (v.iter().map(|p| p.0).sum::<f64>() / n, v.iter().map(|p| p.1).sum::<f64>() / n);
            (v.iter().map(|p| (p.0 - mx).powi(2) + (p.1 - my).powi(2)).sum::<f64>() / n).sqrt()
        };
        (fluct(&early), fluct(&late), contacts)
    };
    let (e36, l36, c36) = run(LateralDampingModel::Eq36);
    let (ec, lc, _) = run(LateralDampingModel::Constant);
    assert!(c36 > 0, "the impulse and imbalance should bring the string to the wall");
    // Sign (§3.5): the constant model underestimates the fluctuation at low speed, in both windows
    // (measured +3.8 % in each: 109.7 vs 105.6 and 33.3 vs 32.1 N·m).
    assert!(e36 > ec && l36 > lc, "eq. 3.6 {e36}/{l36} vs constant {ec}/{lc} N·m");
    // "Lower decay" is not reproduced: the late/early ratios agree within 0.1 % (0.30397 vs 0.30392),
    // so only that they do not differ the other way by more is held here; docs/physics.md says so.
    assert!((l36 / e36) / (lc / ec) > 0.999, "decay eq. 3.6 {} vs constant {}", l36 / e36, lc / ec);
}

/// Stabilizers (blade diameter close to gauge) are the first to touch the wall when the BHA is displaced uniformly.
#[test]
fn stabilizers_touch_first() {
    let s = load("ch5_field_string.toml").build().unwrap();
    let mut st = static_equilibrium(&s).unwrap();
    let stab_clear = s
        .segments()
        .iter()
        .zip(s.elements())
        .filter(|(_, e)| e.kind == ElementKind::Stabilizer)
        .map(|(g, _)| g.clearance)
        .fold(f64::INFINITY, f64::min);
    for i in 0..s.n_segments() {
        *st.pos_mut(i, DOF_X) = stab_clear + 1e-3;
    }
    for (i, e) in s.elements().iter().enumerate() {
        let touching = s.contact_force(&st, i).normal > 0.0;
        assert_eq!(touching, e.kind == ElementKind::Stabilizer, "element {i} {:?}", e.kind);
    }
}
