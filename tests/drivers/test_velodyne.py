"""VLP-16 decoding, scan assembly, libpcap reading and the two loop sources, on real packets.

Real data (tests/data/velodyne, licences beside it): `velodyne_example.pcap`, a real VLP-16 capture
(84 packets, strongest return) from rust-lidar-utils, and `vlp16_einride_240.bin`, the first 240 raw
1206-byte payloads of vlp16-go's recording (about three turns at 10 Hz). Packets built from known points
are encoded here by the test's own encoder; the pcap files for the format variants are written here too.
"""

from __future__ import annotations

import math
import socket
import struct
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pytest

from forestnav.core.types import PointCloud
from forestnav.drivers.velodyne import (
    ELEVATION_DEG,
    VERTICAL_OFFSET_M,
    PcapCloudSource,
    PcapError,
    ScanAssembler,
    VelodynePacketError,
    VelodyneUdpSource,
    decode_packet,
    read_pcap,
)

DATA = Path(__file__).resolve().parents[1] / "data" / "velodyne"
REAL_PCAP = DATA / "velodyne_example.pcap"
PACKET_S = 1.327e-3  # the VLP-16 sends 754 data packets a second
WAIT_S = 10.0  # a bound on real time for the reader thread; never asserted


def einride_packets() -> list[bytes]:
    raw = (DATA / "vlp16_einride_240.bin").read_bytes()
    assert len(raw) == 240 * 1206
    return [raw[i * 1206 : (i + 1) * 1206] for i in range(240)]


# ------------------------------------------------------------------------------------ the test's encoders


def encode_packet(
    block_az: Sequence[int],
    distance: np.ndarray,
    reflectivity: np.ndarray,
    *,
    stamp_us: int = 0,
    mode: int = 0x37,
    product: int = 0x22,
) -> bytes:
    """12 blocks of (flag, azimuth, 32 x (distance, reflectivity)), then timestamp and factory bytes."""
    out = bytearray()
    for b in range(12):
        out += b"\xff\xee" + struct.pack("<H", int(block_az[b]))
        for c in range(32):
            out += struct.pack("<HB", int(distance[b, c]), int(reflectivity[b, c]))
    out += struct.pack("<IBB", stamp_us, mode, product)
    assert len(out) == 1206
    return bytes(out)


def udp_ipv4(payload: bytes, dst_port: int = 2368, *, frag: int = 0x4000, proto: int = 17) -> bytes:
    udp = struct.pack(">HHHH", 2368, dst_port, 8 + len(payload), 0) + payload
    src, dst = bytes([192, 168, 1, 201]), bytes([255, 255, 255, 255])
    return struct.pack(">BBHHHBBH4s4s", 0x45, 0, 20 + len(udp), 0, frag, 64, proto, 0, src, dst) + udp


def ethernet(ip: bytes, ethertype: int = 0x0800) -> bytes:
    return b"\xff" * 6 + bytes.fromhex("607688000000") + struct.pack(">H", ethertype) + ip


def linux_sll(ip: bytes) -> bytes:
    return struct.pack(">HHH8sH", 0, 1, 6, bytes.fromhex("6076880000000000"), 0x0800) + ip


def write_pcap(
    path: Path,
    records: Sequence[tuple[int, bytes]],
    *,
    link: int = 1,
    order: str = "<",
    ns: bool = False,
    snaplen: int = 65535,
) -> list[int]:
    """A classic libpcap file of (t_ns, frame) records; returns each record's byte offset."""
    out = bytearray(struct.pack(order + "IHHiIII", 0xA1B23C4D if ns else 0xA1B2C3D4, 2, 4, 0, 0, snaplen, link))
    offsets = []
    for t_ns, frame in records:
        sec, rest_ns = divmod(t_ns, 1_000_000_000)
        kept = frame[:snaplen]
        offsets.append(len(out))
        out += struct.pack(order + "IIII", sec, rest_ns if ns else rest_ns // 1000, len(kept), len(frame)) + kept
    path.write_bytes(bytes(out))
    return offsets


def device_times_ns(packets: Sequence[bytes], base_s: int = 1_700_000_000) -> list[int]:
    """Capture times from the packets' own µs-past-the-hour stamps."""
    return [base_s * 1_000_000_000 + struct.unpack_from("<I", p, 1200)[0] * 1000 for p in packets]


def synthetic_turns(start_cdeg: int, n_packets: int, step_cdeg: int = 40) -> list[bytes]:
    """A steady 10 Hz-like rotation with a return on every firing: laser l at (2 + l/4) m."""
    distance = np.tile(np.tile(np.round((2.0 + np.arange(16) / 4) / 0.002).astype(int), 2), (12, 1))
    reflectivity = np.full((12, 32), 7)
    out = []
    for k in range(n_packets):
        az = [(start_cdeg + (12 * k + b) * step_cdeg) % 36000 for b in range(12)]
        out.append(encode_packet(az, distance, reflectivity, stamp_us=k * 1327))
    return out


def feed_all(assembler: ScanAssembler, packets: Sequence[bytes], t0_s: float = 0.0) -> list[PointCloud]:
    clouds: list[PointCloud] = []
    for i, p in enumerate(packets):
        clouds += [c for c in assembler.feed(p, t0_s + i * PACKET_S) if isinstance(c, PointCloud)]
    return clouds


# ------------------------------------------------------------------------------------ decoding


def test_points_built_from_known_ranges_and_azimuths_decode_back_to_them() -> None:
    rng = np.random.default_rng(7)
    distance = rng.integers(200, 40000, (12, 32))  # 0.4 .. 80 m in 2 mm units
    reflectivity = rng.integers(0, 256, (12, 32))
    block_az = [35700 + 40 * b for b in range(12)]  # crosses straight ahead after block 7
    pkt = decode_packet(encode_packet([a % 36000 for a in block_az], distance, reflectivity), min_range_m=0.0)
    assert pkt.xyz_m.shape == (384, 3) and pkt.xyz_m.dtype == np.float32
    laser = np.tile(np.arange(16), 2)
    slot = np.repeat([0, 24], 16) + laser  # firing time in units of 2.304 µs
    # the manual's interpolation: 40 cdeg per block of 48 firings, rounded half up to 0.01 deg
    want_az = (np.floor(np.array(block_az)[:, None] + 40 * slot[None, :] / 48 + 0.5) % 36000).ravel()
    np.testing.assert_array_equal(pkt.azimuth_cdeg, want_az)
    r_m = (distance * 0.002).ravel()
    el = np.radians(ELEVATION_DEG[np.tile(laser, 12)])
    a = np.radians(want_az / 100.0)
    want = np.c_[r_m * np.cos(el) * np.cos(a), -r_m * np.cos(el) * np.sin(a), r_m * np.sin(el)]
    want[:, 2] += VERTICAL_OFFSET_M[np.tile(laser, 12)]
    assert np.abs(pkt.xyz_m - want).max() < 1e-5  # float32 of up to 80 m
    np.testing.assert_array_equal(pkt.intensity, reflectivity.ravel())
    # ring 0 is the lowest beam (-15 deg), ring 15 the highest
    assert np.array_equal(pkt.ring[:16], [0, 8, 1, 9, 2, 10, 3, 11, 4, 12, 5, 13, 6, 14, 7, 15])


def test_azimuth_is_clockwise_from_forward_so_ninety_degrees_is_on_the_right() -> None:
    distance = np.zeros((12, 32), int)
    distance[:, 1] = 5000  # laser 1 (+1 deg) at 10 m, first firing of each block: no interpolation
    pkt = decode_packet(encode_packet([9000] * 12, distance, np.zeros((12, 32), int)))  # no rotation
    x, y, z = pkt.xyz_m[0]
    assert abs(x) < 1e-6 and y == pytest.approx(-10.0 * math.cos(math.radians(1.0)), abs=1e-5)
    assert z == pytest.approx(10.0 * math.sin(math.radians(1.0)) - 0.0007, abs=1e-6)


def test_an_exact_half_unit_of_interpolated_azimuth_rounds_up() -> None:
    distance = np.full((12, 32), 1000)
    # 264 cdeg over the 528 firing times from block 0 to block 11: firing k is k/2 units late
    pkt = decode_packet(encode_packet([100 + 24 * b for b in range(12)], distance, np.zeros((12, 32), int)))
    assert list(pkt.azimuth_cdeg[:4]) == [100, 101, 101, 102]  # 0, 0.5 -> 1, 1, 1.5 -> 2


def test_dual_return_pairs_share_an_azimuth_and_a_repeated_return_is_kept_once() -> None:
    last = np.full((12, 32), 2500)
    strongest = last.copy()
    strongest[1::2, :8] = 1500  # a second, nearer return on 8 firings of every pair
    refl = np.full((12, 32), 9)
    block_az = [1000 + 40 * (b // 2) for b in range(12)]  # 6 firing pairs
    pkt = decode_packet(encode_packet(block_az, np.where(np.arange(12)[:, None] % 2, strongest, last), refl, mode=0x39))
    assert pkt.return_mode == 0x39
    assert len(pkt.ring) == 6 * 32 + 6 * 8  # every last return, and the 8 strongest that differ
    # the strongest return's azimuth equals its last return's: same firing
    first_pair = pkt.azimuth_cdeg[:40]
    assert list(first_pair[32:40]) == list(first_pair[:8])
    # 5 pair steps of 40 cdeg over the packet: 200 cdeg per 5 x 48 firings
    assert first_pair[31] == 1000 + math.floor(200 * (24 + 15) / 240 + 0.5)


@pytest.mark.parametrize(
    ("mutate", "reason", "where"),
    [
        (lambda p: p[:1000], "length", "byte 1000"),
        (lambda p: p[:300] + b"\xff\x00" + p[302:], "flag", "byte 300: block 3 starts with ff00"),
        (lambda p: p[:402] + struct.pack("<H", 36000) + p[404:], "azimuth", "byte 402: block 4 azimuth 36000"),
        (lambda p: p[:1204] + b"\x30" + p[1205:], "return_mode", "byte 1204: return mode 0x30"),
        (lambda p: p[:1205] + b"\x21", "product", "byte 1205: product id 0x21 is not a VLP-16"),
    ],
)
def test_a_malformed_packet_is_a_typed_error_naming_the_byte(
    mutate: Callable[[bytes], bytes], reason: str, where: str
) -> None:
    with pytest.raises(VelodynePacketError) as info:
        decode_packet(mutate(einride_packets()[0]))
    assert info.value.reason == reason
    assert where in str(info.value)


def test_the_decoding_matches_velodyne_decoder_on_real_captures() -> None:
    """Same point count, rings and reflectivities; every point within 1 mm, except where velodyne_decoder's
    float32 rounding (it adds 36000 before rounding, at 1/128 of a 0.01-deg unit) puts an interpolated azimuth
    just under a half one unit further: those points are one unit ahead, along the scan, and nowhere else off."""
    vd = pytest.importorskip("velodyne_decoder")
    captures = {"velodyne_example.pcap": [p for _, _, p in read_pcap(REAL_PCAP)], "vlp16-go": einride_packets()}
    figures = {}
    for label, packets in captures.items():
        mine = [decode_packet(p, min_range_m=0.1) for p in packets]
        xyz = np.concatenate([m.xyz_m for m in mine]).astype(np.float64)
        decoder = vd.ScanDecoder(vd.Config(model=vd.Model.VLP16, min_range=0.1))
        batch = vd.PacketVector()
        for i, p in enumerate(packets):
            batch.append(vd.VelodynePacket(i * PACKET_S, list(p)))
        _, theirs = decoder.decode(batch)  # rows x, y, z, intensity, time, column, ring, return type; REP 103
        assert theirs.shape[0] == xyz.shape[0]
        np.testing.assert_array_equal(np.concatenate([m.ring for m in mine]), theirs[:, 6])
        np.testing.assert_array_equal(np.concatenate([m.intensity for m in mine]), theirs[:, 3])
        diff = theirs[:, :3].astype(np.float64) - xyz
        err_m = np.linalg.norm(diff, axis=1)
        off = err_m > 1e-3
        horizontal = np.linalg.norm(xyz[:, :2], axis=1)
        clockwise = np.c_[xyz[:, 1], -xyz[:, 0]] / horizontal[:, None]  # the sensor's direction of turn
        along = np.einsum("ij,ij->i", diff[:, :2], clockwise)
        unit_m = horizontal * math.pi / 18000
        assert np.all(np.abs(along[off] - unit_m[off]) < 1e-4)
        assert np.all(np.abs(diff[off, 2]) < 1e-4)
        figures[label] = (xyz.shape[0], int(off.sum()), float(err_m.max()), float(np.median(err_m)))
    assert figures["velodyne_example.pcap"][:2] == (31630, 26)
    assert figures["vlp16-go"][:2] == (49897, 0)
    assert figures["vlp16-go"][2] < 0.5e-3
    assert all(f[3] < 0.05e-3 for f in figures.values())


# ------------------------------------------------------------------------------------ scans


def test_real_packets_make_one_cloud_per_turn_cut_straight_ahead() -> None:
    asm = ScanAssembler()
    packets = einride_packets()
    clouds = feed_all(asm, packets)
    assert asm.accepted == 240 and asm.gaps == 0
    assert asm.rejected == {"partial_scan": 1}  # the turn under way when the stream started
    assert [len(c.ring) for c in clouds] == [15365, 15329]
    assert [round(c.t_s / PACKET_S) for c in clouds] == [129, 204]  # stamped with their last packet
    for c in clouds:
        assert c.xyz_m.dtype == np.float32 and c.ring.dtype == np.uint8 and c.intensity.dtype == np.uint8
        az_deg = np.degrees(np.arctan2(-c.xyz_m[:, 1], c.xyz_m[:, 0])) % 360  # clockwise from forward
        assert az_deg[:50].max() < 1.0 and az_deg[-50:].min() > 359.0  # starts and ends at the cut
        assert np.linalg.norm(c.xyz_m, axis=1).min() >= 0.4 - 0.02  # min_range, less the 11 mm offsets
        assert set(np.unique(c.ring)) == set(range(2, 16))  # the two lowest beams see nothing in this recording
        for ring in range(2, 16):
            pts = c.xyz_m[c.ring == ring].astype(np.float64)
            laser = int(np.flatnonzero(np.argsort(np.argsort(ELEVATION_DEG)) == ring)[0])
            pts[:, 2] -= VERTICAL_OFFSET_M[laser]
            el = np.degrees(np.arcsin(pts[:, 2] / np.linalg.norm(pts, axis=1)))
            assert np.abs(el - ELEVATION_DEG[laser]).max() < 0.01
            assert ELEVATION_DEG[laser] == sorted(ELEVATION_DEG)[ring]  # ring 0 = the lowest beam


def test_a_turn_whose_wrap_falls_inside_a_block_is_cut_at_each_firing() -> None:
    asm = ScanAssembler(min_range_m=0.0)
    clouds = feed_all(asm, synthetic_turns(10015, 205))
    assert len(clouds) == 2
    assert [len(c.ring) for c in clouds] == [900 * 32, 900 * 32]  # every firing of a turn, once
    az = np.degrees(np.arctan2(-clouds[0].xyz_m[:, 1], clouds[0].xyz_m[:, 0])) % 360
    assert az[0] < 0.01 and az[-1] > 359.9


def test_lost_and_reordered_packets_are_counted_and_the_next_turn_still_comes() -> None:
    packets = synthetic_turns(1000, 230)
    asm = ScanAssembler(min_range_m=0.0)
    kept = packets[:100] + packets[103:150] + [packets[140]] + packets[150:]  # 3 lost, one late duplicate
    clouds = feed_all(asm, kept)
    assert asm.gaps == 1 and asm.rejected["out_of_order"] == 1
    assert [len(c.ring) for c in clouds] == [900 * 32 - 3 * 12 * 32, 900 * 32]


def test_a_silence_drops_the_turn_under_way() -> None:
    packets = synthetic_turns(0, 120)
    asm = ScanAssembler(min_range_m=0.0)
    out = feed_all(asm, packets[:60])
    out += feed_all(asm, packets[60:], t0_s=5.0)  # five seconds without a packet
    # the turn broken by the silence, and the one the stream took up again in the middle of
    assert out == [] and asm.rejected["partial_scan"] == 2


def test_malformed_packets_are_counted_and_the_assembler_keeps_going() -> None:
    packets = einride_packets()
    bad = [packets[0][:600], packets[1][:100] + b"\x00\x00" + packets[1][102:], packets[2][:1205] + b"\x24"]
    asm = ScanAssembler()
    clouds = feed_all(asm, bad + packets[3:])
    assert asm.rejected == {"length": 1, "flag": 1, "product": 1, "partial_scan": 1}
    assert "byte 1205: product id 0x24" in asm.last_rejection
    assert asm.accepted == 237 and len(clouds) == 2


# ------------------------------------------------------------------------------------ libpcap


def test_the_real_capture_reads_as_84_datagrams_to_port_2368() -> None:
    with read_pcap(REAL_PCAP) as reader:
        records = list(reader)
    assert len(records) == 84 and reader.records == 84
    assert {port for _, port, _ in records} == {2368} and {len(p) for _, _, p in records} == {1206}
    assert records[0][0] == pytest.approx(1525347606.36204, abs=1e-6)
    assert records[-1][0] - records[0][0] == pytest.approx(0.110342, abs=1e-6)
    assert reader.rejected == {} and reader.skipped == {}


@pytest.mark.parametrize("order", ["<", ">"])
@pytest.mark.parametrize("ns", [False, True])
@pytest.mark.parametrize(("link", "frame"), [(1, ethernet), (113, linux_sll), (101, lambda ip: ip)])
def test_pcap_byte_orders_timestamp_units_and_link_types_read_the_same(
    tmp_path: Path, order: str, ns: bool, link: int, frame: Callable[[bytes], bytes]
) -> None:
    packets = einride_packets()[:20]
    times = device_times_ns(packets)
    path = tmp_path / "v.pcap"
    write_pcap(
        path, [(t, frame(udp_ipv4(p))) for t, p in zip(times, packets, strict=True)], link=link, order=order, ns=ns
    )
    got = list(read_pcap(path))
    assert [p for _, _, p in got] == packets
    unit_ns = 1 if ns else 1000
    want_s = [t // unit_ns * unit_ns / 1e9 for t in times]
    assert np.abs(np.array([t for t, _, _ in got]) - want_s).max() < 1e-6


def test_a_pcap_cut_in_a_record_header_names_the_offset_after_the_packets_before_it(tmp_path: Path) -> None:
    packets = einride_packets()[:10]
    path = tmp_path / "cut.pcap"
    offsets = write_pcap(
        path, [(t, ethernet(udp_ipv4(p))) for t, p in zip(device_times_ns(packets), packets, strict=True)]
    )
    path.write_bytes(path.read_bytes()[: offsets[7] + 9])
    got = []
    with pytest.raises(PcapError) as info:
        got.extend(read_pcap(path))
    assert len(got) == 7
    assert str(info.value) == f"{path}: byte {offsets[7]}: the record header ends after 9 of 16 bytes"


def test_a_pcap_cut_in_a_record_body_names_the_offset_after_the_packets_before_it(tmp_path: Path) -> None:
    packets = einride_packets()[:10]
    path = tmp_path / "cut.pcap"
    offsets = write_pcap(
        path, [(t, ethernet(udp_ipv4(p))) for t, p in zip(device_times_ns(packets), packets, strict=True)]
    )
    path.write_bytes(path.read_bytes()[: offsets[4] + 16 + 500])
    got = []
    with pytest.raises(PcapError) as info:
        got.extend(read_pcap(path))
    assert len(got) == 4
    assert str(info.value) == f"{path}: byte {offsets[4]}: the record ends after 500 of its 1248 bytes"


def test_pcapng_and_other_files_are_refused_with_a_clear_message(tmp_path: Path) -> None:
    ng = tmp_path / "capture.pcapng"
    ng.write_bytes(bytes.fromhex("0a0d0d0a1c0000004d3c2b1a01000000ffffffffffffffff1c000000"))
    with pytest.raises(PcapError, match=r"byte 0: pcapng is not supported, convert with `editcap -F pcap`"):
        read_pcap(ng)
    other = tmp_path / "notes.pcap"
    other.write_bytes(b"hello, world, this is text\n")
    with pytest.raises(PcapError, match=r"notes.pcap: byte 0: not a libpcap capture \(magic 68656c6c\)"):
        read_pcap(other)
    with pytest.raises(PcapError, match=r"missing.pcap: byte 0: cannot open: No such file or directory"):
        read_pcap(tmp_path / "missing.pcap")


def test_snaplen_cuts_fragments_and_other_traffic_are_counted_not_delivered(tmp_path: Path) -> None:
    p = einride_packets()[0]
    arp = ethernet(bytes(28), ethertype=0x0806)
    tcp = ethernet(udp_ipv4(b"x" * 40, proto=6))
    fragment = ethernet(udp_ipv4(p, frag=0x2000))  # more fragments follow
    records = [(0, ethernet(udp_ipv4(p))), (1000, arp), (2000, tcp), (3000, fragment), (4000, ethernet(udp_ipv4(p)))]
    path = tmp_path / "mixed.pcap"
    write_pcap(path, records)
    reader = read_pcap(path)
    assert len(list(reader)) == 2
    assert reader.skipped == {"not_ip": 1, "not_udp": 1} and reader.rejected == {"ip_fragment": 1}
    short = tmp_path / "snap.pcap"
    offsets = write_pcap(short, [(0, ethernet(udp_ipv4(p)))], snaplen=200)
    reader = read_pcap(short)
    assert list(reader) == [] and reader.rejected == {"snaplen_cut": 1}
    assert reader.last_rejection == (
        f"{short}: record at byte {offsets[0]}: UDP datagram of 1214 bytes cut by the capture's snaplen (200 bytes)"
    )


# ------------------------------------------------------------------------------------ PcapCloudSource


class FakeClock:
    def __init__(self, t_s: float = 0.0) -> None:
        self.t_s = t_s

    def __call__(self) -> float:
        return self.t_s


def einride_pcap(path: Path, packets: Sequence[bytes] | None = None) -> list[int]:
    packets = einride_packets() if packets is None else packets
    frames = [ethernet(udp_ipv4(p)) for p in packets]
    return write_pcap(path, list(zip(device_times_ns(packets), frames, strict=True)))


def test_pcap_replay_is_paced_by_the_capture_times_and_stamped_on_the_loop_clock(tmp_path: Path) -> None:
    path = tmp_path / "turns.pcap"
    einride_pcap(path)
    packets = einride_packets()
    stamp_us = [struct.unpack_from("<I", p, 1200)[0] for p in packets]
    due = [(stamp_us[i] - stamp_us[0]) * 1e-6 for i in (129, 204)]  # the last packets of the two full turns
    clock = FakeClock(100.0)
    src = PcapCloudSource(path, clock, speed=1.0)
    src.start()
    assert src.poll(100.0 + due[0] - 1e-3) == []
    first = src.poll(100.0 + due[0] + 1e-5)
    assert len(first) == 1 and first[0].t_s == pytest.approx(100.0 + due[0], abs=1e-6)
    assert len(first[0].ring) == 15365
    assert src.poll(100.0 + due[1] - 1e-3) == []
    rest = src.poll(1000.0)  # a late poll gets what fell due, each stamped with its due time
    assert [c.t_s for c in rest] == pytest.approx([100.0 + due[1]], abs=1e-6)
    assert src.finished and src.last_error == ""
    c = src.counters()
    assert c.accepted == 240 and c.rejected == {"partial_scan": 2} and c.bytes_read == path.stat().st_size

    fast = PcapCloudSource(path, clock, speed=2.0)
    fast.start()
    assert fast.poll(100.0 + due[0] / 2 - 1e-4) == [] and len(fast.poll(100.0 + due[0] / 2 + 1e-5)) == 1
    polled = PcapCloudSource(path, clock, speed=None)
    assert [len(polled.poll(t)) for t in (0.0, 0.0, 0.0)] == [1, 1, 0]


def test_pcap_replay_of_a_cut_capture_delivers_what_came_before_and_names_the_offset(tmp_path: Path) -> None:
    path = tmp_path / "cut.pcap"
    offsets = einride_pcap(path)
    path.write_bytes(path.read_bytes()[: offsets[210] + 100])
    src = PcapCloudSource(path, FakeClock(), speed=None)
    clouds = [c for _ in range(4) for c in src.poll(0.0)]
    assert [len(c.ring) for c in clouds] == [15365, 15329]
    assert src.finished and src.counters().errors == 1
    assert src.last_error == f"{path}: byte {offsets[210]}: the record ends after 84 of its 1248 bytes"


def test_pcap_replay_counts_malformed_packets_and_goes_on(tmp_path: Path) -> None:
    packets = einride_packets()
    packets[60] = packets[60][:1205] + b"\x21"
    path = tmp_path / "bad.pcap"
    offsets = einride_pcap(path, packets)
    src = PcapCloudSource(path, FakeClock(), speed=None)
    clouds = [c for _ in range(4) for c in src.poll(0.0)]
    assert len(clouds) == 2 and src.counters().rejected == {"product": 1, "partial_scan": 2}
    assert src.last_rejection.startswith(f"{path}: record at byte {offsets[60]}: VLP-16 packet: byte 1205")


def test_pcap_replay_of_pcapng_is_a_clear_error_at_open(tmp_path: Path) -> None:
    ng = tmp_path / "c.pcapng"
    ng.write_bytes(bytes.fromhex("0a0d0d0a1c000000"))
    with pytest.raises(PcapError, match="pcapng is not supported"):
        PcapCloudSource(ng, FakeClock()).start()


# ------------------------------------------------------------------------------------ VelodyneUdpSource


def wait_until(cond: Callable[[], bool], timeout_s: float = WAIT_S) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.002)
    return cond()


def test_udp_source_on_loopback_delivers_one_scan_and_counts_the_garbage() -> None:
    packets = einride_packets()[40:140]  # the turn from packet 54 to 129, and parts of two others
    clock = FakeClock(5.0)
    src = VelodyneUdpSource("127.0.0.1", 0, clock=clock, lost_after_s=2.0)
    src.start()
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        assert src.port
        for i, p in enumerate(packets):
            if i == 50:
                sender.sendto(b"\x00" * 700, ("127.0.0.1", src.port))  # garbage in the middle of the turn
            sender.sendto(p, ("127.0.0.1", src.port))
            if i % 20 == 19:  # let the reader keep up: loopback drops what overflows the socket buffer
                assert wait_until(lambda n=i + 1: src.assembler.accepted >= n)
        assert wait_until(lambda: src.assembler.accepted == 100)
        clouds = src.poll(5.0)
        assert len(clouds) == 1
        offline = feed_all(ScanAssembler(), packets)
        assert len(offline) == 1
        cloud = clouds[0]
        assert isinstance(cloud, PointCloud) and cloud.t_s == 5.0
        np.testing.assert_array_equal(cloud.xyz_m, offline[0].xyz_m)
        assert len(cloud.ring) == 15365
        c = src.counters()
        assert c.rejected == {"length": 1, "partial_scan": 1}
        assert c.accepted == 100 and c.bytes_read == 100 * 1206 + 700 and c.connected
        assert not src.failed
        clock.t_s = 7.0  # two seconds without a packet: a UDP sensor that went quiet is lost
        assert src.failed
        assert src.last_error.startswith("udp://127.0.0.1:0: no VLP-16 data packet for 2.0 s; 1 rejected, last:")
    finally:
        sender.close()
        src.close()


def test_random_packets_with_valid_framing_never_raise_out_of_the_assembler() -> None:
    rng = np.random.default_rng(2024)
    asm = ScanAssembler()
    for k in range(400):
        payload = bytearray(rng.integers(0, 256, 1206, dtype=np.uint8).tobytes())
        for b in range(12):
            payload[b * 100 : b * 100 + 2] = b"\xff\xee"
            if k % 3:  # mostly in range, some azimuths past 35999
                payload[b * 100 + 2 : b * 100 + 4] = struct.pack("<H", int(rng.integers(0, 36000)))
        payload[1204] = int(rng.choice([0x37, 0x38, 0x39, 0x00]))
        payload[1205] = 0x22
        for c in asm.feed(bytes(payload), k * PACKET_S):
            assert isinstance(c, PointCloud) and len(c.xyz_m) == len(c.ring) == len(c.intensity)
    assert asm.accepted + asm.rejected_total - asm.rejected["partial_scan"] == 400
    assert (asm.accepted, asm.rejected["azimuth"], asm.rejected["return_mode"], asm.rejected["out_of_order"]) == (
        84, 134, 78, 104,
    )  # fmt: skip
