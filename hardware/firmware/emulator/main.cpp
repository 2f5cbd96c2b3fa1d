// antrum-emulator: the firmware core on the host, behind a pseudo-terminal, with the bellow plant
// integrated in real time. First stdout line: the pty slave path. Events go to stderr.
#include <poll.h>
#include <unistd.h>

#include "board.h"
#include "device.h"
#include "hostrun/program.h"
#include "options.h"
#include "plant.h"
#include "pty_port.h"
#include "selftest.h"

namespace {

bool in_outage(const emu::Options& o, const emu::StderrEvents& events, double now_s) {
  if (o.outage_after_s < 0.0 || events.first_hello_s() < 0.0) return false;
  const double since = now_s - events.first_hello_s() - o.outage_after_s;
  return since >= 0.0 && since < o.outage_for_s;
}

// A wake-up this late (the process was not scheduled) is reported as "late_wakeup" (ms), the
// limit past which the HIL harness's pacer drops time (hil/pacer.cpp).
constexpr double kLateWakeupS = 0.050;

// One pass a loop: plant to wall-clock time in fixed steps, line in, firmware tick, line out.
void run(const emu::Options& o, emu::PtyPort* port, emu::Plant* plant, emu::ProxSampler* prox,
         antrum::Device* device, const emu::MonotonicClock& clock, emu::StderrEvents* events) {
  const double h_s = 1.0 / o.plant_rate_hz;
  double plant_s = clock.seconds();
  bool outage = false;
  hostrun::run_until_stopped([&] {
    pollfd pfd = {port->master_fd(), static_cast<short>(port->wants_read() ? POLLIN : 0), 0};
    const timespec wait = {0, 500000};  // wake >= 2 kHz: the plant never lags by more than that
    ppoll(&pfd, 1, &wait, nullptr);
    if (pfd.revents & (POLLHUP | POLLERR)) usleep(1000);
    const double now_s = clock.seconds();
    // Late wake-ups are caught up step by step (4000 steps cost well under a millisecond);
    // only after a real stop (SIGSTOP, suspend) is the lost time skipped, not replayed.
    if (now_s - plant_s > 2.0) {
      events->on_event("plant_skip", antrum::kNoBellow, static_cast<int32_t>(1e3 * (now_s - plant_s)));
      plant_s = now_s - h_s;
    } else if (now_s - plant_s > kLateWakeupS) {
      // The plant catches up, but the firmware core did not run for that long, as no board's
      // loop() stalls: a run with these says more about the machine's load than the firmware.
      events->on_event("late_wakeup", antrum::kNoBellow, static_cast<int32_t>(1e3 * (now_s - plant_s)));
    }
    while (plant_s + h_s <= now_s) {
      plant->step(h_s);
      plant_s += h_s;
      prox->sense(plant_s);
    }
    const bool dead = in_outage(o, *events, now_s);
    if (dead != outage) events->on_event(dead ? "outage_begin" : "outage_end", antrum::kNoBellow, 0);
    outage = dead;
    port->set_outage(dead);
    port->pump_rx(now_s, device);
    device->tick();
    port->pump_tx(now_s);
    return hostrun::kContinue;
  });
}

}  // namespace

int main(int argc, char** argv) {
  emu::Options opts;
  if (!emu::parse_options(argc, argv, &opts)) return 2;
  if (opts.self_test) return emu::run_self_test();
  hostrun::install_signals();

  emu::PtyPort port(opts);
  if (!hostrun::open_and_announce("antrum-emulator", &port)) return 1;

  const antrum::DeviceConfig cfg = emu::make_config(opts);
  emu::Plant plant(emu::make_plant_params(opts), cfg.n_bellows);
  emu::MonotonicClock clock;
  emu::ProxSampler prox(plant, 1e-3 * opts.prox_period_ms);
  emu::PlantSensors sensors(plant, prox, cfg, opts);
  emu::PlantValves valves(&plant, cfg, opts.valve_pwm_steps);
  emu::StderrEvents events(clock, opts.log_commands);
  antrum::Device device(cfg, clock, port, sensors, valves, &events);
  device.begin();
  run(opts, &port, &plant, &prox, &device, clock, &events);
  events.on_event("exit", antrum::kNoBellow, 0);
  return 0;
}
