// The simulated ATmega2560: simavr's core loaded with the unmodified .elf of `make firmware-avr`,
// its SRAM painted before the reset vector runs, resets reported with their cause, and the
// fault a harness can inject into the CPU itself (a hang with interrupts off).
#pragma once
#include <stdint.h>

#include <string>

#include "events.h"

struct avr_t;
struct avr_io_t;

namespace hil {

struct StackReport {
  int static_bytes;  // .data + .bss
  int stack_bytes;   // RAMEND down to the deepest byte no longer holding the paint
  int free_bytes;    // never touched between the end of .bss (or the heap) and the stack
  int sram_bytes;
};

class Mcu {
 public:
  static constexpr uint8_t kPaint = 0xC5;

  Mcu() = default;
  ~Mcu();
  Mcu(const Mcu&) = delete;
  Mcu& operator=(const Mcu&) = delete;

  // Loads `elf` into a fresh ATmega2560 at f_cpu_hz; false with a message in *err.
  bool load(const char* elf, uint32_t f_cpu_hz, std::string* err);
  void attach_events(const Events* events) { events_ = events; }

  avr_t* avr() const { return avr_; }
  SimClock clock() const;

  // Address of an ELF symbol as the linker gave it (data symbols carry 0x800000); false if absent.
  bool symbol(const char* name, uint32_t* addr) const;
  avr_io_t* io_module(const char* kind) const;  // simavr's peripheral by its kind ("twi", ...)
  avr_io_t* uart(char name) const;              // UART0 is '0'

  // Executes instructions until the cycle counter reaches `target`; false if the core stopped
  // (crashed, or asleep with interrupts off): it cannot continue.
  bool run_to(uint64_t target);
  // The CPU jumps into avr-libc's _exit (cli; rjmp .): a stuck loop that no interrupt leaves.
  bool hang();
  StackReport stack_report() const;
  int resets() const { return resets_; }

 private:
  static void on_reset(avr_t* avr);

  avr_t* avr_ = nullptr;
  void (*core_reset_)(avr_t*) = nullptr;
  const Events* events_ = nullptr;
  uint32_t f_hz_ = 0;
  void* firmware_ = nullptr;  // elf_firmware_t, kept for its symbols
  int resets_ = 0;
};

}  // namespace hil
