#include "cobs.h"

namespace antrum {

size_t cobs_encode(const uint8_t* src, size_t len, uint8_t* dst, size_t cap) {
  if (cap < cobs_max_encoded(len)) return 0;
  size_t code_pos = 0;  // where the current block's code byte goes
  size_t out = 1;
  uint8_t code = 1;
  for (size_t i = 0; i < len; ++i) {
    if (src[i] != 0) {
      dst[out++] = src[i];
      ++code;
    }
    if (src[i] == 0 || code == 0xFF) {
      dst[code_pos] = code;
      code = 1;
      code_pos = out;
      // A full block that ends the input needs no further code byte (canonical COBS).
      if (src[i] == 0 || i + 1 < len) ++out;
    }
  }
  if (code_pos < out) dst[code_pos] = code;
  return out;
}

bool cobs_decode(const uint8_t* src, size_t len, uint8_t* dst, size_t cap, size_t* out_len) {
  size_t i = 0;
  size_t o = 0;
  while (i < len) {
    const uint8_t code = src[i];
    if (code == 0) return false;
    const size_t end = i + code;
    if (end > len) return false;
    for (size_t j = i + 1; j < end; ++j) {
      if (src[j] == 0 || o >= cap) return false;
      dst[o++] = src[j];
    }
    i = end;
    if (code != 0xFF && i < len) {
      if (o >= cap) return false;
      dst[o++] = 0;
    }
  }
  *out_len = o;
  return true;
}

}  // namespace antrum
