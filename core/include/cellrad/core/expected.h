#pragma once
// Errors as values at module borders. C++20 has no std::expected, so this is the small subset we
// need: a value or an Error that names the file, the line (0 when not applicable) and the fault.
#include <cellrad/core/check.h>

#include <string>
#include <utility>
#include <variant>

namespace cellrad {

enum class ErrorKind {
  BadInput,      // the user's file or options are wrong: CLI exit code 2
  SolverFailure, // the computation failed on valid input: CLI exit code 1
  Io,            // reading or writing failed: CLI exit code 2 for input, 1 for output
  OutOfMemory,   // the work needs more memory than the process may allocate: CLI exit code 1
};

struct Error {
  ErrorKind kind = ErrorKind::BadInput;
  std::string message;
  std::string file;  // empty when the error is not about a file
  int line = 0;      // 1-based source line, 0 when not applicable

  /// "file:line: message", the form compilers use, so editors can jump to it.
  [[nodiscard]] std::string to_string() const {
    std::string s;
    if (!file.empty()) {
      s += file;
      if (line > 0) {
        s += ':';
        s += std::to_string(line);
      }
      s += ": ";
    }
    return s + message;
  }
};

inline Error bad_input(std::string file, int line, std::string message) {
  return Error{ErrorKind::BadInput, std::move(message), std::move(file), line};
}

template <class T>
class [[nodiscard]] Expected {
 public:
  Expected(T value) : v_(std::move(value)) {}        // NOLINT: implicit by design
  Expected(Error error) : v_(std::move(error)) {}    // NOLINT: implicit by design

  [[nodiscard]] bool ok() const { return v_.index() == 0; }
  explicit operator bool() const { return ok(); }
  T& value() & { CELLRAD_DCHECK(ok()); return std::get<0>(v_); }
  const T& value() const& { CELLRAD_DCHECK(ok()); return std::get<0>(v_); }
  T&& value() && { CELLRAD_DCHECK(ok()); return std::get<0>(std::move(v_)); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  [[nodiscard]] const Error& error() const { CELLRAD_DCHECK(!ok()); return std::get<1>(v_); }

 private:
  std::variant<T, Error> v_;
};

/// Expected<void>: success or an Error.
class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(Error error) : error_(std::move(error)), ok_(false) {}  // NOLINT
  [[nodiscard]] bool ok() const { return ok_; }
  explicit operator bool() const { return ok_; }
  [[nodiscard]] const Error& error() const { return error_; }

 private:
  Error error_;
  bool ok_ = true;
};

}  // namespace cellrad
