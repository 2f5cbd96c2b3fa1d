// Consistent Overhead Byte Stuffing (Cheshire & Baker 1999): removes every 0x00 from a frame so
// 0x00 can delimit frames on the wire. Overhead: one byte per started 254 bytes.
#pragma once
#include <stddef.h>
#include <stdint.h>

namespace antrum {

// Worst-case encoded size of len bytes (without the 0x00 delimiter).
constexpr size_t cobs_max_encoded(size_t len) { return len + len / 254 + 1; }

// Encodes src into dst (no delimiter). Returns the encoded length, or 0 if dst is too small.
size_t cobs_encode(const uint8_t* src, size_t len, uint8_t* dst, size_t cap);

// Decodes one frame (delimiter removed). Returns false on a zero byte, a code that points past
// the end, or a dst that is too small.
bool cobs_decode(const uint8_t* src, size_t len, uint8_t* dst, size_t cap, size_t* out_len);

}  // namespace antrum
