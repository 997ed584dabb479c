//! A planner on a byte [`Port`] with a read timeout: a serial device or pseudo-terminal
//! ([`PtyLink`]; for a spawned planner, its process, which [`Link::restart`] starts afresh), or
//! the firmware under QEMU ([`QemuPortLink`]).

use std::io;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use embedded_io_adapters::std::FromStd;
use protocol::{Header, Key, LinkAuth, Message, RecvError, Role, Transport};
use qemu_link::QemuLink;
use serialport::{SerialPort, TTYPort};

use super::fault::{FaultConfig, Faulty};
use super::keys::TempKeyFile;
use super::port::{DeadlinePort, Port};
use super::{send_error, Link, LinkError, LinkKind, LinkStats};

/// A planner on a [`Port`]: a serial device or a pseudo-terminal ([`PtyLink`]; for a spawned
/// planner, its process), or the firmware under QEMU ([`QemuPortLink`]). One implementation
/// of [`Link`] for every byte stream with a read timeout.
pub struct SerialLink<P: Port> {
    transport: Transport<FromStd<DeadlinePort<Faulty<P>>>>,
    kind: LinkKind,
    child: Option<Child>,
    /// The slave end, held open until the child has answered, so that the first bytes are not
    /// lost while it starts.
    slave: Option<TTYPort>,
    stats: LinkStats,
    respawn: Option<Respawn<P>>,
    /// The key file a spawned planner reads (removed with the link).
    key_file: Option<TempKeyFile>,
}

/// Starts the peer again: its new port, its process, the slave end to hold until it answers.
type Respawn<P> = Box<dyn FnMut() -> io::Result<(P, Child, TTYPort)>>;

/// A planner on a serial device or a pseudo-terminal.
pub type PtyLink = SerialLink<TTYPort>;

/// The firmware under QEMU (`qemu_link::QemuLink`), link kind `qemu`. Dropping it kills QEMU.
pub type QemuPortLink = SerialLink<QemuLink>;

impl SerialLink<QemuLink> {
    /// The firmware's UART under QEMU, as booted by [`QemuLink::boot_keyed`] with `key`'s
    /// record (or by [`QemuLink::boot`], whose firmware has no key: then `key` must be
    /// [`Key::INSECURE`]).
    pub fn qemu(link: QemuLink, key: &Key) -> QemuPortLink {
        SerialLink::new(link, LinkKind::Qemu, None, None, key)
    }

    /// Boots the firmware image `elf` under QEMU with a fresh random team key (its record
    /// loaded beside the image) and returns its UART as a link keyed with it: what a test or
    /// tool that runs a scenario under QEMU needs.
    pub fn boot_qemu(elf: &Path) -> io::Result<QemuPortLink> {
        let key = super::keys::random_key()?;
        let record = protocol::auth::key_record(&key);
        let qemu = QemuLink::boot_keyed(elf, Some(&record))?;
        Ok(SerialLink::qemu(qemu, &key))
    }

    /// The QEMU process and its console.
    pub fn qemu_link(&self) -> &QemuLink {
        self.transport.inner().inner().inner().inner()
    }
}

impl SerialLink<TTYPort> {
    /// Opens a pseudo-terminal pair and starts `program args… --key FILE --port <slave>` on
    /// it, FILE a temporary key file of `key` that lives as long as the link (`--insecure`
    /// instead for [`Key::INSECURE`]); [`Link::restart`] does the same again on a new pair.
    pub fn spawn(program: &Path, args: &[String], key: &Key) -> io::Result<PtyLink> {
        let mut args = args.to_vec();
        let key_file = if key.is_insecure() {
            args.push("--insecure".into());
            None
        } else {
            let f = TempKeyFile::new(key)?;
            args.extend(["--key".to_string(), f.path().display().to_string()]);
            Some(f)
        };
        let (master, child, slave) = spawn_on_pty(program, &args)?;
        let mut link = PtyLink::new(master, LinkKind::Pty, Some(child), Some(slave), key);
        link.key_file = key_file;
        let program = program.to_path_buf();
        link.respawn = Some(Box::new(move || spawn_on_pty(&program, &args)));
        Ok(link)
    }

    /// Opens a serial device on which a planner is already running (a board) holding `key`.
    pub fn open(device: &str, baud: u32, key: &Key) -> io::Result<PtyLink> {
        let port = serialport::new(device, baud)
            .timeout(Duration::from_secs(1))
            .open_native()
            .map_err(|e| io::Error::other(format!("{device}: {e}")))?;
        Ok(PtyLink::new(port, LinkKind::Serial, None, None, key))
    }

    /// The child's process id, for a spawned planner.
    pub fn child_id(&self) -> Option<u32> {
        self.child.as_ref().map(Child::id)
    }
}

/// Opens a pseudo-terminal pair and starts `program args… --port <slave>` on it.
fn spawn_on_pty(program: &Path, args: &[String]) -> io::Result<(TTYPort, Child, TTYPort)> {
    let (master, slave) = TTYPort::pair().map_err(|e| io::Error::other(e.to_string()))?;
    let name = slave
        .name()
        .ok_or_else(|| io::Error::other("the pseudo-terminal has no name"))?;
    let child = Command::new(program)
        .args(args)
        .arg("--port")
        .arg(&name)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .map_err(|e| io::Error::new(e.kind(), format!("{}: {e}", program.display())))?;
    Ok((master, child, slave))
}

impl<P: Port> SerialLink<P> {
    fn new(
        port: P,
        kind: LinkKind,
        child: Option<Child>,
        slave: Option<TTYPort>,
        key: &Key,
    ) -> Self {
        SerialLink {
            transport: Transport::new(
                FromStd::new(DeadlinePort::new(Faulty::new(
                    port,
                    FaultConfig::default(),
                    0,
                ))),
                LinkAuth::new(Role::Host, key),
            ),
            key_file: None,
            kind,
            child,
            slave,
            stats: LinkStats::default(),
            respawn: None,
        }
    }

    /// The same link with the faults of `faults` on its byte stream, drawn from `seed`.
    pub fn with_faults(mut self, faults: FaultConfig, seed: u64) -> Self {
        self.transport
            .inner_mut()
            .inner_mut()
            .inner_mut()
            .set_faults(faults, seed);
        self
    }
}

impl<P: Port> Link for SerialLink<P> {
    fn kind(&self) -> LinkKind {
        self.kind
    }

    fn send(&mut self, seq: u32, msg: &Message) -> Result<(), LinkError> {
        self.transport.send(seq, msg).map_err(send_error)?;
        self.stats.frames_sent += 1;
        Ok(())
    }

    fn recv(&mut self, timeout: Duration) -> Result<(Header, Message), LinkError> {
        self.transport
            .inner_mut()
            .inner_mut()
            .set_deadline(Instant::now() + timeout);
        loop {
            match self.transport.recv() {
                Ok(m) => {
                    self.stats.frames_received += 1;
                    return Ok(m);
                }
                Err(RecvError::Decode(_)) => continue,
                Err(RecvError::Eof) => return Err(LinkError::Closed("end of stream".into())),
                Err(RecvError::Io(e)) if e.kind() == io::ErrorKind::TimedOut => {
                    return Err(LinkError::Timeout)
                }
                Err(RecvError::Io(e)) => return Err(LinkError::Closed(e.to_string())),
            }
        }
    }

    fn stats(&self) -> LinkStats {
        LinkStats {
            decoder: self.transport.stats(),
            insecure: self.transport.auth().is_insecure(),
            faults: self.transport.inner().inner().inner().stats(),
            ..self.stats
        }
    }

    fn begin_tick(&mut self, tick: u32) {
        self.transport
            .inner_mut()
            .inner_mut()
            .inner_mut()
            .begin_tick(tick);
    }

    fn peer_status(&mut self) -> Option<String> {
        let Some(child) = self.child.as_mut() else {
            return self
                .transport
                .inner_mut()
                .inner_mut()
                .inner_mut()
                .peer_status();
        };
        match child.try_wait() {
            Ok(Some(status)) => Some(format!("the planner process exited ({status})")),
            Ok(None) => Some(format!(
                "the planner process {} is still running",
                child.id()
            )),
            Err(e) => Some(format!("the planner process: {e}")),
        }
    }

    fn connected(&mut self) {
        self.slave = None;
    }

    fn restart(&mut self) -> Result<Option<String>, LinkError> {
        let Some(respawn) = self.respawn.as_mut() else {
            return Ok(None);
        };
        let fate = match self.child.take() {
            Some(mut old) => {
                let _ = old.kill();
                match old.wait() {
                    Ok(status) => format!("the planner process {} exited ({status})", old.id()),
                    Err(e) => format!("the planner process {}: {e}", old.id()),
                }
            }
            None => "no planner process".to_string(),
        };
        let (port, child, slave) =
            respawn().map_err(|e| LinkError::Closed(format!("restarting the planner: {e}")))?;
        self.transport
            .inner_mut()
            .inner_mut()
            .inner_mut()
            .replace_inner(port);
        self.child = Some(child);
        self.slave = Some(slave);
        Ok(Some(fate))
    }
}

impl<P: Port> Drop for SerialLink<P> {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            // The planner would exit by itself once the master closes; do not leave it behind.
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}
