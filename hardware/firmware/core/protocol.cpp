#include "protocol.h"

#include <string.h>

#include "crc16.h"

namespace antrum {

void Writer::u8(uint8_t v) {
  if (len >= cap) {
    ok = false;
    return;
  }
  buf[len++] = v;
}

void Writer::u16(uint16_t v) {
  u8(static_cast<uint8_t>(v & 0xFF));
  u8(static_cast<uint8_t>(v >> 8));
}

void Writer::u32(uint32_t v) {
  u16(static_cast<uint16_t>(v & 0xFFFF));
  u16(static_cast<uint16_t>(v >> 16));
}

void Writer::f32(float v) {
  static_assert(sizeof(float) == 4, "IEEE-754 binary32 expected");
  uint32_t bits = 0;
  memcpy(&bits, &v, sizeof bits);
  u32(bits);
}

uint8_t Reader::u8() {
  if (pos >= len) {
    ok = false;
    return 0;
  }
  return buf[pos++];
}

uint16_t Reader::u16() {
  const uint16_t lo = u8();
  const uint16_t hi = u8();
  return static_cast<uint16_t>(lo | (hi << 8));
}

size_t encode_frame(uint8_t version, uint8_t type, uint16_t seq, const uint8_t* payload,
                    size_t payload_len, uint8_t* out, size_t cap) {
  if (payload_len > kMaxPayload) return 0;
  uint8_t raw[kMaxRawFrame];
  Writer w(raw, sizeof raw);
  w.u8(version);
  w.u8(type);
  w.u16(seq);
  for (size_t i = 0; i < payload_len; ++i) w.u8(payload[i]);
  w.u16(crc16_ccitt_false(raw, w.len));
  if (!w.ok) return 0;
  const size_t n = cobs_encode(raw, w.len, out, cap);
  if (n == 0 || n + 1 > cap) return 0;
  out[n] = 0x00;
  return n + 1;
}

bool parse_frame(const uint8_t* chunk, size_t len, uint8_t* scratch, size_t cap, FrameView* out) {
  size_t n = 0;
  if (!cobs_decode(chunk, len, scratch, cap, &n)) return false;
  if (n < kHeaderSize + kCrcSize) return false;
  // Shifts on uint16_t, not on an int that is 16 bits wide on AVR.
  const uint16_t got =
      static_cast<uint16_t>(scratch[n - 2] | (static_cast<uint16_t>(scratch[n - 1]) << 8));
  if (crc16_ccitt_false(scratch, n - kCrcSize) != got) return false;
  out->version = scratch[0];
  out->type = scratch[1];
  out->seq = static_cast<uint16_t>(scratch[2] | (static_cast<uint16_t>(scratch[3]) << 8));
  out->payload = scratch + kHeaderSize;
  out->payload_len = n - kHeaderSize - kCrcSize;
  return true;
}

}  // namespace antrum
