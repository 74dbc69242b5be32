// forestnav_mcu: track-level actuation for the forestnav host, Arduino Mega 2560.
//
// Protocol: docs/protocol.md. Python twin: src/forestnav/actuation/emulator.py; both
// share the constants below (tests/actuation/test_link_firmware.py compares them and
// runs this sketch, compiled for the host, against the emulator byte for byte).
//
// Frame: A5 5A | LEN | SEQ | TYPE | PAYLOAD[LEN] | CRC16 (MSB first)
// CRC-16/CCITT-FALSE over LEN..PAYLOAD. Payload integers little-endian.
//
// Safety: outputs start at zero, and are forced back to zero when no valid command
// has arrived for WATCHDOG_TIMEOUT_MS. Heartbeats keep the link alive but do not
// hold the outputs. The AVR hardware watchdog resets the chip if loop() stops running
// (a hang in this code would otherwise freeze the last outputs); after any reset the
// outputs are zero until the host's first valid command.

#include <Arduino.h>
#include <avr/wdt.h>
#include <string.h>

// ---------------------------------------------------------------- shared constants
static const uint8_t SYNC0 = 0xA5;
static const uint8_t SYNC1 = 0x5A;
static const uint8_t HEADER_LEN = 5;
static const uint8_t CRC_LEN = 2;
static const uint8_t MAX_PAYLOAD = 32;
static const uint8_t MAX_FRAME_LEN = HEADER_LEN + MAX_PAYLOAD + CRC_LEN;
static const uint16_t CRC16_POLY = 0x1021;
static const uint16_t CRC16_INIT = 0xFFFF;

static const uint8_t MSG_COMMAND = 0x01;
static const uint8_t MSG_HEARTBEAT = 0x02;
static const uint8_t MSG_ACK = 0x81;
static const uint8_t MSG_TELEMETRY = 0x82;

static const uint8_t COMMAND_PAYLOAD_LEN = 4;
static const uint8_t HEARTBEAT_PAYLOAD_LEN = 0;
static const uint8_t ACK_PAYLOAD_LEN = 3;
static const uint8_t TELEMETRY_PAYLOAD_LEN = 26;

static const uint8_t ACK_OK = 0;
static const uint8_t ACK_LEVEL_OUT_OF_RANGE = 1;

static const uint8_t WD_IDLE = 0;
static const uint8_t WD_ACTIVE = 1;
static const uint8_t WD_TRIPPED = 2;

static const int16_t LEVEL_MAX = 255;
static const uint8_t SEQ_WINDOW = 127;

static const unsigned long WATCHDOG_TIMEOUT_MS = 500;
static const unsigned long TELEMETRY_PERIOD_MS = 100;
static const unsigned long RX_GAP_TIMEOUT_MS = 50;
static const unsigned long BAUD_RATE = 115200;

// ---------------------------------------------------------------- pins (Mega 2560)
static const uint8_t LEFT_PWM_PIN = 5;    // timer 3 PWM
static const uint8_t LEFT_DIR_PIN = 22;   // HIGH = forward
static const uint8_t RIGHT_PWM_PIN = 6;   // timer 4 PWM
static const uint8_t RIGHT_DIR_PIN = 23;  // HIGH = forward

// ---------------------------------------------------------------- state
static uint8_t rx_buf[MAX_FRAME_LEN];
static uint8_t rx_len = 0;
static unsigned long last_byte_ms = 0;
static bool have_last_byte = false;

static bool have_last_seq = false;
static uint8_t last_rx_seq = 0;
static unsigned long last_frame_ms = 0;
static bool have_last_frame = false;

static uint8_t tx_seq = 0;

static int16_t applied_left = 0;
static int16_t applied_right = 0;
static uint8_t wd_state = WD_IDLE;
static unsigned long last_cmd_ms = 0;
static bool have_last_cmd = false;
static uint8_t last_cmd_seq = 0;

static unsigned long boot_ms = 0;
static unsigned long last_telemetry_ms = 0;

// counters wrap modulo 2^16, as documented
static uint16_t cnt_rx_ok = 0;
static uint16_t cnt_bad_crc = 0;
static uint16_t cnt_oversize = 0;
static uint16_t cnt_truncated = 0;
static uint16_t cnt_out_of_order = 0;
static uint16_t cnt_bad_payload = 0;
static uint16_t cnt_watchdog_trips = 0;

// ---------------------------------------------------------------- hardware watchdog (AVR WDT)
// After a watchdog reset the WDT stays enabled at its shortest period (about 15 ms) and
// WDRF in MCUSR keeps it so until cleared (ATmega2560 datasheet, "Watchdog Timer"; avr-libc
// <avr/wdt.h>): it must be switched off before the Arduino core's init() and setup(), or
// the board resets again before setup() runs, forever. So the cause is saved and the WDT
// disabled in .init3, before the C runtime clears .bss; setup() enables it again.
// A bootloader that runs first must disable it too (current Mega 2560 bootloaders do; old
// ones loop in the bootloader after a watchdog reset) and may clear MCUSR, in which case
// reset_flags reads 0. The protocol has no reset-cause field, so it is not sent: a reboot
// shows on the host as uptime restarting and the watchdog state back to IDLE.
#if defined(__AVR__)
#define FNAV_NOINIT __attribute__((section(".noinit")))
#define FNAV_EARLY_INIT __attribute__((naked, used, section(".init3")))
#else  // host build (tests/actuation/test_link_firmware.py): the harness calls it before setup()
#define FNAV_NOINIT
#define FNAV_EARLY_INIT
#endif

uint8_t reset_flags FNAV_NOINIT;  // MCUSR as found at reset (.noinit: the C runtime must not zero it)

void watchdog_early_init(void) FNAV_EARLY_INIT;
void watchdog_early_init(void) {
  reset_flags = MCUSR;
  MCUSR = 0;  // WDRF first: while it is set, WDE cannot be cleared
  wdt_disable();
}

// ---------------------------------------------------------------- CRC-16/CCITT-FALSE
// Bitwise, not table-driven: 512 bytes of table are not worth it at 40-byte frames.
static uint16_t crc16_ccitt_false(const uint8_t *data, uint8_t len) {
  uint16_t crc = CRC16_INIT;
  for (uint8_t i = 0; i < len; i++) {
    crc ^= (uint16_t)data[i] << 8;
    for (uint8_t b = 0; b < 8; b++) {
      crc = (crc & 0x8000) ? (uint16_t)((crc << 1) ^ CRC16_POLY) : (uint16_t)(crc << 1);
    }
  }
  return crc;
}

// ---------------------------------------------------------------- outputs
static void write_track(uint8_t pwm_pin, uint8_t dir_pin, int16_t level) {
  analogWrite(pwm_pin, 0);  // never drive while the direction line changes
  digitalWrite(dir_pin, level >= 0 ? HIGH : LOW);
  analogWrite(pwm_pin, level >= 0 ? level : -level);
}

static void apply_outputs(int16_t left, int16_t right) {
  applied_left = left;
  applied_right = right;
  write_track(LEFT_PWM_PIN, LEFT_DIR_PIN, left);
  write_track(RIGHT_PWM_PIN, RIGHT_DIR_PIN, right);
}

// ---------------------------------------------------------------- transmit
static void send_frame(uint8_t type, const uint8_t *payload, uint8_t len) {
  uint8_t frame[MAX_FRAME_LEN];
  frame[0] = SYNC0;
  frame[1] = SYNC1;
  frame[2] = len;
  frame[3] = tx_seq++;
  frame[4] = type;
  memcpy(frame + HEADER_LEN, payload, len);
  uint16_t crc = crc16_ccitt_false(frame + 2, 3 + len);
  frame[HEADER_LEN + len] = (uint8_t)(crc >> 8);
  frame[HEADER_LEN + len + 1] = (uint8_t)(crc & 0xFF);
  Serial.write(frame, HEADER_LEN + len + CRC_LEN);
}

static void put_u16(uint8_t *p, uint16_t v) {
  p[0] = (uint8_t)(v & 0xFF);
  p[1] = (uint8_t)(v >> 8);
}

static void send_ack(uint8_t seq, uint8_t type, uint8_t status) {
  uint8_t p[ACK_PAYLOAD_LEN] = {seq, type, status};
  send_frame(MSG_ACK, p, ACK_PAYLOAD_LEN);
}

static void send_telemetry(unsigned long now) {
  uint8_t p[TELEMETRY_PAYLOAD_LEN];
  unsigned long uptime = now - boot_ms;
  unsigned long age = have_last_cmd ? now - last_cmd_ms : 0xFFFFUL;
  if (age > 0xFFFFUL) age = 0xFFFFUL;
  put_u16(p + 0, (uint16_t)applied_left);
  put_u16(p + 2, (uint16_t)applied_right);
  p[4] = wd_state;
  p[5] = last_cmd_seq;
  p[6] = (uint8_t)(uptime & 0xFF);
  p[7] = (uint8_t)((uptime >> 8) & 0xFF);
  p[8] = (uint8_t)((uptime >> 16) & 0xFF);
  p[9] = (uint8_t)((uptime >> 24) & 0xFF);
  put_u16(p + 10, (uint16_t)age);
  put_u16(p + 12, cnt_rx_ok);
  put_u16(p + 14, cnt_bad_crc);
  put_u16(p + 16, cnt_oversize);
  put_u16(p + 18, cnt_truncated);
  put_u16(p + 20, cnt_out_of_order);
  put_u16(p + 22, cnt_bad_payload);
  put_u16(p + 24, cnt_watchdog_trips);
  last_telemetry_ms = now;
  send_frame(MSG_TELEMETRY, p, TELEMETRY_PAYLOAD_LEN);
}

// ---------------------------------------------------------------- receive
static bool seq_is_newer(uint8_t seq, uint8_t last) {
  uint8_t diff = (uint8_t)(seq - last);  // modulo 256
  return diff >= 1 && diff <= SEQ_WINDOW;
}

static void handle_frame(uint8_t seq, uint8_t type, const uint8_t *payload, uint8_t len,
                         unsigned long now) {
  uint8_t expected_len;
  if (type == MSG_COMMAND) {
    expected_len = COMMAND_PAYLOAD_LEN;
  } else if (type == MSG_HEARTBEAT) {
    expected_len = HEARTBEAT_PAYLOAD_LEN;
  } else {
    cnt_bad_payload++;  // unknown type, or a host-bound type echoed back
    return;
  }
  if (len != expected_len) {
    cnt_bad_payload++;
    return;
  }
  if (have_last_seq && !seq_is_newer(seq, last_rx_seq)) {
    cnt_out_of_order++;
    return;
  }
  have_last_seq = true;
  last_rx_seq = seq;
  cnt_rx_ok++;
  last_frame_ms = now;
  have_last_frame = true;

  uint8_t status = ACK_OK;
  if (type == MSG_COMMAND) {
    int16_t left = (int16_t)((uint16_t)payload[0] | ((uint16_t)payload[1] << 8));
    int16_t right = (int16_t)((uint16_t)payload[2] | ((uint16_t)payload[3] << 8));
    if (left < -LEVEL_MAX || left > LEVEL_MAX || right < -LEVEL_MAX || right > LEVEL_MAX) {
      status = ACK_LEVEL_OUT_OF_RANGE;  // keep the previous outputs and do not feed the watchdog
      cnt_bad_payload++;
    } else {
      apply_outputs(left, right);
      wd_state = WD_ACTIVE;
      last_cmd_ms = now;
      have_last_cmd = true;
      last_cmd_seq = seq;
    }
  }
  send_ack(seq, type, status);
}

static void drop(uint8_t n) {
  memmove(rx_buf, rx_buf + n, rx_len - n);
  rx_len -= n;
}

// Same search as FrameDecoder._parse: after a failed candidate drop only its first
// byte, so a good frame that starts inside a damaged one is still found.
static void parse_buffer(unsigned long now) {
  while (rx_len > 0) {
    uint8_t i = 0;
    while (i + 1 < rx_len && !(rx_buf[i] == SYNC0 && rx_buf[i + 1] == SYNC1)) i++;
    if (i + 1 >= rx_len) {
      drop(rx_buf[rx_len - 1] == SYNC0 ? rx_len - 1 : rx_len);  // keep a lone first start byte
      return;
    }
    if (i) drop(i);
    if (rx_len < HEADER_LEN) return;
    uint8_t len = rx_buf[2];
    if (len > MAX_PAYLOAD) {
      cnt_oversize++;
      drop(1);
      continue;
    }
    uint8_t total = HEADER_LEN + len + CRC_LEN;
    if (rx_len < total) return;
    uint16_t expected = crc16_ccitt_false(rx_buf + 2, 3 + len);
    uint16_t got = ((uint16_t)rx_buf[total - 2] << 8) | rx_buf[total - 1];
    if (expected != got) {
      cnt_bad_crc++;
      drop(1);
      continue;
    }
    handle_frame(rx_buf[3], rx_buf[4], rx_buf + HEADER_LEN, len, now);
    drop(total);
  }
}

static void flush_partial(unsigned long now) {
  while (rx_len > 0) {
    if (rx_len >= 2) cnt_truncated++;  // the buffer begins at a start pair once it holds two bytes
    drop(1);
    parse_buffer(now);
  }
}

static void receive_byte(uint8_t b, unsigned long now) {
  if (rx_len > 0 && have_last_byte && now - last_byte_ms >= RX_GAP_TIMEOUT_MS) flush_partial(now);
  last_byte_ms = now;
  have_last_byte = true;
  rx_buf[rx_len++] = b;  // parse_buffer keeps rx_len below MAX_FRAME_LEN between bytes
  parse_buffer(now);
}

// ---------------------------------------------------------------- Arduino entry points
void setup() {
  pinMode(LEFT_PWM_PIN, OUTPUT);
  pinMode(LEFT_DIR_PIN, OUTPUT);
  pinMode(RIGHT_PWM_PIN, OUTPUT);
  pinMode(RIGHT_DIR_PIN, OUTPUT);
  apply_outputs(0, 0);  // zero before the serial port can deliver anything
  // WDTO_250MS: a healthy loop() pass takes well under 1 ms (it drains at most the 64-byte
  // RX buffer and queues one 33-byte telemetry frame), and a hung sketch must stop driving
  // within the 500 ms (WATCHDOG_TIMEOUT_MS) the output watchdog promises for a silent host.
  // It is the longest WDT period below 500 ms; WDTO_500MS itself could overshoot with the
  // 128 kHz WDT oscillator's spread. A reset leaves the pins in high impedance: the motor
  // drivers' inputs need pull-downs to read that as zero.
  wdt_enable(WDTO_250MS);
  Serial.begin(BAUD_RATE);
  boot_ms = millis();
  last_telemetry_ms = boot_ms;
}

void loop() {
  wdt_reset();  // once per pass: only a loop() that stops running lets the WDT expire
  unsigned long now = millis();
  while (Serial.available() > 0) receive_byte((uint8_t)Serial.read(), now);

  if (rx_len > 0 && have_last_byte && now - last_byte_ms >= RX_GAP_TIMEOUT_MS) flush_partial(now);

  // unsigned subtraction: correct across the 49.7-day millis() wrap
  if (wd_state == WD_ACTIVE && now - last_cmd_ms >= WATCHDOG_TIMEOUT_MS) {
    apply_outputs(0, 0);
    wd_state = WD_TRIPPED;
    cnt_watchdog_trips++;
    send_telemetry(now);  // tell the host at once, not at the next period
  }
  if (have_last_frame && now - last_frame_ms >= WATCHDOG_TIMEOUT_MS) {
    have_last_seq = false;  // a silent host may have restarted with a new sequence
    have_last_frame = false;
  }
  if (now - last_telemetry_ms >= TELEMETRY_PERIOD_MS) send_telemetry(now);
}
