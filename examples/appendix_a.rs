//! Prints the thesis Appendix A figures, as written and corrected.
use drilltwin::fatigue::{TailRule, thesis_appendix_a};

fn main() {
    for (name, r) in [
        ("as_written", thesis_appendix_a::as_written()),
        ("corrected", thesis_appendix_a::corrected()),
        ("corrected_extrapolated", thesis_appendix_a::corrected_with_tail(TailRule::Extrapolate)),
    ] {
        println!("{name}: {r:?}");
    }
}
