// The skeleton both host programs' main() share: stop on SIGTERM, SIGINT or SIGHUP (and with
// the process that started them), the pty path as the first stdout line (what
// hardware/firmware/host/launcher.py waits for), then one pass after another until a stop.
#pragma once
#include <stdio.h>

#include <functional>
#include <string>

namespace hostrun {

// SIGTERM, SIGINT and SIGHUP request a stop; SIGPIPE is ignored; on Linux the process gets a
// SIGTERM when its parent dies (a test runner killed hard leaves no orphan).
void install_signals();
bool stop_requested();

// Opens `line` (its open(std::string* path, std::string* err)) and prints its path as the first
// stdout line; on failure prints "program: why" to stderr and returns false (main returns 1).
template <class Line>
bool open_and_announce(const char* program, Line* line) {
  std::string path, err;
  if (!line->open(&path, &err)) {
    fprintf(stderr, "%s: %s\n", program, err.c_str());
    return false;
  }
  printf("%s\n", path.c_str());
  fflush(stdout);
  return true;
}

// Returned by a pass to go on.
constexpr int kContinue = -1;

// Runs pass() until a stop is requested (returns 0) or a pass returns an exit status >= 0.
int run_until_stopped(const std::function<int()>& pass);

}  // namespace hostrun
