//! The TCP side of the virtual tracker: a non-blocking listener polled by the sending loop, and
//! one writer thread per client fed by its own bounded [`ClientQueue`]. A client that stalls
//! (stops reading) blocks only its own thread; its queue then drops the oldest frames. A client
//! that disconnects (a write fails) is removed at the next broadcast.

use super::client_queue::{ClientQueue, Frame};
use std::io::{ErrorKind, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Frames a client's queue holds before it drops the oldest (a few seconds at 40 Hz).
pub const CLIENT_QUEUE_FRAMES: usize = 256;

struct Client {
    peer: SocketAddr,
    stream: TcpStream,
    queue: Arc<ClientQueue>,
    writer: JoinHandle<()>,
}

/// Counts of one finished session.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ServerStats {
    /// Clients accepted.
    pub accepted: u64,
    /// Clients whose connection failed and were removed.
    pub disconnected: u64,
    /// Frames dropped from full queues, over all clients.
    pub dropped_frames: u64,
}

/// The listening server (module documentation).
pub struct Server {
    listener: TcpListener,
    clients: Vec<Client>,
    stats: ServerStats,
    capacity: usize,
}

impl Server {
    /// Listens on `addr`. The error is the operating system's (e.g. address in use).
    pub fn bind(addr: SocketAddr) -> std::io::Result<Self> {
        let listener = TcpListener::bind(addr)?;
        listener.set_nonblocking(true)?;
        Ok(Self {
            listener,
            clients: Vec::new(),
            stats: ServerStats::default(),
            capacity: CLIENT_QUEUE_FRAMES,
        })
    }

    /// The address actually bound (the port chosen by the system for port 0).
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.listener.local_addr()
    }

    /// Accepts the connections that are waiting; returns their addresses.
    pub fn accept_pending(&mut self) -> Vec<SocketAddr> {
        let mut new = Vec::new();
        loop {
            match self.listener.accept() {
                Ok((stream, peer)) => {
                    if let Some(c) = self.spawn_client(stream, peer) {
                        new.push(c.peer);
                        self.clients.push(c);
                        self.stats.accepted += 1;
                    }
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                // A connection reset before it was accepted and the like: try again next time.
                Err(_) => break,
            }
        }
        new
    }

    fn spawn_client(&self, stream: TcpStream, peer: SocketAddr) -> Option<Client> {
        stream.set_nonblocking(false).ok()?;
        let _ = stream.set_nodelay(true);
        let mut writer_stream = stream.try_clone().ok()?;
        let queue = Arc::new(ClientQueue::new(self.capacity));
        let q = queue.clone();
        let writer = std::thread::Builder::new()
            .name(format!("igtl-client-{peer}"))
            .spawn(move || {
                while let Some(frame) = q.pop() {
                    if writer_stream.write_all(&frame).is_err() {
                        q.mark_dead();
                        return;
                    }
                }
            })
            .ok()?;
        Some(Client {
            peer,
            stream,
            queue,
            writer,
        })
    }

    /// Removes the clients whose connection failed; returns their addresses.
    pub fn remove_dead(&mut self) -> Vec<SocketAddr> {
        let mut gone = Vec::new();
        let mut k = 0;
        while k < self.clients.len() {
            if self.clients[k].queue.is_dead() {
                let c = self.clients.swap_remove(k);
                let _ = c.stream.shutdown(std::net::Shutdown::Both);
                self.stats.dropped_frames += c.queue.dropped();
                let _ = c.writer.join();
                self.stats.disconnected += 1;
                gone.push(c.peer);
            } else {
                k += 1;
            }
        }
        gone
    }

    /// Queues `frames` (in order) for every client. Never blocks on a client.
    pub fn broadcast(&mut self, frames: &[Frame]) {
        for c in &self.clients {
            for f in frames {
                c.queue.push(f.clone());
            }
        }
    }

    /// Clients connected now.
    pub fn client_count(&self) -> usize {
        self.clients.len()
    }

    /// Closes every connection: the queues are drained for up to `grace`, then the sockets are
    /// shut down (unblocking a writer stuck on a stalled client) and the threads joined.
    pub fn shutdown(mut self, grace: Duration) -> ServerStats {
        for c in &self.clients {
            c.queue.close();
        }
        let until = Instant::now() + grace;
        while Instant::now() < until && self.clients.iter().any(|c| !c.writer.is_finished()) {
            std::thread::sleep(Duration::from_millis(2));
        }
        for c in self.clients.drain(..) {
            let _ = c.stream.shutdown(std::net::Shutdown::Both);
            self.stats.dropped_frames += c.queue.dropped();
            let _ = c.writer.join();
        }
        self.stats
    }
}
