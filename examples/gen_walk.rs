//! Writes a seeded 1e7-sample random walk as raw little-endian f64 (for quick local timing).
fn main() -> std::io::Result<()> {
    let path = std::env::args().nth(1).unwrap_or_else(|| "walk.f64".into());
    let n: usize = std::env::args().nth(2).and_then(|s| s.parse().ok()).unwrap_or(10_000_000);
    let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut x = 0.0f64;
    let mut out = Vec::with_capacity(8 * n);
    for _ in 0..n {
        s ^= s >> 12;
        s ^= s << 25;
        s ^= s >> 27;
        let u = (s.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64;
        x += 2.0 * u - 1.0;
        out.extend_from_slice(&x.to_le_bytes());
    }
    std::fs::write(path, out)
}
