//! A background load the bench makes itself: one busy thread per core at nice 19, like a
//! build beside the run. Ordinary threads get little of it (nice 0 outweighs nice 19 about
//! 70 : 1), but every wake-up of a SCHED_OTHER thread has to preempt one first.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

/// Nice value of the burners: the lowest ordinary priority.
pub const BURNER_NICE: i32 = 19;

/// Cores of this machine, one burner each.
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Busy threads that run until dropped.
pub struct Burners {
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
}

impl Burners {
    /// One burner per core of this machine.
    pub fn start() -> Burners {
        let stop = Arc::new(AtomicBool::new(false));
        let threads = (0..cores())
            .map(|_| {
                let stop = Arc::clone(&stop);
                std::thread::spawn(move || {
                    // SAFETY: setpriority on this thread's own id (Linux: nice is per thread).
                    unsafe {
                        libc::setpriority(libc::PRIO_PROCESS, libc::gettid() as u32, BURNER_NICE)
                    };
                    while !stop.load(Ordering::Relaxed) {
                        core::hint::spin_loop();
                    }
                })
            })
            .collect();
        Burners { stop, threads }
    }
}

impl Drop for Burners {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for thread in self.threads.drain(..) {
            let _ = thread.join();
        }
    }
}
