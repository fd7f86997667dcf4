#pragma once
/// @file
/// Error types of furrow. Bad input (NaN/Inf, non-positive-definite covariances, time going
/// backwards, malformed files) is rejected by throwing one of these; callers can catch
/// `furrow::Error` for all of them.

#include <stdexcept>
#include <string>

namespace furrow {

/// Base of every exception furrow throws on purpose.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A measurement, parameter or file content that cannot be used (NaN, Inf, wrong shape, ...).
class InvalidInput : public Error {
 public:
  using Error::Error;
};

/// A covariance or information matrix that is not symmetric positive definite.
class NotPositiveDefinite : public InvalidInput {
 public:
  using InvalidInput::InvalidInput;
};

/// Time stamps that do not increase where they must.
class TimeOrderError : public InvalidInput {
 public:
  using InvalidInput::InvalidInput;
};

}  // namespace furrow
