// Binary fields of the checkpoint streams (agent, replay buffer, trainer
// header): plain values in host byte order, vectors and strings prefixed by
// a uint64 count. One set of primitives, so a format reads as its fields.
// The Get functions return false on a short read or a count that does not
// fit; callers turn that into their own error.
#ifndef ARO_CORE_COMMON_BINARY_IO_H_
#define ARO_CORE_COMMON_BINARY_IO_H_

#include <cstddef>
#include <cstdint>
#include <istream>
#include <ostream>
#include <string>
#include <type_traits>
#include <vector>

namespace aro {

template <typename T>
void Put(std::ostream& out, const T& v) {
  static_assert(std::is_trivially_copyable_v<T>, "Put writes raw bytes");
  out.write(reinterpret_cast<const char*>(&v), sizeof(T));
}
template <typename T>
bool Get(std::istream& in, T* v) {
  static_assert(std::is_trivially_copyable_v<T>, "Get reads raw bytes");
  return static_cast<bool>(in.read(reinterpret_cast<char*>(v), sizeof(T)));
}

// `n` values with no count (the reader knows n from earlier fields)
template <typename T>
void PutArray(std::ostream& out, const T* p, size_t n) {
  static_assert(std::is_trivially_copyable_v<T>, "PutArray writes raw bytes");
  out.write(reinterpret_cast<const char*>(p), static_cast<std::streamsize>(sizeof(T) * n));
}
template <typename T>
bool GetArray(std::istream& in, T* p, size_t n) {
  static_assert(std::is_trivially_copyable_v<T>, "GetArray reads raw bytes");
  return static_cast<bool>(
      in.read(reinterpret_cast<char*>(p), static_cast<std::streamsize>(sizeof(T) * n)));
}

// a counted vector; Get requires the count to equal v->size() (the reader
// has already sized it from the dimensions)
template <typename T>
void PutVector(std::ostream& out, const std::vector<T>& v) {
  Put(out, static_cast<uint64_t>(v.size()));
  PutArray(out, v.data(), v.size());
}
template <typename T>
bool GetVector(std::istream& in, std::vector<T>* v) {
  uint64_t n = 0;
  if (!Get(in, &n) || n != v->size()) return false;
  return GetArray(in, v->data(), v->size());
}

inline void PutString(std::ostream& out, const std::string& s) {
  Put(out, static_cast<uint64_t>(s.size()));
  out.write(s.data(), static_cast<std::streamsize>(s.size()));
}
// refuses counts above max_size (a corrupt count must not allocate gigabytes)
inline bool GetString(std::istream& in, std::string* s, uint64_t max_size = 1u << 20) {
  uint64_t n = 0;
  if (!Get(in, &n) || n > max_size) return false;
  s->resize(n);
  return static_cast<bool>(in.read(s->data(), static_cast<std::streamsize>(n)));
}

}  // namespace aro

#endif  // ARO_CORE_COMMON_BINARY_IO_H_
