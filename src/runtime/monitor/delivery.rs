//! Delivering packets `latency` steps late, inline ([`DelayedMonitor`]) or
//! from the monitor's own thread ([`AsyncMonitor`]): the same packets either
//! way, whatever the thread timing.

use super::Monitor;
use crate::runtime::events::{Packet, StepEvents};
use crate::runtime::memory::Memory;
use std::collections::VecDeque;
use std::sync::mpsc;

/// Inline delivery with latency: same packets as [`AsyncMonitor`].
#[derive(Debug, Clone)]
pub struct DelayedMonitor {
    core: Monitor,
    queue: VecDeque<Packet>,
}

impl DelayedMonitor {
    /// Delivery through `core`, with its configured latency.
    pub fn new(core: Monitor) -> Self {
        DelayedMonitor {
            core,
            queue: VecDeque::new(),
        }
    }

    /// Events of step `t` in; the packet of step `t - latency` out, if any.
    pub fn step(&mut self, events: StepEvents) -> Option<Packet> {
        let step = events.step;
        let latency = self.core.cfg.latency;
        self.queue.push_back(self.core.ingest(events));
        deliver(&mut self.queue, step, latency)
    }

    /// The memory the monitor has kept so far.
    pub fn memory(&self) -> &Memory {
        &self.core.memory
    }
}

fn deliver(queue: &mut VecDeque<Packet>, step: u32, latency: u32) -> Option<Packet> {
    let due = step.checked_sub(latency)?;
    let mut out = None;
    while queue.front().is_some_and(|p| p.step <= due) {
        out = queue.pop_front();
    }
    out
}

/// Receives, spinning briefly before blocking: the other side usually
/// answers within microseconds, and a blocking wake-up costs more than that.
/// `None` once the sender is gone.
fn recv_soon<T>(rx: &mpsc::Receiver<T>) -> Option<T> {
    for i in 0..4096u32 {
        match rx.try_recv() {
            Ok(v) => return Some(v),
            Err(mpsc::TryRecvError::Disconnected) => return None,
            Err(mpsc::TryRecvError::Empty) => {
                if i % 64 == 63 {
                    std::thread::yield_now();
                } else {
                    std::hint::spin_loop();
                }
            }
        }
    }
    rx.recv().ok()
}

/// The monitor on its own thread. Events are sent as they happen; the packet
/// for step `t - latency` is awaited at step `t`, so delivery never depends
/// on how the two threads are scheduled.
pub struct AsyncMonitor {
    tx: Option<mpsc::Sender<StepEvents>>,
    rx: mpsc::Receiver<Packet>,
    latency: u32,
    queue: VecDeque<Packet>,
    handle: Option<std::thread::JoinHandle<Memory>>,
    last_step: Option<u32>,
}

impl AsyncMonitor {
    /// Starts `core` on its own thread (`contextflow-monitor`).
    pub fn spawn(core: Monitor) -> std::io::Result<AsyncMonitor> {
        let latency = core.cfg.latency;
        let (tx, events) = mpsc::channel::<StepEvents>();
        let (out, rx) = mpsc::channel::<Packet>();
        let handle = std::thread::Builder::new()
            .name("contextflow-monitor".into())
            .spawn(move || {
                let mut core = core;
                while let Some(ev) = recv_soon(&events) {
                    if out.send(core.ingest(ev)).is_err() {
                        break;
                    }
                }
                core.memory
            })?;
        Ok(AsyncMonitor {
            tx: Some(tx),
            rx,
            latency,
            queue: VecDeque::new(),
            handle: Some(handle),
            last_step: None,
        })
    }

    /// Events of step `t` in; the packet of step `t - latency` out, if
    /// any (the same packets as [`DelayedMonitor::step`]).
    pub fn step(&mut self, events: StepEvents) -> Option<Packet> {
        let step = events.step;
        self.last_step = Some(step);
        if let Some(tx) = &self.tx {
            // A dead monitor thread means no more packets; the planner then continues.
            let _ = tx.send(events);
        }
        let due = step.checked_sub(self.latency)?;
        while self.queue.back().is_none_or(|p| p.step < due) {
            match recv_soon(&self.rx) {
                Some(p) => self.queue.push_back(p),
                None => break,
            }
        }
        deliver(&mut self.queue, step, self.latency)
    }

    /// Stops the thread and returns its memory.
    pub fn finish(mut self) -> Option<Memory> {
        self.tx.take();
        self.handle.take().and_then(|h| h.join().ok())
    }
}

impl Drop for AsyncMonitor {
    fn drop(&mut self) {
        self.tx.take();
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}
