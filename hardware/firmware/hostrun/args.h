// The command line of both host programs: "--flag" and "--name value" pairs, --help / -h, and
// the same errors (exit status 2 from main): "PROGRAM: bad option or value: ARG" and the
// usage, or "PROGRAM: WHY" when the options are valid one by one but not together.
#pragma once
#include <functional>

namespace hostrun {

struct CommandLine {
  const char* program;  // prefixes every error: "antrum-emulator", "antrum-hil"
  void (*usage)();      // to stderr: after a bad option, and for --help / -h (then exit(0))
  // A flag without a value: true if `name` is one (and was applied).
  std::function<bool(const char* name)> flag;
  // "--name value": false if `name` is not an option or `value` is invalid for it.
  std::function<bool(const char* name, const char* value)> value;
  // After every argument: nullptr, or why the options are invalid together.
  std::function<const char*()> validate;
};

// Applies argv[1..] through `cl`; on an error prints it (and the usage) to stderr and returns
// false.
bool parse_command_line(int argc, char** argv, const CommandLine& cl);

// The whole of `s` as a number.
bool parse_double(const char* s, double* out);
// "X[,X...]": at most max_n numbers into out, their count in *n; false if empty or malformed.
bool parse_list(const char* s, double* out, int max_n, int* n);
inline bool in_range(double v, double lo, double hi) { return v >= lo && v <= hi; }

}  // namespace hostrun
