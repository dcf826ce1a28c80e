"""The general metadata file and MAVLink's CRC32 that COMPONENT_METADATA announces (configs.param_metadata)."""
from __future__ import annotations

import json
import zlib

from configs.param_metadata import component_general, mavlink_crc32


def _bitwise_crc32(data: bytes) -> int:
    """The oracle: the reflected IEEE polynomial bit by bit, from 0, no inversion (PX4's table, unrolled)."""
    crc = 0
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0xEDB88320 if crc & 1 else crc >> 1
    return crc


def test_mavlink_crc32_is_the_uninverted_ieee_crc_and_not_zlibs():
    for data in (b"", b"a", b"123456789", bytes(range(256)) * 5):
        assert mavlink_crc32(data) == _bitwise_crc32(data)
    assert mavlink_crc32(b"123456789") == 0x2DFD2D88 != zlib.crc32(b"123456789") == 0xCBF43926
    # it runs on: the CRC of a file read in two parts is the CRC of the whole
    assert mavlink_crc32(b"56789", mavlink_crc32(b"1234")) == mavlink_crc32(b"123456789")


def test_the_general_file_names_the_parameters_file_by_its_crc():
    params = b'{"version": 1, "parameters": []}\n'
    doc = json.loads(component_general(params, "mftp://[;comp=1]/param_metadata.json"))
    assert doc == {"version": 1, "metadataTypes": [{"type": 1, "uri": "mftp://[;comp=1]/param_metadata.json",
                                                     "fileCrc": _bitwise_crc32(params)}]}
