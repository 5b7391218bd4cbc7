//! The communication thread: it initialises MPI, owns the world communicator and serves the
//! render threads' requests from a channel, one at a time, until the [`Cluster`] is dropped;
//! then it finalises MPI.

use mpi::datatype::{Partition, PartitionMut};
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use mpi::Count;
use std::sync::mpsc::{channel, Receiver, Sender};
use std::thread::JoinHandle;

use crate::MpiError;

/// A failure of one rank, learnt by all of them through [`Cluster::agree`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct Failure {
    /// The lowest rank that failed.
    pub rank: usize,
    /// Its message.
    pub message: String,
    /// True on the rank that failed (it has its own error to report).
    pub own: bool,
}

enum Cmd {
    AllGather(Vec<u8>, Sender<Result<Vec<Vec<u8>>, MpiError>>),
    Gather(Vec<u8>, Sender<Result<Option<Vec<Vec<u8>>>, MpiError>>),
    AllToAll(Vec<Vec<u8>>, Sender<Result<Vec<Vec<u8>>, MpiError>>),
    Barrier(Sender<()>),
}

/// This process's place in the MPI job, with the communication thread that owns MPI. Every
/// method is collective: all ranks call it, in the same order.
pub struct Cluster {
    tx: Option<Sender<Cmd>>,
    rank: usize,
    size: usize,
    library: String,
    thread: Option<JoinHandle<()>>,
}

impl Cluster {
    /// Starts the communication thread, which initialises MPI (`MPI_THREAD_FUNNELED`: only that
    /// thread calls MPI, and it is the one that initialised it). A process not launched by
    /// `mpirun`/`srun` becomes a job of one rank (an MPI singleton).
    pub fn start() -> Result<Cluster, MpiError> {
        let (tx, rx) = channel::<Cmd>();
        let (ready_tx, ready_rx) = channel();
        let thread = std::thread::Builder::new()
            .name("gtubes-mpi".into())
            .spawn(move || {
                let Some((universe, _level)) =
                    mpi::initialize_with_threading(mpi::Threading::Funneled)
                else {
                    let _ = ready_tx.send(None);
                    return;
                };
                let world = universe.world();
                let library = mpi::environment::library_version().unwrap_or_default();
                let me = (world.rank() as usize, world.size() as usize, library);
                if ready_tx.send(Some(me)).is_err() {
                    return;
                }
                serve(&world, rx);
                // `universe` drops here, on this thread: MPI_Finalize.
            })
            .map_err(MpiError::Thread)?;
        match ready_rx.recv() {
            Ok(Some((rank, size, library))) => Ok(Cluster {
                tx: Some(tx),
                rank,
                size,
                library: library.trim().to_string(),
                thread: Some(thread),
            }),
            _ => {
                let _ = thread.join();
                Err(MpiError::Init)
            }
        }
    }

    /// This process's rank, `0..size`.
    pub fn rank(&self) -> usize {
        self.rank
    }

    /// Number of ranks.
    pub fn size(&self) -> usize {
        self.size
    }

    /// True on rank 0, the one that writes the outputs.
    pub fn is_root(&self) -> bool {
        self.rank == 0
    }

    /// The MPI library's version string.
    pub fn library(&self) -> &str {
        &self.library
    }

    fn ask<T>(&self, cmd: impl FnOnce(Sender<T>) -> Cmd) -> T {
        let (tx, rx) = channel();
        self.tx
            .as_ref()
            .expect("the cluster is running")
            .send(cmd(tx))
            .expect("the MPI thread is running");
        rx.recv().expect("the MPI thread answers")
    }

    /// Every rank's `bytes`, in rank order, on every rank.
    pub fn all_gather(&self, bytes: Vec<u8>) -> Result<Vec<Vec<u8>>, MpiError> {
        self.ask(|tx| Cmd::AllGather(bytes, tx))
    }

    /// Every rank's `bytes`, in rank order, at rank 0 (`None` elsewhere).
    pub fn gather(&self, bytes: Vec<u8>) -> Result<Option<Vec<Vec<u8>>>, MpiError> {
        self.ask(|tx| Cmd::Gather(bytes, tx))
    }

    /// Personalised exchange: `parts[r]` goes to rank `r` (one part per rank); returns what
    /// each rank sent this one, in rank order.
    pub fn all_to_all(&self, parts: Vec<Vec<u8>>) -> Result<Vec<Vec<u8>>, MpiError> {
        assert_eq!(parts.len(), self.size, "one part per rank");
        self.ask(|tx| Cmd::AllToAll(parts, tx))
    }

    /// Waits until every rank got here.
    pub fn barrier(&self) {
        self.ask(Cmd::Barrier)
    }

    /// Every rank's `values` (the same count on each), in rank order, on every rank.
    pub fn all_gather_f64(&self, values: &[f64]) -> Result<Vec<Vec<f64>>, MpiError> {
        let bytes = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        Ok(self
            .all_gather(bytes)?
            .into_iter()
            .map(|b| {
                b.chunks_exact(8)
                    .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
                    .collect()
            })
            .collect())
    }

    /// Tells every rank how this one fared and learns how they did: `Ok` when all succeeded,
    /// else the lowest failed rank's message on every rank. Each rank must call it exactly once
    /// per checkpoint, success or failure, so that a rank that failed never leaves the others
    /// waiting in a collective.
    pub fn agree(&self, status: Result<(), String>) -> Result<(), Failure> {
        self.agree_with(status, Vec::new()).map(|_| ())
    }

    /// [`Cluster::agree`] that also hands every rank each rank's `payload` (in rank order)
    /// when all succeeded: what the ranks must learn of each other before the frame (one
    /// collective, so still exactly one per checkpoint).
    pub fn agree_with(
        &self,
        status: Result<(), String>,
        payload: Vec<u8>,
    ) -> Result<Vec<Vec<u8>>, Failure> {
        let mine = match &status {
            Ok(()) => std::iter::once(0u8).chain(payload).collect(),
            Err(m) => std::iter::once(1u8).chain(m.bytes()).collect(),
        };
        let all = match self.all_gather(mine) {
            Ok(all) => all,
            Err(e) => {
                return Err(Failure {
                    rank: self.rank,
                    message: e.to_string(),
                    own: true,
                })
            }
        };
        match all.iter().position(|b| b.first() != Some(&0)) {
            None => Ok(all.into_iter().map(|mut b| b.split_off(1)).collect()),
            Some(rank) => Err(Failure {
                rank,
                message: String::from_utf8_lossy(all[rank].get(1..).unwrap_or_default())
                    .into_owned(),
                own: status.is_err(),
            }),
        }
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        drop(self.tx.take());
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The communication thread's loop.
fn serve(world: &SimpleCommunicator, rx: Receiver<Cmd>) {
    for cmd in rx {
        match cmd {
            Cmd::AllGather(bytes, tx) => {
                let _ = tx.send(all_gather(world, &bytes));
            }
            Cmd::Gather(bytes, tx) => {
                let _ = tx.send(gather(world, &bytes));
            }
            Cmd::AllToAll(parts, tx) => {
                let _ = tx.send(all_to_all(world, &parts));
            }
            Cmd::Barrier(tx) => {
                world.barrier();
                let _ = tx.send(());
            }
        }
    }
}

/// Every rank's byte count (as u64, so no count overflows before the check), and the
/// displacements of a varcount collective, or `TooLarge` on every rank alike.
fn layout(lengths: &[u64]) -> Result<(Vec<Count>, Vec<Count>), MpiError> {
    let total: u64 = lengths.iter().sum();
    if total > Count::MAX as u64 {
        return Err(MpiError::TooLarge { bytes: total });
    }
    let counts: Vec<Count> = lengths.iter().map(|&l| l as Count).collect();
    let displs = counts
        .iter()
        .scan(0, |acc, &c| {
            let d = *acc;
            *acc += c;
            Some(d)
        })
        .collect();
    Ok((counts, displs))
}

fn split(buf: Vec<u8>, counts: &[Count]) -> Vec<Vec<u8>> {
    let mut out = Vec::with_capacity(counts.len());
    let mut rest = &buf[..];
    for &c in counts {
        let (a, b) = rest.split_at(c as usize);
        out.push(a.to_vec());
        rest = b;
    }
    out
}

fn all_gather(world: &SimpleCommunicator, bytes: &[u8]) -> Result<Vec<Vec<u8>>, MpiError> {
    let mut lengths = vec![0u64; world.size() as usize];
    world.all_gather_into(&(bytes.len() as u64), &mut lengths[..]);
    let (counts, displs) = layout(&lengths)?;
    let mut buf = vec![0u8; counts.iter().map(|&c| c as usize).sum()];
    // Nothing to move (every rank knows): no call, whose empty buffers would share one
    // dangling address, which MPI refuses as send buffer = receive buffer.
    if !buf.is_empty() {
        let mut part = PartitionMut::new(&mut buf[..], counts.clone(), &displs[..]);
        world.all_gather_varcount_into(bytes, &mut part);
    }
    Ok(split(buf, &counts))
}

fn gather(world: &SimpleCommunicator, bytes: &[u8]) -> Result<Option<Vec<Vec<u8>>>, MpiError> {
    // Everyone learns every length, so a gather that is too large fails on every rank alike.
    let mut lengths = vec![0u64; world.size() as usize];
    world.all_gather_into(&(bytes.len() as u64), &mut lengths[..]);
    let (counts, displs) = layout(&lengths)?;
    let root = world.process_at_rank(0);
    if lengths.iter().all(|&l| l == 0) {
        // As in `all_gather`: nothing to move, so no call.
        return Ok((world.rank() == 0).then(|| vec![Vec::new(); lengths.len()]));
    }
    if world.rank() == 0 {
        let mut buf = vec![0u8; counts.iter().map(|&c| c as usize).sum()];
        {
            let mut part = PartitionMut::new(&mut buf[..], counts.clone(), &displs[..]);
            root.gather_varcount_into_root(bytes, &mut part);
        }
        Ok(Some(split(buf, &counts)))
    } else {
        root.gather_varcount_into(bytes);
        Ok(None)
    }
}

fn all_to_all(world: &SimpleCommunicator, parts: &[Vec<u8>]) -> Result<Vec<Vec<u8>>, MpiError> {
    // Every rank learns the whole matrix of lengths (P² numbers), so a rank's send or receive
    // total that is too large fails on every rank alike.
    let p = world.size() as usize;
    let mine: Vec<u64> = parts.iter().map(|b| b.len() as u64).collect();
    let mut matrix = vec![0u64; p * p];
    world.all_gather_into(&mine[..], &mut matrix[..]);
    if matrix.iter().all(|&l| l == 0) {
        return Ok(vec![Vec::new(); p]);
    }
    for r in 0..p {
        layout(&matrix[r * p..(r + 1) * p])?;
        let column: Vec<u64> = (0..p).map(|s| matrix[s * p + r]).collect();
        layout(&column)?;
    }
    let me = world.rank() as usize;
    let (send_counts, send_displs) = layout(&matrix[me * p..(me + 1) * p])?;
    let column: Vec<u64> = (0..p).map(|s| matrix[s * p + me]).collect();
    let (recv_counts, recv_displs) = layout(&column)?;
    let send: Vec<u8> = parts.concat();
    let total: usize = recv_counts.iter().map(|&c| c as usize).sum();
    // At least one byte allocated, so the receive buffer never shares the empty send
    // buffer's dangling address (MPI refuses send buffer = receive buffer).
    let mut buf = Vec::with_capacity(total.max(1));
    buf.resize(total, 0u8);
    {
        let out = Partition::new(&send[..], send_counts, &send_displs[..]);
        let mut part = PartitionMut::new(&mut buf[..], recv_counts.clone(), &recv_displs[..]);
        world.all_to_all_varcount_into(&out, &mut part);
    }
    Ok(split(buf, &recv_counts))
}
