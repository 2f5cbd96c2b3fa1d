"""CRC-16/CCITT-FALSE, the checksum of every Antrum frame.

Parameters: width 16, poly 0x1021, init 0xFFFF, no input or output reflection, xorout 0x0000;
check value (CRC of ASCII "123456789") 0x29B1.
"""

from __future__ import annotations

import binascii

CRC16_INIT = 0xFFFF
CRC16_CHECK = 0x29B1


def crc16_ccitt_false(data: bytes | bytearray | memoryview) -> int:
    """CRC-16/CCITT-FALSE of `data` as an int in 0..0xFFFF.

    `binascii.crc_hqx(data, crc)` is the MSB-first CRC with polynomial 0x1021 started from `crc`
    and no final xor, which with crc = 0xFFFF is exactly CCITT-FALSE, computed in C.
    """
    return binascii.crc_hqx(data, CRC16_INIT)
