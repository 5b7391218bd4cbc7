//! Long work off the GIL, interruptible: the work runs on a scoped thread (on the rayon pool
//! of `threads` workers, all cores by default, as the CLI) while the calling thread waits with
//! the GIL released and wakes every 50 ms to run Python's signal handlers. Ctrl+C (or any
//! handler that raises) sets the cancel flag the renderers check before each band of rows,
//! waits for the workers to stop and raises `KeyboardInterrupt`. A panic in the work is joined
//! and raised as `RuntimeError`, never a crash.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

/// Runs `work(cancel)` as described above; `Ok(None)` from the work means it saw the flag.
pub fn interruptible<T: Send>(
    py: Python<'_>,
    threads: Option<usize>,
    work: impl FnOnce(&AtomicBool) -> Option<T> + Send,
) -> PyResult<T> {
    let pool = match threads {
        Some(n) => Some(
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map_err(|e| {
                    PyRuntimeError::new_err(format!("cannot start worker threads: {e}"))
                })?,
        ),
        None => None,
    };
    let cancel = AtomicBool::new(false);
    let finished = AtomicBool::new(false);
    std::thread::scope(|s| {
        let finished = &finished;
        let cancel = &cancel;
        let pool = pool.as_ref();
        let handle = s.spawn(move || {
            let out = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| match pool {
                Some(p) => p.install(|| work(cancel)),
                None => work(cancel),
            }));
            finished.store(true, Ordering::Release);
            out
        });
        let mut interrupted: Option<PyErr> = None;
        loop {
            let done = py.detach(|| {
                for _ in 0..10 {
                    if finished.load(Ordering::Acquire) {
                        return true;
                    }
                    std::thread::sleep(Duration::from_millis(5));
                }
                finished.load(Ordering::Acquire)
            });
            if done {
                break;
            }
            if interrupted.is_none() {
                if let Err(e) = py.check_signals() {
                    cancel.store(true, Ordering::Relaxed);
                    interrupted = Some(e);
                }
            }
        }
        let out = py.detach(|| handle.join());
        let out = match out {
            Ok(Ok(v)) => v,
            Ok(Err(p)) | Err(p) => {
                let msg = p
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_else(|| "unknown panic".into());
                return Err(PyRuntimeError::new_err(format!(
                    "internal error in gtubes (please report it): {msg}"
                )));
            }
        };
        match (out, interrupted) {
            (_, Some(e)) => Err(e),
            (Some(v), None) => Ok(v),
            (None, None) => Err(PyRuntimeError::new_err("the render was cancelled")),
        }
    })
}
