//! The crate's error.

/// What can go wrong with MPI itself (errors inside MPI calls abort the job: MPI's default
/// error handler).
#[derive(Debug, thiserror::Error)]
pub enum MpiError {
    /// `MPI_Init` was refused (MPI already initialised in this process).
    #[error("MPI could not be initialised (it was initialised already)")]
    Init,
    /// The thread could not be started.
    #[error("cannot start the MPI thread: {0}")]
    Thread(std::io::Error),
    /// A gather would exceed MPI's 32-bit counts (every rank gets this error).
    #[error(
        "the ranks' pieces of the frame total {bytes} bytes, over MPI's limit of 2^31 - 1 \
         bytes for one gather: render a smaller image or use more ranks"
    )]
    TooLarge {
        /// Bytes of the whole gather.
        bytes: u64,
    },
    /// A rank sent a piece that does not fit the frame (a bug, or mixed binaries).
    #[error("rank {rank} sent {bytes} bytes, which do not fit the frame")]
    Garbled {
        /// The sender.
        rank: usize,
        /// What it sent.
        bytes: usize,
    },
}
