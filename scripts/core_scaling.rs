//! How much two threads of plain arithmetic gain over one on this machine:
//! the ceiling for `spacetime bench --parallel`'s speed-up.
//!
//! `rustc -O scripts/core_scaling.rs -o /tmp/core_scaling && /tmp/core_scaling`

use std::time::Instant;

/// A dependent chain of multiply-adds (no memory traffic).
fn work(n: u64) -> u64 {
    let mut x = 1u64;
    for i in 0..n {
        x = x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(i);
    }
    x
}

fn main() {
    let n = 400_000_000;
    for _ in 0..3 {
        let t = Instant::now();
        let a = work(n);
        let one = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let other = std::thread::spawn(move || work(n));
        let b = work(n);
        let c = other.join().unwrap_or(0);
        let two = t.elapsed().as_secs_f64();
        assert!(a == b && b == c);
        println!(
            "one thread {one:.3} s; two threads, the same work each, {two:.3} s: {:.2}x the throughput",
            2.0 * one / two
        );
    }
}
