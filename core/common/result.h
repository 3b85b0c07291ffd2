// Result<T>: the return type of operations that can fail for reasons the
// user can act on (bad input, a missing file, a rejected reply). Programmer
// errors are checks that abort instead.
#ifndef ARO_CORE_COMMON_RESULT_H_
#define ARO_CORE_COMMON_RESULT_H_

#include <cstdlib>
#include <cstdio>
#include <optional>
#include <string>
#include <utility>

namespace aro {

// What kind of failure an error is, for callers that act differently on
// some (the loop retries an unusable LLM reply but ends the run when the
// provider is unreachable). Messages are for people; codes are for code.
enum class ErrorCode {
  kUnknown,
  kInvalidInput,   // bad input the user can fix (flag, file, task sentence)
  kUnusableReply,  // an LLM reply without usable content, even after a follow-up
  kUnavailable,    // a service (LLM endpoint) could not be reached or refused
  kCancelled,      // stopped on request
  kBusy,           // someone else holds the resource (a run's lock)
};

struct Error {
  std::string message;
  ErrorCode code = ErrorCode::kUnknown;
};

inline Error MakeError(std::string message, ErrorCode code = ErrorCode::kUnknown) {
  return Error{std::move(message), code};
}

template <typename T>
class [[nodiscard]] Result {
 public:
  Result(T value) : value_(std::move(value)) {}  // NOLINT: implicit by design
  Result(Error error) : error_(std::move(error.message)), code_(error.code) {}  // NOLINT

  bool ok() const { return value_.has_value(); }
  explicit operator bool() const { return ok(); }
  const std::string& error() const { return error_; }
  ErrorCode code() const { return code_; }

  T& value() & {
    Check();
    return *value_;
  }
  const T& value() const& {
    Check();
    return *value_;
  }
  T&& value() && {
    Check();
    return std::move(*value_);
  }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() { return value(); }
  const T& operator*() const { return value(); }

 private:
  void Check() const {
    if (!value_) {
      std::fprintf(stderr, "aro: Result::value() on an error: %s\n", error_.c_str());
      std::abort();
    }
  }
  std::optional<T> value_;
  std::string error_;
  ErrorCode code_ = ErrorCode::kUnknown;
};

// Status: a Result without a value.
class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(Error error) : error_(std::move(error.message)), code_(error.code), ok_(false) {}  // NOLINT
  static Status Ok() { return Status(); }
  bool ok() const { return ok_; }
  explicit operator bool() const { return ok_; }
  const std::string& error() const { return error_; }
  ErrorCode code() const { return code_; }

 private:
  std::string error_;
  ErrorCode code_ = ErrorCode::kUnknown;
  bool ok_ = true;
};

}  // namespace aro

#endif  // ARO_CORE_COMMON_RESULT_H_
