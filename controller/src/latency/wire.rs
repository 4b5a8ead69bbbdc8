//! The two payloads as bytes, for the socket transports: exactly the bytes iceoryx2 puts in
//! shared memory (`#[repr(C)]`, no padding in either type, checked by the tests below).

use common::messages::{StateSample, TorqueCommand};

/// A payload that is plain data: `#[repr(C)]`, fields only `u32`, `u64`, `f64` and arrays of
/// them, and no padding, so every byte pattern of its size is a valid value.
///
/// # Safety
/// Implement only for types with exactly that layout.
pub unsafe trait Wire: Copy + Default {}

// SAFETY: `#[repr(C)]` with `u64`/`u32`/`f64` fields and arrays of them, no padding (see
// `common::messages` and the size test below).
unsafe impl Wire for StateSample {}
// SAFETY: as above.
unsafe impl Wire for TorqueCommand {}

/// The bytes of `value`.
pub fn bytes_of<T: Wire>(value: &T) -> &[u8] {
    // SAFETY: `T: Wire` has no padding, so all `size_of::<T>()` bytes are initialized; the
    // slice borrows `value`.
    unsafe {
        std::slice::from_raw_parts(
            std::ptr::from_ref(value).cast::<u8>(),
            std::mem::size_of::<T>(),
        )
    }
}

/// A value from exactly `size_of::<T>()` bytes (`None` for any other length).
pub fn from_bytes<T: Wire>(bytes: &[u8]) -> Option<T> {
    if bytes.len() != std::mem::size_of::<T>() {
        return None;
    }
    let mut value = T::default();
    // SAFETY: every byte pattern is a valid `T: Wire`; the lengths are equal and the regions
    // do not overlap (`value` is a fresh local).
    unsafe {
        std::ptr::copy_nonoverlapping(
            bytes.as_ptr(),
            std::ptr::from_mut(&mut value).cast::<u8>(),
            bytes.len(),
        );
    }
    Some(value)
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::messages::{MAX_ACTUATORS, MAX_JOINTS};

    #[test]
    fn payloads_have_no_padding() {
        // The sum of the field sizes is the size: no padding byte anywhere.
        let sample = 8 + 4 * 4 + 8 + 8 * (2 * MAX_JOINTS + MAX_ACTUATORS) + 8 + 8;
        assert_eq!(std::mem::size_of::<StateSample>(), sample);
        let command = 8 + 8 + 4 + 4 + 8 + 8 * MAX_ACTUATORS;
        assert_eq!(std::mem::size_of::<TorqueCommand>(), command);
    }

    #[test]
    fn round_trip_is_exact() {
        let tau = [1.5, -2.25, f64::MIN_POSITIVE];
        let cmd = TorqueCommand::new(7, 3, 6, 0.125, &tau).expect("valid command");
        let back: TorqueCommand = from_bytes(bytes_of(&cmd)).expect("same size");
        assert_eq!(back, cmd);
        assert!(from_bytes::<TorqueCommand>(&[0u8; 3]).is_none());
    }
}
