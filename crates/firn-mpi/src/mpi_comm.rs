//! The MPI transport over rsmpi: one rank per process, started by a launcher (`mpirun`,
//! `mpiexec`, `srun`).
//!
//! A binary built with the cargo feature `mpi` still runs as one plain process when started
//! without a launcher: [`init`] looks at the launcher's environment first and only then pays for
//! `MPI_Init`. Call MPI (every [`Comm`] method) from the main thread only, outside
//! `rayon::ThreadPool::install`: the library is initialised with [`Threading::Funneled`].
//!
//! Messages are byte vectors; one message is limited to `i32::MAX` bytes (MPI counts are C
//! `int`s).

use crate::comm::{Comm, Traffic};
use crate::launcher::launcher_env;
use mpi::Threading;
use mpi::collective::SystemOperation;
use mpi::datatype::PartitionMut;
use mpi::environment::Universe;
use mpi::point_to_point::MatchedReceiveVec;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use mpi::{Count, Tag};

/// Tag of the payload messages of [`Comm::exchange`].
const TAG_EXCHANGE: Tag = 11;
/// Tag of the messages of [`Comm::exchange_known`].
const TAG_KNOWN: Tag = 12;

/// Exit status of a job ended by a panic on any rank (the status Rust gives a panicking `main`).
pub const PANIC_EXIT_CODE: i32 = 101;

/// Why [`init`] refused to start the MPI transport.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    /// The launcher started `announced` ranks but MPI sees a world of `world`: the binary is
    /// linked to another MPI implementation than the launcher's, and every process would run
    /// alone as "rank 0 of 1".
    #[error(
        "the launcher announced {announced} ranks ({var}={announced}) but MPI_Init gave a world \
         of {world}: this binary is linked to a different MPI than the launcher that started it \
         (e.g. Open MPI's library under MPICH's mpiexec, or the reverse); start it with the \
         mpirun of the MPI it is linked to (`ldd` on the binary shows which)"
    )]
    SizeMismatch {
        /// The environment variable that announced the size.
        var: &'static str,
        /// The rank count the launcher announced.
        announced: usize,
        /// The size of `MPI_COMM_WORLD`.
        world: usize,
    },
    /// MPI was initialised already in this process (`MPI_Init` can be called once).
    #[error("MPI is already initialised in this process (init can be called only once)")]
    AlreadyInitialized,
    /// The MPI library cannot call MPI from the main thread of a multi-threaded process.
    #[error(
        "the MPI library granted thread support {granted:?}, but firn needs at least Funneled \
         (rayon threads run beside the main thread, which alone calls MPI)"
    )]
    Threading {
        /// The level the library granted.
        granted: Threading,
    },
}

/// Start the MPI transport if a launcher started this process.
///
/// Returns `Ok(None)` without initialising MPI when none of [`crate::launcher::LAUNCHER_SIZE_VARS`] is set: the
/// binary then runs as one process (and saves the ~0.6 s `MPI_Init` costs a singleton).
/// Otherwise initialises MPI with [`Threading::Funneled`] and checks that the world has the size
/// the launcher announced, which catches a binary started by another MPI's launcher.
///
/// Call it once, from the main thread; MPI is finalised when the returned [`MpiComm`] drops.
pub fn init() -> Result<Option<MpiComm>, LaunchError> {
    let Some((var, announced)) = launcher_env() else {
        return Ok(None);
    };
    let (universe, granted) = mpi::initialize_with_threading(Threading::Funneled)
        .ok_or(LaunchError::AlreadyInitialized)?;
    if granted < Threading::Funneled {
        return Err(LaunchError::Threading { granted });
    }
    let world = universe.world();
    let (rank, size) = (world.rank() as usize, world.size() as usize);
    if size != announced {
        return Err(LaunchError::SizeMismatch {
            var,
            announced,
            world: size,
        });
    }
    Ok(Some(MpiComm {
        rank,
        size,
        traffic: Traffic::default(),
        _universe: universe,
    }))
}

/// Make a panic on any thread of this rank end the whole job: after the previous hook has
/// printed the message, the hook calls `MPI_Abort` on the world communicator with status
/// [`PANIC_EXIT_CODE`], so the other ranks do not hang in their next collective.
///
/// Install it once, at start-up (before or after [`init`]); while MPI is not initialised (a run
/// without a launcher) or after it was finalised, the hook only chains to the previous one and
/// the panic unwinds as usual. Note that it aborts on every panic, including one that would have
/// been caught later (`catch_unwind`, or rayon carrying a worker's panic to its caller): on a
/// distributed run no rank can recover alone.
pub fn install_abort_on_panic() {
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        previous(info);
        if mpi::environment::is_initialized() && !mpi::environment::is_finalized() {
            // MPI_Abort from a thread other than the main one is outside what Funneled
            // promises, but the job is ending anyway, and Open MPI and MPICH both kill it from
            // any thread (checked with a rayon worker in examples/mpi_selftest.rs).
            SimpleCommunicator::world().abort(PANIC_EXIT_CODE);
        }
    }));
}

/// One rank of an MPI job (see [`init`]): the [`Comm`] over `MPI_COMM_WORLD`.
///
/// Owns the MPI environment: dropping it calls `MPI_Finalize`, after which MPI cannot be used
/// again in this process.
pub struct MpiComm {
    rank: usize,
    size: usize,
    traffic: Traffic,
    // Declared last: finalises MPI when the communicator drops.
    _universe: Universe,
}

/// Storage whose address empty byte buffers borrow (see [`anchored`]).
static ANCHOR: [u8; 1] = [0];

/// `b`, or an empty slice at a real address when `b` is empty.
///
/// An empty `Vec<u8>` or `&[u8]` points at the dangling address 1, which is Open MPI's
/// `MPI_IN_PLACE` (`(void *) 1`): passed to a collective it means "in place" and fails
/// (`MPI_Allgatherv`: `MPI_ERR_ARG`). Every byte buffer handed to MPI goes through this.
fn anchored(b: &[u8]) -> &[u8] {
    if b.is_empty() { &ANCHOR[..0] } else { b }
}

/// `n` as an MPI count (panics past `i32::MAX`: one message is limited to 2 GiB).
fn count(n: usize) -> Count {
    Count::try_from(n).unwrap_or_else(|_| panic!("MPI message of {n} elements exceeds i32::MAX"))
}

/// A key with the order of `f64::total_cmp`, NaN (of either sign) made the largest: the max of
/// keys is the max of values, with NaN propagating, exactly and independent of order.
fn f64_key(x: f64) -> i64 {
    let x = if x.is_nan() { f64::NAN } else { x };
    let b = x.to_bits() as i64;
    if b < 0 { b ^ i64::MAX } else { b }
}

/// The inverse of [`f64_key`] (the map is an involution on bit patterns).
fn key_f64(k: i64) -> f64 {
    f64::from_bits((if k < 0 { k ^ i64::MAX } else { k }) as u64)
}

impl MpiComm {
    /// The world communicator (a handle, rebuilt per call: rsmpi's `SimpleCommunicator` is not
    /// `Send`, which [`Comm`] must be).
    fn world(&self) -> SimpleCommunicator {
        SimpleCommunicator::world()
    }

    fn count_sends(&mut self, sends: &[(usize, Vec<u8>)]) {
        for (dst, bytes) in sends {
            debug_assert!(
                *dst < self.size && *dst != self.rank,
                "bad destination {dst}"
            );
            self.traffic.bytes_sent += bytes.len() as u64;
            self.traffic.messages += 1;
        }
    }
}

impl Comm for MpiComm {
    fn rank(&self) -> usize {
        self.rank
    }

    fn size(&self) -> usize {
        self.size
    }

    /// An all-to-all of message sizes (`len + 1`, 0 for no message, since a message may be
    /// empty), then nonblocking sends of the payloads and blocking receives of the announced
    /// ones; the sends are completed before returning, so large messages cannot deadlock.
    fn exchange(&mut self, sends: Vec<(usize, Vec<u8>)>) -> Vec<(usize, Vec<u8>)> {
        let world = self.world();
        let n = self.size;
        let mut out_counts = vec![0u64; n];
        for (dst, bytes) in &sends {
            assert!(
                out_counts[*dst] == 0,
                "exchange: two messages to rank {dst}"
            );
            out_counts[*dst] = bytes.len() as u64 + 1;
        }
        let mut in_counts = vec![0u64; n];
        world.all_to_all_into(&out_counts[..], &mut in_counts[..]);
        self.count_sends(&sends);

        let mut got: Vec<(usize, Vec<u8>)> = in_counts
            .iter()
            .enumerate()
            .filter(|&(_, &c)| c > 0)
            .map(|(src, &c)| (src, vec![0u8; (c - 1) as usize]))
            .collect();
        mpi::request::scope(|scope| {
            let requests: Vec<_> = sends
                .iter()
                .map(|(dst, bytes)| {
                    count(bytes.len());
                    world.process_at_rank(*dst as i32).immediate_send_with_tag(
                        scope,
                        anchored(bytes),
                        TAG_EXCHANGE,
                    )
                })
                .collect();
            for (src, buf) in &mut got {
                let mut anchor = [0u8; 1];
                let into = if buf.is_empty() {
                    &mut anchor[..0]
                } else {
                    &mut buf[..]
                };
                world
                    .process_at_rank(*src as i32)
                    .receive_into_with_tag(into, TAG_EXCHANGE);
            }
            for r in requests {
                r.wait_without_status();
            }
        });
        got
    }

    /// Nonblocking sends, then a matched probe and receive per rank of `from` (the probe gives
    /// the length), then the sends are completed.
    fn exchange_known(
        &mut self,
        sends: Vec<(usize, Vec<u8>)>,
        from: &[usize],
    ) -> Vec<(usize, Vec<u8>)> {
        let world = self.world();
        self.count_sends(&sends);
        mpi::request::scope(|scope| {
            let requests: Vec<_> = sends
                .iter()
                .map(|(dst, bytes)| {
                    count(bytes.len());
                    world.process_at_rank(*dst as i32).immediate_send_with_tag(
                        scope,
                        anchored(bytes),
                        TAG_KNOWN,
                    )
                })
                .collect();
            let got = from
                .iter()
                .map(|&src| {
                    let (bytes, _) = world
                        .process_at_rank(src as i32)
                        .matched_probe_with_tag(TAG_KNOWN)
                        .matched_receive_vec::<u8>();
                    (src, bytes)
                })
                .collect();
            for r in requests {
                r.wait_without_status();
            }
            got
        })
    }

    /// An all-gather of the lengths, then a variable-count all-gather of the bytes.
    fn all_gather(&mut self, bytes: Vec<u8>) -> Vec<Vec<u8>> {
        let world = self.world();
        let n = self.size;
        let mine = count(bytes.len());
        let mut counts: Vec<Count> = vec![0; n];
        world.all_gather_into(&mine, &mut counts[..]);
        let mut displs: Vec<Count> = Vec::with_capacity(n);
        let mut total = 0usize;
        for &c in &counts {
            displs.push(count(total));
            total += c as usize;
        }
        count(total);
        // One spare byte, so that the receive buffer is never empty (see `anchored`).
        let mut buf = vec![0u8; total + 1];
        {
            let mut partition = PartitionMut::new(&mut buf[..], &counts[..], &displs[..]);
            world.all_gather_varcount_into(anchored(&bytes), &mut partition);
        }
        counts
            .iter()
            .zip(&displs)
            .map(|(&c, &d)| buf[d as usize..(d + c) as usize].to_vec())
            .collect()
    }

    /// An `MPI_MAX` all-reduce of `i64` keys in the order of `f64::total_cmp`, with every NaN
    /// mapped to the positive quiet NaN, the largest key: the result is exact, the same on every
    /// rank, NaN wherever any rank had a NaN (as the canonical `f64::NAN`), and `+0.0` where
    /// ranks disagree on the sign of a zero.
    fn max_f64(&mut self, v: &mut [f64]) {
        let keys: Vec<i64> = v.iter().map(|&x| f64_key(x)).collect();
        let mut maxes = vec![0i64; v.len()];
        self.world()
            .all_reduce_into(&keys[..], &mut maxes[..], SystemOperation::max());
        for (x, k) in v.iter_mut().zip(maxes) {
            *x = key_f64(k);
        }
    }

    /// Payload bytes and messages of [`Comm::exchange`] and [`Comm::exchange_known`]; the
    /// collectives (the size all-to-all, all-gathers, reductions) are not counted.
    fn traffic(&self) -> Traffic {
        self.traffic
    }

    fn abort(&self, code: i32) -> ! {
        self.world().abort(code)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::launcher::launched_size;

    #[test]
    fn f64_keys_order_like_max_and_round_trip() {
        let xs = [
            f64::NEG_INFINITY,
            -1e300,
            -1.0,
            -f64::MIN_POSITIVE,
            -0.0,
            0.0,
            f64::MIN_POSITIVE,
            1.0,
            1e300,
            f64::INFINITY,
        ];
        for w in xs.windows(2) {
            assert!(f64_key(w[0]) < f64_key(w[1]), "{} vs {}", w[0], w[1]);
        }
        for &x in &xs {
            assert_eq!(key_f64(f64_key(x)).to_bits(), x.to_bits());
        }
        let neg_nan = f64::from_bits(f64::NAN.to_bits() | (1 << 63));
        for nan in [f64::NAN, neg_nan] {
            assert!(f64_key(nan) > f64_key(f64::INFINITY));
            assert!(key_f64(f64_key(nan)).is_nan());
        }
    }

    #[test]
    fn no_launcher_means_no_mpi() {
        // The test harness is not started by a launcher (unless someone runs it under mpirun).
        if launched_size().is_none() {
            assert!(init().unwrap().is_none());
            assert!(!mpi::environment::is_initialized());
        }
    }
}
