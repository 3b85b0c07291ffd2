// Async-signal-safe text building for the signal handlers of sandboxed
// children (SIGSYS, SIGXCPU, timers): fixed buffers, no allocation, no
// locale, only write(2).
#ifndef ARO_CORE_CODEGEN_SIGNAL_SAFE_H_
#define ARO_CORE_CODEGEN_SIGNAL_SAFE_H_

#include <unistd.h>

#include <cstddef>

namespace aro::signal_safe {

// Appends `s` to buf[*len], truncating at `cap` and keeping a terminating 0.
inline void Append(char* buf, size_t* len, size_t cap, const char* s) {
  while (*s && *len + 1 < cap) buf[(*len)++] = *s++;
  buf[*len] = 0;
}

// Appends `v` in decimal.
inline void AppendInt(char* buf, size_t* len, size_t cap, long v) {
  char tmp[24];
  int k = 23;
  tmp[k] = 0;
  bool neg = v < 0;
  unsigned long u = neg ? static_cast<unsigned long>(-v) : static_cast<unsigned long>(v);
  do {
    tmp[--k] = static_cast<char>('0' + u % 10);
    u /= 10;
  } while (u && k > 1);
  if (neg) tmp[--k] = '-';
  Append(buf, len, cap, tmp + k);
}

// Writes all of s[0..n) unless the descriptor fails.
inline void WriteAll(int fd, const char* s, size_t n) {
  while (n > 0) {
    ssize_t w = write(fd, s, n);
    if (w <= 0) return;
    s += w;
    n -= static_cast<size_t>(w);
  }
}

}  // namespace aro::signal_safe

#endif  // ARO_CORE_CODEGEN_SIGNAL_SAFE_H_
