"""SDO in the DBC: every frame of a CAN run's log decodes with cocrip.dbc (cantools' API
and command line), the start-up writes of the modes of operation decode to what the host
sent, and the SDO messages change nothing the bus load or the drives build on."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import can
import cantools
import pytest
from can_helpers import short_can_run

from can_bus import busload, dbc, sdo
from can_bus.cia402 import DriveNode
from can_bus.drives import DEFAULT_NODES, drives

ROOT = Path(__file__).resolve().parents[1]
DURATION_S = 0.05  # the start-up (boot-up, NMT start, mode SDOs) and the enable sequence


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[int, int]]:
    """A short horizontal run with CAN enabled: its can.log and node ID -> mode written."""
    asm = short_can_run("horizontal", DURATION_S)
    log = asm.can.write_log(tmp_path_factory.mktemp("sdo") / "can.log")
    return log, {lk.drive.node_id: int(lk.mode) for lk in asm.can.links}


def test_every_frame_of_a_run_decodes(run) -> None:
    log, modes = run
    db = cantools.database.load_file(str(dbc.DBC_PATH))
    frames = list(can.LogReader(str(log)))
    known = {m.frame_id for m in db.messages}
    assert frames and not [f"0x{m.arbitration_id:03X}" for m in frames if m.arbitration_id not in known]
    for m in frames:
        db.decode_message(m.arbitration_id, bytes(m.data))  # raises on a payload it cannot decode

    requests = [(m.arbitration_id - 0x600, db.decode_message(m.arbitration_id, bytes(m.data), decode_choices=False))
                for m in frames if m.arbitration_id & 0x780 == 0x600]
    writes = {n: v for n, v in requests if v["Index"] == 0x6060}
    assert set(writes) == set(modes)  # one write of the modes of operation per drive
    for n, v in writes.items():
        # what the host sends: an expedited 1-byte download of the drive's mode
        assert sdo.download_request(0x6060, 0, modes[n], 1) == \
            db.encode_message(0x600 + n, v)
        assert (v["Command"], v["SubIndex"], v["Data"]) == (0x2F, 0, modes[n])
    named = db.decode_message(0x601, sdo.download_request(0x6060, 0, modes[1], 1))
    assert (named["Command"], named["Index"]) == ("DownloadRequest1Byte", "ModesOfOperation")
    confirmed = [db.decode_message(m.arbitration_id, bytes(m.data)) for m in frames
                 if m.arbitration_id & 0x780 == 0x580]
    assert len(confirmed) == len(modes)
    assert all((c["Command"], c["Index"]) == ("DownloadResponse", "ModesOfOperation") for c in confirmed)


def _cantools_decode(log: Path, *flags: str) -> list[str]:
    with log.open() as stdin:
        out = subprocess.run([sys.executable, "-m", "cantools", "decode", *flags, "can_bus/cocrip.dbc"],
                             stdin=stdin, capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    return out.stdout.splitlines()


def test_cantools_command_line_knows_every_frame(run) -> None:
    log, modes = run
    lines = _cantools_decode(log)
    assert lines and not [ln for ln in lines if "Unknown frame id" in ln]
    assert "SDO_REQUEST_M1L(" in lines and "SDO_RESPONSE_M3(" in lines and "    Index: ModesOfOperation," in lines
    one = _cantools_decode(log, "--single-line")
    assert len(one) == len(log.read_text().splitlines())
    assert not [ln for ln in one if "Unknown frame id" in ln]
    assert any(f"SDO_REQUEST_M1L(Command: DownloadRequest1Byte, Index: ModesOfOperation, SubIndex: 0, "
               f"Data: {modes[1]})" in ln for ln in one)
    assert any("SDO_RESPONSE_M3(Command: DownloadResponse, Index: ModesOfOperation, SubIndex: 0, Data: 0)" in ln
               for ln in one)


def test_uploads_and_aborts_decode() -> None:
    db = dbc.load_database()
    node = DriveNode(drives({"M1H1": 7})[0])
    up = db.decode_message(0x607, sdo.upload_request(0x6041, 0))
    assert (up["Command"], up["Index"], up["Data"]) == ("UploadRequest", "Statusword", 0)
    answer = db.decode_message(0x587, sdo.serve(node.od, sdo.upload_request(0x1017, 0)), decode_choices=False)
    # the heartbeat time is UNSIGNED16: a 2-byte upload response
    assert (answer["Command"], answer["Index"], answer["Data"]) == (0x4B, 0x1017, node.od.read(0x1017))
    named = db.decode_message(0x587, sdo.serve(node.od, sdo.upload_request(0x6060, 0)))
    assert (named["Command"], named["Index"]) == ("UploadResponse1Byte", "ModesOfOperation")   # INTEGER8
    refused = db.decode_message(0x587, sdo.serve(node.od, sdo.download_request(0x6041, 0, 1, 2)))
    assert (refused["Command"], refused["Index"], refused["Data"]) == ("Abort", "Statusword", 0x06010002)
    real = db.decode_message(0x607, sdo.download_request(0x6085, 0, 12.5), decode_choices=False)
    assert real["Command"] == 0x23
    assert real["Data"] == int.from_bytes(sdo.download_request(0x6085, 0, 12.5)[4:], "little")


def test_every_object_of_the_drives_is_named() -> None:
    missing = sorted({e.index for d in drives() for e in DriveNode(d).od} - set(dbc.SDO_OBJECTS))
    assert not missing, (f"objects {', '.join(f'0x{i:04X}' for i in missing)} have no name in "
                         f"can_bus/dbc.py SDO_OBJECTS: add them and run python -m can_bus dbc")


def test_sdo_messages_are_not_cyclic_traffic() -> None:
    specs = [m for m in dbc.messages() if m.name.startswith("SDO_")]
    assert len(specs) == 2 * len(DEFAULT_NODES)
    assert all(not m.cyclic and m.length == 8 for m in specs)
    assert {m.sender for m in specs if m.name.startswith("SDO_REQUEST_")} == {dbc.HOST}
    # the bus load's control cycle: SYNC, RPDO1 and TPDO1 per drive, no SDO
    cycle = busload.representative_cycle(drives(), dbc.build_database())
    assert len(cycle) == 1 + 2 * len(DEFAULT_NODES)
    assert not [fid for fid, _d in cycle if fid & 0x780 in (0x580, 0x600)]
    assert busload.bus_loads(busload.BusConfig())[0].frames_per_cycle == 1 + 2 * len(DEFAULT_NODES)
