use drilltwin::calibrate::*;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let text = std::fs::read_to_string(&args[1]).unwrap();
    let mut doc: toml::Value = toml::from_str(&text).unwrap();
    for kv in &args[2..] {
        let (k, v) = kv.split_once('=').unwrap();
        drilltwin::study::patch_value(&mut doc, k, &toml::Value::Float(v.parse().unwrap())).unwrap();
    }
    let obj = RigObjective {
        document: doc.clone(),
        parameters: vec![],
        targets: vec![],
        duration_s: std::env::var("DUR").map(|v| v.parse().unwrap()).unwrap_or(15.0),
        warmup_s: 3.0,
        seed: 1,
    };
    let (_, rig) = obj.rig_at(&[]).unwrap();
    let t = Target {
        recording_id: "x".into(),
        setpoint_rpm: None,
        features: vec![
            TargetFeature { feature: Feature::TorqueFluctuation, recorded: 0.0, tolerance: 1.0 },
            TargetFeature { feature: Feature::BitSsi, recorded: 0.0, tolerance: 1.0 },
        ],
    };
    let t0 = std::time::Instant::now();
    let (sig, s) = obj.simulate(&rig, &t).unwrap();
    eprintln!("wall {:.2}s", t0.elapsed().as_secs_f64());
    for (f, v) in &sig.values {
        println!("{:24} {:10.4}", f.name(), v);
    }
    println!("strength {:.3}", sig.oscillation_strength);
    if let Ok(path) = std::env::var("MCAP_OUT") {
        use drilltwin::recordings::export::*;
        let series = [
            ExportSeries {
                topic: "/surface/rotary_speed",
                quantity: "rotary_speed",
                unit: "rad/s",
                t_s: &s.t_s,
                values: &s.rotary_speed,
            },
            ExportSeries {
                topic: "/surface/surface_torque",
                quantity: "surface_torque",
                unit: "N*m",
                t_s: &s.t_s,
                values: &s.surface_torque,
            },
        ];
        let series = if std::env::var("SPEED_ONLY").is_ok() { &series[..1] } else { &series[..] };
        let bytes = write_run(series, &Default::default(), &ExportOptions::default()).unwrap();
        std::fs::write(path, bytes).unwrap();
    }
    let n = s.rotary_speed.len();
    for i in (0..n.min(3000)).step_by(50) {
        eprint!("{:.1}/{:.1} ", s.rotary_speed[i], s.bit_speed[i]);
    }
    eprintln!();
}
