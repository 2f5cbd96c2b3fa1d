// The serial line of both host programs (antrum-emulator, antrum-hil): a pseudo-terminal in raw
// mode whose slave path the host opens. The master end is ours, non-blocking.
#pragma once
#include <string>

namespace hostrun {

class Pty {
 public:
  Pty() = default;
  ~Pty();
  Pty(const Pty&) = delete;
  Pty& operator=(const Pty&) = delete;

  // Creates the pty, raw before any byte is written (a cooked pty would echo our own frames
  // back to us), and holds its slave open: the pty survives the host closing and reopening it,
  // and the host's termios stay readable. With `spare` > 0 that many ptys are taken and given
  // back first, so this one is not the lowest free number (see pty.cpp). Returns false with a
  // message in *err.
  bool open(int spare, std::string* err);

  int master_fd() const { return master_; }
  int slave_fd() const { return slave_; }
  const std::string& path() const { return path_; }

 private:
  int master_ = -1;
  int slave_ = -1;
  std::string path_;
};

}  // namespace hostrun
