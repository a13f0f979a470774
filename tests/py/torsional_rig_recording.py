#!/usr/bin/env python3
"""A torsional test rig recording made without drilltwin: an independent model, an independent writer.

The rig is the classic two-inertia model of a torsional stick-slip test rig: a drive-side inertia
J1 on a PI speed controller, a shaft of stiffness k and damping c, and a lower disc J2 on a brake
with a Stribeck friction law and a Karnopp stick band (the disc stops exactly and stays stuck
while the shaft torque is below the breakaway torque). It is integrated here with a
semi-implicit Euler step in plain Python, sampled at 1 kHz with seeded Gaussian sensor noise,
and written with the Python `mcap` package as JSON channels on the topics of
datasets/mappings/drilltwin_export.toml.

    python tests/py/torsional_rig_recording.py OUT_DIR

Writes OUT_DIR/torsional_rig.mcap (surface speed, torque and the lower disc's speed on
/downhole/bit_speed), OUT_DIR/torsional_rig_speed_only.mcap,
OUT_DIR/steady_rig.mcap (the same rig at a speed where it turns steadily) and
OUT_DIR/torsional_rig.json with the model's parameters and the features of the noise-free
signals computed here, independently of drilltwin:
  frequency_hz  1 / mean period between upward mean crossings of the surface speed
  surface_ssi   median over 5 s windows of (max - min) / (2 mean) of the surface speed
                (100 Hz block means, as the label's definition on the analysis grid)
  bit_ssi       the same of the lower disc's speed
  sticking_fraction  share of samples with the lower disc below 0.1 rad/s
"""

import json
import math
import random
import sys
from pathlib import Path

from mcap.writer import CompressionType, Writer

T0_NS = 1_700_000_000_000_000_000
RATE_HZ = 1000.0
SUBSTEPS = 10

RIG = {
    "j_drive_kg_m2": 0.12,
    "shaft_stiffness_n_m_rad": 35.0,
    "shaft_damping_n_m_s_rad": 0.02,
    "j_disc_kg_m2": 0.10,
    "kp_n_m_s_rad": 5.3,
    "ki_n_m_rad": 118.0,
    "torque_limit_n_m": 15.0,
    "normal_force_n": 200.0,
    "friction_radius_m": 0.05,
    "mu_static": 0.8,
    "mu_kinetic": 0.3,
    "stribeck_speed_rad_s": 4.0,
    "speed_noise_rad_s": 0.05,
    "disc_speed_noise_rad_s": 0.05,
    "torque_noise_n_m": 0.02,
}


def simulate(rpm, seconds, seed):
    """Surface speed (rad/s), shaft torque at the drive (N m) and disc speed (rad/s), noise-free, at RATE_HZ."""
    p = RIG
    h = 1.0 / (RATE_HZ * SUBSTEPS)
    w_set = rpm * 2.0 * math.pi / 60.0
    j1, j2, k, c = p["j_drive_kg_m2"], p["j_disc_kg_m2"], p["shaft_stiffness_n_m_rad"], p["shaft_damping_n_m_s_rad"]
    wr = p["normal_force_n"] * p["friction_radius_m"]
    ms, mk, ws = p["mu_static"], p["mu_kinetic"], p["stribeck_speed_rad_s"]
    w1 = w2 = twist = integral = 0.0  # start from rest
    stick_band = 1e-3
    speed, torque, disc = [], [], []
    n = int(seconds * RATE_HZ)
    for i in range(n * SUBSTEPS):
        shaft = k * twist + c * (w1 - w2)
        drive = p["kp_n_m_s_rad"] * (w_set - w1) + p["ki_n_m_rad"] * integral
        drive = max(-p["torque_limit_n_m"], min(p["torque_limit_n_m"], drive))
        w1 += h * (drive - shaft) / j1
        if abs(w2) < stick_band and abs(shaft) <= wr * ms:
            w2 = 0.0  # stuck: the brake holds whatever the shaft applies, up to breakaway
        else:
            mu = mk + (ms - mk) * math.exp(-abs(w2) / ws)
            sign = 1.0 if (w2 > 0 or (w2 == 0 and shaft > 0)) else -1.0
            w2_new = w2 + h * (shaft - wr * mu * sign) / j2
            # Friction cannot reverse the disc: it stops at zero instead.
            w2 = 0.0 if w2 != 0.0 and w2_new * w2 < 0 else w2_new
        twist += h * (w1 - w2)
        integral += h * (w_set - w1)
        if i % SUBSTEPS == SUBSTEPS - 1:
            speed.append(w1)
            torque.append(k * twist + c * (w1 - w2))
            disc.append(w2)
    return speed, torque, disc


def ssi(speed):
    """Median over 5 s windows of (max - min) / (2 mean) of 100 Hz block means."""
    blocks = [sum(speed[i:i + 10]) / 10 for i in range(0, len(speed) - 9, 10)]
    win = 500
    ssis = []
    for a in range(0, len(blocks) - win + 1, win):
        w = blocks[a:a + win]
        ssis.append((max(w) - min(w)) / (2 * abs(sum(w) / len(w))))
    ssis.sort()
    mid = len(ssis) // 2
    return ssis[mid] if len(ssis) % 2 else 0.5 * (ssis[mid - 1] + ssis[mid])


def features(speed):
    """Frequency from mean crossings, SSI from 5 s windows of 100 Hz block means."""
    m = sum(speed) / len(speed)
    ups = [i for i in range(1, len(speed)) if speed[i - 1] < m <= speed[i]]
    # Ignore chatter: keep crossings at least 0.1 s apart.
    kept = []
    for i in ups:
        if not kept or i - kept[-1] > 0.1 * RATE_HZ:
            kept.append(i)
    freq = (len(kept) - 1) / ((kept[-1] - kept[0]) / RATE_HZ) if len(kept) > 2 else 0.0
    return freq, ssi(speed)


def write(path, speed, torque, seed, disc=None):
    rng = random.Random(seed)
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile="", library="torsional_rig_recording.py")
        schema = w.register_schema(
            name="Value", encoding="jsonschema",
            data=json.dumps({"type": "object", "properties": {"value": {"type": "number"}}}).encode())
        chans = [("/surface/rotary_speed", speed, RIG["speed_noise_rad_s"])]
        if torque is not None:
            chans.append(("/surface/surface_torque", torque, RIG["torque_noise_n_m"]))
        if disc is not None:
            chans.append(("/downhole/bit_speed", disc, RIG["disc_speed_noise_rad_s"]))
        ids = [w.register_channel(topic=t, message_encoding="json", schema_id=schema) for t, _, _ in chans]
        for k in range(len(speed)):
            t = T0_NS + int(k * 1e9 / RATE_HZ)
            for cid, (_, series, sd) in zip(ids, chans):
                v = series[k] + rng.gauss(0.0, sd)
                w.add_message(channel_id=cid, log_time=t, publish_time=t, data=json.dumps({"value": v}).encode())
        w.finish()


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    warmup = 3.0
    speed, torque, disc = simulate(40.0, 33.0, 1)
    cut = int(warmup * RATE_HZ)
    speed, torque, disc = speed[cut:], torque[cut:], disc[cut:]
    freq, surface_ssi = features(speed)
    bit_ssi = ssi(disc)
    sticking = sum(1 for w in disc if abs(w) < 0.1) / len(disc)
    write(out / "torsional_rig.mcap", speed, torque, 11, disc)
    write(out / "torsional_rig_speed_only.mcap", speed, None, 12)
    steady, steady_torque, _ = simulate(120.0, 23.0, 2)
    write(out / "steady_rig.mcap", steady[cut:], steady_torque[cut:], 13)
    sfreq, sssi = features(steady[cut:])
    (out / "torsional_rig.json").write_text(json.dumps(
        {"rig": RIG, "rpm": 40.0, "frequency_hz": freq, "surface_ssi": surface_ssi, "bit_ssi": bit_ssi,
         "sticking_fraction": sticking, "steady_rpm": 120.0, "steady_surface_ssi": sssi},
        indent=1))
    print(f"torsional rig: {freq:.3f} Hz, surface SSI {surface_ssi:.3f}, bit SSI {bit_ssi:.3f}, "
          f"sticking {sticking:.3f}; steady rig SSI {sssi:.4f}; wrote {out}")


if __name__ == "__main__":
    main()
