//! Self-test of the MPI transport: run under `mpirun -n N` (any N >= 1).
//!
//! It exercises every [`Comm`] method with rank-dependent data (an empty message, a 4 MiB
//! message, NaN in `max_f64`) and asserts the results on every rank; rank 0 prints
//! `mpi selftest ok: N ranks`. Arguments:
//! - `panic`: rank 1 (rank 0 if alone) panics after init, on the main thread, while the others
//!   wait in a collective; the job must end non-zero within seconds.
//! - `panic-thread`: the same, from a rayon worker thread.
//!
//! Started without a launcher it runs as one process without initialising MPI.

use firn_mpi::mpi_comm::{self, MpiComm};
use firn_mpi::{Comm, CommExt, Traffic};
use std::time::Instant;

/// Deterministic bytes of a message from `src` to `dst` of length `len`.
fn payload(src: usize, dst: usize, len: usize) -> Vec<u8> {
    (0..len)
        .map(|i| (i.wrapping_mul(31) ^ (src * 7 + dst * 13)) as u8)
        .collect()
}

/// The length of `src`'s `exchange` message to `dst`, or `None` for no message.
/// Every third pair sends nothing, rank 0 -> 1 sends an empty message, rank 1 -> 0 sends 4 MiB.
fn sparse_len(src: usize, dst: usize) -> Option<usize> {
    match (src, dst) {
        (0, 1) => Some(0),
        (1, 0) => Some(4 << 20),
        _ if (src + 2 * dst).is_multiple_of(3) => None,
        _ => Some(src * 100 + dst),
    }
}

fn selftest(mut c: MpiComm) {
    let (r, n) = (c.rank(), c.size());
    assert_eq!(
        Some(n),
        firn_mpi::launcher::launched_size(),
        "world size != launcher size"
    );
    assert!(r < n);
    let t0 = Instant::now();
    let mut expect = Traffic::default();

    // exchange: sparse, receivers do not know their senders.
    for round in 0..3 {
        let sends: Vec<_> = (0..n)
            .filter(|&d| d != r)
            .filter_map(|d| sparse_len(r, d).map(|len| (d, payload(r, d, len + round))))
            .collect();
        for (_, b) in &sends {
            expect.bytes_sent += b.len() as u64;
            expect.messages += 1;
        }
        let got = c.exchange(sends);
        let want: Vec<_> = (0..n)
            .filter(|&s| s != r)
            .filter_map(|s| sparse_len(s, r).map(|len| (s, payload(s, r, len + round))))
            .collect();
        assert_eq!(got.len(), want.len(), "rank {r}: exchange sources");
        for (g, w) in got.iter().zip(&want) {
            assert_eq!(g.0, w.0, "rank {r}: exchange source order");
            assert!(g.1 == w.1, "rank {r}: exchange payload from {}", g.0);
        }
    }
    // Empty exchange: nobody sends anything.
    assert!(c.exchange(Vec::new()).is_empty());
    // Full exchange of empty messages: everyone hears from everyone.
    let got = c.exchange(
        (0..n)
            .filter(|&d| d != r)
            .map(|d| (d, Vec::new()))
            .collect(),
    );
    expect.messages += n as u64 - 1;
    assert_eq!(
        got,
        (0..n)
            .filter(|&s| s != r)
            .map(|s| (s, Vec::new()))
            .collect::<Vec<_>>()
    );

    // exchange_known: a ring both ways, with variable lengths (rank 0 sends 4 MiB up, empty down).
    if n > 1 {
        let up = (r + 1) % n;
        let down = (r + n - 1) % n;
        let len_up = |s: usize| if s == 0 { 4 << 20 } else { 10 * s + 1 };
        let len_down = |s: usize| if s == 0 { 0 } else { 3 * s };
        let mut sends = vec![(up, payload(r, up, len_up(r)))];
        if down != up {
            sends.push((down, payload(r, down, len_down(r))));
        }
        for (_, b) in &sends {
            expect.bytes_sent += b.len() as u64;
            expect.messages += 1;
        }
        let mut from = vec![down, up];
        from.sort();
        from.dedup();
        let got = c.exchange_known(sends, &from);
        assert_eq!(got.len(), from.len());
        for (src, bytes) in got {
            // From `down` comes its upward message, from `up` its downward one (n = 2: the same
            // rank, which sent only the upward message).
            let want = if src == down {
                payload(src, r, len_up(src))
            } else {
                payload(src, r, len_down(src))
            };
            assert!(bytes == want, "rank {r}: exchange_known from {src}");
        }
    }
    assert!(c.exchange_known(Vec::new(), &[]).is_empty());

    // all_gather: variable lengths, rank 0 empty, the last rank 4 MiB.
    let len = |s: usize| match s {
        0 => 0,
        s if s == n - 1 => 4 << 20,
        s => 5 * s,
    };
    let all = c.all_gather(payload(r, r, len(r)));
    assert_eq!(all.len(), n);
    for (s, b) in all.iter().enumerate() {
        assert!(*b == payload(s, s, len(s)), "rank {r}: all_gather of {s}");
    }
    assert_eq!(c.all_gather(Vec::new()), vec![Vec::<u8>::new(); n]);
    let u = c.all_gather_u64(&[r as u64, u64::MAX - r as u64]);
    assert_eq!(
        u,
        (0..n as u64)
            .map(|s| vec![s, u64::MAX - s])
            .collect::<Vec<_>>()
    );

    // max_f64: rank-dependent values, NaN on the last rank only, signed zeros, infinities.
    let last = r == n - 1;
    let mut v = [
        r as f64,
        -(r as f64) - 1.0,
        if last { f64::NAN } else { r as f64 },
        if last { -f64::NAN } else { -1.0 },
        if r == 0 { 0.0 } else { -0.0 },
        f64::NEG_INFINITY,
        if r == 0 { f64::INFINITY } else { 1e300 },
        1.5e-310 * (r + 1) as f64,
    ];
    c.max_f64(&mut v);
    assert_eq!(v[0], (n - 1) as f64);
    assert_eq!(v[1], -1.0);
    assert!(v[2].is_nan() && v[3].is_nan(), "rank {r}: NaN lost: {v:?}");
    assert_eq!(v[4].to_bits(), 0.0f64.to_bits());
    assert_eq!(v[5], f64::NEG_INFINITY);
    assert_eq!(v[6], f64::INFINITY);
    assert_eq!(v[7], 1.5e-310 * n as f64);
    let mut empty: [f64; 0] = [];
    c.max_f64(&mut empty);
    assert!(c.any(r == n - 1));
    assert!(!c.any(false));

    assert_eq!(c.traffic(), expect, "rank {r}: traffic");
    let t = t0.elapsed();
    // Everyone must have finished before rank 0 reports.
    c.all_gather(Vec::new());
    if r == 0 {
        println!(
            "mpi selftest ok: {n} ranks ({:.1} ms)",
            t.as_secs_f64() * 1e3
        );
    }
}

fn main() {
    mpi_comm::install_abort_on_panic();
    let mode = std::env::args().nth(1).unwrap_or_default();
    let comm = match mpi_comm::init() {
        Ok(Some(c)) => c,
        Ok(None) => {
            println!("mpi selftest: no launcher, ran as one process without MPI");
            return;
        }
        Err(e) => {
            eprintln!("mpi selftest: {e}");
            std::process::exit(2);
        }
    };
    let mut c = comm;
    match mode.as_str() {
        "" => selftest(c),
        "panic" | "panic-thread" => {
            // Rank 1 panics (rank 0 on a one-rank run).
            let victim = 1.min(c.size() - 1);
            if c.rank() == victim {
                if mode == "panic" {
                    panic!("deliberate panic on rank {victim}");
                }
                rayon::scope(|s| {
                    s.spawn(|_| panic!("deliberate panic on rank {victim}, in a rayon worker"));
                });
            }
            // The others wait for rank 1 in a collective; only MPI_Abort can end them.
            c.all_gather(vec![1]);
            eprintln!(
                "rank {}: passed the collective, which must not happen",
                c.rank()
            );
            std::process::exit(0);
        }
        other => {
            eprintln!(
                "mpi selftest: unknown argument {other:?} (expected none, panic or panic-thread)"
            );
            std::process::exit(2);
        }
    }
}
