//! The in-process transport: ranks are threads of one process exchanging messages through
//! shared mailboxes. It runs the distributed stepper in the ordinary test suite, with no MPI.

use crate::comm::{Comm, Traffic};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};

struct Envelope {
    src: usize,
    round: u64,
    bytes: Vec<u8>,
}

#[derive(Default)]
struct Mailbox {
    inbox: Mutex<Vec<Envelope>>,
    ready: Condvar,
}

struct Hub {
    boxes: Vec<Mailbox>,
    aborted: AtomicBool,
}

/// One rank of an in-process group (see [`run`]).
pub struct LocalComm {
    rank: usize,
    round: u64,
    hub: Arc<Hub>,
    traffic: Traffic,
}

fn lock(m: &Mutex<Vec<Envelope>>) -> MutexGuard<'_, Vec<Envelope>> {
    // A rank that panicked while holding the lock leaves valid data (pushes are atomic here).
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl LocalComm {
    /// `size` connected ranks, to be moved into one thread each.
    pub fn group(size: usize) -> Vec<LocalComm> {
        let hub = Arc::new(Hub {
            boxes: (0..size).map(|_| Mailbox::default()).collect(),
            aborted: AtomicBool::new(false),
        });
        (0..size)
            .map(|rank| LocalComm {
                rank,
                round: 0,
                hub: Arc::clone(&hub),
                traffic: Traffic::default(),
            })
            .collect()
    }

    fn send(&mut self, dst: usize, bytes: Vec<u8>) {
        self.traffic.bytes_sent += bytes.len() as u64;
        self.traffic.messages += 1;
        let b = &self.hub.boxes[dst];
        lock(&b.inbox).push(Envelope {
            src: self.rank,
            round: self.round,
            bytes,
        });
        b.ready.notify_all();
    }

    fn recv(&self, src: usize) -> Vec<u8> {
        let b = &self.hub.boxes[self.rank];
        let mut inbox = lock(&b.inbox);
        loop {
            if self.hub.aborted.load(Ordering::SeqCst) {
                drop(inbox);
                panic!("rank {}: another rank aborted the job", self.rank);
            }
            if let Some(k) = inbox
                .iter()
                .position(|e| e.src == src && e.round == self.round)
            {
                return inbox.swap_remove(k).bytes;
            }
            inbox = b
                .ready
                .wait_timeout(inbox, std::time::Duration::from_millis(50))
                .map(|(g, _)| g)
                .unwrap_or_else(|e| e.into_inner().0);
        }
    }
}

impl Comm for LocalComm {
    fn rank(&self) -> usize {
        self.rank
    }

    fn size(&self) -> usize {
        self.hub.boxes.len()
    }

    fn exchange(&mut self, sends: Vec<(usize, Vec<u8>)>) -> Vec<(usize, Vec<u8>)> {
        // Every rank hears from every other once per round: a presence byte, then the payload.
        let n = self.size();
        let mut out: Vec<Option<Vec<u8>>> = vec![None; n];
        for (dst, bytes) in sends {
            out[dst] = Some(bytes);
        }
        for (dst, msg) in out.into_iter().enumerate() {
            if dst != self.rank {
                let framed = match msg {
                    Some(mut b) => {
                        b.push(1);
                        b
                    }
                    None => vec![0],
                };
                self.send(dst, framed);
            }
        }
        let mut got = Vec::new();
        let me = self.rank;
        for src in (0..n).filter(|&s| s != me) {
            let mut b = self.recv(src);
            if b.pop() == Some(1) {
                got.push((src, b));
            }
        }
        self.round += 1;
        got
    }

    fn exchange_known(
        &mut self,
        sends: Vec<(usize, Vec<u8>)>,
        from: &[usize],
    ) -> Vec<(usize, Vec<u8>)> {
        for (dst, bytes) in sends {
            self.send(dst, bytes);
        }
        let got = from.iter().map(|&s| (s, self.recv(s))).collect();
        self.round += 1;
        got
    }

    fn all_gather(&mut self, bytes: Vec<u8>) -> Vec<Vec<u8>> {
        let (n, me) = (self.size(), self.rank);
        for dst in (0..n).filter(|&d| d != me) {
            self.send(dst, bytes.clone());
        }
        let all = (0..n)
            .map(|src| {
                if src == self.rank {
                    bytes.clone()
                } else {
                    self.recv(src)
                }
            })
            .collect();
        self.round += 1;
        all
    }

    fn max_f64(&mut self, v: &mut [f64]) {
        let bytes = v.iter().flat_map(|x| x.to_le_bytes()).collect();
        for other in self.all_gather(bytes) {
            for (x, c) in v.iter_mut().zip(other.chunks_exact(8)) {
                let y = f64::from_le_bytes(c.try_into().unwrap_or([0; 8]));
                // NaN propagates, as a fault flag must.
                if y > *x || y.is_nan() {
                    *x = y;
                }
            }
        }
    }

    fn traffic(&self) -> Traffic {
        self.traffic
    }

    fn abort(&self, code: i32) -> ! {
        self.hub.aborted.store(true, Ordering::SeqCst);
        for b in &self.hub.boxes {
            b.ready.notify_all();
        }
        panic!("rank {} aborted the job with status {code}", self.rank);
    }
}

/// Run `f` on `size` ranks, one thread each, and return each rank's result in rank order.
/// A panic on any rank aborts the others (their next receive panics) and is returned as `Err`
/// with its message for that rank.
pub fn run<T: Send>(size: usize, f: impl Fn(LocalComm) -> T + Sync) -> Vec<Result<T, String>> {
    let comms = LocalComm::group(size);
    let hub = Arc::clone(&comms[0].hub);
    std::thread::scope(|s| {
        let handles: Vec<_> = comms
            .into_iter()
            .map(|c| {
                let f = &f;
                let hub = Arc::clone(&hub);
                s.spawn(move || {
                    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(c)));
                    if r.is_err() {
                        hub.aborted.store(true, Ordering::SeqCst);
                        for b in &hub.boxes {
                            b.ready.notify_all();
                        }
                    }
                    r
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(Err)
                    .map_err(|e| panic_message(e.as_ref()))
            })
            .collect()
    })
}

fn panic_message(e: &(dyn std::any::Any + Send)) -> String {
    e.downcast_ref::<String>()
        .cloned()
        .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_else(|| "panic".into())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::comm::CommExt;

    #[test]
    fn collectives_agree_on_every_rank() {
        let out = run(4, |mut c| {
            let r = c.rank();
            let got = c.exchange(vec![((r + 1) % 4, vec![r as u8; r + 1])]);
            let mut m = [r as f64, -(r as f64)];
            c.max_f64(&mut m);
            let all = c.all_gather_u64(&[r as u64 * 10]);
            let back = c.exchange_known(vec![((r + 3) % 4, vec![r as u8])], &[(r + 1) % 4]);
            (got, m, all, back)
        });
        for (r, res) in out.into_iter().enumerate() {
            let (got, m, all, back) = res.unwrap();
            let src = (r + 3) % 4;
            assert_eq!(got, vec![(src, vec![src as u8; src + 1])]);
            assert_eq!(m, [3.0, 0.0]);
            assert_eq!(all, vec![vec![0], vec![10], vec![20], vec![30]]);
            assert_eq!(back, vec![((r + 1) % 4, vec![((r + 1) % 4) as u8])]);
        }
    }

    #[test]
    fn a_panic_on_one_rank_stops_the_others() {
        let out = run(3, |mut c| {
            if c.rank() == 1 {
                panic!("boom on 1");
            }
            c.all_gather(vec![1]);
        });
        assert!(out[1].as_ref().unwrap_err().contains("boom on 1"));
        assert!(out[0].is_err() && out[2].is_err());
    }
}
