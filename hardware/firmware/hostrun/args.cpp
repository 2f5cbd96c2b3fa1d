#include "args.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

namespace hostrun {

bool parse_command_line(int argc, char** argv, const CommandLine& cl) {
  for (int i = 1; i < argc; ++i) {
    const char* a = argv[i];
    if (cl.flag(a)) continue;
    if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
      cl.usage();
      exit(0);
    }
    if (i + 1 < argc && cl.value(a, argv[i + 1])) {
      ++i;
      continue;
    }
    fprintf(stderr, "%s: bad option or value: %s\n", cl.program, a);
    cl.usage();
    return false;
  }
  const char* why = cl.validate();
  if (why != nullptr) {
    fprintf(stderr, "%s: %s\n", cl.program, why);
    return false;
  }
  return true;
}

bool parse_double(const char* s, double* out) {
  char* end = nullptr;
  *out = strtod(s, &end);
  return end != s && *end == '\0';
}

bool parse_list(const char* s, double* out, int max_n, int* n) {
  *n = 0;
  for (const char* p = s; *p != '\0';) {
    if (*n >= max_n) return false;
    char* end = nullptr;
    out[*n] = strtod(p, &end);
    if (end == p || (*end != ',' && *end != '\0')) return false;
    ++*n;
    p = *end == ',' ? end + 1 : end;
  }
  return *n > 0;
}

}  // namespace hostrun
