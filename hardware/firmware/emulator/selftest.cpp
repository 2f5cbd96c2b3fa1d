#include "selftest.h"

#include <stdio.h>
#include <string.h>

#include <vector>

#include "cobs.h"
#include "crc16.h"
#include "device.h"
#include "protocol.h"

namespace emu {

namespace {

int g_checks = 0;
int g_failures = 0;

void check(bool ok, const char* what) {
  ++g_checks;
  if (!ok) {
    ++g_failures;
    fprintf(stderr, "self-test FAILED: %s\n", what);
  }
}

using Bytes = std::vector<uint8_t>;

Bytes encode(const Bytes& in) {
  Bytes out(antrum::cobs_max_encoded(in.size()));
  out.resize(antrum::cobs_encode(in.data(), in.size(), out.data(), out.size()));
  return out;
}

void check_cobs(const Bytes& in, const Bytes& expected, const char* what) {
  const Bytes enc = encode(in);
  check(enc == expected, what);
  Bytes dec(in.size() + 1);
  size_t n = 0;
  check(antrum::cobs_decode(enc.data(), enc.size(), dec.data(), dec.size(), &n) && n == in.size() &&
            memcmp(dec.data(), in.data(), n) == 0,
        what);
}

Bytes run(int from, int to) {
  Bytes b;
  for (int v = from; v <= to; ++v) b.push_back(static_cast<uint8_t>(v));
  return b;
}

Bytes cat(Bytes a, const Bytes& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

void test_crc_cobs() {
  const char* digits = "123456789";
  check(antrum::crc16_ccitt_false(reinterpret_cast<const uint8_t*>(digits), 9) == 0x29B1,
        "CRC-16/CCITT-FALSE check value 0x29B1");
  check_cobs({0x00}, {0x01, 0x01}, "cobs 00");
  check_cobs({0x00, 0x00}, {0x01, 0x01, 0x01}, "cobs 00 00");
  check_cobs({0x00, 0x11, 0x00}, {0x01, 0x02, 0x11, 0x01}, "cobs 00 11 00");
  check_cobs({0x11, 0x22, 0x00, 0x33}, {0x03, 0x11, 0x22, 0x02, 0x33}, "cobs 11 22 00 33");
  check_cobs({0x11, 0x22, 0x33, 0x44}, {0x05, 0x11, 0x22, 0x33, 0x44}, "cobs 11 22 33 44");
  check_cobs({0x11, 0x00, 0x00, 0x00}, {0x02, 0x11, 0x01, 0x01, 0x01}, "cobs 11 00 00 00");
  check_cobs(run(1, 254), cat({0xFF}, run(1, 254)), "cobs 01..FE");
  check_cobs(cat({0x00}, run(1, 254)), cat({0x01, 0xFF}, run(1, 254)), "cobs 00 01..FE");
  check_cobs(run(1, 255), cat(cat({0xFF}, run(1, 254)), {0x02, 0xFF}), "cobs 01..FF");
  check_cobs(cat(run(2, 255), {0x00}), cat(cat({0xFF}, run(2, 255)), {0x01, 0x01}),
             "cobs 02..FF 00");
  check_cobs(cat(run(3, 255), {0x00, 0x01}), cat(cat({0xFE}, run(3, 255)), {0x02, 0x01}),
             "cobs 03..FF 00 01");
  const uint8_t bad[] = {0x05, 0x11, 0x22};
  uint8_t out[8];
  size_t n = 0;
  check(!antrum::cobs_decode(bad, sizeof bad, out, sizeof out, &n), "cobs rejects a short block");
}

struct FakeClock final : antrum::Clock {
  uint32_t us = 1000;
  uint32_t micros() override { return us; }
};

struct FakePort final : antrum::SerialPort {
  Bytes bytes;
  size_t writable() override { return 1024; }
  void write(const uint8_t* d, size_t n) override { bytes.insert(bytes.end(), d, d + n); }
  // Frames written so far, decoded; clears the buffer.
  std::vector<Bytes> frames() {
    std::vector<Bytes> out;
    Bytes chunk;
    for (uint8_t b : bytes) {
      if (b != 0) {
        chunk.push_back(b);
        continue;
      }
      uint8_t scratch[antrum::kMaxRawFrame];
      antrum::FrameView f;
      if (antrum::parse_frame(chunk.data(), chunk.size(), scratch, sizeof scratch, &f)) {
        Bytes m = {f.type};
        m.insert(m.end(), f.payload, f.payload + f.payload_len);
        out.push_back(m);
      } else {
        out.push_back({0x00});  // marks an undecodable frame
      }
      chunk.clear();
    }
    bytes.clear();
    return out;
  }
};

struct FakeSensors final : antrum::SensorBus {
  antrum::SensorSample s = {};
  int failing = -1;  // the bellow whose sensor does not answer, -1: none
  int read(antrum::SensorSample* out) override {
    *out = s;
    return failing;
  }
};

struct FakeValves final : antrum::Valves {
  int16_t set[antrum::kMaxBellows] = {};
  int vents = 0;
  void set_pressure(uint8_t b, int16_t c) override { set[b] = c; }
  void vent_all() override {
    ++vents;
    memset(set, 0, sizeof set);
  }
};

void host_send(antrum::Device* d, uint8_t version, uint8_t type, const Bytes& payload) {
  uint8_t wire[antrum::kMaxWireFrame];
  const size_t n = antrum::encode_frame(version, type, 7, payload.data(), payload.size(), wire,
                                        sizeof wire);
  d->on_bytes(wire, n);
}

Bytes command_payload(const int16_t (&counts)[5]) {
  Bytes p = {5};
  for (int16_t c : counts) {
    p.push_back(static_cast<uint8_t>(c & 0xFF));
    p.push_back(static_cast<uint8_t>((static_cast<uint16_t>(c) >> 8) & 0xFF));
  }
  return p;
}

int count_type(const std::vector<Bytes>& frames, uint8_t type) {
  int n = 0;
  for (const Bytes& f : frames) n += f[0] == type ? 1 : 0;
  return n;
}

void advance(antrum::Device* d, FakeClock* c, uint32_t ms) {
  for (uint32_t i = 0; i < ms; ++i) {
    c->us += 1000;
    d->tick();
  }
}

void test_device() {
  FakeClock clock;
  FakePort port;
  FakeSensors sensors;
  FakeValves valves;
  antrum::DeviceConfig cfg;
  for (int i = 0; i < 5; ++i) cfg.cal[i] = {1e-6f, 0, 1e-3f, 0, 10.0f, 0};
  antrum::Device dev(cfg, clock, port, sensors, valves);
  dev.begin();
  const uint8_t v = antrum::kProtocolVersion;

  host_send(&dev, v, antrum::kCommand, command_payload({100, 100, 100, 100, 100}));
  check(valves.set[0] == 0 && dev.bad_frames() == 1, "COMMAND before HELLO_REQUEST is ignored");

  host_send(&dev, static_cast<uint8_t>(v + 1), antrum::kHelloRequest, {});
  std::vector<Bytes> f = port.frames();
  check(f.size() == 1 && f[0][0] == antrum::kHello && f[0][4] == v,
        "HELLO_REQUEST of another version still gets our HELLO");

  advance(&dev, &clock, 1000);
  f = port.frames();
  const int n_sensors = count_type(f, antrum::kSensors);
  check(n_sensors >= 199 && n_sensors <= 201, "SENSORS streamed at 200 Hz");
  uint8_t last_flags = 0;
  for (const Bytes& m : f) last_flags = m[0] == antrum::kSensors ? m[5] : last_flags;
  check(last_flags & antrum::kFlagVented, "SENSORS says vented before any COMMAND");
  check(count_type(f, antrum::kFault) == 1, "the rejected COMMAND is reported once as BAD_FRAME");

  host_send(&dev, v, antrum::kCommand, command_payload({100, -9000, 20000, 0, 50}));
  check(valves.set[0] == 100 && valves.set[1] == -8000 && valves.set[2] == 15000,
        "COMMAND clamped to -80..150 kPa");
  f = port.frames();
  check(count_type(f, antrum::kFault) == 1 && f[0][1] == antrum::kFaultPressureClamped &&
            f[0][2] == 1,
        "clamping reports FAULT(PRESSURE_CLAMPED, bellow 1)");

  advance(&dev, &clock, 240);
  host_send(&dev, v, antrum::kHeartbeat, {});
  advance(&dev, &clock, 250);
  check(!dev.vented() && count_type(port.frames(), antrum::kFault) == 0,
        "HEARTBEAT keeps the watchdog quiet for 250 ms");
  advance(&dev, &clock, 1);
  f = port.frames();
  bool watchdog_fault = false;
  for (const Bytes& m : f) watchdog_fault |= m[0] == antrum::kFault && m[1] == 1 && m[3] == 251;
  check(dev.vented() && valves.set[0] == 0 && watchdog_fault,
        "watchdog vents 251 ms after the last HEARTBEAT and reports FAULT(WATCHDOG, 251 ms)");

  host_send(&dev, v, antrum::kCommand, command_payload({100, 100, 100, 100, 100}));
  sensors.s.force[3] = 7000;  // 7 N > 6 N limit
  advance(&dev, &clock, 10);
  f = port.frames();
  bool force_fault = false;
  for (const Bytes& m : f) force_fault |= m[0] == antrum::kFault && m[1] == 2 && m[2] == 3;
  check(force_fault && dev.vented(), "force above the limit vents and names bellow 3");

  sensors.s.force[3] = 0;
  sensors.failing = 2;
  host_send(&dev, v, antrum::kCommand, command_payload({100, 100, 100, 100, 100}));
  advance(&dev, &clock, 5);
  f = port.frames();
  check(dev.vented() && count_type(f, antrum::kFault) == 1 && f.back()[1] == 5 && f.back()[2] == 2,
        "a sensor that stops answering vents and names bellow 2 once");
  host_send(&dev, v, antrum::kCommand, command_payload({100, 100, 100, 100, 100}));
  advance(&dev, &clock, 5);
  check(dev.vented() && count_type(port.frames(), antrum::kFault) == 0,
        "a COMMAND while it still fails is vented again at the next sweep, no second FAULT");
  sensors.failing = -1;
  host_send(&dev, v, antrum::kCommand, command_payload({100, 100, 100, 100, 100}));
  advance(&dev, &clock, 10);
  check(!dev.vented() && valves.set[0] == 100, "once it answers again a COMMAND holds");

  const uint8_t junk[] = {0x05, 0x11, 0x00};
  const uint32_t before = dev.bad_frames();
  dev.on_bytes(junk, sizeof junk);
  check(dev.bad_frames() == before + 1, "a corrupt frame is counted");
}

}  // namespace

int run_self_test() {
  test_crc_cobs();
  test_device();
  printf("self-test: %d checks, %d failed\n", g_checks, g_failures);
  return g_failures == 0 ? 0 : 1;
}

}  // namespace emu
