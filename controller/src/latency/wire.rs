//! The two payloads as bytes, for the socket transports: exactly the bytes iceoryx2 puts in
//! shared memory (the codec of [`common::wire`], shared with the Zenoh bridge).

pub use common::wire::{Wire, bytes_of, from_bytes};

#[cfg(test)]
mod tests {
    use super::*;
    use common::messages::TorqueCommand;

    #[test]
    fn round_trip_is_exact() {
        let tau = [1.5, -2.25, f64::MIN_POSITIVE];
        let cmd = TorqueCommand::new(7, 3, 6, 0.125, &tau).expect("valid command");
        let back: TorqueCommand = from_bytes(bytes_of(&cmd)).expect("same size");
        assert_eq!(back, cmd);
        assert!(from_bytes::<TorqueCommand>(&[0u8; 3]).is_none());
    }
}
