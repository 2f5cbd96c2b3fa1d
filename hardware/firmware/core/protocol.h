// Antrum wire protocol v1 (hardware/PROTOCOL.md is the reference; keep the two in step).
// Frame on the wire: COBS(header | payload | crc16) 0x00, all integers little-endian.
// header = version u8, type u8, seq u16; crc16 = CRC-16/CCITT-FALSE over header and payload.
#pragma once
#include <stddef.h>
#include <stdint.h>

#include "cobs.h"

namespace antrum {

constexpr uint8_t kProtocolVersion = 1;
constexpr uint8_t kMaxBellows = 8;
constexpr size_t kHeaderSize = 4;
constexpr size_t kCrcSize = 2;
constexpr size_t kHelloFixedSize = 22;
constexpr size_t kHelloPerBellowSize = 18;
constexpr size_t kMaxPayload = kHelloFixedSize + kHelloPerBellowSize * kMaxBellows;
constexpr size_t kMaxRawFrame = kHeaderSize + kMaxPayload + kCrcSize;
constexpr size_t kMaxWireFrame = cobs_max_encoded(kMaxRawFrame) + 1;  // + delimiter

enum MsgType : uint8_t {
  kHelloRequest = 0x01,  // host -> device
  kCommand = 0x02,
  kHeartbeat = 0x03,
  kVent = 0x04,
  kHello = 0x81,  // device -> host
  kSensors = 0x82,
  kFault = 0x83,
};

enum FaultCode : uint8_t {
  kFaultWatchdog = 1,        // no COMMAND/HEARTBEAT within watchdog_ms: vented
  kFaultForceLimit = 2,      // a force reading crossed the firmware's limit: vented
  kFaultPressureClamped = 3,  // a set-point was outside the limits and was clamped
  kFaultBadFrame = 4,        // frames from the host failed COBS/CRC/length/version checks
  kFaultSensor = 5,          // a sensor did not answer on I2C: vented
};

constexpr uint8_t kNoBellow = 0xFF;

enum SensorFlags : uint8_t {
  kFlagPressure = 0x01,  // a pressure block follows the displacement/force block
  kFlagVented = 0x02,    // no set-point is active (boot, VENT, or a fault)
  kFlagFault = 0x04,     // a fault vented the rig since the last COMMAND
};

// Little-endian writer over a caller-owned buffer; `ok` turns false on overflow.
struct Writer {
  uint8_t* buf;
  size_t cap;
  size_t len = 0;
  bool ok = true;
  Writer(uint8_t* b, size_t c) : buf(b), cap(c) {}
  void u8(uint8_t v);
  void u16(uint16_t v);
  void u32(uint32_t v);
  void i16(int16_t v) { u16(static_cast<uint16_t>(v)); }
  void i32(int32_t v) { u32(static_cast<uint32_t>(v)); }
  void f32(float v);
};

// Little-endian reader; `ok` turns false when reading past the end.
struct Reader {
  const uint8_t* buf;
  size_t len;
  size_t pos = 0;
  bool ok = true;
  Reader(const uint8_t* b, size_t n) : buf(b), len(n) {}
  uint8_t u8();
  uint16_t u16();
  int16_t i16() { return static_cast<int16_t>(u16()); }
};

struct FrameView {
  uint8_t version;
  uint8_t type;
  uint16_t seq;
  const uint8_t* payload;
  size_t payload_len;
};

// Builds a wire frame (COBS + delimiter) into out. Returns its length, 0 if out is too small.
size_t encode_frame(uint8_t version, uint8_t type, uint16_t seq, const uint8_t* payload,
                    size_t payload_len, uint8_t* out, size_t cap);

// Decodes one received chunk (between delimiters) into scratch and checks length and CRC.
// The protocol version is NOT checked here: the caller decides (HELLO_REQUEST is version-free).
bool parse_frame(const uint8_t* chunk, size_t len, uint8_t* scratch, size_t cap, FrameView* out);

}  // namespace antrum
