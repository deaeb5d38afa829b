"""Expedited SDO (CiA 301): the 8-byte requests and responses for one object up to 4 bytes.

Every object travels as its data type (can_bus.od.DATA_TYPES): UNSIGNED8/16/32 and
INTEGER8/16/32 little-endian in 1, 2 or 4 bytes, the SI quantities as REAL32. An upload
says its size; a download must have the object's size (else the abort "length of service
parameter does not match", as CiA 301 asks). Segmented and block transfers are not needed
for the parameters here and are refused with an abort, as a drive without them would.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass

from can_bus.od import ABORT_TYPE, DATA_TYPES, ObjectDictionary, SDOAbort
from can_bus.protocol import SDO_RX_BASE, SDO_TX_BASE  # noqa: F401  (callers use sdo.SDO_RX_BASE)

ABORT_COMMAND = 0x05040001    # client/server command specifier not valid
ABORT_GENERAL = 0x08000000

_CCS_DOWNLOAD = 1  # command specifiers in bits 5..7
_CCS_UPLOAD = 2
_SCS_UPLOAD = 2
_SCS_DOWNLOAD = 3
_CS_ABORT = 4

# Byte 0 of the expedited frames used here (CiA 301 command specifier: bits 5..7 the
# service, 2..3 the unused data bytes n, 1 expedited, 0 size indicated), by name as the
# DBC shows them.
REQUEST_SPECIFIERS: dict[int, str] = {
    0x22: "DownloadRequestNoSize", 0x23: "DownloadRequest4Bytes", 0x2B: "DownloadRequest2Bytes",
    0x2F: "DownloadRequest1Byte", 0x40: "UploadRequest", 0x80: "Abort"}
RESPONSE_SPECIFIERS: dict[int, str] = {
    0x42: "UploadResponseNoSize", 0x43: "UploadResponse4Bytes", 0x4B: "UploadResponse2Bytes",
    0x4F: "UploadResponse1Byte", 0x60: "DownloadResponse", 0x80: "Abort"}


def _head(cs: int, index: int, sub: int) -> bytes:
    return struct.pack("<BHB", cs, index, sub)


def pack(data_type: str, value: int | float) -> bytes:
    """The bytes of a value of this data type (an integer type takes the value rounded)."""
    code, _size = DATA_TYPES[data_type]
    return struct.pack("<" + code, float(value) if code == "f" else int(round(value)))


def download_request(index: int, sub: int, value: int | float, size: int = 4, *,
                     data_type: str | None = None) -> bytes:
    """Client request writing `value`: as data_type when given, else an int of `size`
    bytes or a float as REAL32."""
    if data_type is not None:
        data = pack(data_type, value)
    elif isinstance(value, float):
        data = struct.pack("<f", value)
    else:
        if size not in (1, 2, 4):
            raise ValueError(f"expedited integer size is 1, 2 or 4 bytes, not {size}")
        data = int(value).to_bytes(size, "little", signed=int(value) < 0)
    n = 4 - len(data)
    return _head((_CCS_DOWNLOAD << 5) | (n << 2) | 0x03, index, sub) + data + bytes(n)


def upload_request(index: int, sub: int) -> bytes:
    return _head(_CCS_UPLOAD << 5, index, sub) + bytes(4)


def abort_frame(index: int, sub: int, code: int) -> bytes:
    return _head(_CS_ABORT << 5, index, sub) + struct.pack("<I", code)


def serve(od: ObjectDictionary, request: bytes) -> bytes:
    """The server's response to one request (never raises on content)."""
    if len(request) != 8:
        return abort_frame(0, 0, ABORT_GENERAL)
    cs, index, sub = struct.unpack_from("<BHB", request)
    ccs = cs >> 5
    try:
        if ccs == _CCS_DOWNLOAD:
            if not cs & 0x02:  # segmented
                return abort_frame(index, sub, ABORT_COMMAND)
            code, size = DATA_TYPES[od.entry(index, sub).data_type]
            if cs & 0x01 and 4 - ((cs >> 2) & 0x03) != size:
                raise SDOAbort(ABORT_TYPE, index, sub, f"{4 - ((cs >> 2) & 0x03)} bytes for an object of {size}")
            od.write(index, sub, struct.unpack_from("<" + code, request, 4)[0])
            return _head(_SCS_DOWNLOAD << 5, index, sub) + bytes(4)
        if ccs == _CCS_UPLOAD:
            e = od.entry(index, sub)
            data = pack(e.data_type, e.value)
            n = 4 - len(data)
            return _head((_SCS_UPLOAD << 5) | (n << 2) | 0x03, index, sub) + data + bytes(n)
        return abort_frame(index, sub, ABORT_COMMAND)
    except SDOAbort as exc:
        return abort_frame(index, sub, exc.code)
    except (struct.error, ValueError, OverflowError):   # a value its type cannot carry
        return abort_frame(index, sub, ABORT_GENERAL)


@dataclass(frozen=True)
class Response:
    """A server response as the client reads it."""
    index: int
    sub: int
    ok: bool
    abort_code: int = 0
    data: bytes = b""   # upload: the 4 data bytes


def parse_response(data: bytes) -> Response | None:
    """None for a frame that is no expedited response."""
    if len(data) != 8:
        return None
    cs, index, sub = struct.unpack_from("<BHB", data)
    scs = cs >> 5
    if scs == _CS_ABORT:
        return Response(index, sub, False, struct.unpack_from("<I", data, 4)[0])
    if scs == _SCS_DOWNLOAD:
        return Response(index, sub, True)
    if scs == _SCS_UPLOAD:
        return Response(index, sub, True, 0, bytes(data[4:8]))
    return None
