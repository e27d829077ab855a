//! The communicator: what the distributed stepper needs from a transport.
//!
//! Every method is collective unless it says otherwise: all ranks call it, in the same order.
//! No method sums floating-point numbers, so a distributed run can reproduce the bits of a
//! one-process run; the only float reduction is an element-wise maximum, which is exact and
//! independent of the order it is taken in.

/// Bytes and messages this rank has sent (for scaling reports).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Traffic {
    /// Payload bytes sent to other ranks.
    pub bytes_sent: u64,
    /// Point-to-point messages sent to other ranks.
    pub messages: u64,
}

/// A group of ranks that exchange byte messages.
pub trait Comm: Send {
    /// This rank, `0 .. size()`.
    fn rank(&self) -> usize;

    /// Number of ranks.
    fn size(&self) -> usize;

    /// Sparse exchange: send each `(rank, bytes)` of `sends` (at most one per destination, none
    /// to this rank) and receive every message other ranks addressed to this rank in the same
    /// call, sorted by source rank. Ranks that send nothing to this rank are absent.
    fn exchange(&mut self, sends: Vec<(usize, Vec<u8>)>) -> Vec<(usize, Vec<u8>)>;

    /// Exchange with known peers: send each of `sends` and receive exactly one message from
    /// each rank in `from` (ascending), returned in the order of `from`.
    fn exchange_known(
        &mut self,
        sends: Vec<(usize, Vec<u8>)>,
        from: &[usize],
    ) -> Vec<(usize, Vec<u8>)>;

    /// Every rank's `bytes`, indexed by rank.
    fn all_gather(&mut self, bytes: Vec<u8>) -> Vec<Vec<u8>>;

    /// Element-wise maximum over all ranks, in place (`v` has the same length everywhere).
    fn max_f64(&mut self, v: &mut [f64]);

    /// What this rank has sent so far.
    fn traffic(&self) -> Traffic;

    /// End the whole job at once with exit status `code` (not collective: any rank may call
    /// it, e.g. from a panic hook, and every rank stops).
    fn abort(&self, code: i32) -> !;
}

/// Helpers built on the required methods.
pub trait CommExt: Comm {
    /// `u64` values of every rank, indexed by rank (integers: exact, no float sum).
    fn all_gather_u64(&mut self, v: &[u64]) -> Vec<Vec<u64>> {
        let bytes = v.iter().flat_map(|x| x.to_le_bytes()).collect();
        self.all_gather(bytes)
            .into_iter()
            .map(|b| {
                b.chunks_exact(8)
                    .map(|c| u64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
                    .collect()
            })
            .collect()
    }

    /// Whether any rank passed `true`.
    fn any(&mut self, flag: bool) -> bool {
        let mut v = [f64::from(u8::from(flag))];
        self.max_f64(&mut v);
        v[0] > 0.0
    }
}

impl<C: Comm + ?Sized> CommExt for C {}

impl<C: Comm + ?Sized> Comm for Box<C> {
    fn rank(&self) -> usize {
        (**self).rank()
    }
    fn size(&self) -> usize {
        (**self).size()
    }
    fn exchange(&mut self, sends: Vec<(usize, Vec<u8>)>) -> Vec<(usize, Vec<u8>)> {
        (**self).exchange(sends)
    }
    fn exchange_known(
        &mut self,
        sends: Vec<(usize, Vec<u8>)>,
        from: &[usize],
    ) -> Vec<(usize, Vec<u8>)> {
        (**self).exchange_known(sends, from)
    }
    fn all_gather(&mut self, bytes: Vec<u8>) -> Vec<Vec<u8>> {
        (**self).all_gather(bytes)
    }
    fn max_f64(&mut self, v: &mut [f64]) {
        (**self).max_f64(v)
    }
    fn traffic(&self) -> Traffic {
        (**self).traffic()
    }
    fn abort(&self, code: i32) -> ! {
        (**self).abort(code)
    }
}
