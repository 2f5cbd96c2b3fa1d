#include "pty.h"

#include <fcntl.h>
#include <stdlib.h>
#include <termios.h>
#include <unistd.h>

namespace hostrun {

Pty::~Pty() {
  if (slave_ >= 0) close(slave_);
  if (master_ >= 0) close(master_);
}

bool Pty::open(int spare, std::string* err) {
  // Linux hands out the lowest free pty number, so a pty another process has just closed comes
  // back at once, and a host still reconnecting to that path (a SerialRig whose board died)
  // would join this line. Taking `spare` first and giving them back skips that many.
  int taken[8];
  const int n_spare = spare < 0 ? 0 : (spare > 8 ? 8 : spare);
  for (int i = 0; i < n_spare; ++i) taken[i] = posix_openpt(O_RDWR | O_NOCTTY);
  master_ = posix_openpt(O_RDWR | O_NOCTTY);
  for (int i = 0; i < n_spare; ++i) {
    if (taken[i] >= 0) close(taken[i]);
  }
  if (master_ < 0 || grantpt(master_) != 0 || unlockpt(master_) != 0) {
    *err = "posix_openpt/grantpt/unlockpt failed";
    return false;
  }
  const char* name = ptsname(master_);
  if (name == nullptr) {
    *err = "ptsname failed";
    return false;
  }
  path_ = name;
  slave_ = ::open(name, O_RDWR | O_NOCTTY | O_NONBLOCK);
  if (slave_ < 0) {
    *err = "cannot open the pty slave";
    return false;
  }
  termios tio;
  if (tcgetattr(slave_, &tio) != 0) {
    *err = "tcgetattr failed";
    return false;
  }
  cfmakeraw(&tio);
  tcsetattr(slave_, TCSANOW, &tio);
  fcntl(master_, F_SETFL, fcntl(master_, F_GETFL) | O_NONBLOCK);
  return true;
}

}  // namespace hostrun
