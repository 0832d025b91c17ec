"""End to end: the RSU's hand-off to a roadside radio. `i2x-rsu replay --radio`
sends every payload fragment as a USDOT RSU 4.1 immediate-forward message over
UDP; a radio stand-in here receives them on loopback, reads them with its own
parser (written from the specification's field list, not from the runtime's
code) and must get back exactly the fragments the capture file holds, in order,
bit for bit. A profile the radio cannot take is refused before anything is sent.
"""
import os
import socket
import struct
import subprocess
import threading

import pytest

RSU = os.environ["I2X_RSU"]
SOURCE = os.environ["I2X_SOURCE_DIR"]
RECORDING = os.path.join(SOURCE, "sim/sample/recordings/demo_medium_0_sparse_r0")
FIELDS = ["Version", "Type", "PSID", "Priority", "TxMode", "TxChannel", "TxInterval",
          "DeliveryStart", "DeliveryStop", "Signature", "Encryption", "Payload"]


def parse_ifm(datagram):
    """The twelve Key=Value lines in order; returns (fields, payload bytes)."""
    text = datagram.decode("ascii")
    assert text.endswith("\n"), "an IFM ends with a newline"
    lines = text[:-1].split("\n")
    assert [line.split("=", 1)[0] for line in lines] == FIELDS
    fields = dict(line.split("=", 1) for line in lines)
    assert fields["Payload"] == fields["Payload"].upper()
    return fields, bytes.fromhex(fields["Payload"])


def read_capture(path):
    records, data, at = [], open(path, "rb").read(), 0
    while at < len(data):
        (n,) = struct.unpack_from("<I", data, at)
        records.append(data[at + 4:at + 4 + n])
        at += 4 + n
    return records


class Radio:
    """Collects datagrams on a loopback port until stopped."""

    def __init__(self):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self.datagrams, self.stopping = [], False
        self.thread = threading.Thread(target=self._receive)
        self.thread.start()

    def _receive(self):
        while True:
            try:
                self.datagrams.append(self.sock.recv(65536))
            except socket.timeout:
                if self.stopping:
                    return

    def stop(self):
        self.stopping = True
        self.thread.join()
        self.sock.close()


def write_profile(tmp_path, extra):
    base = open(os.path.join(SOURCE, "boards/profiles/host-x86_64.toml")).read()
    path = tmp_path / "board.toml"
    path.write_text(base + "\n" + extra)
    return path


def replay(tmp_path, profile, radio_port, cycles=60):
    capture = tmp_path / "payloads.cap"
    done = subprocess.run(
        [RSU, "replay", "--recording", RECORDING, "--profile", str(profile), "--quiet",
         "--capture", str(capture), "--radio", f"127.0.0.1:{radio_port}",
         "--max-cycles", str(cycles), "--predictor", "cv",
         # Modes coding: its larger agents make cycles of several fragments.
         "--payload-coding", "modes"],
        capture_output=True, text=True, timeout=300)
    return done, capture


def test_radio_receives_every_fragment_bit_for_bit(tmp_path):
    profile = write_profile(tmp_path, '[radio]\npsid = 0x8002\nchannel = 172\npriority = 5\n'
                                      'tx_mode = "ALT"\ntype = "I2X-TEST"\n')
    radio = Radio()
    try:
        done, capture = replay(tmp_path, profile, radio.port)
    finally:
        radio.stop()
    assert done.returncode == 0, done.stderr
    fragments = read_capture(capture)
    assert len(fragments) > 60
    parsed = [parse_ifm(d) for d in radio.datagrams]
    assert [payload for _, payload in parsed] == fragments
    fields = parsed[0][0]
    assert fields["Version"] == "0.7" and fields["Type"] == "I2X-TEST"
    assert int(fields["PSID"], 16) == 0x8002 and fields["TxChannel"] == "172"
    assert fields["Priority"] == "5" and fields["TxMode"] == "ALT"
    assert fields["Signature"] == "False" and fields["Encryption"] == "False"
    assert f"radio    {len(fragments)} immediate-forward messages sent, 0 refused" in done.stdout


@pytest.mark.parametrize("extra, reason", [
    ("[radio]\npriority = 9\n", "radio.priority"),
    ("[radio]\nchannel = 190\n", "radio.channel"),
    ('[radio]\ntx_mode = "BURST"\n', "radio.tx_mode"),
    ('[radio]\ntype = "A B"\n', "message type"),
])
def test_a_radio_configuration_it_cannot_take_is_refused(tmp_path, extra, reason):
    radio = Radio()
    try:
        done, _ = replay(tmp_path, write_profile(tmp_path, extra), radio.port, cycles=5)
    finally:
        radio.stop()
    assert done.returncode != 0
    assert reason in done.stderr
    assert radio.datagrams == []


def test_an_mtu_no_message_can_carry_is_refused(tmp_path):
    base = open(os.path.join(SOURCE, "boards/profiles/host-x86_64.toml")).read()
    profile = tmp_path / "board.toml"
    profile.write_text(base.replace("mtu = 1200", "mtu = 4000"))
    radio = Radio()
    try:
        done, _ = replay(tmp_path, profile, radio.port, cycles=5)
    finally:
        radio.stop()
    assert done.returncode != 0
    assert "does not fit one immediate-forward message" in done.stderr
    assert radio.datagrams == []
