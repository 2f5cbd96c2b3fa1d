#include "crc16.h"

namespace antrum {

// Bitwise, not table-driven: 512 bytes of table would be a quarter of an Uno's RAM, and a
// 42-byte frame costs well under 100 us on a 16 MHz AVR this way.
uint16_t crc16_ccitt_false(const uint8_t* data, size_t len, uint16_t crc) {
  for (size_t i = 0; i < len; ++i) {
    crc = static_cast<uint16_t>(crc ^ (static_cast<uint16_t>(data[i]) << 8));
    for (int bit = 0; bit < 8; ++bit) {
      const bool top = (crc & 0x8000u) != 0;
      crc = static_cast<uint16_t>(crc << 1);
      if (top) crc = static_cast<uint16_t>(crc ^ 0x1021u);
    }
  }
  return crc;
}

}  // namespace antrum
