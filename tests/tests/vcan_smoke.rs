//! The harness's own check of real SocketCAN: on `$VCAN_IFACE` (a vcan interface in the QEMU
//! guest of `scripts/vm-can-test`), a frame sent on one raw CAN socket arrives on a second one
//! (vcan loops every frame back to the interface's other sockets).
//!
//! The host kernel has no CAN (`AF_CAN` fails), so the test is ignored there; the harness runs
//! every `vcan_*` test binary in the guest with `--ignored --test-threads=1`.

use socketcan::{CanFrame, CanSocket, EmbeddedFrame, ExtendedId, Frame, Id, Socket, StandardId};
use std::time::{Duration, Instant};

fn iface() -> String {
    std::env::var("VCAN_IFACE").unwrap_or_else(|_| "vcan0".into())
}

/// Reads from `socket` until a frame with `id` arrives (other traffic on the bus is skipped).
fn receive(socket: &CanSocket, id: Id, within: Duration) -> CanFrame {
    let deadline = Instant::now() + within;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        assert!(!left.is_zero(), "no frame with id {id:?} within {within:?}");
        match socket.read_frame_timeout(left) {
            Ok(frame) if frame.id() == id => return frame,
            Ok(_) => continue,
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => continue,
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => continue,
            Err(e) => panic!("reading from the CAN socket: {e}"),
        }
    }
}

#[test]
#[ignore = "needs vcan: scripts/vm-can-test"]
fn a_frame_sent_on_one_socket_arrives_on_another() {
    let iface = iface();
    let tx = CanSocket::open(&iface).unwrap_or_else(|e| panic!("open {iface}: {e}"));
    let rx = CanSocket::open(&iface).unwrap_or_else(|e| panic!("open {iface}: {e}"));

    let frames = [
        // a CANopen SYNC (COB-ID 0x80, no data) and an RPDO-sized frame
        (
            Id::Standard(StandardId::new(0x80).expect("11-bit id")),
            &[][..],
        ),
        (
            Id::Standard(StandardId::new(0x201).expect("11-bit id")),
            &[0x0f, 0x00, 0x10, 0x27, 0x00, 0x00, 0xff, 0x7f][..],
        ),
        (
            Id::Extended(ExtendedId::new(0x18ff_50e5).expect("29-bit id")),
            &[1, 3, 3, 7][..],
        ),
    ];
    for (id, data) in frames {
        let frame = CanFrame::new(id, data).expect("a classic CAN frame");
        tx.write_frame(&frame).expect("write the frame");
        let got = receive(&rx, id, Duration::from_secs(5));
        assert_eq!(got.data(), data, "payload of {id:?}");
        assert_eq!(got.dlc(), data.len(), "DLC of {id:?}");
        assert!(!got.is_remote_frame() && !got.is_error_frame());
    }
}
