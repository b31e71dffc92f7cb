"""The harness's own check of real SocketCAN from Python: python-can and canopen on $VCAN_IFACE
(a vcan interface in the QEMU guest of scripts/vm-can-test, which runs this file with its
venv's `python -m pytest -q`; it also runs as a plain script, exit 0 = pass).

vcan loops every frame back to the interface's other sockets, so a second bus sees what the
first one sends.
"""

import os
import time

import can
import canopen

IFACE = os.environ.get("VCAN_IFACE", "vcan0")


def bus():
    return can.Bus(interface="socketcan", channel=IFACE)


def receive(rx, arbitration_id, within_s=5.0):
    """The next message with this id (other traffic is skipped), or None."""
    deadline = time.monotonic() + within_s
    while (left := deadline - time.monotonic()) > 0:
        msg = rx.recv(timeout=left)
        if msg is not None and msg.arbitration_id == arbitration_id:
            return msg
    return None


def test_a_frame_sent_on_one_bus_arrives_on_another():
    with bus() as tx, bus() as rx:
        for arbitration_id, extended, data in [
            (0x201, False, bytes([0x0F, 0x00, 0x10, 0x27, 0x00, 0x00, 0xFF, 0x7F])),
            (0x18FF50E5, True, bytes([1, 3, 3, 7])),
        ]:
            tx.send(
                can.Message(arbitration_id=arbitration_id, is_extended_id=extended, data=data)
            )
            got = receive(rx, arbitration_id)
            assert got is not None, f"no frame 0x{arbitration_id:X} on {IFACE}"
            assert got.is_extended_id == extended
            assert bytes(got.data) == data


def test_periodic_send_through_the_broadcast_manager():
    # python-can's socketcan send_periodic uses CAN_BCM (the can-bcm module)
    with bus() as tx, bus() as rx:
        task = tx.send_periodic(
            can.Message(arbitration_id=0x80, is_extended_id=False, data=b""), period=0.01
        )
        try:
            got = [receive(rx, 0x80) for _ in range(3)]
        finally:
            task.stop()
        assert all(m is not None for m in got), f"periodic SYNC frames on {IFACE}: {got}"


def test_canopen_network_sends_a_sync_and_an_nmt_command():
    network = canopen.Network()
    network.connect(interface="socketcan", channel=IFACE)
    try:
        with bus() as rx:
            network.sync.transmit()
            assert receive(rx, 0x80) is not None, "no SYNC"
            network.nmt.send_command(0x01)  # start all nodes
            nmt = receive(rx, 0x000)
            assert nmt is not None, "no NMT command"
            assert bytes(nmt.data) == bytes([0x01, 0x00])
    finally:
        network.disconnect()


if __name__ == "__main__":
    for name, fn in list(globals().items()):
        if name.startswith("test_") and callable(fn):
            fn()
            print(f"{name}: ok")
