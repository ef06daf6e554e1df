//! Step workers: threads that live as long as their [`StepEngine`] and run
//! the forward and backward pass over their share of each step's rows.
//!
//! Spawning threads for every pass cost more than the passes saved on small
//! steps (two spawns per thread per step, with their stacks mapped and
//! unmapped). The workers here are spawned once; each step hands them owned
//! data (the parameters, the gathered inputs and the output gradients behind
//! an `Arc`, returned for reuse), so no borrow crosses a thread and no
//! `unsafe` is needed. Every worker keeps its own [`Tape`] between the two
//! passes of a step. The caller runs the first share itself.
//!
//! [`StepEngine`]: super::StepEngine

use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, channel};
use std::thread::JoinHandle;

use r4_core::MlpShape;

use super::net::{self, Tape};

/// What the passes of one step read: the parameters and the gathered input
/// rows (`rows × inputs`, row-major).
#[derive(Debug, Default)]
pub(crate) struct StepData {
    pub params: Vec<f32>,
    pub xb: Vec<f32>,
}

enum Job {
    /// Forward over rows `r0..r1` of `data` into `y` (resized to the share).
    Forward {
        data: Arc<StepData>,
        rows: (usize, usize),
        y: Vec<f32>,
    },
    /// Backward of the last forward with the output gradients `dy` (all
    /// rows), into `grad` (zeroed first).
    Backward { dy: Arc<Vec<f32>>, grad: Vec<f32> },
}

struct Worker {
    jobs: Option<Sender<Job>>,
    replies: Receiver<Vec<f32>>,
    handle: Option<JoinHandle<()>>,
}

/// Threads for the shares after the first of every step.
pub(crate) struct Workers {
    workers: Vec<Worker>,
}

impl Workers {
    /// `n` workers for the network `shape`.
    pub fn new(shape: MlpShape, n: usize) -> Self {
        let workers = (0..n)
            .map(|_| {
                let (jobs, inbox) = channel();
                let (outbox, replies) = channel();
                let handle = std::thread::spawn(move || work(shape, &inbox, &outbox));
                Worker {
                    jobs: Some(jobs),
                    replies,
                    handle: Some(handle),
                }
            })
            .collect();
        Self { workers }
    }

    /// Starts the forward pass of worker `i` over `rows` of `data`; its
    /// outputs come back from [`Self::finish`].
    pub fn forward(&self, i: usize, data: &Arc<StepData>, rows: (usize, usize), y: Vec<f32>) {
        self.send(
            i,
            Job::Forward {
                data: Arc::clone(data),
                rows,
                y,
            },
        );
    }

    /// Starts the backward pass of worker `i`; its gradient comes back from
    /// [`Self::finish`]. By then the worker holds no `Arc` of the step.
    pub fn backward(&self, i: usize, dy: &Arc<Vec<f32>>, grad: Vec<f32>) {
        self.send(
            i,
            Job::Backward {
                dy: Arc::clone(dy),
                grad,
            },
        );
    }

    /// The result of worker `i`'s last job. A worker that panicked passes
    /// its panic on to the caller, as a scoped thread would.
    pub fn finish(&mut self, i: usize) -> Vec<f32> {
        match self.workers[i].replies.recv() {
            Ok(v) => v,
            Err(_) => self.resume_panic(i),
        }
    }

    fn send(&self, i: usize, job: Job) {
        if let Some(jobs) = &self.workers[i].jobs {
            // A failed send means the worker stopped; `finish` reports why.
            let _ = jobs.send(job);
        }
    }

    fn resume_panic(&mut self, i: usize) -> ! {
        let w = &mut self.workers[i];
        w.jobs = None;
        if let Some(Err(payload)) = w.handle.take().map(JoinHandle::join) {
            std::panic::resume_unwind(payload);
        }
        panic!("step worker {i} stopped without a result");
    }
}

impl Drop for Workers {
    fn drop(&mut self) {
        for w in &mut self.workers {
            w.jobs = None;
        }
        for w in &mut self.workers {
            if let Some(h) = w.handle.take() {
                // A worker's panic was passed on by `finish` already, or the
                // engine is being dropped during an unwind: nothing to add.
                let _ = h.join();
            }
        }
    }
}

/// A worker's loop: runs jobs until its engine is dropped.
fn work(shape: MlpShape, inbox: &Receiver<Job>, outbox: &Sender<Vec<f32>>) {
    let d = shape.inputs();
    let mut tape = Tape::default();
    let mut last: Option<(Arc<StepData>, (usize, usize))> = None;
    while let Ok(job) = inbox.recv() {
        let reply = match job {
            Job::Forward {
                data,
                rows: (r0, r1),
                mut y,
            } => {
                y.resize(r1 - r0, 0.0);
                net::forward(
                    &shape,
                    &data.params,
                    &data.xb[r0 * d..r1 * d],
                    r1 - r0,
                    &mut y,
                    &mut tape,
                );
                last = Some((data, (r0, r1)));
                y
            }
            Job::Backward { dy, mut grad } => {
                grad.iter_mut().for_each(|v| *v = 0.0);
                if let Some((data, (r0, r1))) = last.take() {
                    net::backward(
                        &shape,
                        &data.params,
                        &data.xb[r0 * d..r1 * d],
                        &dy[r0..r1],
                        &mut tape,
                        &mut grad,
                    );
                }
                // Both `Arc`s of the step are dropped before the reply, so
                // the engine gets its buffers back unshared.
                drop(dy);
                grad
            }
        };
        if outbox.send(reply).is_err() {
            break;
        }
    }
}
