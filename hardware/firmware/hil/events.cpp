#include "events.h"

#include <stdarg.h>
#include <stdio.h>

namespace hil {

void Events::emit(const char* name, int bellow, long value, const char* extra) const {
  if (quiet_) return;
  fprintf(stderr, "event %s bellow=%d value=%ld t_s=%.6f%s%s\n", name, bellow, value,
          clock_.t_s(), extra != nullptr ? " " : "", extra != nullptr ? extra : "");
  fflush(stderr);
}

void Events::emitf(const char* name, int bellow, long value, const char* fmt, ...) const {
  if (quiet_) return;
  char extra[512];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(extra, sizeof extra, fmt, ap);
  va_end(ap);
  emit(name, bellow, value, extra);
}

}  // namespace hil
