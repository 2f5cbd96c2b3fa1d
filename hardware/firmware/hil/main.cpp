// antrum-hil: the Mega 2560 firmware, unmodified, on simavr at 16 MHz. UART0 is bridged to a
// pseudo-terminal (its path is the first stdout line, as antrum-emulator does), the I2C bus
// carries the board's mux and sensors, the valve pins drive the emulator's bellow plant, and
// simulated time is kept in step with wall time. Events go to stderr (events.h).
#include <stdio.h>

#include <string>

#include <avr_twi.h>
#include <avr_uart.h>
#include <sim_avr.h>

#include "bench.h"
#include "calibration_probe.h"
#include "events.h"
#include "frames.h"
#include "hostrun/program.h"
#include "i2c_bus.h"
#include "mcu.h"
#include "options.h"
#include "pacer.h"
#include "probes.h"
#include "twi_timing.h"
#include "uart_bridge.h"
#include "valves.h"

namespace {

struct Board {
  hil::Mcu* mcu;
  hil::Bench* bench;
  hil::UartBridge* uart;
  hil::Pacer* pacer;
  const double* first_hello_s;
};

// One plant step at a time: the AVR runs its cycles, then the bench (valves, plant, sensors)
// and the line catch up, then the pacer waits for the wall clock; wall time it drops (the
// harness was not scheduled) the plant still lives through. Returns the exit status.
int run(const hil::Options& o, const Board& b, const hil::Events& events) {
  const hil::SimClock clock = b.mcu->clock();
  const double h_s = 1.0 / o.plant_rate_hz;
  const uint64_t step = clock.cycles(h_s);
  bool hung = false;
  return hostrun::run_until_stopped([&] {
    if (!b.mcu->run_to(clock.now() + step)) {
      events.emit("avr_stopped", hil::kNoBellow, 0, "why=crashed-or-asleep-with-interrupts-off");
      return 4;
    }
    const double t_s = clock.t_s();
    b.bench->step(t_s, h_s);
    b.uart->service();
    if (!hung && o.hang_after_s >= 0.0 && *b.first_hello_s >= 0.0 &&
        t_s >= *b.first_hello_s + o.hang_after_s) {
      hung = b.mcu->hang();
      events.emit("hang_injected", hil::kNoBellow, hung ? 1 : 0);
    }
    const double dropped_s = b.pacer->pace(t_s);
    if (dropped_s > 0.0) b.bench->coast(dropped_s, h_s);
    return hostrun::kContinue;
  });
}

void report(const hil::Mcu& mcu, const hil::FrameSnooper& up, const hil::FrameSnooper& down,
            const hil::UartBridge& uart, const hil::TwiTiming& twi, const hil::Pacer& pacer,
            const hil::Probes& probes, const hil::Events& events) {
  const hil::FrameCounts& u = up.counts();
  const hil::FrameCounts& d = down.counts();
  events.emitf("summary", hil::kNoBellow, u.sensors,
               "device_frames=%ld device_bad=%ld sensors=%ld faults=%ld hellos=%ld "
               "host_frames=%ld host_bad=%ld bytes_to_host=%ld bytes_to_avr=%ld "
               "bytes_before_host=%ld garbled_to_host=%ld garbled_to_avr=%ld "
               "twi_stalled_starts=%llu resets=%d",
               u.ok, u.bad, u.sensors, u.faults, u.hellos, d.ok, d.bad, uart.bytes_to_host(),
               uart.bytes_to_avr(), uart.bytes_before_host(), uart.garbled_to_host(),
               uart.garbled_to_avr(),
               static_cast<unsigned long long>(twi.stalled_starts()), mcu.resets());
  pacer.report();
  const hil::StackReport s = mcu.stack_report();
  events.emitf("stack", hil::kNoBellow, s.stack_bytes,
               "static_bytes=%d stack_bytes=%d free_bytes=%d sram_bytes=%d", s.static_bytes,
               s.stack_bytes, s.free_bytes, s.sram_bytes);
  if (probes.marks() > 0) probes.report();
}

// The board around the loaded MCU, its pty announced on stdout, run until a signal.
int serve(const hil::Options& o, hil::Mcu* mcu, hil::BoardCalibration* cal) {
  avr_t* avr = mcu->avr();
  const hil::Events events(mcu->clock());
  mcu->attach_events(&events);
  double first_hello_s = -1.0;
  hil::FrameSnooper up(hil::FrameSnooper::Side::kFromDevice, events, cal, &first_hello_s);
  hil::FrameSnooper down(hil::FrameSnooper::Side::kFromHost, events, cal, &first_hello_s);
  hil::I2cBus bus(avr, events, &first_hello_s);
  for (int i = 0; i < o.n_faults; ++i) bus.add_fault(o.faults[i]);
  hil::TwiTiming twi(avr, reinterpret_cast<avr_twi_t*>(mcu->io_module("twi")), events, bus);
  hil::UartBridge uart(avr, reinterpret_cast<avr_uart_t*>(mcu->uart('0')), events, &up, &down,
                       o.host_baud, o.seed);
  hil::ValvePins valves(avr, events, o.log_pins);
  hil::Probes probes(avr, events, &first_hello_s, o.budget_after_s);
  hil::Bench bench(o, *cal, &valves, &bus);
  if (!hostrun::open_and_announce("antrum-hil", &uart)) return 1;
  events.emitf("boot", hil::kNoBellow, static_cast<long>(avr->frequency), "elf=%s stream_hz=%d",
               o.elf.c_str(), cal->stream_hz);
  hil::Pacer pacer(events);
  const int status = run(o, Board{mcu, &bench, &uart, &pacer, &first_hello_s}, events);
  report(*mcu, up, down, uart, twi, pacer, probes, events);
  events.emit("exit", hil::kNoBellow, status);
  return status;
}

}  // namespace

int main(int argc, char** argv) {
  hil::Options o;
  if (!hil::parse_options(argc, argv, &o)) return 2;
  hostrun::install_signals();
  const uint32_t f_hz = static_cast<uint32_t>(o.f_cpu_hz);
  std::string err;
  hil::BoardCalibration cal;
  hil::Mcu mcu;
  if (!hil::read_board_calibration(o.elf.c_str(), f_hz, &cal, &err) ||
      !mcu.load(o.elf.c_str(), f_hz, &err)) {
    fprintf(stderr, "antrum-hil: %s\n", err.c_str());
    return 1;
  }
  return serve(o, &mcu, &cal);
}
