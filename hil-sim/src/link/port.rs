//! Byte ports: the streams under a link, below the frames. A [`Port`] is a byte stream whose
//! reads can be given a timeout: a serial device or pseudo-terminal ([`TTYPort`]), the
//! firmware's UART under QEMU ([`QemuLink`]), or one end of the in-process pipe ([`PipeEnd`]).
//! [`DeadlinePort`] turns a port's per-read timeout into a deadline for a whole receive.
//!
//! This module depends on no other part of the link: the fault injector
//! ([`super::fault::Faulty`]) wraps a port and is one itself, and the links are built on both.

use std::cell::RefCell;
use std::collections::VecDeque;
use std::io;
use std::rc::Rc;
use std::time::{Duration, Instant};

use qemu_link::QemuLink;
use serialport::{SerialPort, TTYPort};

/// A byte stream to a planner whose reads can be given a timeout: a serial device or
/// pseudo-terminal ([`TTYPort`]), or the firmware's UART under QEMU ([`QemuLink`]).
pub trait Port: io::Read + io::Write {
    /// How long the next `read` may wait for its first byte before failing with `TimedOut`.
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()>;
    /// What is known about the other side when the link failed.
    fn peer_status(&mut self) -> Option<String> {
        None
    }
}

impl Port for TTYPort {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        self.set_timeout(timeout)
            .map_err(|e| io::Error::other(e.to_string()))
    }
}

impl Port for QemuLink {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        QemuLink::set_read_timeout(self, timeout);
        Ok(())
    }

    /// Whether QEMU still runs, and the last lines the firmware printed (a panic's message).
    fn peer_status(&mut self) -> Option<String> {
        let state = match self.wait_exit(Duration::ZERO) {
            Ok(status) => format!("QEMU exited ({status})"),
            Err(e) if e.kind() == io::ErrorKind::TimedOut => "QEMU is still running".to_string(),
            Err(e) => format!("QEMU: {e}"),
        };
        let console = self.console();
        let tail: Vec<&str> = console
            .iter()
            .rev()
            .filter(|l| !l.starts_with("stack: "))
            .take(3)
            .map(String::as_str)
            .collect();
        Some(if tail.is_empty() {
            state
        } else {
            let tail: Vec<&str> = tail.into_iter().rev().collect();
            format!("{state}; its console ends: {}", tail.join(" | "))
        })
    }
}

/// A port whose every read waits at most until a deadline.
pub struct DeadlinePort<P> {
    port: P,
    deadline: Instant,
}

impl<P> DeadlinePort<P> {
    /// `port`, its reads due by now (set a deadline before the first read).
    pub fn new(port: P) -> Self {
        DeadlinePort {
            port,
            deadline: Instant::now(),
        }
    }

    /// Every read from now on waits at most until `deadline`.
    pub fn set_deadline(&mut self, deadline: Instant) {
        self.deadline = deadline;
    }

    /// The port underneath.
    pub fn inner(&self) -> &P {
        &self.port
    }

    /// The port underneath.
    pub fn inner_mut(&mut self) -> &mut P {
        &mut self.port
    }
}

/// A read interrupted by a signal (EINTR: Ctrl-C, whose handler stops the run at the end of
/// the tick) is tried again until the deadline: the link is not closed for it.
impl<P: Port> io::Read for DeadlinePort<P> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        loop {
            let left = self.deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(io::ErrorKind::TimedOut.into());
            }
            self.port.set_read_timeout(left)?;
            match self.port.read(buf) {
                // A serial read never returns 0 bytes unless the other side is gone.
                Ok(0) => return Err(io::ErrorKind::UnexpectedEof.into()),
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                other => return other,
            }
        }
    }
}

impl<P: Port> io::Write for DeadlinePort<P> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.port.write(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.port.flush()
    }
}

type Queue = Rc<RefCell<VecDeque<u8>>>;

/// One end of an in-memory byte pipe. A read of an empty pipe returns 0 bytes (end of stream,
/// for now): the in-process link is single-threaded and runs the planner side between the
/// host's send and receive.
#[derive(Debug, Clone, Default)]
pub struct PipeEnd {
    rx: Queue,
    tx: Queue,
}

impl PipeEnd {
    /// Two connected ends.
    pub fn pair() -> (PipeEnd, PipeEnd) {
        let (a, b) = (Queue::default(), Queue::default());
        (
            PipeEnd {
                rx: a.clone(),
                tx: b.clone(),
            },
            PipeEnd { rx: b, tx: a },
        )
    }
}

impl io::Read for PipeEnd {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let mut q = self.rx.borrow_mut();
        let n = buf.len().min(q.len());
        for (dst, src) in buf.iter_mut().zip(q.drain(..n)) {
            *dst = src;
        }
        Ok(n)
    }
}

/// A read of an empty pipe returns 0 at once; the timeout is not used.
impl Port for PipeEnd {
    fn set_read_timeout(&mut self, _timeout: Duration) -> io::Result<()> {
        Ok(())
    }
}

impl io::Write for PipeEnd {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.tx.borrow_mut().extend(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

/// A serial port whose reads wait as long as it takes: a read that times out is retried, so a
/// tick loop over it blocks until bytes arrive or the device fails (the planner's end of a pty
/// or a serial device: `vigil planner`, the forgery test).
pub struct BlockingPort(pub TTYPort);

impl io::Read for BlockingPort {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        loop {
            match self.0.read(buf) {
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::TimedOut | io::ErrorKind::Interrupted
                    ) => {}
                other => return other,
            }
        }
    }
}

impl io::Write for BlockingPort {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.0.write(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.0.flush()
    }
}
