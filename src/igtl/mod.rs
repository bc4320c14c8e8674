//! OpenIGTLink, the protocol by which trackers talk to navigation software (3D Slicer's
//! OpenIGTLinkIF, PLUS, pyigtl), and the virtual tracker `emtsim stream` built on it.
//!
//! - [`message`]: the version 1 message header (58 bytes, big-endian, CRC-64 ECMA-182 of the
//!   body) and the `TRANSFORM` body.
//! - [`shortest_rotation`]: the rotation sent for a 5-DOF sensor (z onto the measured axis, no
//!   roll) and rotation matrices as quaternions.
//! - [`trajectory`]: timed true poses (`--trajectory kalman` or a CSV).
//! - [`tracker_simulation`]: the simulated tracker behind the stream (noise, solve from the
//!   previous estimate, optional Kalman filter, dropouts).
//! - [`client_queue`], [`server`]: the TCP side: one writer thread per client with a bounded
//!   queue that drops the oldest message, so that a stalled client never holds up the others.
//!
//! - [`realtime`]: `SCHED_FIFO` for the sending thread, where the system grants it.
//! - [`stream_server`]: the sending loop shared by `emtsim stream` and the workbench's *Stream*
//!   toggle ([`stream_server::StreamServer`]: the loop on a background thread).
//!
//! Headless and independent of the GUI; only `std` networking.

pub mod client_queue;
pub mod message;
pub mod realtime;
pub mod server;
pub mod shortest_rotation;
pub mod stream_server;
pub mod tracker_simulation;
pub mod trajectory;

pub use message::{HEADER_SIZE, TRANSFORM_BODY_SIZE, TransformMessage, crc64};
pub use shortest_rotation::{quaternion_from_matrix, rotation_z_to};
