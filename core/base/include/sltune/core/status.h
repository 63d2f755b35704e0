// Error convention of core: functions that can fail on user input return
// Status or StatusOr<T>; they never throw for bad input and never abort.
// Messages name the offending field and its allowed range. Reading the value
// of a StatusOr that holds an error is a bug of the caller: it aborts with the
// status's message in every build type (not undefined behaviour in Release).
#pragma once

#include <cassert>
#include <optional>
#include <string>
#include <utility>

#include "sltune/core/format_number.h"  // FormatNumber, the messages' number format

namespace sltune::core {

enum class StatusCode {
  kOk = 0,
  kInvalidArgument,
  kOutOfRange,
  kFailedPrecondition,
  kNotFound,
  kInternal,
  kResourceExhausted,  // the disk is full (ENOSPC, EDQUOT)
};

const char* StatusCodeName(StatusCode code);

class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(StatusCode code, std::string message) : code_(code), message_(std::move(message)) {}

  static Status Ok() { return {}; }
  bool ok() const { return code_ == StatusCode::kOk; }
  StatusCode code() const { return code_; }
  const std::string& message() const { return message_; }
  // "INVALID_ARGUMENT: tau must be in (0, 1e6], got -1"
  std::string ToString() const;

 private:
  StatusCode code_ = StatusCode::kOk;
  std::string message_;
};

Status InvalidArgument(std::string message);
Status OutOfRange(std::string message);
Status FailedPrecondition(std::string message);
Status NotFound(std::string message);
Status Internal(std::string message);
Status ResourceExhausted(std::string message);

namespace internal {
// Prints "StatusOr has no value: CODE: message" to stderr and aborts: out of
// line, so that every value() stays a compare and a branch.
[[noreturn]] void AbortOnMissingValue(const Status& status);
}  // namespace internal

// A value or the Status explaining why there is none.
template <typename T>
class [[nodiscard]] StatusOr {
 public:
  StatusOr(T value) : value_(std::move(value)) {}         // NOLINT: implicit by design
  StatusOr(Status status) : status_(std::move(status)) {  // NOLINT: implicit by design
    assert(!status_.ok() && "StatusOr built from an OK status has no value");
    if (status_.ok()) status_ = Internal("StatusOr constructed from OK status without a value");
  }

  bool ok() const { return value_.has_value(); }
  const Status& status() const { return status_; }
  // Each aborts with status()'s message when !ok().
  T& value() & { return CheckedValue(); }
  const T& value() const& { return CheckedValue(); }
  T&& value() && { return std::move(CheckedValue()); }
  T* operator->() { return &CheckedValue(); }
  const T* operator->() const { return &CheckedValue(); }
  T& operator*() & { return CheckedValue(); }
  const T& operator*() const& { return CheckedValue(); }

 private:
  T& CheckedValue() {
    if (!value_.has_value()) [[unlikely]]
      internal::AbortOnMissingValue(status_);
    return *value_;
  }
  const T& CheckedValue() const {
    if (!value_.has_value()) [[unlikely]]
      internal::AbortOnMissingValue(status_);
    return *value_;
  }

  Status status_;
  std::optional<T> value_;
};

}  // namespace sltune::core

#define SLTUNE_RETURN_IF_ERROR(expr)                 \
  do {                                               \
    ::sltune::core::Status sltune_status_ = (expr);  \
    if (!sltune_status_.ok()) return sltune_status_; \
  } while (0)
