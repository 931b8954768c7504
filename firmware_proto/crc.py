"""CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, not reflected, no final xor.

binascii.crc_hqx is exactly this CRC (with 0xFFFF as the start value), in C.
The CRC goes on the wire most significant byte first, the order in which a
non-reflected CRC shifts, so the CRC of a whole intact frame including its CRC is 0.
"""

from binascii import crc_hqx

CRC_INIT = 0xFFFF
CRC_CHECK = 0x29B1  # CRC of b"123456789", the catalogue's check value


def crc16(data: bytes, crc: int = CRC_INIT) -> int:
    return crc_hqx(data, crc)
