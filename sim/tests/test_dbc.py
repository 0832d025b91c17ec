import pytest

from conftest import REPO_DIR
from i2xsim import dbc


@pytest.fixture(scope="module")
def db():
    return dbc.load(REPO_DIR / "io" / "signal_controller.dbc")


def test_reads_the_three_frames_of_the_controller_dbc(db):
    assert {m.name: (m.frame_id, m.length) for m in db.messages.values()} == {
        "CTRL_HEARTBEAT": (767, 8), "SG_STATE": (768, 8), "SG_STATE_FD": (1024, 64)}
    likely = db.messages["SG_STATE"].signals["likely_end"]
    assert (likely.start_bit, likely.length, likely.scale) == (16, 16, 0.1)
    assert db.messages["SG_STATE"].signals["movement"].choices[4] == "uturn"


def test_crc8_sae_j1850_check_value():
    # The catalogue check value of CRC-8/SAE-J1850 over "123456789".
    assert dbc.crc8_sae_j1850(b"123456789") == 0x4B


def test_encode_places_bits_as_the_dbc_says(db):
    data = db.messages["SG_STATE"].encode(
        {"group_id": 5, "event_state": 6, "movement": 2, "likely_end": 12.3, "min_end": 0.1,
         "max_end": 6553.4})
    assert data == bytes([5, 0x26, 123, 0, 1, 0, 0xFE, 0xFF])
    decoded = db.messages["SG_STATE"].decode(data)
    assert decoded["movement"] == 2 and decoded["event_state"] == 6
    assert decoded["likely_end"] == pytest.approx(12.3)


def test_out_of_range_value_and_wrong_length_are_errors(db):
    with pytest.raises(dbc.DbcError):
        db.messages["SG_STATE"].encode({"event_state": 16})
    with pytest.raises(dbc.DbcError):
        db.messages["SG_STATE"].decode(b"\x00" * 7)
    with pytest.raises(dbc.DbcError):
        dbc.parse(' SG_ x : 0|8@1+ (1,0) [0|1] "" RSU\n')
