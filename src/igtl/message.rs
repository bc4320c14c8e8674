//! OpenIGTLink version 1 messages (the protocol's `igtl_header.h` and `igtl_transform.h`).
//!
//! Header, 58 bytes, every number big-endian:
//!
//! | offset | size | field |
//! | --- | --- | --- |
//! | 0 | 2 | `uint16` version = 1 |
//! | 2 | 12 | `char[12]` message type, NUL-padded (`TRANSFORM`) |
//! | 14 | 20 | `char[20]` device name, NUL-padded |
//! | 34 | 8 | `uint64` time stamp: seconds · 2³² + fraction of a second · 2³² |
//! | 42 | 8 | `uint64` body size in bytes |
//! | 50 | 8 | `uint64` CRC-64 of the body (ECMA-182: polynomial 0x42F0E1EBA9EA3693, not reflected, initial value 0, no final xor) |
//!
//! `TRANSFORM` body, 48 bytes: 12 `float32`, the 3 × 3 rotation column by column
//! (R11 R21 R31 R12 R22 R32 R13 R23 R33) then the translation in millimetres.

use crate::sim::SimError;
use crc::{CRC_64_ECMA_182, Crc};
use glam::{DMat3, DVec3};

/// Size of the version 1 header, bytes.
pub const HEADER_SIZE: usize = 58;
/// Size of a `TRANSFORM` body, bytes.
pub const TRANSFORM_BODY_SIZE: usize = 48;
/// Longest device name (`char[20]`, without a terminating NUL when all 20 are used).
pub const MAX_DEVICE_NAME: usize = 20;

/// The `crc` crate's CRC-64/ECMA-182 (its parameters are checked against the protocol's in the
/// tests below).
const CRC64: Crc<u64> = Crc::<u64>::new(&CRC_64_ECMA_182);

/// CRC-64 ECMA-182 of `bytes`, as the header carries it.
pub fn crc64(bytes: &[u8]) -> u64 {
    CRC64.checksum(bytes)
}

/// The header's time stamp of `t_s` seconds: the whole seconds in the upper 32 bits, the
/// fraction · 2³² in the lower. `None` for a negative, non-finite or too large time (≥ 2³² s).
pub fn timestamp_from_seconds(t_s: f64) -> Option<u64> {
    if !(0.0..4_294_967_296.0).contains(&t_s) {
        return None;
    }
    let secs = t_s.floor();
    let frac = ((t_s - secs) * 4_294_967_296.0)
        .round()
        .min(4_294_967_295.0);
    Some(((secs as u64) << 32) | frac as u64)
}

/// Seconds of a header time stamp (the inverse of [`timestamp_from_seconds`]).
pub fn seconds_from_timestamp(ts: u64) -> f64 {
    (ts >> 32) as f64 + (ts & 0xFFFF_FFFF) as f64 / 4_294_967_296.0
}

/// Checks a device name: 1 to 20 bytes of printable ASCII.
pub fn check_device_name(name: &str) -> Result<(), SimError> {
    if name.is_empty() || name.len() > MAX_DEVICE_NAME {
        return Err(SimError::invalid(
            "device name",
            format!("'{name}' must have 1 to {MAX_DEVICE_NAME} characters"),
        ));
    }
    if !name.bytes().all(|b| b.is_ascii_graphic() || b == b' ') {
        return Err(SimError::invalid(
            "device name",
            format!("'{name}' must be printable ASCII"),
        ));
    }
    Ok(())
}

/// One `TRANSFORM` message: a device's pose at a time.
#[derive(Clone, Debug, PartialEq)]
pub struct TransformMessage {
    /// The device name (checked by [`check_device_name`]).
    pub device: String,
    /// Time stamp, seconds (the simulated acquisition time).
    pub t_s: f64,
    /// `world_from_sensor` rotation.
    pub rotation: DMat3,
    /// Sensor position, millimetres.
    pub translation_mm: DVec3,
}

impl TransformMessage {
    /// The twelve `float32` of the body: rotation column by column, then the translation (mm).
    pub fn body_values(&self) -> [f32; 12] {
        let r = self.rotation;
        let t = self.translation_mm;
        [
            r.x_axis.x as f32,
            r.x_axis.y as f32,
            r.x_axis.z as f32,
            r.y_axis.x as f32,
            r.y_axis.y as f32,
            r.y_axis.z as f32,
            r.z_axis.x as f32,
            r.z_axis.y as f32,
            r.z_axis.z as f32,
            t.x as f32,
            t.y as f32,
            t.z as f32,
        ]
    }

    /// The whole message, header and body (106 bytes). Errors for a bad device name or a time
    /// stamp outside [0, 2³²) s.
    pub fn encode(&self) -> Result<Vec<u8>, SimError> {
        check_device_name(&self.device)?;
        let ts = timestamp_from_seconds(self.t_s).ok_or_else(|| {
            SimError::invalid(
                "time stamp",
                format!("{} s is outside 0 … 2^32 s", self.t_s),
            )
        })?;
        let mut body = [0u8; TRANSFORM_BODY_SIZE];
        for (chunk, v) in body.chunks_exact_mut(4).zip(self.body_values()) {
            chunk.copy_from_slice(&v.to_be_bytes());
        }
        let mut out = Vec::with_capacity(HEADER_SIZE + TRANSFORM_BODY_SIZE);
        out.extend_from_slice(&1u16.to_be_bytes());
        let mut kind = [0u8; 12];
        kind[..9].copy_from_slice(b"TRANSFORM");
        out.extend_from_slice(&kind);
        let mut device = [0u8; MAX_DEVICE_NAME];
        device[..self.device.len()].copy_from_slice(self.device.as_bytes());
        out.extend_from_slice(&device);
        out.extend_from_slice(&ts.to_be_bytes());
        out.extend_from_slice(&(TRANSFORM_BODY_SIZE as u64).to_be_bytes());
        out.extend_from_slice(&crc64(&body).to_be_bytes());
        out.extend_from_slice(&body);
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc_crate_algorithm_has_the_protocols_parameters() {
        let a = CRC_64_ECMA_182;
        assert_eq!(a.width, 64);
        assert_eq!(a.poly, 0x42F0_E1EB_A9EA_3693);
        assert_eq!(a.init, 0);
        assert!(!a.refin && !a.refout);
        assert_eq!(a.xorout, 0);
        // The catalogue's check value of CRC-64/ECMA-182 ("123456789").
        assert_eq!(crc64(b"123456789"), 0x6C40_DF5F_0B49_7347);
    }

    #[test]
    fn timestamp_round_trips_to_a_quarter_nanosecond() {
        for t in [0.0, 0.025, 1.5, 12_345.678_901] {
            let ts = timestamp_from_seconds(t).unwrap();
            assert!((seconds_from_timestamp(ts) - t).abs() < 2.4e-10, "{t}");
        }
        assert_eq!(timestamp_from_seconds(1.5), Some((1 << 32) | (1 << 31)));
        assert_eq!(timestamp_from_seconds(-1.0), None);
        assert_eq!(timestamp_from_seconds(f64::NAN), None);
    }

    #[test]
    fn device_names_longer_than_20_bytes_are_rejected() {
        assert!(check_device_name("Sensor").is_ok());
        assert!(check_device_name(&"x".repeat(20)).is_ok());
        assert!(check_device_name(&"x".repeat(21)).is_err());
        assert!(check_device_name("").is_err());
        assert!(check_device_name("tab\there").is_err());
    }
}
