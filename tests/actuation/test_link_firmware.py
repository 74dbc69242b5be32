"""The Arduino sketch agrees with protocol.py and with the emulator.

1. The shared constants parsed from the .ino equal protocol.py's.
2. When a host C++ compiler is present, the sketch is compiled against a stub
   Arduino.h and fed the same scripted byte stream as the emulator, at the same
   millis() instants: every byte it sends and every pin it drives must match.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from forestnav.actuation import protocol as p
from forestnav.actuation.emulator import FirmwareEmulator
from forestnav.core.types import TrackLevels

SKETCH = Path(__file__).resolve().parents[2] / "firmware" / "forestnav_mcu" / "forestnav_mcu.ino"

_CONST = re.compile(r"static\s+const\s+(?:unsigned\s+)?\w+\s+(\w+)\s*=\s*(0x[0-9A-Fa-f]+|\d+)\s*;")


def sketch_constants() -> dict[str, int]:
    return {name: int(value, 0) for name, value in _CONST.findall(SKETCH.read_text())}


def test_sketch_constants_match_protocol_module() -> None:
    c = sketch_constants()
    expected = {
        "SYNC0": p.SYNC0,
        "SYNC1": p.SYNC1,
        "HEADER_LEN": p.HEADER_LEN,
        "CRC_LEN": p.CRC_LEN,
        "MAX_PAYLOAD": p.MAX_PAYLOAD,
        "CRC16_POLY": p.CRC16_POLY,
        "CRC16_INIT": p.CRC16_INIT,
        "MSG_COMMAND": p.MsgType.COMMAND,
        "MSG_HEARTBEAT": p.MsgType.HEARTBEAT,
        "MSG_ACK": p.MsgType.ACK,
        "MSG_TELEMETRY": p.MsgType.TELEMETRY,
        "COMMAND_PAYLOAD_LEN": p.PAYLOAD_LEN[p.MsgType.COMMAND],
        "HEARTBEAT_PAYLOAD_LEN": p.PAYLOAD_LEN[p.MsgType.HEARTBEAT],
        "ACK_PAYLOAD_LEN": p.PAYLOAD_LEN[p.MsgType.ACK],
        "TELEMETRY_PAYLOAD_LEN": p.PAYLOAD_LEN[p.MsgType.TELEMETRY],
        "ACK_OK": p.AckStatus.OK,
        "ACK_LEVEL_OUT_OF_RANGE": p.AckStatus.LEVEL_OUT_OF_RANGE,
        "WD_IDLE": p.WatchdogState.IDLE,
        "WD_ACTIVE": p.WatchdogState.ACTIVE,
        "WD_TRIPPED": p.WatchdogState.TRIPPED,
        "LEVEL_MAX": p.LEVEL_MAX,
        "SEQ_WINDOW": p.SEQ_WINDOW,
        "WATCHDOG_TIMEOUT_MS": p.WATCHDOG_TIMEOUT_MS,
        "TELEMETRY_PERIOD_MS": p.TELEMETRY_PERIOD_MS,
        "RX_GAP_TIMEOUT_MS": p.RX_GAP_TIMEOUT_MS,
        "BAUD_RATE": p.BAUD_RATE,
    }
    assert {k: c.get(k) for k in expected} == {k: int(v) for k, v in expected.items()}
    assert c["WATCHDOG_TIMEOUT_MS"] == 500


# ------------------------------------------------------------------------------ compiled sketch

ARDUINO_STUB = r"""
#pragma once
#include <stdint.h>
#include <stddef.h>
#include <string.h>
#define HIGH 1
#define LOW 0
#define OUTPUT 1
unsigned long millis();
void pinMode(uint8_t pin, uint8_t mode);
void digitalWrite(uint8_t pin, uint8_t value);
void analogWrite(uint8_t pin, int value);
struct FakeSerial {
  void begin(unsigned long baud);
  int available();
  int read();
  size_t write(const uint8_t *buf, size_t len);
};
extern FakeSerial Serial;
"""

# avr/wdt.h and MCUSR, recording what the sketch does with them (values as in avr-libc)
WDT_STUB = r"""
#pragma once
#include <stdint.h>
#define _BV(bit) (1 << (bit))
#define WDRF 3
#define WDTO_15MS 0
#define WDTO_120MS 3
#define WDTO_250MS 4
#define WDTO_500MS 5
extern uint8_t MCUSR;
void wdt_enable(uint8_t period);
void wdt_disable(void);
void wdt_reset(void);
"""

HARNESS = r"""
#include "Arduino.h"
#include "forestnav_mcu.ino"
#include <stdio.h>
#include <string>
#include <deque>

uint8_t MCUSR = 0;
static std::string events;  // boot-time calls, in order: D disable, E<period> enable, P pinMode, W<pin>=<v> PWM
static int wdt_resets = 0;
void wdt_enable(uint8_t period) { events += " E" + std::to_string(period); }
void wdt_disable(void) { events += " D"; }
void wdt_reset(void) { wdt_resets++; }

static unsigned long fake_ms = 0;
static std::deque<uint8_t> rx;
static std::string tx;
static int pwm[64];
static int level[64];
unsigned long millis() { return fake_ms; }
void pinMode(uint8_t, uint8_t) { events += " P"; }
void digitalWrite(uint8_t pin, uint8_t value) { level[pin] = value; }
void analogWrite(uint8_t pin, int value) {
  pwm[pin] = value;
  events += " W" + std::to_string(pin) + "=" + std::to_string(value);
}
FakeSerial Serial;
void FakeSerial::begin(unsigned long) {}
int FakeSerial::available() { return (int)rx.size(); }
int FakeSerial::read() { int b = rx.front(); rx.pop_front(); return b; }
size_t FakeSerial::write(const uint8_t *buf, size_t len) {
  char h[3];
  for (size_t i = 0; i < len; i++) { snprintf(h, 3, "%02x", buf[i]); tx += h; }
  return len;
}

// stdin: "B <ms> <MCUSR>" resets (early init with that reset cause, then setup());
// "L <ms> <hex|->" delivers bytes and runs loop() once.
// stdout per B: "boot <reset_flags> <MCUSR after> <events...>"
// stdout per L: "<tx hex|-> <left pwm> <left dir> <right pwm> <right dir> <wdt_reset() calls>"
int main() {
  char cmd;
  unsigned long ms;
  static char hex[1 << 16];
  while (scanf(" %c %lu", &cmd, &ms) == 2) {
    fake_ms = ms;
    if (cmd == 'B') {
      unsigned cause = 0;
      scanf(" %u", &cause);
      MCUSR = (uint8_t)cause;
      reset_flags = 0xEE;  // .noinit: whatever the RAM held
      events.clear();
      watchdog_early_init();
      setup();
      printf("boot %u %u%s\n", (unsigned)reset_flags, (unsigned)MCUSR, events.c_str());
      continue;
    }
    scanf(" %65535s", hex);
    if (hex[0] != '-') {
      for (size_t i = 0; hex[i] && hex[i + 1]; i += 2) {
        unsigned v; sscanf(hex + i, "%2x", &v); rx.push_back((uint8_t)v);
      }
    }
    tx.clear();
    wdt_resets = 0;
    loop();
    printf("%s %d %d %d %d %d\n", tx.empty() ? "-" : tx.c_str(),
           pwm[LEFT_PWM_PIN], level[LEFT_DIR_PIN], pwm[RIGHT_PWM_PIN], level[RIGHT_DIR_PIN], wdt_resets);
  }
  return 0;
}
"""


def _scripted_chunks(rng: np.random.Generator, n_frames: int) -> list[tuple[int, bytes]]:
    """A host byte stream with every kind of defect, cut into reads at increasing millis()."""
    parts: list[bytes] = []
    seq = 0
    for _ in range(n_frames):
        kind = int(rng.integers(0, 20))
        lv = TrackLevels(int(rng.integers(-255, 256)), int(rng.integers(-255, 256)))
        if kind < 9:
            parts.append(p.encode_command(lv, seq))
        elif kind == 9:
            parts.append(p.encode_heartbeat(seq))
        elif kind == 10:
            parts.append(p.encode_command(lv, (seq - 1) % 256))  # duplicate
            continue
        elif kind == 11:
            parts.append(p.encode_command(lv, (seq - 40) % 256))  # old
            continue
        elif kind == 12:
            raw = bytearray(p.encode_command(lv, seq))
            raw[int(rng.integers(0, len(raw)))] ^= int(rng.integers(1, 256))
            parts.append(bytes(raw))
        elif kind == 13:
            parts.append(rng.integers(0, 256, int(rng.integers(1, 12))).astype(np.uint8).tobytes())
            continue
        elif kind == 14:
            parts.append(p.encode_frame(p.MsgType.COMMAND, seq, (300).to_bytes(2, "little", signed=True)
                                        + (0).to_bytes(2, "little")))
        elif kind == 15:
            parts.append(bytes([p.SYNC0, p.SYNC1, 40, seq, 1]))  # oversize
        elif kind == 16:
            parts.append(p.encode_frame(p.MsgType.COMMAND, seq, b"\x01\x02"))  # wrong length
        elif kind == 17:
            parts.append(p.encode_ack(p.Ack(1, 1, p.AckStatus.OK), seq))  # wrong direction
        elif kind == 18:
            parts.append(p.encode_command(lv, seq)[: int(rng.integers(1, 10))])  # cut short
        else:
            seq = int(rng.integers(0, 256))  # host restart / jump
            parts.append(p.encode_command(lv, seq))
        seq = (seq + 1) % 256
    stream = b"".join(parts)
    chunks: list[tuple[int, bytes]] = []
    t_ms, pos = 5, 0
    gaps = np.array([0, 1, 3, 10, 20, 49, 50, 51, 99, 100, 250, 499, 500, 501, 900])
    while pos < len(stream):
        n = int(rng.integers(0, 40))
        chunks.append((t_ms, stream[pos:pos + n]))
        pos += n
        t_ms += int(rng.choice(gaps))
        if rng.random() < 0.3:
            chunks.append((t_ms, b""))  # loop() runs with nothing received
            t_ms += int(rng.choice(gaps))
    return chunks


def build_host_sketch(tmp_path: Path) -> Path:
    (tmp_path / "Arduino.h").write_text(ARDUINO_STUB)
    (tmp_path / "avr").mkdir()
    (tmp_path / "avr" / "wdt.h").write_text(WDT_STUB)
    shutil.copy(SKETCH, tmp_path / "forestnav_mcu.ino")
    (tmp_path / "harness.cpp").write_text(HARNESS)
    exe = tmp_path / "mcu"
    subprocess.run(["g++", "-std=c++11", "-O1", "-Wall", "-Wextra", "-Werror", "-Wno-unused-const-variable",
                    "-I", str(tmp_path), "-o", str(exe), str(tmp_path / "harness.cpp")],
                   check=True, capture_output=True, timeout=120)
    return exe


def run_host_sketch(exe: Path, script: list[str]) -> list[str]:
    run = subprocess.run([str(exe)], input="\n".join(script) + "\n", capture_output=True, text=True,
                         check=True, timeout=60)
    return run.stdout.splitlines()


@pytest.mark.skipif(shutil.which("g++") is None, reason="no host C++ compiler")
def test_compiled_sketch_answers_exactly_like_the_emulator(tmp_path: Path) -> None:
    exe = build_host_sketch(tmp_path)
    rng = np.random.default_rng(7)
    chunks = _scripted_chunks(rng, 2500)
    script = ["B 0 0"] + [f"L {t} {data.hex() or '-'}" for t, data in chunks]
    boot, *lines = run_host_sketch(exe, script)
    assert boot.startswith("boot 0 0 ")
    assert len(lines) == len(chunks)

    emu = FirmwareEmulator()
    emu.step(0.0)  # boot at millis() = 0, like setup()
    for (t_ms, data), line in zip(chunks, lines, strict=True):
        out = emu.feed(data, t_ms / 1000.0)
        tx_hex, lpwm, ldir, rpwm, rdir, wdt_resets = line.split()
        assert (tx_hex, int(lpwm), int(ldir), int(rpwm), int(rdir)) == (
            out.hex() or "-", emu.left_pins.pwm, int(emu.left_pins.forward),
            emu.right_pins.pwm, int(emu.right_pins.forward)), f"diverged at t={t_ms} ms"
        assert wdt_resets == "1", f"loop() at t={t_ms} ms fed the hardware watchdog {wdt_resets} times"

    c = emu.counters()
    # the script exercised every path it claims to
    assert min(c.rx_ok, c.bad_crc, c.oversize, c.truncated, c.out_of_order, c.bad_payload,
               c.watchdog_trips) > 0


# ------------------------------------------------------------------------------ AVR hardware watchdog


def _body(name: str) -> str:
    """Source of a top-level function of the sketch, from its signature to the closing brace at column 0."""
    text = SKETCH.read_text()
    m = re.search(rf"^void {name}\((?:void)?\) \{{\n(.*?)^\}}", text, re.S | re.M)
    assert m is not None, name
    return m.group(1)


def test_sketch_feeds_the_hardware_watchdog_in_loop_and_arms_it_in_setup_after_zeroing() -> None:
    text = SKETCH.read_text()
    assert "#include <avr/wdt.h>" in text
    setup, loop, early = _body("setup"), _body("loop"), _body("watchdog_early_init")
    assert setup.count("wdt_enable(WDTO_250MS);") == 1 and "wdt_enable" not in loop
    assert setup.index("apply_outputs(0, 0);") < setup.index("wdt_enable(") < setup.index("Serial.begin(")
    assert loop.count("wdt_reset();") == 1 and loop.lstrip().startswith("wdt_reset();")
    # the datasheet's order: save the cause, clear WDRF, then disable; in .init3, before init() and setup()
    assert early.index("reset_flags = MCUSR;") < early.index("MCUSR = 0;") < early.index("wdt_disable();")
    assert 'section(".init3")' in text and 'section(".noinit")' in text


@pytest.mark.skipif(shutil.which("g++") is None, reason="no host C++ compiler")
def test_compiled_sketch_boot_disables_the_watchdog_first_and_arms_it_with_outputs_at_zero(tmp_path: Path) -> None:
    exe = build_host_sketch(tmp_path)
    (boot,) = run_host_sketch(exe, ["B 0 0"])
    # power-on: cause 0; D = wdt_disable, P = pinMode, W<pin>=<duty> = analogWrite, E4 = wdt_enable(WDTO_250MS)
    assert boot.split() == ["boot", "0", "0", "D", "P", "P", "P", "P", "W5=0", "W5=0", "W6=0", "W6=0", "E4"]


@pytest.mark.skipif(shutil.which("g++") is None, reason="no host C++ compiler")
def test_after_a_watchdog_reset_outputs_stay_zero_until_the_first_valid_command(tmp_path: Path) -> None:
    exe = build_host_sketch(tmp_path)
    cmd = p.encode_command(TrackLevels(120, -90), 2).hex()
    hb = p.encode_heartbeat(1).hex()
    lines = run_host_sketch(exe, ["B 0 8", "L 100 -", f"L 150 {hb}", "L 300 -", f"L 320 {cmd}"])
    boot, idle, beat, later, driven = (line.split() for line in lines)
    assert boot[:3] == ["boot", "8", "0"]  # WDRF (bit 3) seen, MCUSR cleared
    assert boot[3] == "D" and boot[-1] == "E4"
    dec = p.FrameDecoder(accept=p.MCU_TO_HOST)
    (tel_frame,) = dec.feed(bytes.fromhex(idle[0]))
    tel = p.parse_message(tel_frame)
    assert isinstance(tel, p.Telemetry)
    assert (tel.watchdog, tel.applied, tel.uptime_ms, tel.command_age_ms) == (
        p.WatchdogState.IDLE, TrackLevels(0, 0), 100, 0xFFFF)
    for line in (idle, beat, later):  # a heartbeat keeps the link but drives nothing
        assert [int(v) for v in line[1:5]] == [0, 1, 0, 1]
    assert [int(v) for v in driven[1:5]] == [120, 1, 90, 0]


AVR_GXX = shutil.which("avr-g++")


@pytest.mark.skipif(AVR_GXX is None or shutil.which("avr-objdump") is None, reason="no AVR toolchain (gcc-avr)")
def test_sketch_compiles_for_the_atmega2560_with_the_early_init_in_init3(tmp_path: Path) -> None:
    (tmp_path / "Arduino.h").write_text(ARDUINO_STUB)  # declarations only: compiled, not linked against a core
    src = tmp_path / "forestnav_mcu.cpp"
    shutil.copy(SKETCH, src)
    obj = tmp_path / "forestnav_mcu.o"
    subprocess.run([str(AVR_GXX), "-mmcu=atmega2560", "-Os", "-std=gnu++11", "-Wall", "-Wextra", "-Werror",
                    "-Wno-unused-const-variable", "-I", str(tmp_path), "-c", str(src), "-o", str(obj)],
                   check=True, capture_output=True, timeout=120)
    syms = subprocess.run(["avr-objdump", "-t", str(obj)], check=True, capture_output=True, text=True).stdout
    assert re.search(r"\.init3\s+\w+\s+_Z19watchdog_early_initv", syms)
    assert re.search(r"\.noinit\s+0+1\s+reset_flags", syms)
    # naked: no ret, so execution falls through into .init4 (the C runtime's .bss clearing)
    init3 = subprocess.run(["avr-objdump", "-d", "-j", ".init3", str(obj)], check=True, capture_output=True,
                           text=True).stdout
    assert "wdr" in init3 and "\tret" not in init3
