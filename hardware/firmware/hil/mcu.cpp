#include "mcu.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <avr_extint.h>
#include <avr_uart.h>
#include <avr_watchdog.h>
#include <sim_avr.h>
#include <sim_elf.h>

#include "m2560.h"

namespace hil {

namespace {

constexpr uint32_t kDataSymbolBase = 0x800000;  // avr-ld's offset of the data space

// simavr's reset hook has no parameter: which Mcu an avr_t belongs to (at most a few a process).
struct Owner {
  avr_t* avr;
  Mcu* mcu;
};
Owner g_owners[4];

Mcu* owner_of(avr_t* avr) {
  for (const Owner& o : g_owners) {
    if (o.avr == avr) return o.mcu;
  }
  return nullptr;
}

void set_owner(avr_t* avr, Mcu* mcu) {
  for (Owner& o : g_owners) {
    if (o.avr == avr) o = {nullptr, nullptr};
  }
  if (mcu == nullptr) return;
  for (Owner& o : g_owners) {
    if (o.avr == nullptr) {
      o = {avr, mcu};
      return;
    }
  }
}

// simavr's log goes to stderr: stdout carries only the pty path. Its "Loaded ..." chatter and
// the firmware's console output are dropped, and so are its warnings: simavr 1.6 warns on every
// OCR write of a phase-correct 16-bit timer (it models none of their PWM; valves.cpp reads the
// registers instead). Errors are kept.
void log_to_stderr(avr_t*, const int level, const char* fmt, va_list ap) {
  if (level != LOG_ERROR) return;
  fputs("simavr: ", stderr);
  vfprintf(stderr, fmt, ap);
}

// The firmware busy-loops and never sleeps; if it ever did, the pacer (not simavr's usleep)
// keeps simulated time in step with the wall clock.
void sleep_without_waiting(avr_t*, avr_cycle_count_t) {}

}  // namespace

bool Mcu::load(const char* elf, uint32_t f_cpu_hz, std::string* err) {
  avr_global_logger_set(log_to_stderr);
  auto* fw = static_cast<elf_firmware_t*>(calloc(1, sizeof(elf_firmware_t)));
  firmware_ = fw;
  if (elf_read_firmware(elf, fw) != 0) {
    *err = std::string("cannot read the firmware ELF ") + elf;
    return false;
  }
  avr_ = avr_make_mcu_by_name("atmega2560");
  if (avr_ == nullptr || avr_init(avr_) != 0) {
    *err = "simavr has no atmega2560 core";
    return false;
  }
  avr_load_firmware(avr_, fw);
  f_hz_ = f_cpu_hz;
  avr_->frequency = f_cpu_hz;  // the ELF carries no .mmcu section: the board's crystal
  avr_->sleep = sleep_without_waiting;
  // simavr polls a low INT4..7 pin every cycle while its sense control is "low level" (the
  // reset default), even with the interrupt masked; inflate pins 2 and 3 are INT4/INT5 and sit
  // low whenever vented, which slowed the simulation fivefold. EIMSK stays 0 in this firmware,
  // so no interrupt is lost; the pins still read and drive as before.
  for (uint8_t i = 0; i < 8; ++i) avr_extint_set_strict_lvl_trig(avr_, i, 0);
  // No console echo of UART bytes and no usleep when the firmware polls UCSR0A.
  uint32_t uart_flags = 0;
  avr_ioctl(avr_, AVR_IOCTL_UART_SET_FLAGS('0'), &uart_flags);
  // Paint the SRAM now, before the reset vector runs: what the stack ever overwrites shows.
  memset(avr_->data + RAMSTART, kPaint, RAMEND + 1 - RAMSTART);
  core_reset_ = avr_->reset;
  avr_->reset = on_reset;
  set_owner(avr_, this);
  return true;
}

Mcu::~Mcu() {
  auto* fw = static_cast<elf_firmware_t*>(firmware_);
  if (fw != nullptr) {
    for (uint32_t i = 0; i < fw->symbolcount; ++i) free(fw->symbol[i]);
    free(fw->symbol);
    free(fw->flash);
    free(fw->eeprom);
    free(fw);
  }
  if (avr_ == nullptr) return;
  set_owner(avr_, nullptr);
  avr_terminate(avr_);
  free(avr_);
}

SimClock Mcu::clock() const { return SimClock{&avr_->cycle, static_cast<double>(f_hz_)}; }

bool Mcu::symbol(const char* name, uint32_t* addr) const {
  const auto* fw = static_cast<const elf_firmware_t*>(firmware_);
  for (uint32_t i = 0; i < fw->symbolcount; ++i) {
    if (strcmp(fw->symbol[i]->symbol, name) == 0) {
      *addr = fw->symbol[i]->addr;
      return true;
    }
  }
  return false;
}

avr_io_t* Mcu::io_module(const char* kind) const {
  for (avr_io_t* io = avr_->io_port; io != nullptr; io = io->next) {
    if (strcmp(io->kind, kind) == 0) return io;
  }
  return nullptr;
}

avr_io_t* Mcu::uart(char name) const {
  for (avr_io_t* io = avr_->io_port; io != nullptr; io = io->next) {
    if (strcmp(io->kind, "uart") == 0 && reinterpret_cast<avr_uart_t*>(io)->name == name) return io;
  }
  return nullptr;
}

bool Mcu::run_to(uint64_t target) {
  while (avr_->cycle < target) {
    const int state = avr_run(avr_);
    if (state == cpu_Done || state == cpu_Crashed) return false;
  }
  return true;
}

bool Mcu::hang() {
  uint32_t exit_addr = 0;
  if (!symbol("_exit", &exit_addr)) return false;
  avr_->pc = exit_addr;
  return true;
}

void Mcu::on_reset(avr_t* avr) {
  Mcu* self = owner_of(avr);
  self->core_reset_(avr);
  ++self->resets_;
  // simavr sets WDRF in MCUSR after this hook; its own flag says whether the watchdog fired.
  auto* wdt = reinterpret_cast<avr_watchdog_t*>(self->io_module("watchdog"));
  const bool by_watchdog = wdt != nullptr && wdt->reset_context.wdrf;
  if (self->events_ != nullptr) {
    self->events_->emit("avr_reset", kNoBellow, self->resets_,
                        by_watchdog ? "cause=watchdog" : "cause=other");
  }
}

StackReport Mcu::stack_report() const {
  uint32_t bss_end = 0, data_start = 0, brkval = 0;
  symbol("__bss_end", &bss_end);
  symbol("__data_start", &data_start);
  bss_end -= kDataSymbolBase;
  data_start -= kDataSymbolBase;
  uint32_t heap_top = bss_end;
  if (symbol("__brkval", &brkval)) {  // malloc linked in: the heap grows up from __heap_start
    brkval -= kDataSymbolBase;
    const uint32_t top = avr_->data[brkval] | (avr_->data[brkval + 1] << 8);
    if (top > heap_top) heap_top = top;
  }
  uint32_t lowest = heap_top;
  while (lowest <= RAMEND && avr_->data[lowest] == kPaint) ++lowest;
  StackReport r;
  r.sram_bytes = RAMEND + 1 - RAMSTART;
  r.static_bytes = static_cast<int>(bss_end - data_start);
  r.stack_bytes = static_cast<int>(RAMEND + 1 - lowest);
  r.free_bytes = static_cast<int>(lowest - heap_top);
  return r;
}

}  // namespace hil
