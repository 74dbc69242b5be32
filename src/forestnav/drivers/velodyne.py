"""Velodyne VLP-16: data packets to point clouds, libpcap replay, and a UDP source for the drive loop.

The packet layout, the laser elevations and the firing timing are those of the VLP-16 User Manual
(Velodyne LiDAR, 63-9243 Rev. E, 2019: "Sensor Data": data packet format, laser firing sequence and timing,
precision azimuth calculation). A data packet is the 1206-byte payload of a UDP datagram to port 2368:
12 data blocks of 100 bytes (flag 0xFFEE, azimuth uint16 in 0.01 deg, then 32 channel records of
distance uint16 in 2 mm units and reflectivity uint8: two firing sequences of the 16 lasers), then a
4-byte timestamp (µs past the hour) and two factory bytes: the return mode (0x37 strongest, 0x38 last,
0x39 dual) and the product id (0x22 VLP-16).

Frames. The manual's sensor frame has y forward (away from the cable, which leaves at the back), x to
the right and z up; its azimuth a turns clockwise, seen from above, from +y, and a return at range R on
a laser of elevation w and vertical offset h (Table 9-1) is X = R cos(w) sin(a), Y = R cos(w) cos(a),
Z = R sin(w) + h. Everything here is in REP 103 (x forward, y left, z up): x = R cos(w) cos(a),
y = -R cos(w) sin(a), z = R sin(w) + h, the convention of the ROS velodyne driver and of velodyne_decoder
(which applies the offsets since 3.0), so the points agree with theirs.

Azimuth of a firing: the block's azimuth plus the rotation rate times the firing's time in the block
(the manual's precision-azimuth interpolation between blocks). The rate is taken over the packet's first
and last block (less quantised than one block's 0.01-deg gap, and it needs no next packet; the dual-return
pairs share an azimuth), and the result is rounded half up to the packet's 0.01-deg unit, as the ROS driver
and velodyne_decoder round it (0.09 mrad, far below the beam's 3 mrad divergence). The rounding is done in
exact integers: the firing times are whole multiples of 2.304 µs, so exact halves are common, and a float32
sum (velodyne_decoder adds 36000 before rounding, at 1/128 of a unit) splits values near a half either way.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import socket
import struct
from collections import Counter, deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import numpy as np

from forestnav.core.errors import DriverError, ForestnavError
from forestnav.core.types import Measurement, PointCloud
from forestnav.drivers.streams import replay_stamp
from forestnav.runtime.sources import DeviceSource, SourceCounters

PORT = 2368
PACKET_BYTES = 1206
BLOCKS = 12
CHANNELS = 32  # per block: two firing sequences of the 16 lasers
LASERS = 16
DISTANCE_UNIT_M = 0.002
FIRING_US = 2.304  # one laser firing
SEQUENCE_US = 55.296  # 16 firings and the recharge: one firing sequence
FULL_TURN_CDEG = 36000
RETURN_STRONGEST, RETURN_LAST, RETURN_DUAL = 0x37, 0x38, 0x39
RETURN_MODES = {RETURN_STRONGEST: "strongest", RETURN_LAST: "last", RETURN_DUAL: "dual"}
PRODUCT_VLP16 = 0x22
BLOCK_FLAG = b"\xff\xee"
ELEVATION_DEG = np.array([-15, 1, -13, 3, -11, 5, -9, 7, -7, 9, -5, 11, -3, 13, -1, 15], dtype=np.float64)
RING_OF_LASER = np.argsort(np.argsort(ELEVATION_DEG)).astype(np.uint8)  # 0 = the lowest beam
# each laser's height above the sensor's optical centre (the manual's Table 9-1 "vertical correction")
VERTICAL_OFFSET_M = 1e-3 * np.array(
    [11.2, -0.7, 9.7, -2.2, 8.1, -3.7, 6.6, -5.1, 5.1, -6.6, 3.7, -8.1, 2.2, -9.7, 0.7, -11.2]
)

_CHANNEL = np.dtype([("distance", "<u2"), ("reflectivity", "u1")])
_BLOCK = np.dtype([("flag", "<u2"), ("azimuth", "<u2"), ("channel", _CHANNEL, (CHANNELS,))])
PACKET_DTYPE = np.dtype(  # the whole packet; decoding views its 12 blocks through _BLOCK
    [("block", _BLOCK, (BLOCKS,)), ("stamp_us", "<u4"), ("return_mode", "u1"), ("product_id", "u1")]
)
assert PACKET_DTYPE.itemsize == PACKET_BYTES
_FLAG_LE = int.from_bytes(BLOCK_FLAG, "little")
_OFFSET_RETURN_MODE = 1204
_OFFSET_PRODUCT = 1205

_LASER_OF_CHANNEL = np.tile(np.arange(LASERS), 2)
# a firing's time from its block's start, in firings of 2.304 µs (a sequence is exactly 24 of them)
_SLOTS_PER_SEQUENCE = round(SEQUENCE_US / FIRING_US)
_FIRING_SLOT = np.repeat([0, _SLOTS_PER_SEQUENCE], LASERS) + _LASER_OF_CHANNEL
_SIN_EL = np.sin(np.radians(ELEVATION_DEG))[_LASER_OF_CHANNEL]
_COS_EL = np.cos(np.radians(ELEVATION_DEG))[_LASER_OF_CHANNEL]
_RING_OF_CHANNEL = RING_OF_LASER[_LASER_OF_CHANNEL]
_OFFSET_OF_CHANNEL = VERTICAL_OFFSET_M[_LASER_OF_CHANNEL]
# the same per (block, channel) of a packet, flattened, and cos/sin of every azimuth unit: table look-ups
# instead of trigonometry on each packet's few hundred returns
_BEAM_ALL = np.tile(np.c_[_COS_EL, _SIN_EL, _OFFSET_OF_CHANNEL], (BLOCKS, 1))
_RING_ALL = np.tile(_RING_OF_CHANNEL, BLOCKS)
_COS_AZ = np.cos(np.arange(FULL_TURN_CDEG) * (math.pi / 18000.0))
_MINUS_SIN_AZ = -np.sin(np.arange(FULL_TURN_CDEG) * (math.pi / 18000.0))


class VelodynePacketError(ForestnavError):
    """A datagram that is not a VLP-16 data packet; `reason` is the counter key, `offset` the byte at fault."""

    def __init__(self, reason: str, offset: int, problem: str) -> None:
        self.reason = reason
        self.offset = offset
        super().__init__(f"VLP-16 packet: byte {offset}: {problem}")


class PcapError(ForestnavError):
    """A capture file that cannot be read on: not libpcap, or cut short."""

    def __init__(self, path: str, offset: int, problem: str) -> None:
        self.path = path
        self.offset = offset
        super().__init__(f"{path}: byte {offset}: {problem}")


@dataclass(frozen=True, slots=True, eq=False)
class DecodedPacket:
    """The returns of one data packet, sensor frame (REP 103), in firing order (block, then channel)."""

    xyz_m: np.ndarray  # (N, 3) float32
    ring: np.ndarray  # (N,) uint8, 0 = lowest beam
    intensity: np.ndarray  # (N,) uint8 reflectivity
    azimuth_cdeg: np.ndarray  # (N,) int64, the firing's azimuth in 0.01 deg, clockwise from forward
    block_azimuth_cdeg: np.ndarray  # (12,) int64
    stamp_us: int  # µs past the hour, the sensor's clock
    return_mode: int


_OFFSETS: dict[tuple[int, bool], np.ndarray] = {}


def _firing_offsets_cdeg(sweep_cdeg: int, dual: bool) -> np.ndarray:
    """Each channel's azimuth past its block's for a packet that sweeps `sweep_cdeg` from its first block to its
    last: the interpolation in exact integers, rounded half up (the firing times are whole multiples of 2.304 µs,
    so exact halves are common). Cached: a steady rotation has a handful of sweeps."""
    key = (sweep_cdeg, dual)
    offsets = _OFFSETS.get(key)
    if offsets is None:
        span_slots = (5 if dual else 11) * 2 * _SLOTS_PER_SEQUENCE  # first block's firing to the last block's
        offsets = (sweep_cdeg * _FIRING_SLOT + span_slots // 2) // span_slots
        if len(_OFFSETS) < 4096:  # at most every sweep there is, for both modes
            _OFFSETS[key] = offsets
    return offsets


def _check(payload: bytes) -> np.ndarray:
    """The packet's 12 blocks (a structured array), or VelodynePacketError naming the first byte at fault."""
    if len(payload) != PACKET_BYTES:
        raise VelodynePacketError(
            "length", len(payload), f"the datagram ends after {len(payload)} bytes; a data packet has {PACKET_BYTES}"
        )
    blocks = np.frombuffer(payload, dtype=_BLOCK, count=BLOCKS)
    flags = blocks["flag"]
    if not (flags == _FLAG_LE).all():
        b = int(np.flatnonzero(flags != _FLAG_LE)[0])
        found = payload[b * 100 : b * 100 + 2].hex()
        raise VelodynePacketError("flag", b * 100, f"block {b} starts with {found}, expected {BLOCK_FLAG.hex()}")
    azimuth = blocks["azimuth"]
    if azimuth.max() >= FULL_TURN_CDEG:
        b = int(np.flatnonzero(azimuth >= FULL_TURN_CDEG)[0])
        raise VelodynePacketError("azimuth", b * 100 + 2, f"block {b} azimuth {azimuth[b]} is past 35999 (0.01 deg)")
    mode = payload[_OFFSET_RETURN_MODE]
    if mode not in RETURN_MODES:
        raise VelodynePacketError(
            "return_mode", _OFFSET_RETURN_MODE, f"return mode 0x{mode:02x} is none of 0x37 strongest, 0x38 last, "
            "0x39 dual",
        )  # fmt: skip
    product = payload[_OFFSET_PRODUCT]
    if product != PRODUCT_VLP16:
        raise VelodynePacketError(
            "product", _OFFSET_PRODUCT, f"product id 0x{product:02x} is not a VLP-16 (0x{PRODUCT_VLP16:02x})"
        )
    return blocks


def decode_packet(payload: bytes, min_range_m: float = 0.0) -> DecodedPacket:
    """The returns of one VLP-16 data packet (distance 0 = no return, dropped; so are returns nearer than
    min_range_m); in dual-return mode a strongest return identical to the block pair's last return is dropped
    as the duplicate it is. Raises VelodynePacketError for anything that is not a VLP-16 data packet."""
    blocks = _check(payload)
    az_block = blocks["azimuth"].astype(np.int64)
    distance = blocks["channel"]["distance"]
    mode = payload[_OFFSET_RETURN_MODE]
    dual = mode == RETURN_DUAL
    azimuth = az_block[:, None] + _firing_offsets_cdeg(int(az_block[-1] - az_block[0]) % FULL_TURN_CDEG, dual)
    azimuth %= FULL_TURN_CDEG
    # the nearest kept distance in 2 mm units (at least 1: 0 is no return)
    keep = distance >= max(1, math.ceil(min_range_m / DISTANCE_UNIT_M - 1e-9))
    reflectivity = blocks["channel"]["reflectivity"]
    if dual:  # blocks come in pairs (last, strongest) over the same firings
        same = (distance[1::2] == distance[0::2]) & (reflectivity[1::2] == reflectivity[0::2])
        keep[1::2] &= ~same
    idx = np.flatnonzero(keep)
    r_m = distance.reshape(-1).take(idx) * DISTANCE_UNIT_M
    az = azimuth.reshape(-1).take(idx)
    beam = _BEAM_ALL.take(idx, axis=0)  # cos and sin of the elevation, vertical offset
    horizontal_m = r_m * beam[:, 0]
    xyz = np.empty((r_m.size, 3), dtype=np.float32)
    xyz[:, 0] = horizontal_m * _COS_AZ.take(az)
    xyz[:, 1] = horizontal_m * _MINUS_SIN_AZ.take(az)  # the sensor's azimuth is clockwise: right is -y
    xyz[:, 2] = r_m * beam[:, 1] + beam[:, 2]
    return DecodedPacket(
        xyz_m=xyz,
        ring=_RING_ALL.take(idx),
        intensity=reflectivity.reshape(-1).take(idx),
        azimuth_cdeg=az,
        block_azimuth_cdeg=az_block,
        stamp_us=int.from_bytes(payload[1200:1204], "little"),
        return_mode=mode,
    )


class ScanAssembler:
    """Data packets (one datagram per `feed`) to one `PointCloud` per full rotation, cut where the azimuth
    wraps through 0 (straight ahead), even inside a packet.

    A cloud is stamped with the arrival time of its last packet. A rotation that swept less than
    `min_coverage_deg` (the first one after a start, which begins mid-turn, or one broken by a silence of
    more than `max_gap_s`) is not delivered: counted as `partial_scan`. A packet whose azimuth goes back is
    counted as `out_of_order`; malformed packets by their reason (`length`, `flag`, `azimuth`, `return_mode`,
    `product`). Lost packets inside a rotation are counted in `gaps`; the scan is still delivered. A parser
    in the sense of forestnav.drivers.streams (accepted = packets decoded), so a DeviceSource can own it.
    """

    def __init__(self, min_range_m: float = 0.4, min_coverage_deg: float = 350.0, max_gap_s: float = 0.1) -> None:
        # 0.4 m: the ROS velodyne driver's VLP-16 default; nearer returns are the sensor's own housing and dust
        if not (min_range_m >= 0.0 and math.isfinite(min_range_m)):
            raise ValueError(f"min_range_m must be >= 0, got {min_range_m}")
        if not 0.0 < min_coverage_deg <= 360.0:
            raise ValueError(f"min_coverage_deg must be in (0, 360], got {min_coverage_deg}")
        if not max_gap_s > 0.0:
            raise ValueError(f"max_gap_s must be > 0, got {max_gap_s}")
        self.min_range_m = min_range_m
        self.min_coverage_cdeg = round(min_coverage_deg * 100)
        self.max_gap_s = max_gap_s
        self.accepted = 0
        self.rejected: Counter[str] = Counter()
        self.scans = 0
        self.gaps = 0
        self.last_rejection = ""
        self.last_packet_t_s: float | None = None  # arrival of the newest packet decoded
        self.reset_stream()

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    def reset_stream(self) -> None:
        """Forget the rotation under way (the stream broke: what follows cannot continue it)."""
        self._parts: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._prev_az0: int | None = None
        self._abs_az0 = 0  # the unwrapped azimuth of the newest packet's first block
        self._rot = 0  # the rotation (unwrapped azimuth // 36000) being assembled
        self._first_cdeg: int | None = None  # unwrapped azimuths of the rotation's first and last block
        self._last_cdeg = 0
        self._scan_t_s = 0.0
        self._prev_t_s: float | None = None

    def feed(self, data: bytes, t_s: float | None = None) -> list[Measurement]:
        try:
            pkt = decode_packet(data, self.min_range_m)
        except VelodynePacketError as err:
            self.rejected[err.reason] += 1
            self.last_rejection = str(err)
            return []
        t = 0.0 if t_s is None else t_s
        blocks = pkt.block_azimuth_cdeg
        az0 = int(blocks[0])
        sweep = (int(blocks[-1]) - az0) % FULL_TURN_CDEG
        silent = t_s is not None and self._prev_t_s is not None and t - self._prev_t_s > self.max_gap_s
        if self._prev_az0 is None or silent:
            self._drop_partial()
            self._abs_az0 = az0
            self._rot = 0
        else:
            step = (az0 - self._prev_az0) % FULL_TURN_CDEG
            if step > FULL_TURN_CDEG // 2:
                self.rejected["out_of_order"] += 1
                self.last_rejection = f"VLP-16 packet: azimuth {az0} is behind the previous packet's {self._prev_az0}"
                return []
            if sweep > 0 and step > 2 * sweep:  # a packet sweeps 11/12 of the step to the next one
                self.gaps += 1
            self._abs_az0 += step
        self.accepted += 1
        self.last_packet_t_s = t
        self._prev_az0 = az0
        self._prev_t_s = t
        base = self._abs_az0  # unwrapped: a packet sweeps far less than a turn
        if (base + 2 * sweep) // FULL_TURN_CDEG == self._rot:  # no firing of this packet can reach the cut
            if self._first_cdeg is None:
                self._first_cdeg = base
            self._last_cdeg = base + sweep
            if pkt.ring.size:
                self._parts.append((pkt.xyz_m, pkt.ring, pkt.intensity))
            self._scan_t_s = t
            return []
        out: list[Measurement] = []
        block_abs = base + (blocks - az0) % FULL_TURN_CDEG
        block_rot = block_abs // FULL_TURN_CDEG
        point_rot = (base + (pkt.azimuth_cdeg - az0) % FULL_TURN_CDEG) // FULL_TURN_CDEG
        top = max(int(block_rot.max()), int(point_rot.max()) if point_rot.size else 0)
        if top > self._rot:
            self._add(pkt, point_rot <= self._rot, block_abs[block_rot <= self._rot], t)
            out.extend(self._finish())
            self._rot = top
            self._add(pkt, point_rot >= top, block_abs[block_rot >= top], t)
        else:
            self._add(pkt, np.ones(point_rot.size, dtype=bool), block_abs, t)
        return out

    def flush(self) -> list[PointCloud]:
        """The rotation under way, if it already covers enough (the end of a recording)."""
        out = self._finish()
        self.reset_stream()
        return out

    def _add(self, pkt: DecodedPacket, mask: np.ndarray, block_abs: np.ndarray, t_s: float) -> None:
        if block_abs.size:
            lo, hi = int(block_abs.min()), int(block_abs.max())
            self._first_cdeg = lo if self._first_cdeg is None else min(self._first_cdeg, lo)
            self._last_cdeg = max(self._last_cdeg, hi)
        if mask.any():
            self._parts.append((pkt.xyz_m[mask], pkt.ring[mask], pkt.intensity[mask]))
        if block_abs.size or mask.any():
            self._scan_t_s = t_s

    def _finish(self) -> list[PointCloud]:
        parts, first, last = self._parts, self._first_cdeg, self._last_cdeg
        self._parts, self._first_cdeg, self._last_cdeg = [], None, 0
        if first is None:
            return []
        if last - first < self.min_coverage_cdeg:
            self.rejected["partial_scan"] += 1
            return []
        self.scans += 1
        if not parts:
            return [
                PointCloud(self._scan_t_s, np.zeros((0, 3), np.float32), np.zeros(0, np.uint8), np.zeros(0, np.uint8))
            ]
        xyz = np.concatenate([p[0] for p in parts])
        ring = np.concatenate([p[1] for p in parts])
        intensity = np.concatenate([p[2] for p in parts])
        return [PointCloud(self._scan_t_s, xyz, ring, intensity)]

    def _drop_partial(self) -> None:
        if self._first_cdeg is not None:
            self.rejected["partial_scan"] += 1
        self._parts, self._first_cdeg, self._last_cdeg = [], None, 0


# ---------------------------------------------------------------------------------------------- libpcap

_MAGIC = {  # the first four bytes of the file: (struct byte order, seconds per timestamp unit)
    b"\xd4\xc3\xb2\xa1": ("<", 1e-6),
    b"\xa1\xb2\xc3\xd4": (">", 1e-6),
    b"\x4d\x3c\xb2\xa1": ("<", 1e-9),
    b"\xa1\xb2\x3c\x4d": (">", 1e-9),
}
_PCAPNG = b"\x0a\x0d\x0d\x0a"
LINK_NULL, LINK_ETHERNET, LINK_RAW, LINK_SLL, LINK_IPV4, LINK_IPV6, LINK_SLL2 = 0, 1, 101, 113, 228, 229, 276
_LINKS = {LINK_NULL, LINK_ETHERNET, LINK_RAW, LINK_SLL, LINK_IPV4, LINK_IPV6, LINK_SLL2}
_MAX_RECORD = 262144  # libpcap's own largest snaplen: a longer record is a corrupt header
_ETH_IPV4, _ETH_IPV6, _ETH_VLAN = 0x0800, 0x86DD, (0x8100, 0x88A8)


class PcapReader:
    """The UDP datagrams of a classic libpcap capture, as (t_s, udp_dst_port, payload).

    Both byte orders, µs and ns timestamps; link types Ethernet (1, with VLAN tags), Linux cooked (113, 276),
    raw IP (101, 228, 229) and BSD loopback (0); IPv4, and IPv6 without extension headers. Other traffic is
    skipped (`skipped`: not_ip, not_udp); an IPv4 fragment, a datagram cut by the snaplen or a frame that
    contradicts its own lengths is counted in `rejected` (ip_fragment, snaplen_cut, malformed) with
    `last_rejection` naming the record's byte offset. A file that is not libpcap (pcapng included) raises
    PcapError on opening; one cut short raises PcapError at the cut, after every record before it.
    Hand-written: dpkt's reader (1.9.8, last released 2022) yields a record body cut short as a short buffer
    without a word, and reports a cut record header without its offset.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = str(path)
        self.records = 0
        self.bytes_read = 0
        self.record_offset = 0  # byte offset of the record last read
        self.skipped: Counter[str] = Counter()
        self.rejected: Counter[str] = Counter()
        self.last_rejection = ""
        try:
            self._f: BinaryIO = open(path, "rb")  # noqa: SIM115 (closed by close(), the iterator outlives a with)
        except OSError as err:
            raise PcapError(self.path, 0, f"cannot open: {err.strerror or err}") from None
        try:
            self._read_header()
        except BaseException:
            self._f.close()
            raise

    def _read_header(self) -> None:
        head = self._f.read(24)
        self.bytes_read = len(head)
        magic = head[:4]
        if magic == _PCAPNG:
            raise PcapError(self.path, 0, "pcapng is not supported, convert with `editcap -F pcap`")
        if len(head) < 4 or magic not in _MAGIC:
            raise PcapError(self.path, 0, f"not a libpcap capture (magic {magic.hex() or 'missing'})")
        if len(head) < 24:
            raise PcapError(self.path, len(head), f"the file header ends after {len(head)} of 24 bytes")
        self._order, self._unit_s = _MAGIC[magic]
        major, _minor, _zone, _sigfigs, self.snaplen, network = struct.unpack(self._order + "HHiIII", head[4:])
        if major != 2:
            raise PcapError(self.path, 4, f"libpcap version {major} is not 2")
        self.link_type = network & 0xFFFF  # the upper bits carry FCS information
        if self.link_type not in _LINKS:
            raise PcapError(
                self.path, 20, f"link type {self.link_type} is not supported (Ethernet 1, Linux cooked 113/276, "
                "raw IP 101/228/229, BSD loopback 0)",
            )  # fmt: skip

    def close(self) -> None:
        self._f.close()

    def __enter__(self) -> PcapReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __iter__(self) -> Iterator[tuple[float, int, bytes]]:
        offset = 24
        header = struct.Struct(self._order + "IIII")
        while True:
            head = self._f.read(16)
            if not head:
                return
            if len(head) < 16:
                raise PcapError(self.path, offset, f"the record header ends after {len(head)} of 16 bytes")
            sec, frac, captured, original = header.unpack(head)
            if captured > _MAX_RECORD:
                raise PcapError(self.path, offset, f"record of {captured} captured bytes: a corrupt record header")
            body = self._f.read(captured)
            if len(body) < captured:
                raise PcapError(self.path, offset, f"the record ends after {len(body)} of its {captured} bytes")
            self.records += 1
            self.bytes_read += 16 + captured
            self.record_offset = offset
            offset += 16 + captured
            found = self._udp(body, captured < original)
            if found is not None:
                yield sec + frac * self._unit_s, found[0], found[1]

    def _reject(self, reason: str, problem: str) -> None:
        self.rejected[reason] += 1
        self.last_rejection = f"{self.path}: record at byte {self.record_offset}: {problem}"

    def _short(self, cut: bool, what: str) -> None:
        if cut:
            self._reject("snaplen_cut", f"{what} cut by the capture's snaplen ({self.snaplen} bytes)")
        else:
            self._reject("malformed", f"{what} longer than the frame")

    def _udp(self, frame: bytes, cut: bool) -> tuple[int, bytes] | None:
        link = self.link_type
        if link == LINK_ETHERNET:
            start, proto = 14, int.from_bytes(frame[12:14], "big") if len(frame) >= 14 else -1
            while proto in _ETH_VLAN and len(frame) >= start + 4:
                proto = int.from_bytes(frame[start + 2 : start + 4], "big")
                start += 4
        elif link == LINK_SLL:
            start, proto = 16, int.from_bytes(frame[14:16], "big") if len(frame) >= 16 else -1
        elif link == LINK_SLL2:
            start, proto = 20, int.from_bytes(frame[0:2], "big") if len(frame) >= 20 else -1
        elif link == LINK_NULL:
            family = int.from_bytes(frame[:4], "little" if self._order == "<" else "big") if len(frame) >= 4 else -1
            start, proto = 4, _ETH_IPV4 if family == 2 else _ETH_IPV6 if family in (10, 24, 28, 30) else 0
        else:  # raw IP: the version nibble says which
            version = frame[0] >> 4 if frame else 0
            start, proto = 0, _ETH_IPV4 if version == 4 else _ETH_IPV6 if version == 6 else 0
        if proto == -1:
            self._short(cut, "link-layer header")
            return None
        ip = memoryview(frame)[start:]
        if proto == _ETH_IPV4:
            if len(ip) < 20:
                self._short(cut, "IPv4 header")
                return None
            ihl = (ip[0] & 0x0F) * 4
            if ip[0] >> 4 != 4 or ihl < 20:
                self._reject("malformed", f"IPv4 header byte 0x{ip[0]:02x}")
                return None
            if int.from_bytes(ip[6:8], "big") & 0x3FFF:  # more-fragments flag or a fragment offset
                self._reject("ip_fragment", "an IPv4 fragment (a LiDAR packet fits one datagram)")
                return None
            if ip[9] != 17:
                self.skipped["not_udp"] += 1
                return None
            udp_at = ihl
        elif proto == _ETH_IPV6:
            if len(ip) < 40:
                self._short(cut, "IPv6 header")
                return None
            if ip[6] != 17:
                self.skipped["not_udp"] += 1
                return None
            udp_at = 40
        else:
            self.skipped["not_ip"] += 1
            return None
        if len(ip) < udp_at + 8:
            self._short(cut, "UDP header")
            return None
        dst_port = int.from_bytes(ip[udp_at + 2 : udp_at + 4], "big")
        udp_len = int.from_bytes(ip[udp_at + 4 : udp_at + 6], "big")
        if udp_len < 8:
            self._reject("malformed", f"UDP length {udp_len} is shorter than its header")
            return None
        if len(ip) < udp_at + udp_len:
            self._short(cut, f"UDP datagram of {udp_len} bytes")
            return None
        return dst_port, bytes(ip[udp_at + 8 : udp_at + udp_len])


def read_pcap(path: str | Path) -> PcapReader:
    """Iterate (t_s, udp_dst_port, payload) over a libpcap file; the reader's counters stay readable."""
    return PcapReader(path)


# ---------------------------------------------------------------------------------------------- sources


class PcapCloudSource:
    """Replays the clouds of a VLP-16 capture as a loop source, paced by the capture's timestamps.

    A cloud is due `(t_capture - t_first) / speed` after `start()` (or the first poll), t_first being the
    first packet to `port`, and it is stamped with that due time on the loop's clock; `speed=None` hands
    one cloud to every poll, stamped with the poll's time. Decoding runs inside `poll` (a replay tool: no
    reader thread). A capture cut short ends the replay with `last_error` naming the byte offset, after
    every cloud before the cut.
    """

    def __init__(
        self,
        path: str | Path,
        clock: Callable[[], float],
        *,
        speed: float | None = 1.0,
        port: int = PORT,
        name: str = "lidar",
        min_range_m: float = 0.4,
        min_coverage_deg: float = 350.0,
    ) -> None:
        if speed is not None and not (speed > 0.0 and math.isfinite(speed)):
            raise ValueError(f"speed must be a finite number > 0 or None (as fast as polled), got {speed}")
        self.name = name
        self.url = str(path)
        self.clock = clock
        self.speed = speed
        self.port = port
        self.assembler = ScanAssembler(min_range_m, min_coverage_deg)
        self.failed = False  # a replay that ends is not a device lost; the navigator's staleness limits stop it
        self.errors = 0
        self.last_error = ""
        self.last_rejection = ""
        self._reader: PcapReader | None = None
        self._packets: Iterator[tuple[float, int, bytes]] | None = None
        self._ready: deque[PointCloud] = deque()
        self._t0_s: float | None = None
        self._t_first_s: float | None = None
        self.finished = False

    def open(self) -> None:
        """Read the file header now: a missing file, pcapng or a bad magic number is a PcapError here."""
        self._reader = PcapReader(self.url)
        self._packets = iter(self._reader)

    def start(self) -> None:
        if self._reader is None:
            self.open()
        self._t0_s = self.clock()

    @property
    def connected(self) -> bool:
        return self._reader is not None and not self.finished

    def poll(self, now_s: float) -> list[Measurement]:
        if self._t0_s is None:
            self._t0_s = now_s
        out: list[Measurement] = []
        while True:
            cloud = self._peek()
            if cloud is None:
                break
            stamp = replay_stamp(now_s, self._t0_s, self._t_first_s, cloud.t_s, self.speed, bool(out))
            if stamp is None:
                break
            self._ready.popleft()
            out.append(PointCloud(stamp, cloud.xyz_m, cloud.ring, cloud.intensity))
        return out

    def _peek(self) -> PointCloud | None:
        while not self._ready and not self.finished:
            if self._packets is None:
                try:
                    self.open()
                except PcapError as err:
                    self._end(str(err))
                    break
            assert self._packets is not None and self._reader is not None
            try:
                t_s, port, payload = next(self._packets)
            except StopIteration:
                self._ready.extend(self.assembler.flush())
                self._end("")
                break
            except PcapError as err:
                self._end(str(err))
                break
            if port != self.port:
                self._reader.skipped["other_port"] += 1
                continue
            if self._t_first_s is None:
                self._t_first_s = t_s
            before = self.assembler.rejected_total - self.assembler.rejected["partial_scan"]
            self._ready.extend(c for c in self.assembler.feed(payload, t_s) if isinstance(c, PointCloud))
            if self.assembler.rejected_total - self.assembler.rejected["partial_scan"] > before:
                self.last_rejection = f"{self.url}: record at byte {self._reader.record_offset}: " + (
                    self.assembler.last_rejection
                )
        return self._ready[0] if self._ready else None

    def _end(self, error: str) -> None:
        self.finished = True
        if error:
            self.errors += 1
            self.last_error = error
        if self._reader is not None:
            self._reader.close()

    def counters(self) -> SourceCounters:
        rejected: Counter[str] = Counter(self.assembler.rejected)
        if self._reader is not None:
            rejected.update(self._reader.rejected)
        return SourceCounters(
            name=self.name,
            url=self.url,
            connected=self.connected,
            bytes_read=self._reader.bytes_read if self._reader is not None else 0,
            accepted=self.assembler.accepted,
            rejected=dict(rejected),
            reopens=0,
            errors=self.errors,
            last_error=self.last_error,
        )

    def close(self) -> None:
        if self._reader is not None:
            self._reader.close()


class UdpSocketSource:
    """A bound UDP socket as a ByteSource (forestnav.drivers.streams): each read is one datagram."""

    def __init__(self, host: str, port: int, timeout_s: float = 0.05, rcvbuf_bytes: int = 4 << 20) -> None:
        self.name = f"udp://{host}:{port}"
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            # ~0.9 MB/s of packets: room for a reader thread that waits on the interpreter for a while
            with contextlib.suppress(OSError):
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf_bytes)
            sock.bind((host, port))
        except OSError as err:
            sock.close()
            raise DriverError(f"{self.name}: cannot bind: {err.strerror or err}") from None
        sock.settimeout(timeout_s)
        self._sock = sock
        self.port: int = sock.getsockname()[1]

    def read(self, max_bytes: int) -> bytes:
        try:
            return self._sock.recv(max_bytes)
        except TimeoutError:
            return b""
        except OSError as err:
            raise DriverError(f"{self.name}: read failed: {err}") from None

    def close(self) -> None:
        self._sock.close()


class VelodyneUdpSource:
    """A VLP-16 on its UDP port as a loop source: a DeviceSource's reader thread over a bound socket, with a
    ScanAssembler as its parser, so every cloud is stamped at the arrival of its last packet on the loop's
    clock and the socket is reopened if it errors.

    A UDP sensor has no connection that could close, so silence is how it goes away: `failed` once no
    VLP-16 data packet has been decoded for `lost_after_s` since `start()` (garbage or another model's
    packets on the port do not count), as well as when the socket stays broken that long.
    """

    def __init__(
        self,
        host: str = "0.0.0.0",
        port: int = PORT,
        *,
        clock: Callable[[], float],
        name: str = "lidar",
        min_range_m: float = 0.4,
        min_coverage_deg: float = 350.0,
        reopen_interval_s: float = 0.5,
        lost_after_s: float = 30.0,
        rcvbuf_bytes: int = 4 << 20,
    ) -> None:
        self.host = host
        self.clock = clock
        self.lost_after_s = lost_after_s
        self.assembler = ScanAssembler(min_range_m, min_coverage_deg)
        self._socket: UdpSocketSource | None = None
        self._requested_port = port
        self._rcvbuf_bytes = rcvbuf_bytes
        self._started_s: float | None = None
        self._device = DeviceSource(
            name, f"udp://{host}:{port}", self.assembler, clock,
            reopen_interval_s=reopen_interval_s, lost_after_s=lost_after_s, opener=self._open_socket,
        )  # fmt: skip

    def _open_socket(self, url: str) -> UdpSocketSource:
        # a port 0 given (tests) is kept once bound, so a reopen listens where the sender already sends
        port = self._socket.port if self._socket is not None else self._requested_port
        self._socket = UdpSocketSource(self.host, port, rcvbuf_bytes=self._rcvbuf_bytes)
        return self._socket

    @property
    def name(self) -> str:
        return self._device.name

    @property
    def url(self) -> str:
        return self._device.url

    @property
    def port(self) -> int | None:
        """The bound port (the one asked for, or the system's pick for port 0), once open."""
        return self._socket.port if self._socket is not None else None

    def open(self) -> None:
        """Bind now, in the caller's thread: a port in use or a wrong address is a DriverError here."""
        self._device.open()

    def start(self) -> None:
        self._device.start()
        self._started_s = self.clock()

    @property
    def connected(self) -> bool:
        return self._device.connected

    def poll(self, now_s: float) -> list[Measurement]:
        return self._device.poll(now_s)

    def _silent_s(self) -> float:
        if self._started_s is None:
            return 0.0
        last = self.assembler.last_packet_t_s
        return self.clock() - (self._started_s if last is None else max(last, self._started_s))

    @property
    def failed(self) -> bool:
        return self._device.failed or self._silent_s() >= self.lost_after_s

    @property
    def last_error(self) -> str:
        silent = self._silent_s()
        if not self._device.failed and silent >= self.lost_after_s:
            bad = self.assembler.rejected_total - self.assembler.rejected["partial_scan"]
            why = f"; {bad} rejected, last: {self.assembler.last_rejection}" if bad else ""
            return f"{self.url}: no VLP-16 data packet for {silent:.1f} s{why}"
        return self._device.last_error

    def counters(self) -> SourceCounters:
        return dataclasses.replace(self._device.counters(), last_error=self.last_error)

    def close(self) -> None:
        self._device.close()
